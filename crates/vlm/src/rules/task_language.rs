//! The controlled task language of the rules planner. It reads the bundled demo tasks
//! and simple phrasings of the same relations, and nothing else:
//!
//! - `place the cubes from the T into the matching colored bowl(s)` (a cube whose
//!   colour has a bowl goes inside it, the others stay on T);
//! - `stack the cubes in the order A, B, C` (first named at the bottom; `..., with the
//!   A cube on top` puts the first at the top) and `stack A on B [on C ...]`;
//! - `line up the cubes from left to right in the order A, B, C` (or right to left);
//! - `put|place|move X [and Y ...] in|into|inside|on|onto|on top of Z`;
//! - `[put|place|move] X [to the|on the] left of Y`, and `right of`;
//! - `open the X`, `close the X` (or `shut`: X starts open and moves away from where it
//!   started, *opened*'s geometry).
//!
//! Clauses are separated by `;`, `.`, `, then`, `then`, or an `and` (or a comma) before
//! a verb; a preamble up to a colon ("Task: ...") is skipped. Objects are matched to the
//! scene's labels ("block" reads as "cube"; a bare colour in a list takes the
//! clause's noun, so "red" in "stack the cubes ..." is "red cube").

use crate::label_match::{LabelMatcher, normalise};
use crate::rules::relation::Relation;

/// The text is outside the task language, or names objects the scene lacks.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct TaskLanguageError {
    message: String,
    /// The object phrase that named no scene object, if that is what went wrong.
    unknown_object: Option<String>,
}

#[allow(non_snake_case)]
fn TaskLanguageError(message: String) -> TaskLanguageError {
    TaskLanguageError {
        message,
        unknown_object: None,
    }
}

impl TaskLanguageError {
    /// The object phrase the scene lacks, when that is the error ("the apple").
    pub fn unknown_object(&self) -> Option<&str> {
        self.unknown_object.as_deref()
    }
}

/// The supported forms, for error messages.
pub const FORMS: &str = "\"place the cubes from the T into the matching colored bowl\", \
\"stack the cubes in the order A, B, C\", \"stack A on B\", \
\"line up the cubes from left to right in the order A, B, C\", \
\"put|place|move X [and Y | each X | every X | all Xs] in|into|inside|on|onto|on top of|\
next to|beside|left of|right of|in front of|behind|above|below Z\", \"open the X\", \"close the X\"; \
clauses joined by \"then\", \";\" or \"and\" before a verb";

/// The relations a task asks for, over `labels` (the scene's object labels).
pub fn read_task(task: &str, labels: &[String]) -> Result<Vec<Relation>, TaskLanguageError> {
    let scene = Scene::new(labels);
    let text = normalise_text(task);
    if text.contains("matching") && text.contains("bowl") {
        return scene.same_color(&text);
    }
    let mut relations = Vec::new();
    for clause in clauses(&text) {
        relations.extend(scene.clause(&clause)?);
    }
    if relations.is_empty() {
        return Err(TaskLanguageError(format!(
            "the rules planner found no subgoal in {task:?}; it reads {FORMS}"
        )));
    }
    Ok(relations)
}

/// Lowercase, `block` read as `cube`, `grey` as `gray`, punctuation other than clause
/// and list separators dropped.
fn normalise_text(task: &str) -> String {
    let mut text = String::with_capacity(task.len());
    for c in task.to_lowercase().chars() {
        if c.is_alphanumeric() || matches!(c, ' ' | ',' | ';' | '.' | ':') {
            text.push(c);
        } else {
            text.push(' ');
        }
    }
    text.split_whitespace()
        .map(|word| {
            let (core, tail) = word.split_at(word.trim_end_matches([',', ';', '.', ':']).len());
            let core = match core {
                "block" => "cube",
                "blocks" => "cubes",
                "grey" => "gray",
                other => other,
            };
            format!("{core}{tail}")
        })
        .collect::<Vec<_>>()
        .join(" ")
}

fn clauses(text: &str) -> Vec<String> {
    // A preamble ends at a colon ("task: put ...", "please do the following: ...").
    let text = text.rsplit_once(':').map_or(text, |(_, rest)| rest);
    let mut text = text
        .replace(", then ", ";")
        .replace(" then ", ";")
        .replace(", and then ", ";");
    // "put X in Y and put Z on W": an "and" before a verb starts a clause.
    for verb in CLAUSE_VERBS {
        text = text
            .replace(&format!(", and {verb} "), &format!("; {verb} "))
            .replace(&format!(" and {verb} "), &format!("; {verb} "))
            .replace(&format!(", {verb} "), &format!("; {verb} "));
    }
    text.split([';', '.'])
        .map(|clause| clause.trim().trim_matches(',').trim().to_owned())
        .filter(|clause| !clause.is_empty())
        .collect()
}

struct Scene<'a> {
    labels: &'a [String],
    normalised: Vec<String>,
}

impl<'a> Scene<'a> {
    fn new(labels: &'a [String]) -> Self {
        Self {
            labels,
            normalised: labels
                .iter()
                .map(|label| normalise(label).join(" "))
                .collect(),
        }
    }

    /// The label an object phrase denotes; a bare colour takes `noun`.
    fn resolve(&self, phrase: &str, noun: Option<&str>) -> Result<String, TaskLanguageError> {
        let words = normalise(phrase);
        let wanted = words.join(" ");
        let exact = |wanted: &str| {
            self.normalised
                .iter()
                .position(|label| label == wanted)
                .map(|index| self.labels[index].clone())
        };
        if let Some(label) = exact(&wanted) {
            return Ok(label);
        }
        if let (Some(noun), [_single]) = (noun, words.as_slice())
            && let Some(label) = exact(&format!("{wanted} {}", normalise(noun).join(" ")))
        {
            return Ok(label);
        }
        // "the cube" when the scene has one cube, "the round bowl" for "green bowl"; a
        // short object phrase only, never a clause's remainder.
        if words.len() <= 4
            && let Some(found) = LabelMatcher::new(self.labels).match_name(phrase)
        {
            return Ok(found.label);
        }
        let phrase = phrase.trim();
        let phrase = phrase.strip_prefix("the ").unwrap_or(phrase);
        Err(TaskLanguageError {
            message: format!(
                "the task names {phrase:?}, which is none of the scene's objects [{}]",
                self.labels
                    .iter()
                    .map(|label| format!("{label:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            unknown_object: Some(phrase.to_owned()),
        })
    }

    fn clause(&self, clause: &str) -> Result<Vec<Relation>, TaskLanguageError> {
        let mut clause = clause.trim_start_matches("and ").trim();
        // Words that only pace the instructions.
        while let Some(rest) = ["please ", "first ", "then ", "now ", "next ", "finally "]
            .iter()
            .find_map(|lead| clause.strip_prefix(lead))
        {
            clause = rest.trim();
        }
        // "put X in Y and the Z on W": each part with its own relation is a clause.
        let parts: Vec<&str> = clause.split(" and ").collect();
        let ordered = clause.contains(" order ");
        if !ordered && parts.len() > 1 && parts.iter().all(|part| has_relation(part)) {
            let mut relations = Vec::new();
            for part in parts {
                relations.extend(self.clause(part)?);
            }
            return Ok(relations);
        }
        if let Some(rest) = clause.strip_prefix("open ") {
            return Ok(vec![Relation::Opened {
                target: self.resolve(rest, None)?,
            }]);
        }
        if let Some(rest) = clause
            .strip_prefix("close ")
            .or_else(|| clause.strip_prefix("shut "))
        {
            return Ok(vec![Relation::Closed {
                target: self.resolve(rest, None)?,
            }]);
        }
        if let Some(rest) = clause.strip_prefix("stack ") {
            return self.stack(rest);
        }
        if clause.starts_with("line up ") || clause.starts_with("arrange ") {
            return self.line(clause);
        }
        type Make = fn(String, String) -> Relation;
        let beside: [(&str, Make); 12] = [
            (" to the left of ", |target, reference| Relation::LeftOf {
                target,
                reference,
            }),
            (" on the left of ", |target, reference| Relation::LeftOf {
                target,
                reference,
            }),
            (" left of ", |target, reference| Relation::LeftOf {
                target,
                reference,
            }),
            (" to the right of ", |target, reference| Relation::RightOf {
                target,
                reference,
            }),
            (" on the right of ", |target, reference| Relation::RightOf {
                target,
                reference,
            }),
            (" right of ", |target, reference| Relation::RightOf {
                target,
                reference,
            }),
            (" next to ", |target, reference| Relation::NextTo {
                target,
                reference,
            }),
            (" beside ", |target, reference| Relation::NextTo {
                target,
                reference,
            }),
            (" in front of ", |target, reference| Relation::InFrontOf {
                target,
                reference,
            }),
            (" behind ", |target, reference| Relation::Behind {
                target,
                reference,
            }),
            (" above ", |target, reference| Relation::OnTopOf {
                target,
                reference,
            }),
            // X below Y: Y ends up on X.
            (" below ", |target, reference| Relation::OnTopOf {
                target: reference,
                reference: target,
            }),
        ];
        for (marker, make) in beside {
            if let Some((before, after)) = clause.split_once(marker) {
                let reference = self.resolve(after, None)?;
                return self
                    .targets(strip_verb(before))?
                    .into_iter()
                    .map(|target| Ok(make(target, reference.clone())))
                    .collect();
            }
        }
        for (marker, on) in [
            (" on top of ", true),
            (" inside ", false),
            (" into ", false),
            (" onto ", true),
            (" in ", false),
            (" on ", true),
        ] {
            if let Some((before, after)) = clause.split_once(marker) {
                let reference = self.resolve(after, None)?;
                return self
                    .targets(strip_verb(before))?
                    .into_iter()
                    .filter(|target| *target != reference)
                    .map(|target| {
                        Ok(if on {
                            Relation::OnTopOf {
                                target,
                                reference: reference.clone(),
                            }
                        } else {
                            Relation::Inside {
                                target,
                                reference: reference.clone(),
                            }
                        })
                    })
                    .collect();
            }
        }
        Err(TaskLanguageError(format!(
            "the rules planner cannot read {clause:?}; it reads {FORMS}"
        )))
    }

    /// The objects a clause moves: `x`, `x and y`, `x, y and z`, or every object of a
    /// kind (`each cube`, `every cube`, `all cubes`, `all the cubes`, `the cubes`);
    /// `from the T` after them is skipped.
    fn targets(&self, text: &str) -> Result<Vec<String>, TaskLanguageError> {
        // Where the objects come from does not change what they must end up as.
        let text = text.split(" from ").next().unwrap_or(text).trim();
        for quantifier in ["each ", "every ", "all the ", "all ", "the "] {
            if let Some(kind) = text.strip_prefix(quantifier) {
                let noun = normalise(kind);
                let plural = kind.trim().ends_with('s') || quantifier != "the ";
                if let ([noun], true) = (noun.as_slice(), plural) {
                    let all: Vec<String> = self
                        .labels
                        .iter()
                        .zip(&self.normalised)
                        .filter(|(_, normal)| normal.rsplit(' ').next() == Some(noun.as_str()))
                        .map(|(label, _)| label.clone())
                        .collect();
                    if !all.is_empty() {
                        return Ok(all);
                    }
                }
            }
        }
        text.split(" and ")
            .flat_map(|part| part.split(','))
            .map(str::trim)
            .filter(|part| !part.is_empty())
            .map(|part| self.resolve(part, None))
            .collect()
    }

    /// `the cubes in the order a, b, c [with the a cube on top]` or `a on b on c`.
    fn stack(&self, rest: &str) -> Result<Vec<Relation>, TaskLanguageError> {
        if let Some((head, order)) = rest.split_once(" order ") {
            let noun = noun_of(head);
            let (order, top) = match order.split_once(" with ") {
                Some((order, top)) => (order, Some(top)),
                None => (order, None),
            };
            let mut names = self.list(order, noun)?;
            if let Some(top) = top {
                let top = top
                    .trim_end_matches(" on top")
                    .trim_end_matches(" at the top");
                if names.first() == Some(&self.resolve(top, noun)?) {
                    names.reverse();
                }
            }
            return Ok(names
                .windows(2)
                .map(|pair| Relation::OnTopOf {
                    target: pair[1].clone(),
                    reference: pair[0].clone(),
                })
                .collect());
        }
        let names = rest
            .split(" on top of ")
            .flat_map(|part| part.split(" on "))
            .map(|part| self.resolve(part, None))
            .collect::<Result<Vec<_>, _>>()?;
        if names.len() < 2 {
            return Err(TaskLanguageError(format!(
                "\"stack {rest}\" names fewer than two objects"
            )));
        }
        Ok(names
            .windows(2)
            .map(|pair| Relation::OnTopOf {
                target: pair[0].clone(),
                reference: pair[1].clone(),
            })
            .collect())
    }

    /// `line up the cubes from left to right in the order a, b, c`.
    fn line(&self, clause: &str) -> Result<Vec<Relation>, TaskLanguageError> {
        let (head, order) = clause.split_once(" order ").ok_or_else(|| {
            TaskLanguageError(format!(
                "{clause:?} gives no order (\"in the order A, B, C\")"
            ))
        })?;
        let mut names = self.list(order, noun_of(head))?;
        if head.contains("right to left") {
            names.reverse();
        }
        Ok(names
            .windows(2)
            .map(|pair| Relation::LeftOf {
                target: pair[0].clone(),
                reference: pair[1].clone(),
            })
            .collect())
    }

    /// `a, b, and c` / `a, b and c` / `of a, b, c`.
    fn list(&self, text: &str, noun: Option<&str>) -> Result<Vec<String>, TaskLanguageError> {
        let text = text.trim().trim_start_matches("of ");
        let names = text
            .split(',')
            .flat_map(|part| part.split(" and "))
            .map(|part| part.trim().trim_start_matches("and ").trim())
            .filter(|part| !part.is_empty())
            .map(|part| self.resolve(part, noun))
            .collect::<Result<Vec<_>, _>>()?;
        if names.len() < 2 {
            return Err(TaskLanguageError(format!(
                "{text:?} names fewer than two objects"
            )));
        }
        Ok(names)
    }

    /// Every cube into the bowl of its colour, or kept on the source container.
    fn same_color(&self, text: &str) -> Result<Vec<Relation>, TaskLanguageError> {
        let source = text
            .split_once(" from ")
            .map(|(_, rest)| {
                let end = [" into ", " in ", " to "]
                    .iter()
                    .filter_map(|marker| rest.find(marker))
                    .min()
                    .unwrap_or(rest.len());
                rest[..end].trim().to_owned()
            })
            .map(|phrase| self.resolve(&phrase, None))
            .transpose()?;
        let mut relations = Vec::new();
        for (label, normalised) in self.labels.iter().zip(&self.normalised) {
            let Some(colour) = normalised.strip_suffix(" cube") else {
                continue;
            };
            let bowl = format!("{colour} bowl");
            if let Some(index) = self.normalised.iter().position(|other| *other == bowl) {
                relations.push(Relation::Inside {
                    target: label.clone(),
                    reference: self.labels[index].clone(),
                });
            } else if let Some(source) = &source {
                relations.push(Relation::OnTopOf {
                    target: label.clone(),
                    reference: source.clone(),
                });
            }
        }
        if relations.is_empty() {
            return Err(TaskLanguageError(
                "the scene has no cube to sort into a matching bowl".into(),
            ));
        }
        Ok(relations)
    }
}

/// Whether a clause part states a relation of its own (not a list item).
fn has_relation(part: &str) -> bool {
    let part = format!(" {part} ");
    [
        " in ",
        " into ",
        " inside ",
        " on ",
        " onto ",
        " left of ",
        " right of ",
        " next to ",
        " beside ",
        " front of ",
        " behind ",
        " above ",
        " below ",
    ]
    .iter()
    .any(|marker| part.contains(marker))
        || ["open ", "close ", "shut "]
            .iter()
            .any(|verb| part.trim_start().starts_with(verb))
}

/// Verbs that begin a clause.
const CLAUSE_VERBS: &[&str] = &[
    "put", "place", "move", "set", "drop", "stack", "open", "close", "shut", "line up", "arrange",
];

fn strip_verb(text: &str) -> &str {
    let text = text.trim();
    for verb in ["put ", "place ", "move ", "set ", "drop "] {
        if let Some(rest) = text.strip_prefix(verb) {
            return rest.trim();
        }
    }
    text
}

/// The noun of a list head: "the cubes in the" -> "cube".
fn noun_of(head: &str) -> Option<&'static str> {
    let words = normalise(head);
    ["cube", "bowl"]
        .into_iter()
        .find(|noun| words.iter().any(|word| word == noun))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(items: &[&str]) -> Vec<String> {
        items.iter().map(|item| (*item).to_owned()).collect()
    }

    fn sentences(relations: &[Relation]) -> Vec<String> {
        relations.iter().map(Relation::sentence).collect()
    }

    #[test]
    fn put_x_in_y_with_several_targets() {
        let scene = labels(&["red cube", "blue cube", "drawer"]);
        let relations = read_task(
            "Open the drawer, then put the red cube and the blue cube in the drawer",
            &scene,
        )
        .unwrap();
        assert_eq!(
            sentences(&relations),
            [
                "The drawer is open.",
                "The red cube is inside the drawer.",
                "The blue cube is inside the drawer."
            ]
        );
    }

    #[test]
    fn stack_forms() {
        let scene = labels(&["red cube", "black cube", "blue cube"]);
        let on = read_task(
            "Stack the red block on the black block on the blue block",
            &scene,
        )
        .unwrap();
        assert_eq!(
            sentences(&on),
            [
                "The red cube is on top of the black cube.",
                "The black cube is on top of the blue cube."
            ]
        );
        // The paper's example: first named on top.
        let paper = read_task(
            "Stack three cubes in the order of red, black, and blue, with the red cube on top.",
            &scene,
        )
        .unwrap();
        assert_eq!(
            sentences(&paper),
            [
                "The black cube is on top of the blue cube.",
                "The red cube is on top of the black cube."
            ]
        );
    }

    #[test]
    fn left_and_right_of() {
        let scene = labels(&["red cube", "green cube"]);
        assert_eq!(
            sentences(
                &read_task("Put the red cube to the left of the green cube.", &scene).unwrap()
            ),
            ["The red cube is on the left of the green cube."]
        );
        assert_eq!(
            sentences(&read_task("green cube right of red cube", &scene).unwrap()),
            ["The green cube is on the right of the red cube."]
        );
        assert_eq!(
            sentences(
                &read_task(
                    "Line up the cubes from right to left in the order red, green",
                    &scene
                )
                .unwrap()
            ),
            ["The green cube is on the left of the red cube."]
        );
    }

    #[test]
    fn preambles_and_clauses_joined_by_and() {
        let scene = labels(&["red cube", "blue cube", "red bowl", "gray tray"]);
        let relations = read_task(
            "Your task: put the red cube in the red bowl and place the blue cube on the gray tray",
            &scene,
        )
        .unwrap();
        assert_eq!(
            sentences(&relations),
            [
                "The red cube is inside the red bowl.",
                "The blue cube is on top of the gray tray."
            ]
        );
    }

    #[test]
    fn an_object_the_scene_lacks_is_named_in_the_error() {
        let scene = labels(&["red bowl"]);
        let err = read_task("Put the apple in the red bowl", &scene).unwrap_err();
        assert_eq!(err.unknown_object(), Some("apple"));
        let err = read_task("Dance around the table", &scene).unwrap_err();
        assert_eq!(err.unknown_object(), None);
    }

    #[test]
    fn clear_errors() {
        let scene = labels(&["red cube", "red bowl"]);
        let err = read_task("Put the apple in the red bowl", &scene).unwrap_err();
        assert!(err.to_string().contains("\"apple\""), "{err}");
        assert!(
            err.to_string().contains("\"red cube\", \"red bowl\""),
            "{err}"
        );
        let err = read_task("Dance around the table", &scene).unwrap_err();
        assert!(err.to_string().contains("open the X"), "{err}");
    }
}
