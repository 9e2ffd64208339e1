//! The VLM's answers to stages 1 to 3: the objects (caption, then the task-relevant
//! objects), the subgoals, and the initial status (one yes/no query per subgoal run
//! concurrently, or one batched query). Stage 4 is in [`super::affordances`], the
//! re-check in [`super::recheck`].

use std::sync::Arc;

use futures::future::try_join_all;
use minijinja::context;

use super::PipelineOptions;
use super::text::{dedup, match_names, object_label, specs_from_sentences};
use crate::backend::VlmBackend;
use crate::config::VqaMode;
use crate::error::SetupError;
use crate::label_match::LabelMatcher;
use crate::parse::{self, ParseError};
use crate::pipeline::{DraftSubgoals, MissedObjects, PlanStages, StageInput, SubgoalInput};
use crate::plan::PlanLimits;
use crate::plan_check;
use crate::planner::RecheckRequest;
use crate::prompts::{PromptSet, Template};
use crate::query::PromptImage;
use crate::report::StageSource;
use crate::stage::Stage;
use crate::stage_run::StageRun;

/// The stages of the VLM planner: its backend, prompts and settings.
#[derive(Debug)]
pub(crate) struct VlmStages {
    pub(crate) backend: Arc<dyn VlmBackend>,
    pub(crate) prompts: PromptSet,
    pub(crate) options: PipelineOptions,
}

fn need_image(image: Option<&PromptImage>, stage: Stage) -> Result<&PromptImage, SetupError> {
    image.ok_or_else(|| {
        SetupError::invalid(
            stage,
            "an image is needed for this stage unless the plan overrides it",
        )
    })
}

impl PlanStages for VlmStages {
    const SOURCE: StageSource = StageSource::Vlm;
    const STATUS_READS_PROGRAMS: bool = false;

    fn backend(&self) -> &str {
        self.backend.name()
    }

    fn model(&self) -> &str {
        self.backend.model()
    }

    /// Stage 1: caption, then the task-relevant objects. With known labels (from the
    /// initial detections) the answer is matched to them; otherwise names become labels.
    async fn objects(
        &self,
        run: &StageRun,
        input: &StageInput<'_>,
    ) -> Result<Vec<String>, SetupError> {
        let image = need_image(input.image, Stage::Objects)?;
        let known = plan_check::detection_labels(input.detections);
        let limits = input.limits;
        let caption_prompt = self.prompts.render(
            run.stage,
            Template::ObjectsCaption,
            context! { known_objects => &known },
        )?;
        let caption = self
            .ask(
                run,
                &self.query(run.stage, None, caption_prompt, Some(image)),
            )
            .await?;
        let list_prompt = self.prompts.render(
            run.stage,
            Template::ObjectsList,
            context! { task => input.task, caption => caption.trim(), known_objects => &known },
        )?;
        let query = self.query(run.stage, None, list_prompt, Some(image));
        let matcher = LabelMatcher::new(&known);
        let (objects, warnings) = self
            .ask_parsed(run, query, |answer| {
                let names = parse::string_list(answer)?;
                let found = if known.is_empty() {
                    let objects = dedup(names.iter().map(|name| object_label(name)));
                    if objects.is_empty() {
                        return Err(ParseError {
                            expected: "a non-empty list of objects",
                            reason: "the list is empty".into(),
                        });
                    }
                    (objects, Vec::new())
                } else {
                    match_names(&matcher, &names)?
                };
                PlanLimits::check("objects", found.0.len(), limits.max_objects)?;
                Ok(found)
            })
            .await?;
        for warning in warnings {
            run.warn(warning);
        }
        Ok(objects)
    }

    /// Stage 2: numbered subgoals, each matched to the objects.
    async fn subgoals(
        &self,
        run: &StageRun,
        input: &StageInput<'_>,
        objects: &[String],
    ) -> Result<DraftSubgoals, SetupError> {
        let limits = input.limits;
        let system = self
            .prompts
            .render(run.stage, Template::SubgoalsSystem, context! {})?;
        let user = self.prompts.render(
            run.stage,
            Template::SubgoalsUser,
            context! { task => input.task, objects => objects },
        )?;
        let matcher = LabelMatcher::new(objects);
        let query = self.query(run.stage, Some(system), user, input.image);
        let (subgoals, warnings) = self
            .ask_parsed(run, query, |answer| {
                let items = parse::numbered_list(answer)?;
                PlanLimits::check("subgoals", items.len(), limits.max_subgoals)?;
                specs_from_sentences(&matcher, &items)
            })
            .await?;
        for warning in warnings {
            run.warn(warning);
        }
        Ok(DraftSubgoals::specs(subgoals))
    }

    /// Stage 3: h0, one yes/no query per subgoal run concurrently, or one batched query.
    async fn initial_status(
        &self,
        run: &StageRun,
        at: &SubgoalInput<'_>,
    ) -> Result<Vec<bool>, SetupError> {
        let image = need_image(at.input.image, Stage::InitialStatus)?;
        let subgoals: Vec<&str> = at.specs.iter().map(|s| s.text.as_str()).collect();
        if subgoals.is_empty() {
            return Ok(Vec::new());
        }
        let task = at.input.task;
        let system = self
            .prompts
            .render(run.stage, Template::InitialStatusSystem, context! {})?;
        match self.options.vqa_mode {
            VqaMode::PerSubgoal => {
                let queries = subgoals
                    .iter()
                    .map(|subgoal| {
                        let user = self.prompts.render(
                            run.stage,
                            Template::InitialStatusUser,
                            context! { task => task, subgoal => subgoal },
                        )?;
                        Ok(self.query(run.stage, Some(system.clone()), user, Some(image)))
                    })
                    .collect::<Result<Vec<_>, SetupError>>()?;
                try_join_all(
                    queries
                        .into_iter()
                        .map(|query| self.ask_parsed(run, query, parse::yes_no)),
                )
                .await
            }
            VqaMode::Batched => {
                let user = self.prompts.render(
                    run.stage,
                    Template::InitialStatusBatched,
                    context! { task => task, subgoals => subgoals },
                )?;
                let count = subgoals.len();
                let query = self.query(run.stage, Some(system), user, Some(image));
                self.ask_parsed(run, query, |answer| parse::numbered_yes_no(answer, count))
                    .await
            }
        }
    }

    async fn affordances(
        &self,
        run: &StageRun,
        at: &SubgoalInput<'_>,
    ) -> Result<Vec<String>, SetupError> {
        self.ask_affordances(run, at).await
    }

    async fn missed_objects(
        &self,
        run: &StageRun,
        request: &RecheckRequest,
    ) -> Result<MissedObjects, SetupError> {
        self.ask_missed_objects(run, request).await
    }
}
