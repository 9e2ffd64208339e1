//! One open episode: its plan, compiled affordances, box state and filter, and the
//! per-frame path from detections to a reward.
//!
//! A frame is checked completely before anything changes, so a rejected frame leaves
//! the episode exactly as it was. After the episode is built, applying a frame
//! allocates nothing except the reply of a decision frame.

use std::collections::HashMap;

use t2reward_affordance::{
    AffordanceProgram, CompileContext, ImageSize, LabelTable, Outcome, Rect, SceneState, Scratch,
    Slot, UndefinedKind,
};
use t2reward_filter::{EpisodeTracker, FilterConfig, Observation, SubgoalOrigin};
use t2reward_proto::v1 as pb;
use t2reward_vlm::plan::Plan;
use t2reward_vlm::planner::RecheckRequest;
use t2reward_vlm::query::PromptImage;

use crate::convert;
use crate::error::ServiceError;
use crate::trace::Trace;

/// Everything an episode is built from.
#[derive(Debug)]
pub struct EpisodeInit {
    pub task: String,
    pub labels: HashMap<String, String>,
    pub image: ImageSize,
    pub plan: Plan,
    pub filter: FilterConfig,
    pub trace_length: u32,
    pub initial_detections: Vec<pb::Detection>,
    pub limits: FrameLimits,
}

/// The per-frame bounds an episode checks.
#[derive(Debug, Clone, Copy)]
pub struct FrameLimits {
    pub max_detections: usize,
    pub max_label_bytes: usize,
}

/// A detection that passed validation, waiting to be applied.
#[derive(Debug, Clone, Copy)]
struct Checked {
    slot: Option<Slot>,
    rect: Rect,
    score: f32,
}

#[derive(Debug, Default, Clone, Copy)]
struct Counters {
    affordance_errors: u64,
    unknown_labels: u64,
    duplicate_labels: u64,
}

#[derive(Debug)]
pub struct Episode {
    task: String,
    labels: HashMap<String, String>,
    image: ImageSize,
    plan: Plan,
    label_table: LabelTable,
    programs: Vec<AffordanceProgram>,
    scene: SceneState,
    scratch: Scratch,
    observation: Observation,
    tracker: EpisodeTracker,
    trace: Trace,
    trace_length: u32,
    last_index: Option<u64>,
    checked: Vec<Checked>,
    counters: Counters,
    /// Bumped whenever the plan changes, so a re-check can tell it raced another.
    plan_generation: u64,
    limits: FrameLimits,
}

impl Episode {
    /// Compiles the plan's affordances and starts the filter at the plan's h0.
    pub fn new(init: EpisodeInit) -> Result<Self, ServiceError> {
        let EpisodeInit {
            task,
            labels,
            image,
            plan,
            filter,
            trace_length,
            initial_detections,
            limits,
        } = init;
        let label_table = LabelTable::new(plan.objects.iter().cloned())
            .map_err(|e| ServiceError::invalid("plan.objects", e.to_string()))?;
        let programs = compile_programs(&plan, &label_table, image)?;
        let h0: Vec<bool> = plan
            .subgoals
            .iter()
            .map(|s| s.initially_satisfied)
            .collect();
        let tracker =
            EpisodeTracker::new(filter, &h0).map_err(|e| convert::filter_config_error(&e))?;
        let subgoals = plan.subgoals.len();
        let mut episode = Self {
            task,
            labels,
            image,
            scene: SceneState::for_labels(&label_table),
            scratch: Scratch::for_programs(&programs),
            observation: Observation::new(subgoals),
            trace: Trace::new(subgoals, trace_length as usize),
            trace_length,
            label_table,
            programs,
            plan,
            tracker,
            last_index: None,
            checked: Vec::new(),
            counters: Counters::default(),
            plan_generation: 0,
            limits,
        };
        // The first frame's boxes become the initial boxes (and the last seen ones),
        // and h0 is settled on them (a no-op for the paper's model).
        episode.check_detections(&initial_detections, "initial_detections", None)?;
        episode.observe_checked();
        if !initial_detections.is_empty() {
            episode.evaluate_programs()?;
            episode
                .tracker
                .settle(&episode.observation)
                .map_err(|e| ServiceError::Internal(e.to_string()))?;
        }
        Ok(episode)
    }

    /// The plan in effect.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    pub fn image(&self) -> ImageSize {
        self.image
    }

    /// The settings in effect, as the API reports them.
    pub fn filter_settings(&self) -> pb::FilterSettings {
        convert::filter_settings(
            self.tracker.config(),
            self.tracker.subgoal_weights(),
            self.trace_length,
        )
    }

    pub fn h_hat(&self) -> &[f64] {
        self.tracker.h_hat()
    }

    pub fn frames_seen(&self) -> u64 {
        self.tracker.counters().frames
    }

    /// Applies one frame. On error nothing has changed.
    pub fn apply(&mut self, frame: &pb::Frame) -> Result<Option<pb::RewardUpdate>, ServiceError> {
        if let Some(last) = self.last_index.filter(|&last| frame.index <= last) {
            return Err(ServiceError::InvalidFrame {
                index: frame.index,
                field: "index".into(),
                message: format!("must be greater than the previous frame's index {last}"),
            });
        }
        self.check_detections(&frame.detections, "detections", Some(frame.index))?;
        self.observe_checked();
        self.evaluate_programs()?;
        self.last_index = Some(frame.index);
        let degenerate_before = self.tracker.counters().degenerate_weights;
        let decision = self
            .tracker
            .step(&self.observation, frame.decision)
            .map_err(|e| ServiceError::Internal(e.to_string()))?;
        let update = decision.map(|d| pb::RewardUpdate {
            frame_index: frame.index,
            reward: d.reward,
            h_hat: d.h_hat.to_vec(),
            delta: d.delta.to_vec(),
            done: d.done,
            decision: d.number,
        });
        if self.tracker.counters().degenerate_weights > degenerate_before {
            metrics::counter!(crate::metrics::DEGENERATE_WEIGHTS).increment(1);
        }
        self.trace.push(
            frame.index,
            self.tracker.h_hat(),
            update.as_ref().map(|u| u.reward),
        );
        Ok(update)
    }

    pub fn plan_generation(&self) -> u64 {
        self.plan_generation
    }

    /// What a Set-of-Mark re-check needs: the task, the plan and the boxes to draw
    /// (`detections` when given, else the last box seen of every object). The caller
    /// sets the deadline and the plan limits.
    pub fn recheck_request(
        &self,
        image: PromptImage,
        detections: &[pb::Detection],
    ) -> Result<RecheckRequest, ServiceError> {
        let mut boxes = Vec::new();
        if detections.is_empty() {
            for (slot, label) in self.label_table.iter() {
                if let Some(rect) = self.scene.current(slot) {
                    boxes.push(t2reward_affordance::Detection::new(label, rect, 1.0));
                }
            }
        } else {
            for (i, d) in detections.iter().enumerate() {
                let (rect, score) = convert::detection(d, self.image, self.limits.max_label_bytes)
                    .map_err(|(sub, message)| {
                        ServiceError::invalid(format!("detections[{i}]{sub}"), message)
                    })?;
                boxes.push(t2reward_affordance::Detection::new(
                    d.label.clone(),
                    rect,
                    score,
                ));
            }
        }
        Ok(RecheckRequest {
            task: self.task.clone(),
            image,
            image_size: self.image,
            plan: self.plan.clone(),
            boxes,
            limits: t2reward_vlm::plan::PlanLimits::default(),
            deadline: tokio::time::Instant::now(),
        })
    }

    /// Switches to a revised plan: subgoal `j` keeps the filter state of old subgoal
    /// `previous[j]`, or starts from its own initial status; boxes of objects in both
    /// plans carry over. Reward weights become equal (given ones were per old subgoal).
    /// On error nothing changes.
    pub fn replan(&mut self, plan: Plan, previous: &[Option<usize>]) -> Result<(), ServiceError> {
        if previous.len() != plan.subgoals.len() {
            return Err(ServiceError::Internal(format!(
                "re-check gave {} origins for {} subgoals",
                previous.len(),
                plan.subgoals.len()
            )));
        }
        let label_table = LabelTable::new(plan.objects.iter().cloned())
            .map_err(|e| ServiceError::Internal(format!("re-check plan objects: {e}")))?;
        let programs = compile_programs(&plan, &label_table, self.image)?;
        let origins: Vec<SubgoalOrigin> = plan
            .subgoals
            .iter()
            .zip(previous)
            .map(|(subgoal, previous)| match previous {
                Some(i) => SubgoalOrigin::Keep(*i),
                None => SubgoalOrigin::Fresh(subgoal.initially_satisfied),
            })
            .collect();
        self.tracker
            .replan(&origins, None)
            .map_err(|e| convert::filter_config_error(&e))?;

        let mut scene = SceneState::for_labels(&label_table);
        // Two passes through the scene's own API: the first sets every carried object's
        // initial box, the second its last seen box.
        for pass in [SceneState::initial, SceneState::current] {
            scene.begin_frame();
            for (slot, label) in label_table.iter() {
                if let Some(rect) = self
                    .label_table
                    .slot(label)
                    .and_then(|old| pass(&self.scene, old))
                {
                    let _ = scene.observe(slot, rect);
                }
            }
        }
        scene.begin_frame();
        let subgoals = plan.subgoals.len();
        self.scratch = Scratch::for_programs(&programs);
        self.observation = Observation::new(subgoals);
        self.trace.reset(subgoals);
        self.scene = scene;
        self.label_table = label_table;
        self.programs = programs;
        self.plan = plan;
        self.plan_generation += 1;
        Ok(())
    }

    /// Validates `detections` into the reusable `checked` buffer without touching the
    /// episode's state. `index` is the frame's, for error messages.
    fn check_detections(
        &mut self,
        detections: &[pb::Detection],
        list: &str,
        index: Option<u64>,
    ) -> Result<(), ServiceError> {
        let fail = |field: String, message: String| match index {
            Some(index) => ServiceError::InvalidFrame {
                index,
                field,
                message,
            },
            None => ServiceError::InvalidArgument { field, message },
        };
        if detections.len() > self.limits.max_detections {
            return Err(fail(
                list.to_owned(),
                format!(
                    "has {} detections, at most {} allowed",
                    detections.len(),
                    self.limits.max_detections
                ),
            ));
        }
        self.checked.clear();
        for (i, d) in detections.iter().enumerate() {
            let (rect, score) = convert::detection(d, self.image, self.limits.max_label_bytes)
                .map_err(|(sub, message)| fail(format!("{list}[{i}]{sub}"), message))?;
            self.checked.push(Checked {
                slot: self.label_table.slot(&d.label),
                rect,
                score,
            });
        }
        Ok(())
    }

    /// Runs every subgoal's program on the scene as it now is, filling the
    /// observation the filter weighs.
    fn evaluate_programs(&mut self) -> Result<(), ServiceError> {
        for (i, program) in self.programs.iter().enumerate() {
            let outcome = program.evaluate(&self.scene, &mut self.scratch);
            let recorded = match outcome {
                Outcome::Observed { d0, d1 } => self.observation.set(i, d0, d1),
                Outcome::NotObserved => self.observation.set_unobserved(i),
                Outcome::Undefined(kind) => {
                    count_undefined(&mut self.counters, kind);
                    self.observation.set_unobserved(i)
                }
            };
            // Indices come from the plan the observation was sized for, and outcome
            // distances are finite and non-negative by the evaluator's contract.
            if let Err(error) = recorded {
                return Err(ServiceError::Internal(error.to_string()));
            }
        }
        Ok(())
    }

    /// Puts the checked detections into the scene as this frame's boxes.
    fn observe_checked(&mut self) {
        self.scene.begin_frame();
        for c in &self.checked {
            let Some(slot) = c.slot else {
                self.counters.unknown_labels += 1;
                continue;
            };
            let already = self.scene.seen(slot);
            // Slots come from this episode's own label table, which sized the scene.
            let _ = self.scene.observe_scored(slot, c.rect, c.score);
            if already {
                self.counters.duplicate_labels += 1;
            }
        }
    }

    fn counters(&self) -> pb::EpisodeCounters {
        let t = self.tracker.counters();
        pb::EpisodeCounters {
            frames: t.frames,
            decisions: t.decisions,
            degenerate_weights: t.degenerate_weights,
            unobserved: t.unobserved,
            affordance_errors: self.counters.affordance_errors,
            last_frame_index: self.last_index.unwrap_or_default(),
            total_reward: t.total_reward,
            unknown_labels: self.counters.unknown_labels,
            duplicate_labels: self.counters.duplicate_labels,
        }
    }

    /// GetEpisode's view (the caller fills in id and times).
    pub fn describe(&self, include_trace: bool) -> pb::GetEpisodeResponse {
        pb::GetEpisodeResponse {
            episode_id: String::new(),
            task: self.task.clone(),
            plan: Some(convert::plan(&self.plan)),
            h_hat: self.h_hat().to_vec(),
            counters: Some(self.counters()),
            trace: if include_trace {
                self.trace.rows()
            } else {
                Vec::new()
            },
            filter: Some(self.filter_settings()),
            labels: self.labels.clone(),
            image_size: Some(convert::image_size(self.image)),
            age_seconds: 0.0,
            idle_seconds: 0.0,
            last_evidence: self
                .observation
                .entries()
                .iter()
                .map(|entry| match entry {
                    Some(d) => pb::SubgoalEvidence {
                        observed: true,
                        d0: d.d0,
                        d1: d.d1,
                    },
                    None => pb::SubgoalEvidence {
                        observed: false,
                        d0: 0.0,
                        d1: 0.0,
                    },
                })
                .collect(),
        }
    }

    /// CloseEpisode's summary (the caller fills in the duration).
    pub fn summary(&self) -> pb::EpisodeSummary {
        let counters = self.counters();
        pb::EpisodeSummary {
            total_reward: counters.total_reward,
            final_h_hat: self.h_hat().to_vec(),
            frames: counters.frames,
            decisions: counters.decisions,
            done: self.tracker.done(),
            counters: Some(counters),
            duration_seconds: 0.0,
        }
    }
}

fn count_undefined(counters: &mut Counters, kind: UndefinedKind) {
    counters.affordance_errors += 1;
    metrics::counter!(crate::metrics::AFFORDANCE_ERRORS, "kind" => kind.as_str()).increment(1);
}

/// Compiles every subgoal's affordance against the plan's labels; an error names the
/// subgoal and carries the compiler's `line:column: message`.
fn compile_programs(
    plan: &Plan,
    labels: &LabelTable,
    image: ImageSize,
) -> Result<Vec<AffordanceProgram>, ServiceError> {
    plan.subgoals
        .iter()
        .enumerate()
        .map(|(i, subgoal)| {
            let context = CompileContext::new(labels, &subgoal.target, image);
            t2reward_affordance::compile(&subgoal.affordance, &context).map_err(|error| {
                ServiceError::invalid(
                    format!("plan.affordances[{i}]"),
                    format!(
                        "subgoal {:?} (target {:?}): {error}",
                        subgoal.text, subgoal.target
                    ),
                )
            })
        })
        .collect()
}
