//! Any text, compiled as an affordance program against a fixed label table: it compiles
//! or returns a positioned error (the same one `check` gives), and whatever compiles
//! evaluates on every scene below to finite, non-negative distances (or "not observed"
//! / "undefined"), never a panic.

#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use t2reward_affordance::{
    CompileContext, ImageSize, LabelTable, Outcome, ProgramLimits, Rect, SceneState, Scratch,
    check, compile,
};

const IMAGE: ImageSize = ImageSize::new(640, 480);
/// The labels of the reference's examples, so the seeds compile.
const LABELS: [&str; 5] = ["red cube", "red bowl", "gray tray", "green cube", "drawer"];

fn labels() -> &'static LabelTable {
    static LABELS_TABLE: OnceLock<LabelTable> = OnceLock::new();
    LABELS_TABLE.get_or_init(|| match LabelTable::new(LABELS) {
        Ok(table) => table,
        Err(error) => panic!("fixed labels: {error}"),
    })
}

/// Boxes per label (in `LABELS` order) for a few frames: ordinary, the target missing,
/// boxes at and beyond the image border, tiny and huge ones.
fn frames() -> Vec<[Option<[f64; 4]>; 5]> {
    vec![
        [
            Some([100.0, 300.0, 130.0, 330.0]),
            Some([400.0, 250.0, 500.0, 330.0]),
            Some([80.0, 280.0, 300.0, 400.0]),
            Some([200.0, 300.0, 230.0, 330.0]),
            Some([500.0, 50.0, 600.0, 150.0]),
        ],
        [None, Some([400.0, 250.0, 500.0, 330.0]), None, None, None],
        [
            Some([430.0, 270.0, 460.0, 300.0]),
            Some([400.0, 250.0, 500.0, 330.0]),
            None,
            Some([-600.0, -400.0, 1.0, 1.0]),
            Some([520.0, 60.0, 620.0, 160.0]),
        ],
        [
            Some([639.0, 479.0, 1200.0, 900.0]),
            Some([0.0, 0.0, 0.001, 0.001]),
            Some([0.0, 0.0, 640.0, 480.0]),
            Some([-1e6, -1e6, 1e6, 1e6]),
            Some([100.0, 50.0, 100.000_001, 50.000_001]),
        ],
    ]
}

fn evaluate_everywhere(program: &t2reward_affordance::AffordanceProgram) {
    let table = labels();
    let mut scene = SceneState::for_labels(table);
    let mut scratch = Scratch::for_program(program);
    for frame in frames() {
        scene.begin_frame();
        for ((slot, _), corners) in table.iter().zip(frame) {
            let Some([x1, y1, x2, y2]) = corners else {
                continue;
            };
            if let Ok(rect) = Rect::new(x1, y1, x2, y2) {
                let _ = scene.observe(slot, rect);
            }
        }
        match program.evaluate(&scene, &mut scratch) {
            Outcome::Observed { d0, d1 } => {
                assert!(d0.is_finite() && d0 >= 0.0, "d0 = {d0}");
                assert!(d1.is_finite() && d1 >= 0.0, "d1 = {d1}");
            }
            Outcome::NotObserved | Outcome::Undefined(_) => {}
        }
        let _ = program.explain(&scene, &mut scratch);
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(source) = std::str::from_utf8(data) else {
        return;
    };
    let table = labels();
    let checked = check(source, table, IMAGE, &ProgramLimits::default());
    // Two targets: the program's regions are the same, the distances are not.
    for target in ["red cube", "drawer"] {
        let context = CompileContext::new(table, target, IMAGE);
        match compile(source, &context) {
            Ok(program) => {
                assert!(checked.is_ok(), "compiles but check says {checked:?}");
                evaluate_everywhere(&program);
            }
            Err(error) => {
                assert!(error.line >= 1 && error.column >= 1, "{error}");
                assert!(!error.message.is_empty(), "{error:?}");
                assert_eq!(
                    checked.as_ref().err(),
                    Some(&error),
                    "check and compile disagree"
                );
            }
        }
    }
});
