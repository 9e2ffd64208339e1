//! The rules planner's task language on phrasings written for this test (none is a
//! demo task): each must read as exactly the subgoals listed, in order.

use t2reward_vlm::rules::task_language::read_task;

const LABELS: [&str; 9] = [
    "red cube",
    "blue cube",
    "green cube",
    "red bowl",
    "blue bowl",
    "gray tray",
    "drawer",
    "plate",
    "fork",
];

const PHRASINGS: &[(&str, &[&str])] = &[
    (
        "Put the red cube in the red bowl",
        &["The red cube is inside the red bowl."],
    ),
    (
        "place the blue block into the blue bowl.",
        &["The blue cube is inside the blue bowl."],
    ),
    (
        "Move the green cube inside the red bowl",
        &["The green cube is inside the red bowl."],
    ),
    (
        "Drop the red cube onto the gray tray",
        &["The red cube is on top of the gray tray."],
    ),
    (
        "Set the fork on the plate",
        &["The fork is on top of the plate."],
    ),
    (
        "Put the red cube on top of the blue cube",
        &["The red cube is on top of the blue cube."],
    ),
    (
        "Stack the green cube on the red cube",
        &["The green cube is on top of the red cube."],
    ),
    (
        "Put the fork to the left of the plate",
        &["The fork is on the left of the plate."],
    ),
    (
        "Place the fork on the right of the plate",
        &["The fork is on the right of the plate."],
    ),
    (
        "Move the red cube next to the blue bowl",
        &["The red cube is next to the blue bowl."],
    ),
    (
        "Put the fork beside the plate",
        &["The fork is next to the plate."],
    ),
    (
        "Put the green cube in front of the gray tray",
        &["The green cube is in front of the gray tray."],
    ),
    (
        "Move the blue cube behind the red bowl",
        &["The blue cube is behind the red bowl."],
    ),
    (
        "Hold the red cube above the blue cube",
        &["The red cube is on top of the blue cube."],
    ),
    (
        "Place the blue cube below the red cube",
        &["The red cube is on top of the blue cube."],
    ),
    ("Open the drawer", &["The drawer is open."]),
    ("Please open the drawer.", &["The drawer is open."]),
    ("Close the drawer", &["The drawer is closed."]),
    (
        "Put the red cube in the drawer and shut the drawer",
        &[
            "The red cube is inside the drawer.",
            "The drawer is closed.",
        ],
    ),
    (
        "Put the red cube and the blue cube on the gray tray",
        &[
            "The red cube is on top of the gray tray.",
            "The blue cube is on top of the gray tray.",
        ],
    ),
    (
        "Put the red cube, the blue cube and the green cube in the drawer",
        &[
            "The red cube is inside the drawer.",
            "The blue cube is inside the drawer.",
            "The green cube is inside the drawer.",
        ],
    ),
    (
        "Put each cube on the gray tray",
        &[
            "The red cube is on top of the gray tray.",
            "The blue cube is on top of the gray tray.",
            "The green cube is on top of the gray tray.",
        ],
    ),
    (
        "Move every block into the drawer",
        &[
            "The red cube is inside the drawer.",
            "The blue cube is inside the drawer.",
            "The green cube is inside the drawer.",
        ],
    ),
    (
        "Put all the cubes in the drawer",
        &[
            "The red cube is inside the drawer.",
            "The blue cube is inside the drawer.",
            "The green cube is inside the drawer.",
        ],
    ),
    (
        "Put all bowls on the gray tray",
        &[
            "The red bowl is on top of the gray tray.",
            "The blue bowl is on top of the gray tray.",
        ],
    ),
    (
        "Open the drawer, then put the red cube in the drawer",
        &["The drawer is open.", "The red cube is inside the drawer."],
    ),
    (
        "Open the drawer and put the red cube in the drawer",
        &["The drawer is open.", "The red cube is inside the drawer."],
    ),
    (
        "Put the red cube in the red bowl and put the blue cube in the blue bowl",
        &[
            "The red cube is inside the red bowl.",
            "The blue cube is inside the blue bowl.",
        ],
    ),
    (
        "Put the red cube in the red bowl, and place the blue cube in the blue bowl.",
        &[
            "The red cube is inside the red bowl.",
            "The blue cube is inside the blue bowl.",
        ],
    ),
    (
        "Put the red cube in the red bowl; put the fork on the plate",
        &[
            "The red cube is inside the red bowl.",
            "The fork is on top of the plate.",
        ],
    ),
    (
        "First put the fork left of the plate. Then put the red cube on the gray tray.",
        &[
            "The fork is on the left of the plate.",
            "The red cube is on top of the gray tray.",
        ],
    ),
    (
        "Task: put the green cube into the blue bowl",
        &["The green cube is inside the blue bowl."],
    ),
    (
        "Instructions for the robot: move the red block onto the blue block",
        &["The red cube is on top of the blue cube."],
    ),
    (
        "Move the red cube from the grey tray into the red bowl",
        &["The red cube is inside the red bowl."],
    ),
    ("Put the cube in the red bowl", &[]),
    (
        "Put the silver fork on the white plate",
        &["The fork is on top of the plate."],
    ),
    (
        "Put the fork right of the plate",
        &["The fork is on the right of the plate."],
    ),
    (
        "Stack the red cube on the blue cube on the green cube",
        &[
            "The red cube is on top of the blue cube.",
            "The blue cube is on top of the green cube.",
        ],
    ),
    (
        "Line up the cubes from left to right in the order blue, red, green",
        &[
            "The blue cube is on the left of the red cube.",
            "The red cube is on the left of the green cube.",
        ],
    ),
    (
        "red cube left of blue cube",
        &["The red cube is on the left of the blue cube."],
    ),
    (
        "Put the red cube in the drawer and the blue cube on the plate",
        &[
            "The red cube is inside the drawer.",
            "The blue cube is on top of the plate.",
        ],
    ),
    (
        "Move the green block to the right of the red block, then open the drawer",
        &[
            "The green cube is on the right of the red cube.",
            "The drawer is open.",
        ],
    ),
];

#[test]
fn every_phrasing_reads_as_its_subgoals() {
    let labels: Vec<String> = LABELS.iter().map(|l| (*l).to_owned()).collect();
    let mut wrong = Vec::new();
    for (task, expected) in PHRASINGS {
        let read = read_task(task, &labels).map(|relations| {
            relations
                .iter()
                .map(t2reward_vlm::rules::relation::Relation::sentence)
                .collect::<Vec<_>>()
        });
        match (&read, expected.is_empty()) {
            (Ok(sentences), false) if sentences == expected => {}
            // Marked with no subgoals: must be refused (ambiguous or unreadable).
            (Err(_), true) => {}
            _ => wrong.push(format!("{task:?}: {read:?}")),
        }
    }
    assert!(PHRASINGS.len() >= 40, "{} phrasings", PHRASINGS.len());
    // Every relation's program compiles against the scene (new relations included).
    let table = t2reward_affordance::LabelTable::new(LABELS).unwrap();
    let image = t2reward_affordance::ImageSize::new(640, 480);
    for (task, _) in PHRASINGS {
        for relation in read_task(task, &labels).unwrap_or_default() {
            let context =
                t2reward_affordance::CompileContext::new(&table, relation.target(), image);
            if let Err(err) = t2reward_affordance::compile(&relation.program(), &context) {
                wrong.push(format!("{task:?}: {}: {err}", relation.sentence()));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} of {} misread:\n{}",
        wrong.len(),
        PHRASINGS.len(),
        wrong.join("\n")
    );
}
