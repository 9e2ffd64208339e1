//! A re-check's revised subgoals and where each comes from: a subgoal of the old plan
//! it continues (same target and references), or none, a new subgoal whose h0 and
//! program are planned afresh.

use crate::error::SetupError;
use crate::plan::{Subgoal, SubgoalSpec};
use crate::stage::Stage;

/// Where one subgoal of a revised plan comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Origin {
    /// It continues the old plan's subgoal at this index.
    Continues(usize),
    /// It is new: the index among the new subgoals, in plan order.
    New(usize),
}

/// The origins of a revised plan's subgoals.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Revision {
    origins: Vec<Origin>,
    new: usize,
}

impl Revision {
    /// For each subgoal of `revised`, the old subgoal it continues: the same target and
    /// references, each old subgoal continued at most once.
    pub(crate) fn new(old: &[Subgoal], revised: &[SubgoalSpec]) -> Self {
        let mut taken = vec![false; old.len()];
        let mut new = 0;
        let origins = revised
            .iter()
            .map(|spec| {
                let found = old.iter().enumerate().position(|(index, subgoal)| {
                    !taken[index]
                        && subgoal.target == spec.target
                        && same_set(&subgoal.references, &spec.references)
                });
                match found {
                    Some(index) => {
                        taken[index] = true;
                        Origin::Continues(index)
                    }
                    None => {
                        new += 1;
                        Origin::New(new - 1)
                    }
                }
            })
            .collect();
        Self { origins, new }
    }

    /// Per subgoal, the old subgoal it continues (the outcome's `previous`).
    pub(crate) fn previous(&self) -> Vec<Option<usize>> {
        self.origins
            .iter()
            .map(|origin| match origin {
                Origin::Continues(index) => Some(*index),
                Origin::New(_) => None,
            })
            .collect()
    }

    /// The items of the new subgoals, from one item per subgoal of the revised plan.
    pub(crate) fn new_ones<T: Clone>(&self, items: &[T]) -> Vec<T> {
        self.origins
            .iter()
            .zip(items)
            .filter(|(origin, _)| matches!(origin, Origin::New(_)))
            .map(|(_, item)| item.clone())
            .collect()
    }

    /// One value per subgoal of the revised plan: `kept` of the old subgoal it
    /// continues, or its entry of `planned` (one per new subgoal).
    pub(crate) fn merge<T: Clone>(
        &self,
        stage: Stage,
        old: &[Subgoal],
        kept: impl Fn(&Subgoal) -> T,
        planned: &[T],
    ) -> Result<Vec<T>, SetupError> {
        if planned.len() != self.new {
            return Err(SetupError::Inconsistent {
                stage,
                message: format!("{} answers for {} new subgoals", planned.len(), self.new),
            });
        }
        self.origins
            .iter()
            .map(|origin| {
                let value = match origin {
                    Origin::Continues(index) => old.get(*index).map(&kept),
                    Origin::New(index) => planned.get(*index).cloned(),
                };
                value.ok_or_else(|| SetupError::Inconsistent {
                    stage,
                    message: "a revised subgoal continues no old subgoal".into(),
                })
            })
            .collect()
    }
}

fn same_set(a: &[String], b: &[String]) -> bool {
    a.len() == b.len() && a.iter().all(|item| b.contains(item))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn subgoal(target: &str, reference: &str, h0: bool, program: &str) -> Subgoal {
        Subgoal {
            text: format!("The {target} is inside the {reference}."),
            target: target.into(),
            references: vec![reference.into()],
            initially_satisfied: h0,
            affordance: program.into(),
        }
    }

    fn spec(target: &str, reference: &str) -> SubgoalSpec {
        subgoal(target, reference, false, "").spec()
    }

    #[test]
    fn continued_subgoals_match_by_objects() {
        let old = vec![subgoal("red cube", "red bowl", true, "")];
        let new = vec![spec("blue cube", "blue bowl"), spec("red cube", "red bowl")];
        let revision = Revision::new(&old, &new);
        assert_eq!(revision.origins, [Origin::New(0), Origin::Continues(0)]);
        assert_eq!(revision.previous(), [None, Some(0)]);
    }

    #[test]
    fn an_old_subgoal_is_continued_once() {
        let old = vec![subgoal("red cube", "red bowl", true, "")];
        let new = vec![spec("red cube", "red bowl"), spec("red cube", "red bowl")];
        assert_eq!(
            Revision::new(&old, &new).origins,
            [Origin::Continues(0), Origin::New(0)]
        );
    }

    #[test]
    fn merge_keeps_continued_and_places_new_values_in_order() {
        let old = vec![
            subgoal("red cube", "red bowl", true, "old red"),
            subgoal("green cube", "green bowl", false, "old green"),
        ];
        let new = vec![
            spec("blue cube", "blue bowl"),
            spec("green cube", "green bowl"),
            spec("black cube", "blue cube"),
        ];
        let revision = Revision::new(&old, &new);
        assert_eq!(revision.new_ones(&["a", "b", "c"]), ["a", "c"]);
        let status = revision
            .merge(
                Stage::InitialStatus,
                &old,
                |s| s.initially_satisfied,
                &[true, false],
            )
            .unwrap();
        assert_eq!(status, [true, false, false]);
        let programs = revision
            .merge(
                Stage::Affordances,
                &old,
                |s| s.affordance.clone(),
                &["blue".to_owned(), "black".to_owned()],
            )
            .unwrap();
        assert_eq!(programs, ["blue", "old green", "black"]);
    }

    #[test]
    fn merge_refuses_a_wrong_number_of_new_values() {
        let old = vec![subgoal("red cube", "red bowl", true, "")];
        let revision = Revision::new(&old, &[spec("blue cube", "blue bowl")]);
        let err = revision
            .merge(Stage::InitialStatus, &old, |s| s.initially_satisfied, &[])
            .unwrap_err();
        assert!(
            err.to_string().contains("0 answers for 1 new subgoals"),
            "{err}"
        );
    }
}
