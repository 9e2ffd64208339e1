//! The setup pipeline (paper Section 3.1) that every planner runs: (1) objects,
//! (2) subgoals from the task and the objects, (3) the initial status h0 and (4) the
//! affordance programs, side by side (or 4 then 3 when h0 is read from the programs).
//!
//! The pipeline owns what does not depend on who answers: client overrides skip their
//! stage and are checked here, per-subgoal overrides must match the subgoals, the setup
//! cache (when the planner has one) skips 2 and 4, every stage runs under the caller's
//! deadline (a stage still running when it passes is dropped with its requests, and the
//! error names it; when 3 or 4 fails the other is dropped), each stage gets a report,
//! and every setup and re-check records its duration. A planner provides the stages
//! ([`PlanStages`]).

mod recheck;
mod revision;
pub(crate) mod stages;

use std::future::Future;
use std::sync::Arc;

use t2reward_affordance::LabelTable;
use tokio::time::Instant;

use crate::error::SetupError;
use crate::plan::{Plan, PlanOverrides, Subgoal, SubgoalSpec, assemble};
use crate::plan_check;
use crate::planner::{SetupOutcome, SetupRequest};
use crate::report::{SetupReport, StageSource};
use crate::setup_cache::{CachedPlan, ObjectsKey, SetupCache, SetupCacheKey};
use crate::stage::Stage;
use crate::stage_run::StageRun;
use revision::Revision;
pub(crate) use stages::{DraftSubgoals, MissedObjects, PlanStages, StageInput, SubgoalInput};

/// The setup cache with what, besides task, objects and model, its plans depend on.
#[derive(Debug)]
pub(crate) struct PlanCache {
    plans: Arc<SetupCache>,
    prompt_version: Arc<str>,
}

impl PlanCache {
    /// `plans` written with the prompts of `prompt_version`.
    pub(crate) fn new(plans: Arc<SetupCache>, prompt_version: Arc<str>) -> Self {
        Self {
            plans,
            prompt_version,
        }
    }

    fn key(&self, task: &str, objects: &[String], model: &str) -> SetupCacheKey {
        SetupCacheKey::new(task, objects, model, &self.prompt_version)
    }

    /// The objects key of a request with an image; `None` without one.
    fn objects_key(&self, input: &StageInput<'_>, model: &str) -> Option<ObjectsKey> {
        let image = input.image?;
        Some(ObjectsKey::new(
            image.pixels_sha256(),
            input.detections.iter().map(|d| d.label.as_str()),
            input.task,
            model,
            &self.prompt_version,
        ))
    }
}

/// The pipeline over one planner's stages, with its cache if it has one.
#[derive(Debug)]
pub(crate) struct SetupPipeline<S> {
    stages: S,
    cache: Option<PlanCache>,
}

impl<S: PlanStages> SetupPipeline<S> {
    pub(crate) const fn new(stages: S, cache: Option<PlanCache>) -> Self {
        Self { stages, cache }
    }

    pub(crate) fn stages(&self) -> &S {
        &self.stages
    }

    /// Runs the setup, recording its duration and outcome.
    pub(crate) async fn plan(&self, request: &SetupRequest) -> Result<SetupOutcome, SetupError> {
        match normalised_task(&request.task) {
            Some(task) => {
                let request = SetupRequest {
                    task,
                    ..request.clone()
                };
                measured(self.run_plan(&request)).await
            }
            None => measured(self.run_plan(request)).await,
        }
    }

    fn report(&self) -> SetupReport {
        SetupReport {
            backend: self.stages.backend().to_owned(),
            model: self.stages.model().to_owned(),
            ..SetupReport::default()
        }
    }

    async fn cached(&self, task: &str, objects: &[String]) -> Option<Arc<CachedPlan>> {
        let cache = self.cache.as_ref()?;
        cache
            .plans
            .get(&cache.key(task, objects, self.stages.model()))
            .await
    }

    /// The subgoals an earlier setup of `task` over `objects` got, even if it failed
    /// after them.
    async fn kept_subgoals(&self, task: &str, objects: &[String]) -> Option<Arc<Vec<SubgoalSpec>>> {
        let cache = self.cache.as_ref()?;
        cache
            .plans
            .subgoals(&cache.key(task, objects, self.stages.model()))
            .await
    }

    async fn keep_subgoals(&self, task: &str, objects: &[String], subgoals: &[SubgoalSpec]) {
        if let Some(cache) = &self.cache {
            let key = cache.key(task, objects, self.stages.model());
            cache.plans.insert_subgoals(key, subgoals.to_vec()).await;
        }
    }

    async fn remember(&self, task: &str, objects: &[String], plan: CachedPlan) {
        if let Some(cache) = &self.cache {
            let key = cache.key(task, objects, self.stages.model());
            cache.plans.insert(key, plan).await;
        }
    }

    async fn run_plan(&self, request: &SetupRequest) -> Result<SetupOutcome, SetupError> {
        let started = Instant::now();
        let deadline = request.deadline;
        let overrides = &request.overrides;
        let input = StageInput {
            task: &request.task,
            image: request.image.as_ref(),
            image_size: request.image_size,
            detections: &request.initial_detections,
            limits: &request.limits,
        };
        let mut report = self.report();
        let mut warnings = Vec::new();

        // 1. Objects.
        let run = StageRun::start(Stage::Objects);
        let objects_key = self
            .cache
            .as_ref()
            .and_then(|cache| cache.objects_key(&input, self.stages.model()));
        let cached_objects = match (&self.cache, &objects_key) {
            (Some(cache), Some(key)) if overrides.objects.is_empty() => {
                cache.plans.objects(key).await
            }
            _ => None,
        };
        let (objects, source) = if !overrides.objects.is_empty() {
            (overrides.objects.clone(), StageSource::Override)
        } else if let Some(objects) = cached_objects {
            (objects.as_ref().clone(), StageSource::Cache)
        } else {
            let objects = within(deadline, Stage::Objects, self.stages.objects(&run, &input));
            let objects = objects.await?;
            if let (Some(cache), Some(key)) = (&self.cache, objects_key) {
                cache.plans.insert_objects(key, objects.clone()).await;
            }
            (objects, S::SOURCE)
        };
        let labels = plan_check::label_table(&objects)?;
        report.push(run.finish(source, &mut warnings));

        // The cache holds subgoals with their programs; it serves only when neither
        // is overridden.
        let use_cache = overrides.subgoals.is_empty() && overrides.affordances.is_empty();
        let cached = if use_cache {
            self.cached(&request.task, &objects).await
        } else {
            None
        };
        report.cache_hit = cached.is_some();

        // 2. Subgoals.
        let run = StageRun::start(Stage::Subgoals);
        let (draft, source) = if let Some(cached) = &cached {
            let draft = DraftSubgoals::specs(cached.subgoals.clone());
            (draft, StageSource::Cache)
        } else if !overrides.subgoals.is_empty() {
            plan_check::check_subgoal_overrides(&overrides.subgoals, &objects)?;
            let draft = DraftSubgoals::specs(overrides.subgoals.clone());
            (draft, StageSource::Override)
        } else if let Some(kept) = self.kept_subgoals(&request.task, &objects).await {
            (
                DraftSubgoals::specs(kept.as_ref().clone()),
                StageSource::Cache,
            )
        } else {
            let subgoals = self.stages.subgoals(&run, &input, &objects);
            let draft = within(deadline, Stage::Subgoals, subgoals).await?;
            self.keep_subgoals(&request.task, &objects, &draft.specs)
                .await;
            (draft, S::SOURCE)
        };
        report.push(run.finish(source, &mut warnings));
        check_lengths(overrides, draft.specs.len())?;

        // 3 and 4: every subgoal is new.
        let revision = Revision::new(&[], &draft.specs);
        let given = Given {
            status: &overrides.initial_status,
            programs: &overrides.affordances,
        };
        let scope = Scope {
            input,
            labels: &labels,
            deadline,
        };
        let (status, programs) = self
            .status_and_programs(&scope, &revision, &[], &draft, cached.as_deref(), given)
            .await?;
        let status = status.into_values(&mut report, &mut warnings);
        let programs = programs.into_values(&mut report, &mut warnings);

        if use_cache && cached.is_none() {
            let plan = CachedPlan {
                subgoals: draft.specs.clone(),
                affordances: programs.clone(),
            };
            self.remember(&request.task, &objects, plan).await;
        }

        let plan = Plan {
            objects,
            subgoals: assemble(draft.specs, status, programs),
        };
        report.warnings = warnings;
        report.seconds = started.elapsed().as_secs_f64();
        Ok(SetupOutcome { plan, report })
    }

    /// Stages 3 and 4 for the new subgoals of `revision`, side by side (or the programs
    /// first when h0 is read from them); one value per subgoal of the revised plan,
    /// continued subgoals keeping their old h0 and program, unless the cache serves
    /// every program.
    async fn status_and_programs(
        &self,
        scope: &Scope<'_>,
        revision: &Revision,
        old: &[Subgoal],
        draft: &DraftSubgoals,
        cached: Option<&CachedPlan>,
        given: Given<'_>,
    ) -> Result<(StageOutcome<bool>, StageOutcome<String>), SetupError> {
        let specs = revision.new_ones(&draft.specs);
        let drafts = draft.programs.as_deref().map(|p| revision.new_ones(p));
        let at = SubgoalInput {
            input: scope.input,
            labels: scope.labels,
            specs: &specs,
            drafts: drafts.as_deref(),
            programs: None,
        };
        let status_run = StageRun::start(Stage::InitialStatus);
        let affordance_run = StageRun::start(Stage::Affordances);
        let status = async |programs: Option<&[String]>| {
            status_run.begin();
            if !given.status.is_empty() {
                status_run.end();
                return Ok((given.status.to_vec(), StageSource::Override));
            }
            let at = SubgoalInput { programs, ..at };
            let status = self.stages.initial_status(&status_run, &at);
            let status = within(scope.deadline, Stage::InitialStatus, status).await;
            status_run.end();
            Ok((status?, S::SOURCE))
        };
        // The cache's programs are for every subgoal, the others for the new ones.
        let programs_work = async {
            if let Some(cached) = cached {
                return Ok((cached.affordances.clone(), StageSource::Cache));
            }
            if !given.programs.is_empty() {
                let image_size = scope.input.image_size;
                plan_check::check_affordance_overrides(
                    given.programs,
                    &specs,
                    scope.labels,
                    image_size,
                )?;
                return Ok((given.programs.to_vec(), StageSource::Override));
            }
            let programs = self.stages.affordances(&affordance_run, &at);
            let programs = within(scope.deadline, Stage::Affordances, programs).await?;
            Ok((programs, S::SOURCE))
        };
        let programs = async {
            let programs = programs_work.await;
            affordance_run.end();
            programs
        };
        let ((status, status_source), (programs, programs_source)) = if S::STATUS_READS_PROGRAMS {
            let (programs, source) = programs.await?;
            let new_programs = match source {
                StageSource::Cache => revision.new_ones(&programs),
                _ => programs.clone(),
            };
            (status(Some(&new_programs)).await?, (programs, source))
        } else {
            // The first failure ends both: a dead VLM should not keep the other
            // stage asking.
            tokio::try_join!(status(None), programs)?
        };
        let status = revision.merge(
            Stage::InitialStatus,
            old,
            |kept| kept.initially_satisfied,
            &status,
        )?;
        let programs = match programs_source {
            StageSource::Cache => programs,
            _ => revision.merge(
                Stage::Affordances,
                old,
                |kept| kept.affordance.clone(),
                &programs,
            )?,
        };
        Ok((
            StageOutcome {
                values: status,
                run: status_run,
                source: status_source,
            },
            StageOutcome {
                values: programs,
                run: affordance_run,
                source: programs_source,
            },
        ))
    }
}

/// What stages 3 and 4 share.
struct Scope<'a> {
    input: StageInput<'a>,
    labels: &'a LabelTable,
    deadline: Instant,
}

/// The client's h0 and programs, empty when not given.
#[derive(Debug, Clone, Copy)]
struct Given<'a> {
    status: &'a [bool],
    programs: &'a [String],
}

impl Given<'_> {
    /// Nothing given (a re-check).
    const NOTHING: Given<'static> = Given {
        status: &[],
        programs: &[],
    };
}

/// A finished stage's values, one per subgoal, and how it ran.
struct StageOutcome<T> {
    values: Vec<T>,
    run: StageRun,
    source: StageSource,
}

impl<T> StageOutcome<T> {
    /// The values; the stage's report goes to `report`, its warnings to `warnings`.
    fn into_values(self, report: &mut SetupReport, warnings: &mut Vec<String>) -> Vec<T> {
        report.push(self.run.finish(self.source, warnings));
        self.values
    }
}

/// Per-subgoal overrides must have one entry per subgoal.
fn check_lengths(overrides: &PlanOverrides, subgoals: usize) -> Result<(), SetupError> {
    plan_check::check_length(
        Stage::InitialStatus,
        "initial statuses",
        overrides.initial_status.len(),
        subgoals,
    )?;
    plan_check::check_length(
        Stage::Affordances,
        "affordance programs",
        overrides.affordances.len(),
        subgoals,
    )
}

/// Runs a whole setup or re-check and records its duration by outcome.
async fn measured<T>(run: impl Future<Output = Result<T, SetupError>>) -> Result<T, SetupError> {
    let started = Instant::now();
    let result = run.await;
    let outcome = match &result {
        Ok(_) => "ok",
        Err(err) => err.kind().as_str(),
    };
    crate::metrics::setup(outcome, started.elapsed());
    result
}

/// Runs `future` until the setup deadline; running out names `stage`.
pub(crate) async fn within<T>(
    deadline: Instant,
    stage: Stage,
    future: impl Future<Output = Result<T, SetupError>>,
) -> Result<T, SetupError> {
    tokio::time::timeout_at(deadline, future)
        .await
        .unwrap_or(Err(SetupError::DeadlineExceeded { stage }))
}

/// The task text as every stage sees it: spaces collapsed, no trailing full stop. The
/// same task typed with a final "." or an extra space then asks the same prompts, so
/// it finds the same cached plan and the same recorded answers. `None`: already so.
pub(crate) fn normalised_task(task: &str) -> Option<String> {
    let words: Vec<&str> = task.split_whitespace().collect();
    let mut normal = words.join(" ");
    while normal.ends_with('.') {
        normal.pop();
    }
    (normal != task).then_some(normal)
}

#[cfg(test)]
mod task_tests {
    use super::normalised_task;

    #[test]
    fn tasks_differing_in_spacing_or_a_full_stop_are_one_task() {
        assert_eq!(normalised_task("Put the cube in the bowl"), None);
        for variant in [
            "Put the cube in the bowl.",
            "  Put the  cube in\nthe bowl. ",
        ] {
            assert_eq!(
                normalised_task(variant).as_deref(),
                Some("Put the cube in the bowl")
            );
        }
    }
}
