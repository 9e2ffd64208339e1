//! The affordance compiler as the planners use it: accept a program only if it
//! compiles for the plan's labels, target and image size; evaluate it on a set of
//! boxes for the rules planner's h0.

use t2reward_affordance::{
    CompileContext, CompileError, Detection, ImageSize, LabelTable, Outcome, SceneState, Scratch,
    compile, diagnose,
};

/// Compiles `source` for `target`; the error displays as `line:column: message`.
pub(crate) fn check(
    source: &str,
    labels: &LabelTable,
    target: &str,
    image_size: ImageSize,
) -> Result<(), CompileError> {
    compile(source, &CompileContext::new(labels, target, image_size)).map(|_| ())
}

/// Like [`check`], the error listing every mistake the compiler can tell apart, one
/// `line:column: message` per line: what a repair prompt sends back, so that sloppy
/// code is fixed in one round rather than one mistake per round.
pub(crate) fn check_all(
    source: &str,
    labels: &LabelTable,
    target: &str,
    image_size: ImageSize,
) -> Result<(), String> {
    let errors = diagnose(source, &CompileContext::new(labels, target, image_size));
    if errors.is_empty() {
        return Ok(());
    }
    Err(errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("\n"))
}

/// Whether the target's centre lies in the `satisfied` region (d1 = 0) when
/// `detections` are the first frame; `None` when the target or a box the program reads
/// is not among them.
pub(crate) fn satisfied_in(
    source: &str,
    labels: &LabelTable,
    target: &str,
    image_size: ImageSize,
    detections: &[Detection],
) -> Result<Option<bool>, CompileError> {
    let program = compile(source, &CompileContext::new(labels, target, image_size))?;
    let mut scene = SceneState::for_labels(labels);
    scene.observe_detections(labels, detections);
    let mut scratch = Scratch::for_program(&program);
    Ok(match program.evaluate(&scene, &mut scratch) {
        Outcome::Observed { d1, .. } => Some(d1 == 0.0),
        Outcome::NotObserved | Outcome::Undefined(_) => None,
    })
}
