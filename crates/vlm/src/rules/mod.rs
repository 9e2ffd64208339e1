//! The `rules` planner: a deterministic offline planner for demos and CI. It is NOT a
//! VLM and sees no pixels. Objects are the labels of the initial detections; subgoals
//! come from a small controlled task language (see [`task_language`]) that covers the
//! bundled demo tasks of docs/demo-tasks.md; affordances are programs from relation
//! templates, compiled like a VLM's; h0 evaluates each program on the initial boxes
//! (satisfied when the target's centre lies in the `satisfied` region).

pub mod relation;
pub mod task_language;

use futures::FutureExt as _;
use futures::future::BoxFuture;

use crate::affordance_check;
use crate::error::SetupError;
use crate::pipeline::{
    DraftSubgoals, MissedObjects, PlanStages, SetupPipeline, StageInput, SubgoalInput,
};
use crate::plan::SubgoalSpec;
use crate::plan_check;
use crate::planner::{RecheckOutcome, RecheckRequest, SetupOutcome, SetupPlanner, SetupRequest};
use crate::report::StageSource;
use crate::stage::Stage;
use crate::stage_run::StageRun;
use relation::Relation;

/// The rules planner's name in reports and metrics.
pub const RULES_BACKEND: &str = "rules";
/// The task language's version, reported as the model.
pub const RULES_MODEL: &str = "task-language-1";

/// The offline planner.
#[derive(Debug, Default, Clone, Copy)]
pub struct RulesPlanner;

impl RulesPlanner {
    /// The planner.
    pub fn new() -> Self {
        Self
    }
}

/// The pipeline over the rules: no cache (planning is cheaper than a lookup).
static PIPELINE: SetupPipeline<RulesStages> = SetupPipeline::new(RulesStages, None);

/// The stages as rules: objects from the initial detections, subgoals and their
/// programs from the task language, h0 from the programs on the initial boxes.
#[derive(Debug)]
struct RulesStages;

impl PlanStages for RulesStages {
    const SOURCE: StageSource = StageSource::Rules;
    const STATUS_READS_PROGRAMS: bool = true;

    fn backend(&self) -> &str {
        RULES_BACKEND
    }

    fn model(&self) -> &str {
        RULES_MODEL
    }

    /// The initial detections' labels, and every object the task names that the first
    /// frame lacks (a cube still hidden in a drawer): those are tracked once detected.
    async fn objects(
        &self,
        run: &StageRun,
        input: &StageInput<'_>,
    ) -> Result<Vec<String>, SetupError> {
        let mut objects = plan_check::detection_labels(input.detections);
        if objects.is_empty() {
            return Err(SetupError::invalid(
                Stage::Objects,
                "the rules planner takes its objects from the initial detections; send \
                 initial_detections or plan.objects",
            ));
        }
        while objects.len() < input.limits.max_objects {
            let Err(err) = task_language::read_task(input.task, &objects) else {
                break;
            };
            let Some(phrase) = err.unknown_object() else {
                break;
            };
            let label = crate::label_match::label_from_name(phrase);
            if label.is_empty() || objects.contains(&label) {
                break;
            }
            run.warn(format!(
                "the task names {label:?}, which the first frame does not show; it is \
                 tracked from the frame it is first detected in"
            ));
            objects.push(label);
        }
        Ok(objects)
    }

    async fn subgoals(
        &self,
        _run: &StageRun,
        input: &StageInput<'_>,
        objects: &[String],
    ) -> Result<DraftSubgoals, SetupError> {
        let relations = task_language::read_task(input.task, objects)
            .map_err(|err| SetupError::invalid(Stage::Subgoals, err.to_string()))?;
        Ok(DraftSubgoals {
            specs: relations.iter().map(spec_of).collect(),
            programs: Some(relations.iter().map(Relation::program).collect()),
        })
    }

    /// h0 per subgoal: whether the target's initial centre lies in the `satisfied`
    /// region evaluated on the initial boxes. A target not detected counts as not yet
    /// satisfied, with a warning.
    async fn initial_status(
        &self,
        run: &StageRun,
        at: &SubgoalInput<'_>,
    ) -> Result<Vec<bool>, SetupError> {
        let programs = at.programs.ok_or_else(|| SetupError::Inconsistent {
            stage: Stage::InitialStatus,
            message: "h0 is read from the programs, and none were given".into(),
        })?;
        Ok(at
            .specs
            .iter()
            .zip(programs)
            .map(|(spec, program)| initial_status(run, at, spec, program))
            .collect())
    }

    async fn affordances(
        &self,
        _run: &StageRun,
        at: &SubgoalInput<'_>,
    ) -> Result<Vec<String>, SetupError> {
        let (labels, image_size) = (at.labels, at.input.image_size);
        let programs = at.drafts.ok_or_else(|| {
            SetupError::invalid(
                Stage::Affordances,
                "the rules planner writes programs only for the subgoals it plans; with \
                 plan.subgoals given, give plan.affordances too",
            )
        })?;
        for (index, (program, spec)) in programs.iter().zip(at.specs).enumerate() {
            // A template that does not compile is a defect here, not the client's.
            affordance_check::check(program, labels, &spec.target, image_size).map_err(|err| {
                SetupError::AffordanceRejected {
                    subgoal: index,
                    function: "satisfied",
                    attempts: 1,
                    message: err.to_string(),
                }
            })?;
        }
        Ok(programs.to_vec())
    }

    async fn missed_objects(
        &self,
        _run: &StageRun,
        request: &RecheckRequest,
    ) -> Result<MissedObjects, SetupError> {
        // Without a VLM, a missed object is one the tracker reports but the plan lacks.
        let added = plan_check::detection_labels(&request.boxes)
            .into_iter()
            .filter(|label| !request.plan.objects.contains(label))
            .collect();
        Ok(MissedObjects {
            added,
            marked: None,
        })
    }
}

fn spec_of(relation: &Relation) -> SubgoalSpec {
    SubgoalSpec {
        text: relation.sentence(),
        target: relation.target().to_owned(),
        references: relation.references(),
    }
}

/// One subgoal's h0 from its program on the initial boxes.
fn initial_status(
    run: &StageRun,
    at: &SubgoalInput<'_>,
    spec: &SubgoalSpec,
    program: &str,
) -> bool {
    let input = &at.input;
    let satisfied = affordance_check::satisfied_in(
        program,
        at.labels,
        &spec.target,
        input.image_size,
        input.detections,
    );
    match satisfied {
        Ok(Some(satisfied)) => satisfied,
        Ok(None) => {
            run.warn(format!(
                "subgoal {:?}: an object it reads is not in the initial detections; \
                 h0 taken as not satisfied",
                spec.text
            ));
            false
        }
        Err(err) => {
            run.warn(format!("subgoal {:?}: h0 not evaluated: {err}", spec.text));
            false
        }
    }
}

impl SetupPlanner for RulesPlanner {
    fn backend(&self) -> &str {
        RULES_BACKEND
    }

    fn model(&self) -> &str {
        RULES_MODEL
    }

    fn plan<'a>(
        &'a self,
        request: &'a SetupRequest,
    ) -> BoxFuture<'a, Result<SetupOutcome, SetupError>> {
        PIPELINE.plan(request).boxed()
    }

    fn recheck<'a>(
        &'a self,
        request: &'a RecheckRequest,
    ) -> BoxFuture<'a, Result<RecheckOutcome, SetupError>> {
        PIPELINE.recheck(request).boxed()
    }
}
