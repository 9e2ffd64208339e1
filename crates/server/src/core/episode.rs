//! One open episode: its plan, compiled affordances, box state and filter, and the
//! per-frame path from checked detections to a decision.
//!
//! A frame is checked completely before anything changes (its fields at the edge, its
//! index here), so a rejected frame leaves the episode exactly as it was. Once the
//! episode is warm (its trace at capacity), applying a frame allocates nothing.

use std::collections::HashMap;

use t2reward_affordance::{
    AffordanceProgram, CompileContext, Detection, ImageSize, LabelTable, Outcome, Rect, SceneState,
    Scratch, Slot, UndefinedKind,
};
use t2reward_filter::{EpisodeTracker, FilterConfig, Observation, SubgoalDistances, SubgoalOrigin};
use t2reward_vlm::plan::Plan;
use t2reward_vlm::planner::RecheckRequest;
use t2reward_vlm::query::PromptImage;

use crate::core::error::{FieldPath, FrameError, ServiceError, filter_setting_error};
use crate::core::frame::{CheckedDetection, CheckedFrame, Decision};
use crate::core::trace::Trace;
use crate::metrics;

/// Everything an episode is built from.
#[derive(Debug)]
pub struct EpisodeInit {
    pub task: String,
    pub labels: HashMap<String, String>,
    pub image: ImageSize,
    pub plan: Plan,
    pub filter: FilterConfig,
    pub trace_length: u32,
    /// The most work one frame may take (see [`FrameCost`]); a plan over it is refused.
    pub max_frame_cost: u64,
}

/// The worst-case work of one frame, in rectangle operations: every subgoal's
/// affordance program at its worst, plus the filter's particle updates. It is known
/// when the plan is, so a plan too costly for the service is refused before its first
/// frame, and costly episodes run their frames off the async runtime's threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct FrameCost(pub u64);

impl FrameCost {
    /// What one particle's update for one subgoal counts as: about ten rectangle
    /// operations by the affordance and filter benchmarks (docs/benchmarks.md).
    pub const PER_PARTICLE: u64 = 10;

    fn of(programs: &[AffordanceProgram], particles: usize) -> Self {
        let programs_cost = programs
            .iter()
            .fold(0u64, |sum, p| sum.saturating_add(p.worst_case_cost()));
        let particle_updates = (particles as u64).saturating_mul(programs.len() as u64);
        Self(programs_cost.saturating_add(particle_updates.saturating_mul(Self::PER_PARTICLE)))
    }

    /// The cost, or INVALID_ARGUMENT naming the limit when it is over `max`.
    fn within(self, max: u64) -> Result<Self, ServiceError> {
        if self.0 <= max {
            return Ok(self);
        }
        Err(ServiceError::invalid(
            "plan",
            format!(
                "one frame of this plan costs up to {} operations (affordance programs plus \
                 {} per particle and subgoal), over the limit limits.max_frame_cost = {max}; \
                 use fewer particles or subgoals, or simpler affordances",
                self.0,
                Self::PER_PARTICLE
            ),
        ))
    }
}

/// A detection ready to go into the scene: its label resolved to the plan's slot.
#[derive(Debug, Clone, Copy)]
struct Resolved {
    slot: Option<Slot>,
    rect: Rect,
    score: f32,
}

/// What an episode counts besides the filter's own counters.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct EpisodeCounters {
    pub frames: u64,
    pub decisions: u64,
    pub degenerate_weights: u64,
    pub unobserved: u64,
    pub affordance_errors: u64,
    /// The last applied frame's index, 0 before any.
    pub last_frame_index: u64,
    pub total_reward: f64,
    pub unknown_labels: u64,
    pub duplicate_labels: u64,
}

#[derive(Debug, Default, Clone, Copy)]
struct LabelCounters {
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
    resolved: Vec<Resolved>,
    counters: LabelCounters,
    /// Bumped whenever the plan changes, so a re-check can tell it raced another.
    plan_generation: u64,
    frame_cost: FrameCost,
    max_frame_cost: u64,
}

impl Episode {
    /// Compiles the plan's affordances and starts the filter at the plan's h0. The
    /// initial detections become the initial boxes (and the last seen ones), and the
    /// filter settles h0 on them (the paper's model keeps the VLM's h0 as it is).
    pub fn new(init: EpisodeInit, initial: &[CheckedDetection<'_>]) -> Result<Self, ServiceError> {
        let EpisodeInit {
            task,
            labels,
            image,
            plan,
            filter,
            trace_length,
            max_frame_cost,
        } = init;
        let label_table = LabelTable::new(plan.objects.iter().cloned())
            .map_err(|e| ServiceError::invalid("plan.objects", e.to_string()))?;
        let programs = compile_programs(&plan, &label_table, image)?;
        let frame_cost = FrameCost::of(&programs, filter.particles).within(max_frame_cost)?;
        let h0: Vec<bool> = plan
            .subgoals
            .iter()
            .map(|s| s.initially_satisfied)
            .collect();
        let tracker = EpisodeTracker::new(filter, &h0).map_err(|e| filter_setting_error(&e))?;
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
            resolved: Vec::new(),
            counters: LabelCounters::default(),
            plan_generation: 0,
            frame_cost,
            max_frame_cost,
        };
        // The first frame's boxes become the initial boxes (and the last seen ones),
        // and h0 is settled on them (a no-op for the paper's model).
        episode.observe(initial);
        if !initial.is_empty() {
            episode.evaluate_programs()?;
            episode
                .tracker
                .settle(&episode.observation)
                .map_err(|e| ServiceError::Internal(e.to_string()))?;
        }
        Ok(episode)
    }

    pub fn task(&self) -> &str {
        &self.task
    }

    /// The client's free-form labels of the episode.
    pub fn labels(&self) -> &HashMap<String, String> {
        &self.labels
    }

    /// The plan in effect.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    pub fn image(&self) -> ImageSize {
        self.image
    }

    /// The filter settings in effect.
    pub fn filter_config(&self) -> &FilterConfig {
        self.tracker.config()
    }

    /// The reward weights in effect, one per subgoal.
    pub fn subgoal_weights(&self) -> &[f64] {
        self.tracker.subgoal_weights()
    }

    /// The worst-case work of one frame under the plan in effect.
    pub fn frame_cost(&self) -> FrameCost {
        self.frame_cost
    }

    /// Rows of h_hat the trace keeps.
    pub fn trace_length(&self) -> u32 {
        self.trace_length
    }

    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    pub fn h_hat(&self) -> &[f64] {
        self.tracker.h_hat()
    }

    /// Every subgoal above the completion threshold.
    pub fn done(&self) -> bool {
        self.tracker.done()
    }

    pub fn frames_seen(&self) -> u64 {
        self.tracker.counters().frames
    }

    /// The last frame's distances per subgoal (`None`: not observed).
    pub fn last_evidence(&self) -> &[Option<SubgoalDistances>] {
        self.observation.entries()
    }

    pub fn counters(&self) -> EpisodeCounters {
        let t = self.tracker.counters();
        EpisodeCounters {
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

    /// Applies one checked frame. On error nothing has changed.
    pub fn apply(&mut self, frame: &CheckedFrame<'_>) -> Result<Option<Decision<'_>>, FrameError> {
        if let Some(last) = self.last_index.filter(|&last| frame.index <= last) {
            return Err(FrameError::IndexNotIncreasing {
                index: frame.index,
                last,
            });
        }
        self.observe(frame.detections);
        self.evaluate_programs()?;
        self.last_index = Some(frame.index);
        let degenerate_before = self.tracker.counters().degenerate_weights;
        let decided = self
            .tracker
            .step(&self.observation, frame.decision)
            .map_err(|e| FrameError::Internal(e.to_string()))?
            .map(|d| (d.number, d.reward, d.done));
        if self.tracker.counters().degenerate_weights > degenerate_before {
            metrics::degenerate_weights();
        }
        self.trace.push(
            frame.index,
            self.tracker.h_hat(),
            decided.map(|(_, reward, _)| reward),
        );
        Ok(decided.map(|(number, reward, done)| Decision {
            frame_index: frame.index,
            number,
            reward,
            h_hat: self.tracker.h_hat(),
            delta: self.tracker.delta(),
            done,
        }))
    }

    pub fn plan_generation(&self) -> u64 {
        self.plan_generation
    }

    /// What a Set-of-Mark re-check needs: the task, the plan and the boxes to draw
    /// (`boxes` when given, else the last box seen of every object). The caller sets
    /// the deadline and the plan limits.
    pub fn recheck_request(&self, image: PromptImage, boxes: Vec<Detection>) -> RecheckRequest {
        let boxes = if boxes.is_empty() {
            self.label_table
                .iter()
                .filter_map(|(slot, label)| {
                    self.scene
                        .current(slot)
                        .map(|rect| Detection::new(label, rect, 1.0))
                })
                .collect()
        } else {
            boxes
        };
        RecheckRequest {
            task: self.task.clone(),
            image,
            image_size: self.image,
            plan: self.plan.clone(),
            boxes,
            limits: t2reward_vlm::plan::PlanLimits::default(),
            deadline: tokio::time::Instant::now(),
        }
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
        // A revised plan is held to the same per-frame budget as the first one.
        let frame_cost = FrameCost::of(&programs, self.tracker.config().particles)
            .within(self.max_frame_cost)?;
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
            .map_err(|e| filter_setting_error(&e))?;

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
        self.frame_cost = frame_cost;
        self.plan_generation += 1;
        Ok(())
    }

    /// Runs every subgoal's program on the scene as it now is, filling the
    /// observation the filter weighs.
    fn evaluate_programs(&mut self) -> Result<(), FrameError> {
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
                return Err(FrameError::Internal(error.to_string()));
            }
        }
        Ok(())
    }

    /// Puts `detections` into the scene as this frame's boxes, resolving labels into the
    /// reusable buffer first so that the scene sees the whole frame at once.
    fn observe(&mut self, detections: &[CheckedDetection<'_>]) {
        self.resolved.clear();
        self.resolved.extend(detections.iter().map(|d| Resolved {
            slot: d.object.slot(&self.label_table),
            rect: d.rect,
            score: d.score,
        }));
        self.scene.begin_frame();
        for r in &self.resolved {
            let Some(slot) = r.slot else {
                self.counters.unknown_labels += 1;
                continue;
            };
            let already = self.scene.seen(slot);
            // Slots come from this episode's own label table, which sized the scene.
            let _ = self.scene.observe_scored(slot, r.rect, r.score);
            if already {
                self.counters.duplicate_labels += 1;
            }
        }
    }
}

fn count_undefined(counters: &mut LabelCounters, kind: UndefinedKind) {
    counters.affordance_errors += 1;
    metrics::affordance_error(kind.as_str());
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
                ServiceError::InvalidArgument {
                    field: FieldPath::new("plan").field("affordances").index(i),
                    message: format!(
                        "subgoal {:?} (target {:?}): {error}",
                        subgoal.text, subgoal.target
                    ),
                }
            })
        })
        .collect()
}
