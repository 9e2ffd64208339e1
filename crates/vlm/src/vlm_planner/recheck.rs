//! The re-check against the VLM (paper appendix): the tracked boxes are drawn numbered
//! on the new frame, and the VLM lists the task-relevant objects the marks miss. A name
//! that matches a tracked object is not new.

use minijinja::context;

use super::stages::VlmStages;
use super::text::{dedup, object_label};
use crate::error::{SetupError, quote};
use crate::label_match::LabelMatcher;
use crate::parse;
use crate::pipeline::MissedObjects;
use crate::plan::PlanLimits;
use crate::planner::RecheckRequest;
use crate::prompts::Template;
use crate::set_of_mark;
use crate::stage::Stage;
use crate::stage_run::StageRun;

impl VlmStages {
    /// The objects the VLM sees that the plan lacks, and the marked frame the revised
    /// subgoals are asked on.
    pub(super) async fn ask_missed_objects(
        &self,
        run: &StageRun,
        request: &RecheckRequest,
    ) -> Result<MissedObjects, SetupError> {
        let old = &request.plan;
        let rects: Vec<_> = request.boxes.iter().map(|d| d.rect).collect();
        let marked = set_of_mark::draw_marks(&request.image, &rects)
            .map_err(|err| SetupError::invalid(Stage::Recheck, err.to_string()))?;
        let marks: Vec<&str> = request.boxes.iter().map(|d| d.label.as_str()).collect();
        let prompt = self.prompts.render(
            Stage::Recheck,
            Template::RecheckSom,
            context! { task => &request.task, objects => marks },
        )?;
        let query = self.query(Stage::Recheck, None, prompt, Some(&marked));
        let tracked = LabelMatcher::new(&old.objects);
        // A new object takes the label its detections carry when the request has
        // them, so that its subgoals are observed on the frames that follow.
        let detected = LabelMatcher::new(
            request
                .boxes
                .iter()
                .map(|d| d.label.as_str())
                .filter(|label| tracked.match_name(label).is_none()),
        );
        let names = self.ask_parsed(run, query, parse::string_list).await?;
        let added: Vec<String> = dedup(
            names
                .iter()
                .filter(|name| tracked.match_name(name).is_none())
                .map(|name| {
                    detected
                        .match_name(name)
                        .map_or_else(|| object_label(name), |found| found.label)
                }),
        );
        let objects = old.objects.len() + added.len();
        if let Err(err) = PlanLimits::check("objects", objects, request.limits.max_objects) {
            return Err(SetupError::Unparseable {
                stage: Stage::Recheck,
                attempts: 1,
                reason: err.to_string(),
                quote: quote(&added.join(", "), 200),
            });
        }
        Ok(MissedObjects {
            added,
            marked: Some(marked),
        })
    }
}
