//! Conversions between the wire types of `t2reward.v1` and the domain types of the
//! core, filter, affordance and VLM crates, both ways. Wire values that the domain
//! cannot hold are rejected here with INVALID_ARGUMENT naming the field; range checks
//! are `validate`'s.

use t2reward_affordance::ImageSize;
use t2reward_filter::{FilterConfig, LikelihoodModel, MotionModel, RewardMode, UnobservedMotion};
use t2reward_proto::v1 as pb;
use t2reward_vlm::plan::{Plan, PlanOverrides, SubgoalSpec};
use t2reward_vlm::report::SetupReport;

use crate::config::FilterDefaults;
use crate::core::episode::{Episode, EpisodeCounters};
use crate::core::error::ServiceError;
use crate::core::frame::Decision;
use crate::core::trace::TraceRow;

/// Rows of h_hat kept for GetEpisode when the client does not say: none, so an
/// episode's memory does not grow with its frames unless the client asks for a trace.
pub const DEFAULT_TRACE_LENGTH: u32 = 0;
/// The most trace rows a client may ask for: with the most subgoals, GetEpisode's reply
/// stays under gRPC's default 4 MiB message limit.
pub const MAX_TRACE_LENGTH: u32 = 10_000;

/// The filter settings of a request over the defaults of its motion model (the
/// request's, else the server's `[filter] motion`); the seed is drawn when absent.
/// Range checks are `validate`'s (the filter's own, naming `filter.<field>`).
pub fn filter_config(
    settings: Option<&pb::FilterSettings>,
    defaults: &FilterDefaults,
) -> Result<(FilterConfig, u32), ServiceError> {
    let motion = match settings.map(|s| pb::MotionModel::try_from(s.motion)) {
        None | Some(Ok(pb::MotionModel::Unspecified)) => defaults.motion,
        Some(Ok(pb::MotionModel::Paper)) => MotionModel::Paper,
        Some(Ok(pb::MotionModel::Switching)) => MotionModel::Switching,
        Some(Err(_)) => {
            return Err(ServiceError::invalid(
                "filter.motion",
                format!(
                    "expected MOTION_MODEL_PAPER (1) or MOTION_MODEL_SWITCHING (2), got {}",
                    settings.map_or(0, |s| s.motion)
                ),
            ));
        }
    };
    let base = match motion {
        MotionModel::Paper => FilterConfig::paper(),
        MotionModel::Switching => FilterConfig::default(),
    };
    let mut config = FilterConfig {
        seed: rand::random(),
        ..base
    };
    let Some(s) = settings else {
        return Ok((config, DEFAULT_TRACE_LENGTH));
    };
    config.likelihood = match pb::LikelihoodModel::try_from(s.likelihood) {
        Ok(pb::LikelihoodModel::Unspecified) => config.likelihood,
        Ok(pb::LikelihoodModel::Paper) => LikelihoodModel::Paper,
        Ok(pb::LikelihoodModel::Calibrated) => LikelihoodModel::Calibrated,
        Err(_) => {
            return Err(ServiceError::invalid(
                "filter.likelihood",
                format!(
                    "expected LIKELIHOOD_MODEL_PAPER (1) or LIKELIHOOD_MODEL_CALIBRATED (2), got {}",
                    s.likelihood
                ),
            ));
        }
    };
    if let Some(rate) = s.switch_rate {
        config.switch_rate = rate;
    }
    if let Some(scale) = s.evidence_scale {
        config.evidence_scale = scale;
    }
    if let Some(rate) = s.outlier_rate {
        config.outlier_rate = rate;
    }
    if let Some(error) = s.initial_status_error {
        config.initial_status_error = error;
    }
    if let Some(rate) = s.moving_switch_rate {
        config.moving_switch_rate = rate;
    }
    if let Some(threshold) = s.motion_threshold {
        config.motion_threshold = threshold;
    }
    if let Some(particles) = s.particles {
        config.particles = usize::try_from(particles).unwrap_or(usize::MAX);
    }
    if let Some(alpha) = s.alpha {
        config.alpha = alpha;
    }
    if let Some(beta) = s.beta {
        config.beta = beta;
    }
    if let Some(seed) = s.seed {
        config.seed = seed;
    }
    if let Some(interval) = s.decision_interval {
        config.decision_interval = interval;
    }
    config.reward_mode = match pb::RewardMode::try_from(s.reward_mode) {
        Ok(pb::RewardMode::Unspecified | pb::RewardMode::Signed) => RewardMode::Signed,
        Ok(pb::RewardMode::Abs) => RewardMode::Abs,
        Err(_) => {
            return Err(ServiceError::invalid(
                "filter.reward_mode",
                format!(
                    "expected REWARD_MODE_SIGNED (1) or REWARD_MODE_ABS (2), got {}",
                    s.reward_mode
                ),
            ));
        }
    };
    config.unobserved_motion = match pb::UnobservedMotion::try_from(s.unobserved_motion) {
        Ok(pb::UnobservedMotion::Unspecified | pb::UnobservedMotion::Hold) => {
            UnobservedMotion::Hold
        }
        Ok(pb::UnobservedMotion::Propagate) => UnobservedMotion::Propagate,
        Err(_) => {
            return Err(ServiceError::invalid(
                "filter.unobserved_motion",
                format!(
                    "expected UNOBSERVED_MOTION_HOLD (1) or UNOBSERVED_MOTION_PROPAGATE (2), got {}",
                    s.unobserved_motion
                ),
            ));
        }
    };
    if !s.subgoal_weights.is_empty() {
        config.subgoal_weights = Some(s.subgoal_weights.clone());
    }
    if let Some(threshold) = s.completion_threshold {
        config.completion_threshold = threshold;
    }
    if let Some(epsilon) = s.epsilon {
        config.epsilon = epsilon;
    }
    let trace_length = s.trace_length.unwrap_or(DEFAULT_TRACE_LENGTH);
    if trace_length > MAX_TRACE_LENGTH {
        return Err(ServiceError::invalid(
            "filter.trace_length",
            format!("expected at most {MAX_TRACE_LENGTH} rows, got {trace_length}"),
        ));
    }
    Ok((config, trace_length))
}

/// The settings in effect, every field filled in.
pub fn filter_settings(
    config: &FilterConfig,
    weights: &[f64],
    trace_length: u32,
) -> pb::FilterSettings {
    pb::FilterSettings {
        particles: u32::try_from(config.particles).ok(),
        alpha: Some(config.alpha),
        beta: Some(config.beta),
        seed: Some(config.seed),
        decision_interval: Some(config.decision_interval),
        reward_mode: match config.reward_mode {
            RewardMode::Signed => pb::RewardMode::Signed,
            RewardMode::Abs => pb::RewardMode::Abs,
        } as i32,
        subgoal_weights: weights.to_vec(),
        completion_threshold: Some(config.completion_threshold),
        epsilon: Some(config.epsilon),
        trace_length: Some(trace_length),
        unobserved_motion: match config.unobserved_motion {
            UnobservedMotion::Hold => pb::UnobservedMotion::Hold,
            UnobservedMotion::Propagate => pb::UnobservedMotion::Propagate,
        } as i32,
        motion: match config.motion {
            MotionModel::Paper => pb::MotionModel::Paper,
            MotionModel::Switching => pb::MotionModel::Switching,
        } as i32,
        likelihood: match config.likelihood {
            LikelihoodModel::Paper => pb::LikelihoodModel::Paper,
            LikelihoodModel::Calibrated => pb::LikelihoodModel::Calibrated,
        } as i32,
        switch_rate: Some(config.switch_rate),
        evidence_scale: Some(config.evidence_scale),
        outlier_rate: Some(config.outlier_rate),
        initial_status_error: Some(config.initial_status_error),
        moving_switch_rate: Some(config.moving_switch_rate),
        motion_threshold: Some(config.motion_threshold),
    }
}

/// The client's plan parts.
pub fn plan_overrides(overrides: Option<&pb::PlanOverrides>) -> PlanOverrides {
    let Some(o) = overrides else {
        return PlanOverrides::default();
    };
    PlanOverrides {
        objects: o.objects.clone(),
        subgoals: o
            .subgoals
            .iter()
            .map(|s| SubgoalSpec {
                text: s.text.clone(),
                target: s.target.clone(),
                references: s.references.clone(),
            })
            .collect(),
        initial_status: o.initial_status.clone(),
        affordances: o.affordances.clone(),
    }
}

pub fn plan(plan: &Plan) -> pb::Plan {
    pb::Plan {
        objects: plan.objects.clone(),
        subgoals: plan
            .subgoals
            .iter()
            .map(|s| pb::Subgoal {
                text: s.text.clone(),
                target: s.target.clone(),
                references: s.references.clone(),
                initially_satisfied: s.initially_satisfied,
                affordance: s.affordance.clone(),
            })
            .collect(),
    }
}

pub fn setup_report(report: &SetupReport) -> pb::SetupReport {
    pb::SetupReport {
        stages: report
            .stages
            .iter()
            .map(|s| pb::StageReport {
                stage: s.stage.as_str().to_owned(),
                queries: s.queries,
                seconds: s.seconds,
                source: s.source.as_str().to_owned(),
            })
            .collect(),
        queries: report.queries,
        seconds: report.seconds,
        cache_hit: report.cache_hit,
        backend: report.backend.clone(),
        model: report.model.clone(),
        warnings: report.warnings.clone(),
    }
}

pub fn image_size(size: ImageSize) -> pb::ImageSize {
    pb::ImageSize {
        width: size.width,
        height: size.height,
    }
}

/// A decision frame's reply.
pub fn reward_update(decision: &Decision<'_>) -> pb::RewardUpdate {
    pb::RewardUpdate {
        frame_index: decision.frame_index,
        reward: decision.reward,
        h_hat: decision.h_hat.to_vec(),
        delta: decision.delta.to_vec(),
        done: decision.done,
        decision: decision.number,
    }
}

/// The settings an episode runs with, as the API reports them.
pub fn episode_filter_settings(episode: &Episode) -> pb::FilterSettings {
    filter_settings(
        episode.filter_config(),
        episode.subgoal_weights(),
        episode.trace_length(),
    )
}

pub fn counters(c: &EpisodeCounters) -> pb::EpisodeCounters {
    pb::EpisodeCounters {
        frames: c.frames,
        decisions: c.decisions,
        degenerate_weights: c.degenerate_weights,
        unobserved: c.unobserved,
        affordance_errors: c.affordance_errors,
        last_frame_index: c.last_frame_index,
        total_reward: c.total_reward,
        unknown_labels: c.unknown_labels,
        duplicate_labels: c.duplicate_labels,
    }
}

pub fn trace_row(row: TraceRow<'_>) -> pb::TraceRow {
    pb::TraceRow {
        frame_index: row.frame_index,
        h_hat: row.h_hat.iter().map(|&h| f64::from(h)).collect(),
        reward: row.reward.map(f64::from),
    }
}

/// GetEpisode's view of an episode (the caller fills in id and times).
pub fn describe(episode: &Episode, include_trace: bool) -> pb::GetEpisodeResponse {
    pb::GetEpisodeResponse {
        episode_id: String::new(),
        task: episode.task().to_owned(),
        plan: Some(plan(episode.plan())),
        h_hat: episode.h_hat().to_vec(),
        counters: Some(counters(&episode.counters())),
        trace: if include_trace {
            episode.trace().rows().map(trace_row).collect()
        } else {
            Vec::new()
        },
        filter: Some(episode_filter_settings(episode)),
        labels: episode.labels().clone(),
        image_size: Some(image_size(episode.image())),
        trace_off: episode.trace_length() == 0,
        age_seconds: 0.0,
        idle_seconds: 0.0,
        last_evidence: episode
            .last_evidence()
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

/// CloseEpisode's summary of an episode (the caller fills in the duration).
pub fn summary(episode: &Episode) -> pb::EpisodeSummary {
    let c = episode.counters();
    pb::EpisodeSummary {
        total_reward: c.total_reward,
        final_h_hat: episode.h_hat().to_vec(),
        frames: c.frames,
        decisions: c.decisions,
        done: episode.done(),
        counters: Some(counters(&c)),
        duration_seconds: 0.0,
    }
}
