//! Reading an answer's text: subgoal sentences and object names matched to labels,
//! names made labels, and one function cut out of a code answer.

use crate::label_match::LabelMatcher;
use crate::parse::ParseError;
use crate::plan::SubgoalSpec;
use crate::plan_check::quoted_list;

/// Subgoal sentences matched to labels; fuzzy matches become warnings.
pub(super) fn specs_from_sentences(
    matcher: &LabelMatcher,
    sentences: &[String],
) -> Result<(Vec<SubgoalSpec>, Vec<String>), ParseError> {
    let mut specs = Vec::with_capacity(sentences.len());
    let mut warnings = Vec::new();
    for sentence in sentences {
        if let Some(word) = transient_word(sentence) {
            return Err(ParseError {
                expected: "subgoals that are lasting states of the objects",
                reason: format!(
                    "subgoal {sentence:?} is about the robot or its grasp ({word:?}): it \
                     stops holding once the object is put down, so the task could never \
                     be done; state where the objects end up instead"
                ),
            });
        }
        let found = matcher.match_sentence(sentence).ok_or_else(|| ParseError {
            expected: "subgoals that name the objects",
            reason: format!(
                "subgoal {sentence:?} must name the object that moves, before its verb, \
                 as one of the objects [{}]",
                matcher.label_list()
            ),
        })?;
        for fuzzy in found.matches.iter().filter(|m| m.is_fuzzy()) {
            warnings.push(format!(
                "subgoal {sentence:?}: read {:?} as the object {:?} (similarity {:.2})",
                fuzzy.found, fuzzy.label, fuzzy.similarity
            ));
        }
        specs.push(SubgoalSpec {
            text: sentence.clone(),
            target: found.target,
            references: found.references,
        });
    }
    Ok((specs, warnings))
}

/// A word that makes a subgoal transient: a state of the robot or of its grasp, which
/// ends when the object is released ("the block is grasped by the robot arm").
fn transient_word(sentence: &str) -> Option<String> {
    const TRANSIENT: &[&str] = &[
        "robot",
        "gripper",
        "grasp",
        "grasps",
        "grasped",
        "grasping",
        "grip",
        "gripped",
        "gripping",
        "hold",
        "holds",
        "held",
        "holding",
        "carried",
        "carrying",
        "lifted",
        "lifting",
        "hand",
        "end-effector",
        "effector",
    ];
    sentence
        .to_lowercase()
        .split(|c: char| !(c.is_alphanumeric() || c == '-'))
        .find(|word| TRANSIENT.contains(word))
        .map(str::to_owned)
}

/// Object names matched to the known labels; unknown names are dropped with a warning.
pub(super) fn match_names(
    matcher: &LabelMatcher,
    names: &[String],
) -> Result<(Vec<String>, Vec<String>), ParseError> {
    let mut objects: Vec<String> = Vec::new();
    let mut warnings = Vec::new();
    for name in names {
        match matcher.match_name(name) {
            Some(found) => {
                if found.is_fuzzy() {
                    warnings.push(format!(
                        "object {name:?} read as the detected label {:?} (similarity {:.2})",
                        found.label, found.similarity
                    ));
                }
                if !objects.contains(&found.label) {
                    objects.push(found.label);
                }
            }
            None => warnings.push(format!(
                "object {name:?} is not among the detected labels and is not tracked"
            )),
        }
    }
    if objects.is_empty() {
        let known: Vec<String> = matcher.labels().map(str::to_owned).collect();
        return Err(ParseError {
            expected: "objects among the detected labels",
            reason: format!("none of {names:?} is one of [{}]", quoted_list(&known)),
        });
    }
    Ok((objects, warnings))
}

/// An object name as a label: trimmed, lowercase, without a leading article.
pub(super) fn object_label(name: &str) -> String {
    let lower = name.trim().to_lowercase();
    let words: Vec<&str> = lower.split_whitespace().collect();
    let words = match words.first() {
        Some(&("a" | "an" | "the")) => &words[1..],
        _ => &words[..],
    };
    words.join(" ")
}

pub(super) fn dedup(items: impl IntoIterator<Item = String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for item in items {
        if !item.is_empty() && !out.contains(&item) {
            out.push(item);
        }
    }
    out
}

/// Keeps only `def name(...)` of a code answer that defines several functions (a
/// model asked for `unsatisfied` may repeat `satisfied`).
pub(super) fn only_function(code: &str, name: &str) -> String {
    let header = format!("def {name}(");
    let mut chunks: Vec<String> = Vec::new();
    for line in code.lines() {
        if line.starts_with("def ") || chunks.is_empty() {
            chunks.push(String::new());
        }
        if let Some(chunk) = chunks.last_mut() {
            chunk.push_str(line);
            chunk.push('\n');
        }
    }
    let defs = chunks.iter().filter(|c| c.starts_with("def ")).count();
    match chunks.iter().find(|chunk| chunk.starts_with(&header)) {
        Some(chunk) if defs > 1 => chunk.trim_end().to_owned(),
        _ => code.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_function_keeps_the_asked_one() {
        let code = "def satisfied(boxes):\n    return workspace()\n\ndef unsatisfied(boxes):\n    return workspace()";
        assert_eq!(
            only_function(code, "unsatisfied"),
            "def unsatisfied(boxes):\n    return workspace()"
        );
        let single = "def unsatisfied(boxes):\n    return workspace()";
        assert_eq!(only_function(single, "unsatisfied"), single);
        assert_eq!(only_function("x = 1", "unsatisfied"), "x = 1");
    }

    #[test]
    fn subgoals_about_the_grasp_are_refused_with_the_reason() {
        let matcher = LabelMatcher::new(["blue cube", "red bowl"]);
        let ask = |sentence: &str| specs_from_sentences(&matcher, &[sentence.to_owned()]);
        let err = ask("The blue block is grasped by the robot arm.").unwrap_err();
        assert!(err.reason.contains("\"grasped\""), "{}", err.reason);
        assert!(
            err.reason.contains("state where the objects end up"),
            "{}",
            err.reason
        );
        assert!(ask("The gripper is holding the blue cube.").is_err());
        let (specs, _) = ask("The blue cube is inside the red bowl.").unwrap();
        assert_eq!(specs[0].target, "blue cube");
    }

    #[test]
    fn object_labels() {
        assert_eq!(object_label("  A Red Cube "), "red cube");
        assert_eq!(object_label("the gray tray"), "gray tray");
        assert_eq!(object_label("apple"), "apple");
    }
}
