//! The trajectory format `t2reward relabel` reads and writes: JSON Lines, one episode
//! per line. Field names and meanings are those of the gRPC API (docs/relabel.md).

use serde::{Deserialize, Serialize};
use t2reward_proto::v1 as pb;

/// One input line: an episode to relabel.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeLine {
    /// The caller's name for the episode, copied to the output.
    #[serde(default)]
    pub id: Option<String>,
    pub task: String,
    pub image_size: ImageSize,
    /// Plan parts, as OpenEpisode's `plan`; with all four, no planner runs.
    #[serde(default)]
    pub plan: Option<PlanOverrides>,
    /// The planner for what the plan leaves out: `rules` or the configured backend's
    /// name (default: the configured one).
    #[serde(default)]
    pub planner: String,
    #[serde(default)]
    pub initial_detections: Vec<Detection>,
    #[serde(default)]
    pub filter: FilterSettings,
    pub frames: Vec<Frame>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSize {
    pub width: u32,
    pub height: u32,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanOverrides {
    #[serde(default)]
    pub objects: Vec<String>,
    #[serde(default)]
    pub subgoals: Vec<SubgoalSpec>,
    #[serde(default)]
    pub initial_status: Vec<bool>,
    #[serde(default)]
    pub affordances: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubgoalSpec {
    pub text: String,
    pub target: String,
    #[serde(default)]
    pub references: Vec<String>,
}

/// A detection: `label`, or `label_index` into the plan's objects.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Detection {
    #[serde(default)]
    pub label: String,
    #[serde(default)]
    pub label_index: Option<u32>,
    /// `[x1, y1, x2, y2]` in pixels.
    #[serde(rename = "box")]
    pub bbox: [f32; 4],
    #[serde(default)]
    pub score: f32,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    pub index: u64,
    #[serde(default)]
    pub decision: bool,
    #[serde(default)]
    pub detections: Vec<Detection>,
}

/// FilterSettings; unset fields take the defaults. Enums by their lower-case names.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterSettings {
    pub particles: Option<u32>,
    pub alpha: Option<f64>,
    pub beta: Option<f64>,
    /// Without it, the seed is derived from `--seed` and the line number.
    pub seed: Option<u64>,
    pub decision_interval: Option<u32>,
    /// `signed` or `abs`.
    pub reward_mode: Option<String>,
    #[serde(default)]
    pub subgoal_weights: Vec<f64>,
    pub completion_threshold: Option<f64>,
    pub epsilon: Option<f64>,
    /// `hold` or `propagate`.
    pub unobserved_motion: Option<String>,
    /// `paper` or `switching`.
    pub motion: Option<String>,
    /// `paper` or `calibrated`.
    pub likelihood: Option<String>,
    pub switch_rate: Option<f64>,
    pub evidence_scale: Option<f64>,
    pub outlier_rate: Option<f64>,
    pub initial_status_error: Option<f64>,
    pub moving_switch_rate: Option<f64>,
    pub motion_threshold: Option<f64>,
}

/// One output line: an episode's rewards, or why it could not be relabelled.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RelabelledLine {
    /// The input line, from 1.
    pub line: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode: Option<RelabelledEpisode>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<LineError>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RelabelledEpisode {
    /// The plan's subgoal texts, the order of every h_hat.
    pub subgoals: Vec<String>,
    /// The seed the filter ran with.
    pub seed: u64,
    /// h_hat before the first frame (h0, settled on the initial detections).
    pub initial_h_hat: Vec<f64>,
    pub frames: Vec<RelabelledFrame>,
    pub total_reward: f64,
    /// Every subgoal above the completion threshold after the last frame.
    pub done: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RelabelledFrame {
    pub index: u64,
    pub h_hat: Vec<f64>,
    /// Set on decision frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct LineError {
    /// The stable kind of the gRPC API (`invalid_frame`, ...), or `unreadable_line`.
    pub kind: String,
    pub message: String,
}

impl EpisodeLine {
    /// The OpenEpisodeRequest this line stands for, with `seed` when it gives none.
    pub fn open_request(&self, seed: u64) -> Result<pb::OpenEpisodeRequest, String> {
        let f = &self.filter;
        let filter = pb::FilterSettings {
            particles: f.particles,
            alpha: f.alpha,
            beta: f.beta,
            seed: Some(f.seed.unwrap_or(seed)),
            decision_interval: f.decision_interval,
            reward_mode: enum_value(
                "reward_mode",
                &f.reward_mode,
                "REWARD_MODE_",
                pb::RewardMode::from_str_name,
                pb::RewardMode::as_str_name,
            )?,
            subgoal_weights: f.subgoal_weights.clone(),
            completion_threshold: f.completion_threshold,
            epsilon: f.epsilon,
            trace_length: Some(0),
            unobserved_motion: enum_value(
                "unobserved_motion",
                &f.unobserved_motion,
                "UNOBSERVED_MOTION_",
                pb::UnobservedMotion::from_str_name,
                pb::UnobservedMotion::as_str_name,
            )?,
            motion: enum_value(
                "motion",
                &f.motion,
                "MOTION_MODEL_",
                pb::MotionModel::from_str_name,
                pb::MotionModel::as_str_name,
            )?,
            likelihood: enum_value(
                "likelihood",
                &f.likelihood,
                "LIKELIHOOD_MODEL_",
                pb::LikelihoodModel::from_str_name,
                pb::LikelihoodModel::as_str_name,
            )?,
            switch_rate: f.switch_rate,
            evidence_scale: f.evidence_scale,
            outlier_rate: f.outlier_rate,
            initial_status_error: f.initial_status_error,
            moving_switch_rate: f.moving_switch_rate,
            motion_threshold: f.motion_threshold,
        };
        Ok(pb::OpenEpisodeRequest {
            task: self.task.clone(),
            image: Vec::new(),
            initial_detections: self
                .initial_detections
                .iter()
                .map(Detection::proto)
                .collect(),
            filter: Some(filter),
            plan: self.plan.as_ref().map(|p| pb::PlanOverrides {
                objects: p.objects.clone(),
                subgoals: p
                    .subgoals
                    .iter()
                    .map(|s| pb::SubgoalSpec {
                        text: s.text.clone(),
                        target: s.target.clone(),
                        references: s.references.clone(),
                    })
                    .collect(),
                initial_status: p.initial_status.clone(),
                affordances: p.affordances.clone(),
            }),
            labels: Default::default(),
            vlm_backend: self.planner.clone(),
            image_size: Some(pb::ImageSize {
                width: self.image_size.width,
                height: self.image_size.height,
            }),
        })
    }
}

impl Detection {
    pub fn proto(&self) -> pb::Detection {
        let [x1, y1, x2, y2] = self.bbox;
        pb::Detection {
            label: self.label.clone(),
            r#box: Some(pb::BoundingBox { x1, y1, x2, y2 }),
            score: self.score,
            label_index: self.label_index,
        }
    }
}

impl Frame {
    pub fn proto(&self) -> pb::Frame {
        pb::Frame {
            index: self.index,
            detections: self.detections.iter().map(Detection::proto).collect(),
            decision: self.decision,
        }
    }
}

/// A filter enum given by its proto value name in lower case without the enum's prefix
/// (`signed` for `REWARD_MODE_SIGNED`), so every value the proto gains is accepted
/// without a table here; absent is 0, the server's default.
fn enum_value<E>(
    field: &str,
    value: &Option<String>,
    prefix: &str,
    from_str_name: fn(&str) -> Option<E>,
    as_str_name: fn(&E) -> &'static str,
) -> Result<i32, String>
where
    E: TryFrom<i32> + Into<i32>,
{
    let Some(name) = value.as_deref() else {
        return Ok(0);
    };
    let proto_name = format!("{prefix}{}", name.to_ascii_uppercase());
    let lower_case = name.bytes().all(|b| b.is_ascii_lowercase() || b == b'_');
    match from_str_name(&proto_name) {
        Some(known) if lower_case && name != "unspecified" => Ok(known.into()),
        _ => {
            let known: Vec<String> = (1..)
                .map_while(|i| E::try_from(i).ok())
                .map(|e| {
                    as_str_name(&e)
                        .trim_start_matches(prefix)
                        .to_ascii_lowercase()
                })
                .collect();
            Err(format!(
                "filter.{field}: expected one of {known:?}, got {name:?}"
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reward_mode(name: Option<&str>) -> Result<i32, String> {
        enum_value(
            "reward_mode",
            &name.map(str::to_owned),
            "REWARD_MODE_",
            pb::RewardMode::from_str_name,
            pb::RewardMode::as_str_name,
        )
    }

    #[test]
    fn enum_names_are_the_proto_names_in_lower_case() {
        assert_eq!(reward_mode(None), Ok(0));
        assert_eq!(
            reward_mode(Some("signed")),
            Ok(pb::RewardMode::Signed as i32)
        );
        assert_eq!(reward_mode(Some("abs")), Ok(pb::RewardMode::Abs as i32));
        let motion = enum_value(
            "motion",
            &Some("switching".to_owned()),
            "MOTION_MODEL_",
            pb::MotionModel::from_str_name,
            pb::MotionModel::as_str_name,
        );
        assert_eq!(motion, Ok(pb::MotionModel::Switching as i32));
    }

    #[test]
    fn unknown_enum_names_list_the_known_ones() {
        for bad in ["SIGNED", "unspecified", "sign", ""] {
            assert_eq!(
                reward_mode(Some(bad)),
                Err(format!(
                    "filter.reward_mode: expected one of [\"signed\", \"abs\"], got {bad:?}"
                ))
            );
        }
    }
}
