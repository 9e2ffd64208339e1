//! The relations the rules planner knows, their subgoal sentences and their
//! affordance programs (written in the affordance language, so they pass the same
//! compiler as a VLM's; see docs/demo-tasks.md for what each relation means).

/// A spatial relation between a target object and a reference.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Relation {
    /// The target's centre is inside the reference's box, shrunk by a margin.
    Inside { target: String, reference: String },
    /// On a cube: a band just above its top edge; on a flat reference (tray,
    /// drawer, plate): the same as inside.
    OnTopOf { target: String, reference: String },
    /// A band beside the reference, one to two object widths away, level with it.
    LeftOf { target: String, reference: String },
    /// The mirror image of `LeftOf`.
    RightOf { target: String, reference: String },
    /// Either band of `LeftOf` and `RightOf`.
    NextTo { target: String, reference: String },
    /// Nearer the camera: a band below the reference in the image, as wide as it.
    InFrontOf { target: String, reference: String },
    /// Farther from the camera: a band above the reference in the image.
    Behind { target: String, reference: String },
    /// The target (a drawer) has moved away from where it started.
    Opened { target: String },
    /// The target (a drawer that starts open) has moved away from where it started:
    /// boxes show a change of place, not which way, so closing is *opened*'s geometry
    /// for an object that starts open.
    Closed { target: String },
}

/// Shrink margin of *inside*, as a fraction of the reference's size per side.
const INSIDE_MARGIN: f64 = 0.2;
/// Half-size of the "not moved" box of *opened*, as a fraction of the initial size,
/// and at least [`OPENED_STILL_MIN_PX`]: a drawer's box is flat, and a tenth of its
/// height is within a tracker's jitter.
const OPENED_STILL: f64 = 0.1;
const OPENED_STILL_MIN_PX: f64 = 8.0;

impl Relation {
    /// The relation a subgoal sentence states about `target` and its first reference,
    /// when it is one of these: "inside"/"in"/"into", "on top of"/"on"/"onto", "left
    /// of", "right of", "open". A VLM's subgoal whose programs never compile falls back
    /// to the relation's own program.
    pub fn from_subgoal(text: &str, target: &str, references: &[String]) -> Option<Self> {
        let words: Vec<String> = text
            .to_lowercase()
            .split(|c: char| !c.is_alphanumeric())
            .filter(|w| !w.is_empty())
            .map(str::to_owned)
            .collect();
        let has = |w: &str| words.iter().any(|word| word == w);
        let target = target.to_owned();
        let Some(reference) = references.first().cloned() else {
            if has("closed") || has("close") || has("shut") {
                return Some(Relation::Closed { target });
            }
            return (has("open") || has("opened")).then_some(Relation::Opened { target });
        };
        if has("next") || has("beside") {
            Some(Relation::NextTo { target, reference })
        } else if has("front") {
            Some(Relation::InFrontOf { target, reference })
        } else if has("behind") {
            Some(Relation::Behind { target, reference })
        } else if has("left") {
            Some(Relation::LeftOf { target, reference })
        } else if has("right") {
            Some(Relation::RightOf { target, reference })
        } else if has("inside") || has("in") || has("into") || has("within") {
            Some(Relation::Inside { target, reference })
        } else if has("on") || has("onto") || has("top") || has("atop") {
            Some(Relation::OnTopOf { target, reference })
        } else {
            None
        }
    }

    /// The object whose position decides the relation.
    pub fn target(&self) -> &str {
        match self {
            Relation::Inside { target, .. }
            | Relation::OnTopOf { target, .. }
            | Relation::LeftOf { target, .. }
            | Relation::RightOf { target, .. }
            | Relation::NextTo { target, .. }
            | Relation::InFrontOf { target, .. }
            | Relation::Behind { target, .. }
            | Relation::Opened { target }
            | Relation::Closed { target } => target,
        }
    }

    /// The other objects it refers to.
    pub fn references(&self) -> Vec<String> {
        match self {
            Relation::Inside { reference, .. }
            | Relation::OnTopOf { reference, .. }
            | Relation::LeftOf { reference, .. }
            | Relation::RightOf { reference, .. }
            | Relation::NextTo { reference, .. }
            | Relation::InFrontOf { reference, .. }
            | Relation::Behind { reference, .. } => vec![reference.clone()],
            Relation::Opened { .. } | Relation::Closed { .. } => Vec::new(),
        }
    }

    /// The subgoal sentence, in docs/demo-tasks.md's wording.
    pub fn sentence(&self) -> String {
        match self {
            Relation::Inside { target, reference } => {
                format!("The {target} is inside the {reference}.")
            }
            Relation::OnTopOf { target, reference } => {
                format!("The {target} is on top of the {reference}.")
            }
            Relation::LeftOf { target, reference } => {
                format!("The {target} is on the left of the {reference}.")
            }
            Relation::RightOf { target, reference } => {
                format!("The {target} is on the right of the {reference}.")
            }
            Relation::NextTo { target, reference } => {
                format!("The {target} is next to the {reference}.")
            }
            Relation::InFrontOf { target, reference } => {
                format!("The {target} is in front of the {reference}.")
            }
            Relation::Behind { target, reference } => {
                format!("The {target} is behind the {reference}.")
            }
            Relation::Opened { target } => format!("The {target} is open."),
            Relation::Closed { target } => format!("The {target} is closed."),
        }
    }

    /// The affordance program: `satisfied` and `unsatisfied` over the same region.
    pub fn program(&self) -> String {
        let (setup, region) = match self {
            Relation::Inside { reference, .. } => inside(reference),
            Relation::OnTopOf { reference, .. } if is_cube(reference) => stacked_on(reference),
            Relation::OnTopOf { reference, .. } => inside(reference),
            Relation::LeftOf { reference, .. } => beside(reference, Side::Left),
            Relation::RightOf { reference, .. } => beside(reference, Side::Right),
            Relation::NextTo { reference, .. } => {
                let (setup, left) = beside(reference, Side::Left);
                let (_, right) = beside(reference, Side::Right);
                (setup, format!("{left} | {right}"))
            }
            Relation::InFrontOf { reference, .. } => (
                format!("r = boxes[{}]", literal(reference)),
                "rect(r.x1, r.y2 + 0.25 * r.height, r.x2, r.y2 + 1.75 * r.height)".to_owned(),
            ),
            Relation::Behind { reference, .. } => (
                format!("r = boxes[{}]", literal(reference)),
                "rect(r.x1, r.y1 - 1.75 * r.height, r.x2, r.y1 - 0.25 * r.height)".to_owned(),
            ),
            Relation::Opened { target } | Relation::Closed { target } => {
                let setup = format!("d = initial[{}]", literal(target));
                let still = format!(
                    "expand(d.center, max({f} * d.width, {px}), max({f} * d.height, {px}))",
                    f = OPENED_STILL,
                    px = OPENED_STILL_MIN_PX
                );
                return format!(
                    "def satisfied(boxes):\n    {setup}\n    return workspace() - {still}\n\n\
                     def unsatisfied(boxes):\n    {setup}\n    return {still}\n"
                );
            }
        };
        format!(
            "def satisfied(boxes):\n    {setup}\n    return {region}\n\n\
             def unsatisfied(boxes):\n    {setup}\n    return workspace() - {region}\n"
        )
    }
}

enum Side {
    Left,
    Right,
}

fn inside(reference: &str) -> (String, String) {
    (
        format!("r = boxes[{}]", literal(reference)),
        format!(
            "shrink(r, {m} * r.width, {m} * r.height)",
            m = INSIDE_MARGIN
        ),
    )
}

/// Seen from the front and above, a cube stacked on another has its centre a little
/// above the lower cube's top edge, horizontally over it. The band is sized by the
/// lower cube's width: once a cube sits on it, the lower cube's visible box shrinks to
/// a sliver in height, but not in width.
fn stacked_on(reference: &str) -> (String, String) {
    (
        format!("r = boxes[{}]", literal(reference)),
        "rect(r.x1 + 0.15 * r.width, r.y1 - 0.9 * r.width, r.x2 - 0.15 * r.width, r.y1 + 0.3 * r.width)"
            .to_owned(),
    )
}

/// Centre-to-centre one to two widths away, level with the reference.
fn beside(reference: &str, side: Side) -> (String, String) {
    let region = match side {
        Side::Left => "rect(r.x1 - 1.75 * r.width, r.y1, r.x1 - 0.25 * r.width, r.y2)",
        Side::Right => "rect(r.x2 + 0.25 * r.width, r.y1, r.x2 + 1.75 * r.width, r.y2)",
    };
    (
        format!("r = boxes[{}]", literal(reference)),
        region.to_owned(),
    )
}

fn is_cube(label: &str) -> bool {
    label.ends_with(" cube") || label == "cube"
}

/// A double-quoted string literal of the affordance language.
fn literal(label: &str) -> String {
    let mut out = String::with_capacity(label.len() + 2);
    out.push('"');
    for c in label.chars() {
        if c == '"' || c == '\\' {
            out.push('\\');
        }
        out.push(c);
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subgoal_sentences_name_their_relation() {
        let bowl = ["red bowl".to_owned()];
        let of = |text: &str, references: &[String]| {
            Relation::from_subgoal(text, "red cube", references)
        };
        assert_eq!(
            of("The red cube is in the red bowl.", &bowl),
            Some(Relation::Inside {
                target: "red cube".into(),
                reference: "red bowl".into()
            })
        );
        assert!(matches!(
            of("The red cube sits on the red bowl", &bowl),
            Some(Relation::OnTopOf { .. })
        ));
        assert!(matches!(
            of("The red cube is to the left of the red bowl", &bowl),
            Some(Relation::LeftOf { .. })
        ));
        assert!(matches!(
            of("The drawer is opened", &[]),
            Some(Relation::Opened { .. })
        ));
        assert!(matches!(
            of("The drawer is closed", &[]),
            Some(Relation::Closed { .. })
        ));
        assert_eq!(of("The red cube is near the red bowl", &bowl), None);
    }

    #[test]
    fn sentences_follow_the_demo_tasks() {
        let r = Relation::Inside {
            target: "red cube".into(),
            reference: "red bowl".into(),
        };
        assert_eq!(r.sentence(), "The red cube is inside the red bowl.");
        assert_eq!(r.target(), "red cube");
        assert_eq!(r.references(), vec!["red bowl".to_owned()]);
        let o = Relation::Opened {
            target: "drawer".into(),
        };
        assert_eq!(o.sentence(), "The drawer is open.");
        assert!(o.references().is_empty());
        assert!(o.program().contains("initial[\"drawer\"]"));
        let c = Relation::Closed {
            target: "drawer".into(),
        };
        assert_eq!(c.sentence(), "The drawer is closed.");
        assert_eq!(c.program(), o.program(), "a change of place either way");
    }

    #[test]
    fn on_top_of_depends_on_the_reference() {
        let on_tray = Relation::OnTopOf {
            target: "blue cube".into(),
            reference: "gray tray".into(),
        };
        let on_cube = Relation::OnTopOf {
            target: "blue cube".into(),
            reference: "red cube".into(),
        };
        assert!(on_tray.program().contains("shrink("));
        assert!(on_cube.program().contains("r.y1 - 0.9 * r.width"));
    }

    /// Evaluates `relation` with the boxes of the initial and the current frame.
    fn distances(
        relation: &Relation,
        initial: &[(&str, [f64; 4])],
        now: &[(&str, [f64; 4])],
    ) -> (f64, f64) {
        use t2reward_affordance::{
            CompileContext, ImageSize, LabelTable, Rect, SceneState, Scratch,
        };
        let labels = LabelTable::new(initial.iter().map(|(l, _)| *l)).unwrap();
        let program = t2reward_affordance::compile(
            &relation.program(),
            &CompileContext::new(&labels, relation.target(), ImageSize::new(640, 480)),
        )
        .unwrap();
        let mut scene = SceneState::for_labels(&labels);
        for frame in [initial, now] {
            scene.begin_frame();
            for (label, [x1, y1, x2, y2]) in frame {
                scene
                    .observe(
                        labels.slot(label).unwrap(),
                        Rect::new(*x1, *y1, *x2, *y2).unwrap(),
                    )
                    .unwrap();
            }
        }
        program
            .evaluate(&scene, &mut Scratch::for_program(&program))
            .distances()
            .unwrap()
    }

    #[test]
    fn a_cube_on_a_mostly_covered_cube_is_on_top_of_it() {
        let on = Relation::OnTopOf {
            target: "yellow cube".into(),
            reference: "red cube".into(),
        };
        // The red cube's visible box is the strip below the yellow cube: 30 wide, 8 high.
        let boxes = [
            ("yellow cube", [300.0, 262.0, 330.0, 292.0]),
            ("red cube", [300.0, 292.0, 330.0, 300.0]),
        ];
        let (d0, d1) = distances(&on, &boxes, &boxes);
        assert_eq!(d1, 0.0);
        assert!(d0 > 0.0);
    }

    #[test]
    fn a_drawer_at_rest_under_jitter_is_not_open() {
        let open = Relation::Opened {
            target: "drawer".into(),
        };
        // A flat drawer box, 120 x 30, whose detection jitters by a few pixels.
        let start = [("drawer", [260.0, 300.0, 380.0, 330.0])];
        let jittered = [("drawer", [263.0, 304.0, 382.0, 333.0])];
        let (d0, d1) = distances(&open, &start, &jittered);
        assert_eq!(d0, 0.0, "still where it started");
        assert!(d1 > 0.0);
        // Pulled out towards the camera: lower in the image and larger.
        let pulled = [("drawer", [250.0, 330.0, 390.0, 370.0])];
        let (d0, d1) = distances(&open, &start, &pulled);
        assert_eq!(d1, 0.0);
        assert!(d0 > 0.0);
    }
}
