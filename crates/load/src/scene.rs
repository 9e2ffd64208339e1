//! The synthetic tabletop every load episode plays: N cubes, each lowered into its own
//! bowl and lifted out again, with the *inside* relation per subgoal (the reference
//! program of `crates/affordance/language-reference.md`).
//!
//! The motion is a fixed cycle of [`TabletopScene::CYCLE`] steps, staggered per
//! subgoal, so that in every frame some subgoals are satisfied and others not and each
//! subgoal's status keeps flipping: the filter's particles keep moving as in a real
//! episode.

use t2reward_proto::v1 as pb;

/// CLIPort's colour names, one cube and one bowl of each.
const COLOURS: [&str; 11] = [
    "red", "green", "blue", "yellow", "gray", "brown", "cyan", "white", "purple", "pink", "orange",
];

/// The demo tasks' image size.
pub const IMAGE_WIDTH: u32 = 640;
pub const IMAGE_HEIGHT: u32 = 480;

/// Where the cubes start, and where the bowls stand (image y, pixels).
const START_Y: f32 = 120.0;
const BOWL_Y: f32 = 360.0;

/// The task, its N subgoals and the boxes of every step of the cycle.
#[derive(Debug, Clone)]
pub struct TabletopScene {
    subgoals: usize,
    steps: Vec<Vec<pb::Detection>>,
}

impl TabletopScene {
    /// Steps in one cycle: rest, lower, in the bowl, lift, a quarter each.
    pub const CYCLE: usize = 80;
    /// The most subgoals: one per colour.
    pub const MAX_SUBGOALS: usize = COLOURS.len();

    /// A scene of `subgoals` cube-in-bowl subgoals, in `1..=MAX_SUBGOALS`.
    pub fn new(subgoals: usize) -> anyhow::Result<Self> {
        anyhow::ensure!(
            (1..=Self::MAX_SUBGOALS).contains(&subgoals),
            "--subgoals must be in 1..={} (one cube and bowl per colour), got {subgoals}",
            Self::MAX_SUBGOALS
        );
        let steps = (0..Self::CYCLE)
            .map(|step| detections_at(subgoals, step))
            .collect();
        Ok(Self { subgoals, steps })
    }

    pub fn subgoals(&self) -> usize {
        self.subgoals
    }

    /// The detections of cycle step `step % CYCLE`: every cube, then every bowl.
    pub fn detections(&self, step: usize) -> &[pb::Detection] {
        &self.steps[step % Self::CYCLE]
    }

    /// Every cycle step's detections, in order.
    pub fn steps(&self) -> &[Vec<pb::Detection>] {
        &self.steps
    }

    /// The plan's objects, in order: every cube, then every bowl.
    pub fn objects(&self) -> Vec<String> {
        let colours = &COLOURS[..self.subgoals];
        colours
            .iter()
            .map(|c| format!("{c} cube"))
            .chain(colours.iter().map(|c| format!("{c} bowl")))
            .collect()
    }

    /// OpenEpisode for this scene: the whole plan given, so no VLM and no image; the
    /// first step's boxes as initial detections and h0 as they show it.
    pub fn open_request(&self, filter: pb::FilterSettings) -> pb::OpenEpisodeRequest {
        let colours = &COLOURS[..self.subgoals];
        let cube = |c: &str| format!("{c} cube");
        let bowl = |c: &str| format!("{c} bowl");
        let objects = self.objects();
        let subgoals = colours
            .iter()
            .map(|c| pb::SubgoalSpec {
                text: format!("The {c} cube is inside the {c} bowl."),
                target: cube(c),
                references: vec![bowl(c)],
            })
            .collect();
        let initial_status = (0..self.subgoals)
            .map(|i| satisfied_at(self.subgoals, i, 0))
            .collect();
        let affordances = colours.iter().map(|c| inside_program(&bowl(c))).collect();
        pb::OpenEpisodeRequest {
            task: "Place the cubes into the matching colored bowls".into(),
            initial_detections: self.detections(0).to_vec(),
            filter: Some(filter),
            plan: Some(pb::PlanOverrides {
                objects,
                subgoals,
                initial_status,
                affordances,
            }),
            image_size: Some(pb::ImageSize {
                width: IMAGE_WIDTH,
                height: IMAGE_HEIGHT,
            }),
            ..pb::OpenEpisodeRequest::default()
        }
    }
}

/// The *inside* reference program: the target's centre well within the reference's box
/// (shrunk by a fifth on every side); `unsatisfied` left out, so everywhere else.
pub fn inside_program(reference: &str) -> String {
    format!(
        "def satisfied(boxes):\n    c = boxes[\"{reference}\"]\n    return shrink(c, 0.2 * c.width, 0.2 * c.height)\n"
    )
}

/// Horizontal spacing of the bowls and the sizes of bowls and cubes for N subgoals.
fn layout(subgoals: usize) -> (f32, f32, f32, f32) {
    let spacing = IMAGE_WIDTH as f32 / subgoals as f32;
    let bowl_w = (0.8 * spacing).min(80.0);
    let bowl_h = 0.75 * bowl_w;
    let cube = 0.4 * bowl_w;
    (spacing, bowl_w, bowl_h, cube)
}

/// How far subgoal `i`'s cube is on its way into the bowl at `step`: 0 at rest, 1 in
/// the bowl, staggered by `i / N` of a cycle.
fn progress(subgoals: usize, i: usize, step: usize) -> f32 {
    let cycle = TabletopScene::CYCLE;
    let phase = (step + i * cycle / subgoals) % cycle;
    let quarter = cycle / 4;
    match phase / quarter {
        0 => 0.0,
        1 => (phase - quarter) as f32 / quarter as f32,
        2 => 1.0,
        _ => 1.0 - (phase - 3 * quarter) as f32 / quarter as f32,
    }
}

fn cube_centre_y(subgoals: usize, i: usize, step: usize) -> f32 {
    START_Y + progress(subgoals, i, step) * (BOWL_Y - START_Y)
}

/// Whether cube `i`'s centre lies in its bowl's satisfied region at `step`.
fn satisfied_at(subgoals: usize, i: usize, step: usize) -> bool {
    let (_, _, bowl_h, _) = layout(subgoals);
    (cube_centre_y(subgoals, i, step) - BOWL_Y).abs() <= 0.3 * bowl_h
}

fn detection(label: String, cx: f32, cy: f32, w: f32, h: f32) -> pb::Detection {
    pb::Detection {
        label,
        r#box: Some(pb::BoundingBox {
            x1: cx - 0.5 * w,
            y1: cy - 0.5 * h,
            x2: cx + 0.5 * w,
            y2: cy + 0.5 * h,
        }),
        score: 0.9,
        label_index: None,
    }
}

fn detections_at(subgoals: usize, step: usize) -> Vec<pb::Detection> {
    let (spacing, bowl_w, bowl_h, cube) = layout(subgoals);
    let x = |i: usize| (i as f32 + 0.5) * spacing;
    let cubes = (0..subgoals).map(|i| {
        let y = cube_centre_y(subgoals, i, step);
        detection(format!("{} cube", COLOURS[i]), x(i), y, cube, cube)
    });
    let bowls = (0..subgoals)
        .map(|i| detection(format!("{} bowl", COLOURS[i]), x(i), BOWL_Y, bowl_w, bowl_h));
    cubes.chain(bowls).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_subgoal_is_satisfied_about_half_the_cycle_and_not_in_step() {
        for n in [1, 4, 8, TabletopScene::MAX_SUBGOALS] {
            for i in 0..n {
                let satisfied = (0..TabletopScene::CYCLE)
                    .filter(|&s| satisfied_at(n, i, s))
                    .count();
                // The quarter in the bowl, plus the ends of lowering and lifting.
                assert!(
                    (20..=40).contains(&satisfied),
                    "n {n} subgoal {i}: {satisfied}"
                );
            }
        }
        // With four subgoals the statuses differ within one frame.
        let statuses: Vec<bool> = (0..4).map(|i| satisfied_at(4, i, 0)).collect();
        assert!(
            statuses.contains(&true) && statuses.contains(&false),
            "{statuses:?}"
        );
    }

    #[test]
    fn boxes_are_proper_and_inside_the_image() {
        let scene = TabletopScene::new(8).unwrap();
        for step in scene.steps() {
            assert_eq!(step.len(), 16);
            for d in step {
                let b = d.r#box.unwrap();
                assert!(b.x1 < b.x2 && b.y1 < b.y2, "{d:?}");
                assert!(b.x1 >= 0.0 && b.x2 <= IMAGE_WIDTH as f32, "{d:?}");
                assert!(b.y1 >= 0.0 && b.y2 <= IMAGE_HEIGHT as f32, "{d:?}");
            }
        }
    }

    #[test]
    fn the_plan_names_every_object_and_one_program_per_subgoal() {
        let scene = TabletopScene::new(4).unwrap();
        let request = scene.open_request(pb::FilterSettings::default());
        let plan = request.plan.unwrap();
        assert_eq!(plan.objects.len(), 8);
        assert_eq!(plan.subgoals.len(), 4);
        assert_eq!(plan.initial_status.len(), 4);
        assert_eq!(plan.subgoals[2].target, "blue cube");
        assert_eq!(plan.subgoals[2].references, ["blue bowl"]);
        assert!(plan.affordances[2].contains("boxes[\"blue bowl\"]"));
        assert_eq!(request.initial_detections, scene.detections(0));
        let h0: Vec<bool> = (0..4).map(|i| satisfied_at(4, i, 0)).collect();
        assert_eq!(plan.initial_status, h0);
    }

    #[test]
    fn subgoal_counts_outside_the_colours_are_refused() {
        assert!(TabletopScene::new(0).is_err());
        assert!(TabletopScene::new(TabletopScene::MAX_SUBGOALS + 1).is_err());
    }
}
