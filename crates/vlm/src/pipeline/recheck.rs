//! The Set-of-Mark re-check (paper appendix) through the pipeline: the planner names
//! the objects the plan missed; when there are any, the subgoals are planned again over
//! the larger object set. A revised subgoal that continues an old one keeps its h0 and
//! program (unless the cache serves every program); only new subgoals are asked for
//! theirs.

use tokio::time::Instant;

use super::revision::Revision;
use super::{DraftSubgoals, Given, PlanStages, Scope, SetupPipeline, StageInput, measured, within};
use crate::error::SetupError;
use crate::plan::{Plan, assemble};
use crate::plan_check;
use crate::planner::{RecheckOutcome, RecheckRequest};
use crate::report::StageSource;
use crate::setup_cache::CachedPlan;
use crate::stage::Stage;
use crate::stage_run::StageRun;

impl<S: PlanStages> SetupPipeline<S> {
    /// Runs a re-check, recording its duration and outcome.
    pub(crate) async fn recheck(
        &self,
        request: &RecheckRequest,
    ) -> Result<RecheckOutcome, SetupError> {
        match super::normalised_task(&request.task) {
            Some(task) => {
                let request = RecheckRequest {
                    task,
                    ..request.clone()
                };
                measured(self.run_recheck(&request)).await
            }
            None => measured(self.run_recheck(request)).await,
        }
    }

    async fn run_recheck(&self, request: &RecheckRequest) -> Result<RecheckOutcome, SetupError> {
        let started = Instant::now();
        let deadline = request.deadline;
        let old = &request.plan;
        let mut report = self.report();
        let mut warnings = Vec::new();

        let run = StageRun::start(Stage::Recheck);
        let missed = self.stages.missed_objects(&run, request);
        let missed = within(deadline, Stage::Recheck, missed).await?;
        report.push(run.finish(S::SOURCE, &mut warnings));
        if missed.added.is_empty() {
            report.warnings = warnings;
            report.seconds = started.elapsed().as_secs_f64();
            return Ok(RecheckOutcome {
                changed: false,
                added_objects: Vec::new(),
                plan: old.clone(),
                previous: (0..old.subgoals.len()).map(Some).collect(),
                report,
            });
        }

        let mut objects = old.objects.clone();
        objects.extend(missed.added.iter().cloned());
        let labels = plan_check::label_table(&objects)?;
        let cached = self.cached(&request.task, &objects).await;
        report.cache_hit = cached.is_some();
        let input = StageInput {
            task: &request.task,
            image: Some(&request.image),
            image_size: request.image_size,
            detections: &request.boxes,
            limits: &request.limits,
        };

        let run = StageRun::start(Stage::Subgoals);
        let (draft, source) = match &cached {
            Some(cached) => {
                let draft = DraftSubgoals::specs(cached.subgoals.clone());
                (draft, StageSource::Cache)
            }
            None => {
                let marked = StageInput {
                    image: missed.marked.as_ref().or(input.image),
                    ..input
                };
                let subgoals = self.stages.subgoals(&run, &marked, &objects);
                (
                    within(deadline, Stage::Subgoals, subgoals).await?,
                    S::SOURCE,
                )
            }
        };
        report.push(run.finish(source, &mut warnings));

        let revision = Revision::new(&old.subgoals, &draft.specs);
        let scope = Scope {
            input,
            labels: &labels,
            deadline,
        };
        let (status, programs) = self
            .status_and_programs(
                &scope,
                &revision,
                &old.subgoals,
                &draft,
                cached.as_deref(),
                Given::NOTHING,
            )
            .await?;
        let status = status.into_values(&mut report, &mut warnings);
        let programs = programs.into_values(&mut report, &mut warnings);
        if cached.is_none() {
            let plan = CachedPlan {
                subgoals: draft.specs.clone(),
                affordances: programs.clone(),
            };
            self.remember(&request.task, &objects, plan).await;
        }
        report.warnings = warnings;
        report.seconds = started.elapsed().as_secs_f64();
        Ok(RecheckOutcome {
            changed: true,
            added_objects: missed.added,
            previous: revision.previous(),
            plan: Plan {
                objects,
                subgoals: assemble(draft.specs, status, programs),
            },
            report,
        })
    }
}
