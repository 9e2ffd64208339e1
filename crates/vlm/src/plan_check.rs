//! Checks shared by both planners: client overrides, per-subgoal lengths, and the
//! affordance compiler every program passes before it is accepted.

use t2reward_affordance::{Detection, ImageSize, LabelTable};

use crate::affordance_check;
use crate::error::SetupError;
use crate::plan::SubgoalSpec;
use crate::stage::Stage;

/// The distinct labels of `detections`, in first-seen order.
pub(crate) fn detection_labels(detections: &[Detection]) -> Vec<String> {
    // A set beside the list keeps this linear: a client may send thousands of labels.
    let mut seen = std::collections::HashSet::new();
    let mut labels: Vec<String> = Vec::new();
    for detection in detections {
        let label = detection.label.trim();
        if !label.is_empty() && seen.insert(label) {
            labels.push(label.to_owned());
        }
    }
    labels
}

/// The label table of a plan's objects; bad client objects are an invalid request.
pub(crate) fn label_table(objects: &[String]) -> Result<LabelTable, SetupError> {
    if objects.is_empty() {
        return Err(SetupError::invalid(
            Stage::Objects,
            "the plan has no objects",
        ));
    }
    LabelTable::new(objects.iter().cloned())
        .map_err(|err| SetupError::invalid(Stage::Objects, err.to_string()))
}

/// Client subgoals must name plan objects.
pub(crate) fn check_subgoal_overrides(
    subgoals: &[SubgoalSpec],
    objects: &[String],
) -> Result<(), SetupError> {
    let known = |label: &str| objects.iter().any(|object| object == label);
    for (index, subgoal) in subgoals.iter().enumerate() {
        if subgoal.text.trim().is_empty() {
            return Err(SetupError::invalid(
                Stage::Subgoals,
                format!("subgoal {index} has no text"),
            ));
        }
        for label in std::iter::once(&subgoal.target).chain(&subgoal.references) {
            if !known(label) {
                return Err(SetupError::invalid(
                    Stage::Subgoals,
                    format!(
                        "subgoal {index} names {label:?}, which is not one of the objects [{}]",
                        quoted_list(objects)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// A per-subgoal override must have one entry per subgoal.
pub(crate) fn check_length(
    stage: Stage,
    what: &str,
    given: usize,
    subgoals: usize,
) -> Result<(), SetupError> {
    if given == 0 || given == subgoals {
        Ok(())
    } else {
        Err(SetupError::invalid(
            stage,
            format!("{given} {what} given for {subgoals} subgoals"),
        ))
    }
}

/// Client affordance programs must compile; the error carries line:column.
pub(crate) fn check_affordance_overrides(
    sources: &[String],
    subgoals: &[SubgoalSpec],
    labels: &LabelTable,
    image_size: ImageSize,
) -> Result<(), SetupError> {
    for (index, (source, subgoal)) in sources.iter().zip(subgoals).enumerate() {
        affordance_check::check(source, labels, &subgoal.target, image_size).map_err(|err| {
            SetupError::invalid(Stage::Affordances, format!("subgoal {index}: {err}"))
        })?;
    }
    Ok(())
}

pub(crate) fn quoted_list(items: &[String]) -> String {
    items
        .iter()
        .map(|item| format!("{item:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}
