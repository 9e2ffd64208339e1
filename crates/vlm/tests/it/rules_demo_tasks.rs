//! The rules planner plans the four demo tasks of docs/demo-tasks.md from their
//! initial boxes (640 x 480, camera in front of and above the table), h0 included.

use crate::common;

use std::time::Duration;

use common::scene::{self, detection};
use t2reward_affordance::{Detection, ImageSize};
use t2reward_vlm::error::ErrorKind;
use t2reward_vlm::plan::{Plan, PlanLimits, PlanOverrides};
use t2reward_vlm::planner::{SetupPlanner, SetupRequest};
use t2reward_vlm::report::StageSource;
use t2reward_vlm::rules::RulesPlanner;

fn request(task: &str, detections: Vec<Detection>) -> SetupRequest {
    SetupRequest {
        task: task.to_owned(),
        image: None,
        image_size: ImageSize::new(640, 480),
        initial_detections: detections,
        overrides: PlanOverrides::default(),
        limits: PlanLimits::default(),
        deadline: tokio::time::Instant::now() + Duration::from_secs(5),
    }
}

async fn plan(task: &str, detections: Vec<Detection>) -> Plan {
    let outcome = RulesPlanner::new()
        .plan(&request(task, detections))
        .await
        .unwrap();
    assert_eq!(outcome.report.backend, "rules");
    assert_eq!(outcome.report.queries, 0);
    assert!(
        common::all_from(&outcome.report, StageSource::Rules),
        "{:?}",
        outcome.report.stages
    );
    assert!(
        outcome.report.warnings.is_empty(),
        "{:?}",
        outcome.report.warnings
    );
    outcome.plan
}

/// (text, target, references, h0) per subgoal.
fn summary(plan: &Plan) -> Vec<(String, String, Vec<String>, bool)> {
    plan.subgoals
        .iter()
        .map(|s| {
            (
                s.text.clone(),
                s.target.clone(),
                s.references.clone(),
                s.initially_satisfied,
            )
        })
        .collect()
}

fn row(
    text: &str,
    target: &str,
    references: &[&str],
    h0: bool,
) -> (String, String, Vec<String>, bool) {
    (
        text.to_owned(),
        target.to_owned(),
        references.iter().map(|r| (*r).to_owned()).collect(),
        h0,
    )
}

/// A 40-pixel cube with its top-left corner at (x, y).
fn cube(colour: &str, x: f64, y: f64) -> Detection {
    detection(&format!("{colour} cube"), x, y, x + 40.0, y + 40.0)
}

#[tokio::test]
async fn place_same_color() {
    let plan = plan(scene::TASK, scene::detections()).await;
    assert_eq!(
        plan.objects,
        [
            "gray tray",
            "red cube",
            "green cube",
            "blue cube",
            "red bowl",
            "green bowl"
        ]
    );
    assert_eq!(
        summary(&plan),
        [
            row(
                "The red cube is inside the red bowl.",
                "red cube",
                &["red bowl"],
                false
            ),
            row(
                "The green cube is inside the green bowl.",
                "green cube",
                &["green bowl"],
                false
            ),
            row(
                "The blue cube is on top of the gray tray.",
                "blue cube",
                &["gray tray"],
                true
            ),
        ]
    );

    // The red cube already in its bowl: h0 says so.
    let mut detections = scene::detections();
    detections[1] = detection("red cube", 405.0, 280.0, 435.0, 310.0);
    let plan = plan_with(scene::TASK, detections).await;
    assert!(plan.subgoals[0].initially_satisfied);
    assert!(!plan.subgoals[1].initially_satisfied);
}

async fn plan_with(task: &str, detections: Vec<Detection>) -> Plan {
    RulesPlanner::new()
        .plan(&request(task, detections))
        .await
        .unwrap()
        .plan
}

#[tokio::test]
async fn stack_tower() {
    let task = "Stack the blocks in the order red, yellow, gray, green";
    let spread = vec![
        cube("red", 100.0, 300.0),
        cube("yellow", 200.0, 300.0),
        cube("gray", 300.0, 300.0),
        cube("green", 400.0, 300.0),
    ];
    let plan = plan(task, spread).await;
    assert_eq!(
        summary(&plan),
        [
            row(
                "The yellow cube is on top of the red cube.",
                "yellow cube",
                &["red cube"],
                false
            ),
            row(
                "The gray cube is on top of the yellow cube.",
                "gray cube",
                &["yellow cube"],
                false
            ),
            row(
                "The green cube is on top of the gray cube.",
                "green cube",
                &["gray cube"],
                false
            ),
        ]
    );

    // Yellow already stacked on red: seen from the front and above, it sits a little
    // higher in the image, over the red cube.
    let stacked = vec![
        cube("red", 100.0, 300.0),
        cube("yellow", 101.0, 272.0),
        cube("gray", 300.0, 300.0),
        cube("green", 400.0, 300.0),
    ];
    let plan = plan_with(task, stacked).await;
    assert_eq!(common::h0(&plan), [true, false, false]);
}

#[tokio::test]
async fn make_line() {
    let task = "Line up the cubes from left to right in the order red, green, blue";
    let scattered = vec![
        cube("blue", 150.0, 300.0),
        cube("green", 300.0, 320.0),
        cube("red", 450.0, 280.0),
    ];
    let plan = plan(task, scattered).await;
    assert_eq!(
        summary(&plan),
        [
            row(
                "The red cube is on the left of the green cube.",
                "red cube",
                &["green cube"],
                false
            ),
            row(
                "The green cube is on the left of the blue cube.",
                "green cube",
                &["blue cube"],
                false
            ),
        ]
    );

    // Red already one width left of green, level with it.
    let half_done = vec![
        cube("blue", 150.0, 300.0),
        cube("green", 300.0, 320.0),
        cube("red", 240.0, 322.0),
    ];
    let plan = plan_with(task, half_done).await;
    assert_eq!(common::h0(&plan), [true, false]);
}

#[tokio::test]
async fn cleanup_desk() {
    let task = "Open the drawer, then put the red cube and the blue cube in the drawer";
    let closed = vec![
        detection("drawer", 250.0, 150.0, 450.0, 250.0),
        cube("red", 100.0, 350.0),
        cube("blue", 500.0, 350.0),
    ];
    let plan = plan(task, closed).await;
    assert_eq!(plan.objects, ["drawer", "red cube", "blue cube"]);
    assert_eq!(
        summary(&plan),
        [
            row("The drawer is open.", "drawer", &[], false),
            row(
                "The red cube is inside the drawer.",
                "red cube",
                &["drawer"],
                false
            ),
            row(
                "The blue cube is inside the drawer.",
                "blue cube",
                &["drawer"],
                false
            ),
        ]
    );
    assert!(plan.subgoals[0].affordance.contains("initial[\"drawer\"]"));
}

#[tokio::test]
async fn an_object_the_first_frame_lacks_is_kept_and_tracked_once_seen() {
    let outcome = RulesPlanner::new()
        .plan(&request(
            "Put the red cube in the blue bowl",
            scene::detections(),
        ))
        .await
        .unwrap();
    assert!(outcome.plan.objects.contains(&"blue bowl".to_owned()));
    assert_eq!(outcome.plan.subgoals[0].references, ["blue bowl"]);
    assert!(
        outcome
            .report
            .warnings
            .iter()
            .any(|w| w.contains("\"blue bowl\", which the first frame does not show")),
        "{:?}",
        outcome.report.warnings
    );
}

#[tokio::test]
async fn outside_the_task_language_is_invalid_argument() {
    let err = RulesPlanner::new()
        .plan(&request("Juggle the cubes", scene::detections()))
        .await
        .unwrap_err();
    assert_eq!(err.kind(), ErrorKind::InvalidArgument);
    assert!(err.to_string().contains("open the X"), "{err}");

    let err = RulesPlanner::new()
        .plan(&request(scene::TASK, Vec::new()))
        .await
        .unwrap_err();
    assert_eq!(err.kind(), ErrorKind::InvalidArgument);
}
