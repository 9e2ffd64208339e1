//! The subgoal particle filter of T²-VLM (paper Section 3.2, Algorithm 1) and the
//! rewards it produces. Pure arithmetic: no I/O, no async.
//!
//! Per frame, [`SubgoalFilter::update`] moves K particles of the N-subgoal hidden
//! state ([`motion`]), weighs them with the likelihood of the observed subgoals'
//! distances ([`likelihood`]), takes `h_hat` as the weighted mean ([`estimate`]) and
//! resamples systematically ([`resampling`]). [`EpisodeTracker`] adds the decision
//! clock and the reward `sigma` ([`reward`]) and is what a service drives: one tracker
//! per episode, one [`Observation`] buffer refilled every frame, no allocation per
//! frame.
//!
//! Two models: [`FilterConfig::paper`] is Algorithm 1 exactly (constant-velocity
//! motion, the paper's product likelihood, `h0` as given). [`FilterConfig::default`],
//! the service's, adds a regime switch to the motion (conditioned on whether a
//! subgoal's evidence has just moved, [`activity`]), uses a calibrated likelihood,
//! filters each subgoal on its own and settles `h0` on the first frame
//! ([`SubgoalFilter::settle`]): a status change is followed within one or two frames
//! rather than three to six, and the first reward does not pay for correcting the VLM.
//!
//! ```
//! use t2reward_filter::{EpisodeTracker, FilterConfig, Observation};
//!
//! // Two subgoals; the VLM judged the first already satisfied.
//! let config = FilterConfig { seed: 7, decision_interval: 10, ..FilterConfig::default() };
//! let mut tracker = EpisodeTracker::new(config, &[true, false])?;
//! let mut obs = Observation::new(tracker.subgoals());
//! for _frame in 0..30 {
//!     obs.clear();
//!     obs.set(0, 0.6, 0.0)?; // target in the satisfied region of subgoal 0
//!     obs.set(1, 0.5, 0.0)?; // and now of subgoal 1 too
//!     if let Some(decision) = tracker.step(&obs, false)? {
//!         println!("reward {} h_hat {:?} done {}", decision.reward, decision.h_hat, decision.done);
//!     }
//! }
//! assert!(tracker.done());
//! assert_eq!(tracker.counters().decisions, 3);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Where the crate goes beyond the paper, the choice is a documented setting: the
//! model ([`MotionModel`], [`LikelihoodModel`]), `epsilon` in every likelihood factor,
//! [`RewardMode::Signed`] next to the paper's [`RewardMode::Abs`], and
//! [`UnobservedMotion`] for subgoals whose target was not detected (the paper always
//! observes every subgoal).

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod activity;
pub mod config;
pub mod decision;
pub mod estimate;
pub mod filter;
pub mod likelihood;
pub mod motion;
pub mod observation;
pub mod particles;
pub mod resampling;
pub mod reward;
pub mod subgoal_origin;
pub mod tracker;

pub use activity::EvidenceActivity;
pub use config::{
    ConfigField, FilterConfig, FilterConfigError, LikelihoodModel, MotionModel, RewardMode,
    UnobservedMotion,
};
pub use decision::DecisionClock;
pub use filter::SubgoalFilter;
pub use likelihood::{CalibratedLikelihood, Likelihood, ProductLikelihood};
pub use motion::{ConstantVelocityMotion, GaussianNoise, RegimeSwitch};
pub use observation::{Observation, ObservationError, SubgoalDistances};
pub use particles::Particles;
pub use resampling::{Resampled, SystematicResampler, WeightStatus, normalize_weights};
pub use reward::RewardFunction;
pub use subgoal_origin::SubgoalOrigin;
pub use tracker::{Decision, EpisodeTracker, TrackerCounters};
