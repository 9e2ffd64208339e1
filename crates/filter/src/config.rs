//! Filter and reward settings, with the paper's values as defaults, and their validation.

use std::fmt;

/// How the reward `sigma` folds the per-subgoal change of `h_hat` into one number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RewardMode {
    /// Weighted sum of differences: undoing a subgoal gives a negative reward, so a
    /// do/undo cycle cannot farm reward.
    #[default]
    Signed,
    /// Weighted sum of absolute differences, the paper's `sigma` (Section 3.3).
    Abs,
}

/// What the motion model does with a subgoal whose target was not detected in a frame.
///
/// The paper has no notion of an undetected target: Algorithm 1 weighs every subgoal on
/// every frame. Dropping the missing subgoal's likelihood factor is this crate's
/// extension, and it leaves open whether that subgoal's particles keep moving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UnobservedMotion {
    /// The subgoal's particle states (current and previous) stay as they are until the
    /// target is seen again; only resampling, driven by the observed subgoals, moves
    /// them. `h_hat` holds steady while the target is hidden.
    #[default]
    Hold,
    /// Algorithm 1 read literally: every particle moves every frame. With nothing to
    /// weigh it, the subgoal's particle cloud diffuses inside `[0, 1]`, and because
    /// clipping keeps it there, `h_hat` drifts towards the interior (a completed subgoal
    /// loses about 0.3 in 20 hidden frames with the default `alpha` and `beta`).
    Propagate,
}

/// How particles move from one frame to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MotionModel {
    /// Algorithm 1 exactly: constant velocity with Gaussian noise. A particle reaches
    /// the other end of `[0, 1]` only by diffusion, so after a status change `h_hat`
    /// needs several frames (3 to 8 with the paper's alpha and beta) to cross 0.5.
    Paper,
    /// Regime switching: the paper's motion, plus a fixed share (`switch_rate`) of each
    /// observed subgoal's particles jumping to the other end of `[0, 1]` every frame.
    /// The jumped particles are the hypothesis "the status just changed", ready to be
    /// weighed, so a change is followed as soon as the evidence for it outweighs the
    /// prior odds against it; a lone contradicting frame does not outweigh them.
    #[default]
    Switching,
}

/// How a subgoal's distances weigh a particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LikelihoodModel {
    /// The paper's Eq. (weight): `h d0 + (1 - h) d1 + epsilon`. Its likelihood ratio
    /// `(d0 + epsilon) / (d1 + epsilon)` is unbounded: a target one pixel past a
    /// region's edge already counts as strong evidence.
    Paper,
    /// The probability `p` that the frame shows the subgoal satisfied grows smoothly
    /// with the margin `d0 - d1` (a logistic over `evidence_scale`) and is kept within
    /// `[outlier_rate, 1 - outlier_rate]`: `h p + (1 - h)(1 - p)`. Evidence at a region's
    /// edge is weak, and no single frame, however clear, is worth more than a ratio of
    /// `(1 - outlier_rate) / outlier_rate`: a tracker's wrong box is always possible.
    #[default]
    Calibrated,
}

/// Settings of one episode's filter, reward and decision clock.
///
/// `Default` gives the service's model: the paper's K = 100 and alpha = 0.7
/// (Section 3.4) with regime-switching motion, motion noise beta = 0.01, the calibrated
/// likelihood and h0 settled on the first frame. [`FilterConfig::paper`] is
/// Algorithm 1 exactly, with the paper's beta = 0.04.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterConfig {
    /// Number of particles K, in `1..=10_000`.
    pub particles: usize,
    /// Constant-velocity gain alpha, in `[0, 1]`.
    pub alpha: f64,
    /// Standard deviation beta of the Gaussian motion noise, finite and `> 0`.
    pub beta: f64,
    /// Added to every likelihood factor so that one zero distance does not erase a
    /// particle; in units of the image diagonal, finite and `> 0`.
    pub epsilon: f64,
    /// A subgoal counts as complete when its `h_hat` exceeds this, in `(0, 1)`.
    pub completion_threshold: f64,
    /// Decision interval tau in frames: with tau > 0, a frame is also a decision when
    /// tau frames have passed since the previous one; 0 (the default) means only the
    /// frames the client flags decide.
    pub decision_interval: u32,
    /// How rewards are formed from the change of `h_hat`.
    pub reward_mode: RewardMode,
    /// Per-subgoal reward weights, finite and non-negative, one per subgoal, used as
    /// given. `None`: equal weights summing to 1.
    pub subgoal_weights: Option<Vec<f64>>,
    /// What happens to the particles of a subgoal whose target was not detected.
    pub unobserved_motion: UnobservedMotion,
    /// How particles move between frames.
    pub motion: MotionModel,
    /// How distances weigh particles.
    pub likelihood: LikelihoodModel,
    /// [`MotionModel::Switching`]: the share of an observed subgoal's particles that
    /// jump to the other end each frame while its evidence is at rest, in `[0, 0.5]`.
    pub switch_rate: f64,
    /// [`MotionModel::Switching`]: the same share right after the subgoal's evidence
    /// moved or its target was out of sight ([`crate::EvidenceActivity`]), in
    /// `[0, 0.5]`.
    pub moving_switch_rate: f64,
    /// [`MotionModel::Switching`]: the change of `d0 - d1` between two frames, in image
    /// diagonals, above which a subgoal's evidence counts as moving, finite and `>= 0`.
    pub motion_threshold: f64,
    /// [`LikelihoodModel::Calibrated`]: the margin `d0 - d1` (image diagonals) over
    /// which the evidence goes from even to about 73 % sure, finite and `> 0`.
    pub evidence_scale: f64,
    /// [`LikelihoodModel::Calibrated`]: how sure one frame can be at most, as the
    /// chance that it is wrong, in `(0, 0.5)`.
    pub outlier_rate: f64,
    /// [`MotionModel::Switching`]: the chance that a VLM yes/no answer of `h0` is
    /// wrong, in `[0, 0.5)`. Settling ([`crate::SubgoalFilter::settle`]) weighs `h0`
    /// against the first frame with this prior.
    pub initial_status_error: f64,
    /// Seed of the episode's random number generator.
    pub seed: u64,
}

impl FilterConfig {
    /// Largest accepted number of particles.
    pub const MAX_PARTICLES: usize = 10_000;
    /// The paper's motion noise beta (Section 3.4).
    pub const PAPER_BETA: f64 = 0.04;
    /// Default beta of the switching model: status changes come from the switch, so
    /// the noise only needs to keep the cloud from collapsing, and less of it keeps
    /// `h_hat` nearer 0 or 1 at rest (chosen on the tuning split, docs/benchmarks.md).
    pub const DEFAULT_SWITCHING_BETA: f64 = 0.01;
    /// Default `switch_rate` (chosen on the tuning split, docs/benchmarks.md).
    pub const DEFAULT_SWITCH_RATE: f64 = 0.02;
    /// Default `moving_switch_rate`.
    pub const DEFAULT_MOVING_SWITCH_RATE: f64 = 0.3;
    /// Default `motion_threshold`: 0.01 image diagonals, 8 pixels at 640 x 480.
    pub const DEFAULT_MOTION_THRESHOLD: f64 = 0.01;
    /// Default `evidence_scale`: 0.0025 image diagonals, 2 pixels at 640 x 480.
    pub const DEFAULT_EVIDENCE_SCALE: f64 = 0.0025;
    /// Default `outlier_rate`.
    pub const DEFAULT_OUTLIER_RATE: f64 = 0.05;
    /// Default `initial_status_error`: the VQA error the paper reports is about 20 %.
    pub const DEFAULT_INITIAL_STATUS_ERROR: f64 = 0.2;

    /// The largest subgoal weight: rewards are weighted sums of h_hat changes, and weights
    /// near f64::MAX would make them infinite.
    pub const MAX_SUBGOAL_WEIGHT: f64 = 1e6;

    /// Checks every setting for a filter over `n_subgoals` subgoals. The error names
    /// the first offending field and says what was expected.
    pub fn validate(&self, n_subgoals: usize) -> Result<(), FilterConfigError> {
        if n_subgoals == 0 {
            return Err(FilterConfigError::new(
                ConfigField::Subgoals,
                "at least one subgoal",
                "0",
            ));
        }
        if !(1..=Self::MAX_PARTICLES).contains(&self.particles) {
            return Err(FilterConfigError::new(
                ConfigField::Particles,
                "an integer in 1..=10000",
                self.particles,
            ));
        }
        if !(0.0..=1.0).contains(&self.alpha) {
            return Err(FilterConfigError::new(
                ConfigField::Alpha,
                "a number in [0, 1]",
                self.alpha,
            ));
        }
        if !(self.beta.is_finite() && self.beta > 0.0) {
            return Err(FilterConfigError::new(
                ConfigField::Beta,
                "a finite number > 0",
                self.beta,
            ));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return Err(FilterConfigError::new(
                ConfigField::Epsilon,
                "a finite number > 0",
                self.epsilon,
            ));
        }
        if !(self.completion_threshold > 0.0 && self.completion_threshold < 1.0) {
            return Err(FilterConfigError::new(
                ConfigField::CompletionThreshold,
                "a number in (0, 1)",
                self.completion_threshold,
            ));
        }
        if !(0.0..=0.5).contains(&self.switch_rate) {
            return Err(FilterConfigError::new(
                ConfigField::SwitchRate,
                "a number in [0, 0.5]",
                self.switch_rate,
            ));
        }
        if !(0.0..=0.5).contains(&self.moving_switch_rate) {
            return Err(FilterConfigError::new(
                ConfigField::MovingSwitchRate,
                "a number in [0, 0.5]",
                self.moving_switch_rate,
            ));
        }
        if !(self.motion_threshold.is_finite() && self.motion_threshold >= 0.0) {
            return Err(FilterConfigError::new(
                ConfigField::MotionThreshold,
                "a finite number >= 0",
                self.motion_threshold,
            ));
        }
        if !(self.evidence_scale.is_finite() && self.evidence_scale > 0.0) {
            return Err(FilterConfigError::new(
                ConfigField::EvidenceScale,
                "a finite number > 0",
                self.evidence_scale,
            ));
        }
        if !(self.outlier_rate > 0.0 && self.outlier_rate < 0.5) {
            return Err(FilterConfigError::new(
                ConfigField::OutlierRate,
                "a number in (0, 0.5)",
                self.outlier_rate,
            ));
        }
        if !(0.0..0.5).contains(&self.initial_status_error) {
            return Err(FilterConfigError::new(
                ConfigField::InitialStatusError,
                "a number in [0, 0.5)",
                self.initial_status_error,
            ));
        }
        if let Some(weights) = &self.subgoal_weights {
            if weights.len() != n_subgoals {
                return Err(FilterConfigError::new(
                    ConfigField::SubgoalWeights,
                    "one weight per subgoal",
                    format!("{} weights for {n_subgoals} subgoals", weights.len()),
                ));
            }
            if let Some((i, w)) = weights
                .iter()
                .enumerate()
                .find(|(_, w)| !(0.0..=Self::MAX_SUBGOAL_WEIGHT).contains(*w))
            {
                return Err(FilterConfigError::new(
                    ConfigField::SubgoalWeights,
                    "weights in [0, 1e6]",
                    format!("{w} at index {i}"),
                ));
            }
        }
        Ok(())
    }

    /// The reward weights in effect for `n_subgoals` subgoals: the given ones, or equal
    /// weights summing to 1.
    pub fn resolved_subgoal_weights(&self, n_subgoals: usize) -> Vec<f64> {
        match &self.subgoal_weights {
            Some(weights) => weights.clone(),
            None => vec![1.0 / n_subgoals as f64; n_subgoals],
        }
    }
}

impl FilterConfig {
    /// Algorithm 1 of the paper exactly (constant-velocity motion, the product of
    /// `h d0 + (1 - h) d1 + epsilon`, `h0` taken as given), with the service's reward
    /// mode, decision clock and handling of hidden targets.
    pub fn paper() -> Self {
        Self {
            motion: MotionModel::Paper,
            likelihood: LikelihoodModel::Paper,
            beta: Self::PAPER_BETA,
            ..Self::default()
        }
    }
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            particles: 100,
            alpha: 0.7,
            beta: Self::DEFAULT_SWITCHING_BETA,
            epsilon: 1e-3,
            completion_threshold: 0.5,
            decision_interval: 0,
            reward_mode: RewardMode::Signed,
            subgoal_weights: None,
            unobserved_motion: UnobservedMotion::Hold,
            motion: MotionModel::Switching,
            likelihood: LikelihoodModel::Calibrated,
            switch_rate: Self::DEFAULT_SWITCH_RATE,
            moving_switch_rate: Self::DEFAULT_MOVING_SWITCH_RATE,
            motion_threshold: Self::DEFAULT_MOTION_THRESHOLD,
            evidence_scale: Self::DEFAULT_EVIDENCE_SCALE,
            outlier_rate: Self::DEFAULT_OUTLIER_RATE,
            initial_status_error: Self::DEFAULT_INITIAL_STATUS_ERROR,
            seed: 0,
        }
    }
}

/// The setting a [`FilterConfigError`] is about; `name()` is the field's name in the API.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigField {
    /// The list of subgoals (initial status, or the origins of a new plan).
    Subgoals,
    Particles,
    Alpha,
    Beta,
    Epsilon,
    CompletionThreshold,
    SubgoalWeights,
    SwitchRate,
    MovingSwitchRate,
    MotionThreshold,
    EvidenceScale,
    OutlierRate,
    InitialStatusError,
}

impl ConfigField {
    /// The field's name as the API spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Subgoals => "subgoals",
            Self::Particles => "particles",
            Self::Alpha => "alpha",
            Self::Beta => "beta",
            Self::Epsilon => "epsilon",
            Self::CompletionThreshold => "completion_threshold",
            Self::SubgoalWeights => "subgoal_weights",
            Self::SwitchRate => "switch_rate",
            Self::MovingSwitchRate => "moving_switch_rate",
            Self::MotionThreshold => "motion_threshold",
            Self::EvidenceScale => "evidence_scale",
            Self::OutlierRate => "outlier_rate",
            Self::InitialStatusError => "initial_status_error",
        }
    }
}

impl fmt::Display for ConfigField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A setting out of range: which field, what was expected, what was given.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid {field}: expected {expected}, got {actual}")]
pub struct FilterConfigError {
    pub field: ConfigField,
    pub expected: &'static str,
    pub actual: String,
}

impl FilterConfigError {
    pub(crate) fn new(
        field: ConfigField,
        expected: &'static str,
        actual: impl fmt::Display,
    ) -> Self {
        Self {
            field,
            expected,
            actual: actual.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(config: &FilterConfig, n: usize) -> ConfigField {
        config.validate(n).unwrap_err().field
    }

    #[test]
    fn defaults_are_the_papers_values_and_valid() {
        let c = FilterConfig::default();
        assert_eq!(c.motion, MotionModel::Switching);
        assert_eq!(c.likelihood, LikelihoodModel::Calibrated);
        let paper = FilterConfig::paper();
        assert_eq!(
            (paper.motion, paper.likelihood),
            (MotionModel::Paper, LikelihoodModel::Paper)
        );
        assert_eq!(paper.validate(1), Ok(()));
        assert_eq!(c.particles, 100);
        assert_eq!(c.alpha, 0.7);
        assert_eq!(c.beta, 0.01);
        assert_eq!(paper.beta, 0.04);
        assert_eq!(c.epsilon, 1e-3);
        assert_eq!(c.completion_threshold, 0.5);
        assert_eq!(c.decision_interval, 0);
        assert_eq!(c.reward_mode, RewardMode::Signed);
        assert_eq!(c.subgoal_weights, None);
        assert_eq!(c.validate(3), Ok(()));
    }

    #[test]
    fn each_bad_value_names_its_field() {
        let base = FilterConfig::default();
        let cases: Vec<(FilterConfig, ConfigField)> = vec![
            (
                FilterConfig {
                    particles: 0,
                    ..base.clone()
                },
                ConfigField::Particles,
            ),
            (
                FilterConfig {
                    particles: 10_001,
                    ..base.clone()
                },
                ConfigField::Particles,
            ),
            (
                FilterConfig {
                    alpha: -0.01,
                    ..base.clone()
                },
                ConfigField::Alpha,
            ),
            (
                FilterConfig {
                    alpha: 1.01,
                    ..base.clone()
                },
                ConfigField::Alpha,
            ),
            (
                FilterConfig {
                    alpha: f64::NAN,
                    ..base.clone()
                },
                ConfigField::Alpha,
            ),
            (
                FilterConfig {
                    beta: 0.0,
                    ..base.clone()
                },
                ConfigField::Beta,
            ),
            (
                FilterConfig {
                    beta: f64::INFINITY,
                    ..base.clone()
                },
                ConfigField::Beta,
            ),
            (
                FilterConfig {
                    epsilon: 0.0,
                    ..base.clone()
                },
                ConfigField::Epsilon,
            ),
            (
                FilterConfig {
                    epsilon: f64::NAN,
                    ..base.clone()
                },
                ConfigField::Epsilon,
            ),
            (
                FilterConfig {
                    completion_threshold: 0.0,
                    ..base.clone()
                },
                ConfigField::CompletionThreshold,
            ),
            (
                FilterConfig {
                    completion_threshold: 1.0,
                    ..base.clone()
                },
                ConfigField::CompletionThreshold,
            ),
            (
                FilterConfig {
                    subgoal_weights: Some(vec![0.5, 0.5]),
                    ..base.clone()
                },
                ConfigField::SubgoalWeights,
            ),
            (
                FilterConfig {
                    subgoal_weights: Some(vec![0.5, -0.1, 0.6]),
                    ..base.clone()
                },
                ConfigField::SubgoalWeights,
            ),
            (
                FilterConfig {
                    subgoal_weights: Some(vec![0.5, f64::NAN, 0.6]),
                    ..base.clone()
                },
                ConfigField::SubgoalWeights,
            ),
            (
                FilterConfig {
                    switch_rate: 0.6,
                    ..base.clone()
                },
                ConfigField::SwitchRate,
            ),
            (
                FilterConfig {
                    switch_rate: f64::NAN,
                    ..base.clone()
                },
                ConfigField::SwitchRate,
            ),
            (
                FilterConfig {
                    moving_switch_rate: 0.51,
                    ..base.clone()
                },
                ConfigField::MovingSwitchRate,
            ),
            (
                FilterConfig {
                    motion_threshold: -1.0,
                    ..base.clone()
                },
                ConfigField::MotionThreshold,
            ),
            (
                FilterConfig {
                    evidence_scale: 0.0,
                    ..base.clone()
                },
                ConfigField::EvidenceScale,
            ),
            (
                FilterConfig {
                    outlier_rate: 0.5,
                    ..base.clone()
                },
                ConfigField::OutlierRate,
            ),
            (
                FilterConfig {
                    outlier_rate: 0.0,
                    ..base.clone()
                },
                ConfigField::OutlierRate,
            ),
            (
                FilterConfig {
                    initial_status_error: 0.5,
                    ..base.clone()
                },
                ConfigField::InitialStatusError,
            ),
        ];
        for (config, field) in cases {
            assert_eq!(field_of(&config, 3), field, "{config:?}");
        }
        assert_eq!(field_of(&base, 0), ConfigField::Subgoals);
    }

    #[test]
    fn error_message_names_field_expectation_and_value() {
        let config = FilterConfig {
            subgoal_weights: Some(vec![1.0]),
            ..FilterConfig::default()
        };
        let message = config.validate(2).unwrap_err().to_string();
        assert_eq!(
            message,
            "invalid subgoal_weights: expected one weight per subgoal, got 1 weights for 2 subgoals"
        );
        let config = FilterConfig {
            beta: -1.0,
            ..FilterConfig::default()
        };
        assert_eq!(
            config.validate(2).unwrap_err().to_string(),
            "invalid beta: expected a finite number > 0, got -1"
        );
    }

    #[test]
    fn range_ends_that_are_allowed_pass() {
        let base = FilterConfig::default();
        for config in [
            FilterConfig {
                particles: 1,
                ..base.clone()
            },
            FilterConfig {
                particles: 10_000,
                ..base.clone()
            },
            FilterConfig {
                alpha: 0.0,
                ..base.clone()
            },
            FilterConfig {
                alpha: 1.0,
                ..base.clone()
            },
            FilterConfig {
                subgoal_weights: Some(vec![0.0, 0.0]),
                ..base.clone()
            },
        ] {
            assert_eq!(config.validate(2), Ok(()), "{config:?}");
        }
    }

    #[test]
    fn weights_resolve_to_equal_shares_or_as_given() {
        let equal = FilterConfig::default().resolved_subgoal_weights(4);
        assert_eq!(equal, vec![0.25; 4]);
        let given = FilterConfig {
            subgoal_weights: Some(vec![2.0, 3.0]),
            ..FilterConfig::default()
        };
        assert_eq!(given.resolved_subgoal_weights(2), vec![2.0, 3.0]);
    }
}
