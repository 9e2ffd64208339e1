//! One episode's subgoal tracking: the filter, the decision clock and the reward.

use crate::config::{FilterConfig, FilterConfigError};
use crate::decision::DecisionClock;
use crate::filter::{SubgoalFilter, check_origins, remap_values};
use crate::observation::{Observation, ObservationError};
use crate::reward::RewardFunction;
use crate::subgoal_origin::SubgoalOrigin;

/// Runs an episode frame by frame: every frame updates the [`SubgoalFilter`]; at each
/// decision frame it returns the reward `sigma(h_hat now - h_hat at the previous
/// decision)`, the first decision comparing with `h0`. Nothing is allocated per frame.
#[derive(Debug, Clone)]
pub struct EpisodeTracker {
    config: FilterConfig,
    filter: SubgoalFilter,
    reward: RewardFunction,
    clock: DecisionClock,
    // h_hat at the previous decision (h0 before the first).
    baseline: Vec<f64>,
    delta: Vec<f64>,
    counters: TrackerCounters,
}

/// What a decision frame yields. Borrows the tracker until the next step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision<'a> {
    /// The frame's ordinal in the episode, 1 for the first frame.
    pub frame: u64,
    /// Decisions so far in the episode, this one included.
    pub number: u64,
    /// `sigma(delta)`.
    pub reward: f64,
    /// Estimated completion per subgoal, in `[0, 1]`.
    pub h_hat: &'a [f64],
    /// Per-subgoal change of `h_hat` since the previous decision (or since `h0`).
    pub delta: &'a [f64],
    /// Every subgoal's `h_hat` exceeds the completion threshold.
    pub done: bool,
}

/// Running totals of one episode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackerCounters {
    /// Frames applied.
    pub frames: u64,
    /// Decisions made (rewards returned).
    pub decisions: u64,
    /// Frames whose particle weights were all zero or not finite, so resampling used
    /// uniform weights.
    pub degenerate_weights: u64,
    /// Subgoal-frames whose target was not observed.
    pub unobserved: u64,
    /// Sum of all rewards returned.
    pub total_reward: f64,
}

impl EpisodeTracker {
    /// Validates `config` for `h0.len()` subgoals and starts the episode at `h0`.
    pub fn new(config: FilterConfig, h0: &[bool]) -> Result<Self, FilterConfigError> {
        let filter = SubgoalFilter::new(&config, h0)?;
        let n = h0.len();
        let reward = RewardFunction::new(config.reward_mode, config.resolved_subgoal_weights(n));
        Ok(Self {
            clock: DecisionClock::new(config.decision_interval),
            baseline: filter.h_hat().to_vec(),
            delta: vec![0.0; n],
            filter,
            reward,
            config,
            counters: TrackerCounters::default(),
        })
    }

    /// Settles `h0` on the episode's first frame (see [`SubgoalFilter::settle`]) and
    /// makes the settled estimate the baseline of the first reward, so no reward pays
    /// for correcting the VLM's initial answers. Not counted as a frame. Call it before
    /// the first [`step`](Self::step); a wrongly sized observation changes nothing.
    pub fn settle(&mut self, observation: &Observation) -> Result<&[f64], ObservationError> {
        self.filter.settle(observation)?;
        self.baseline.copy_from_slice(self.filter.h_hat());
        self.counters.degenerate_weights = self.filter.degenerate_weights();
        Ok(self.filter.h_hat())
    }

    /// Applies one frame. `decision_flag` is the client's request for a reward at this
    /// frame; see [`DecisionClock`] for frames without flags. Returns the decision when
    /// this frame is one. A wrongly sized observation is rejected and changes nothing.
    pub fn step(
        &mut self,
        observation: &Observation,
        decision_flag: bool,
    ) -> Result<Option<Decision<'_>>, ObservationError> {
        self.filter.update(observation)?;
        self.counters.frames += 1;
        self.counters.unobserved += observation.unobserved_count() as u64;
        self.counters.degenerate_weights = self.filter.degenerate_weights();
        if !self.clock.tick(decision_flag) {
            return Ok(None);
        }
        // The agent acts after each decision.
        self.filter.start_action();
        let h_hat = self.filter.h_hat();
        for ((delta, baseline), &h) in self.delta.iter_mut().zip(&mut self.baseline).zip(h_hat) {
            *delta = h - *baseline;
            *baseline = h;
        }
        let reward = self.reward.reward(&self.delta);
        self.counters.decisions += 1;
        self.counters.total_reward += reward;
        Ok(Some(Decision {
            frame: self.counters.frames,
            number: self.counters.decisions,
            reward,
            h_hat,
            delta: &self.delta,
            done: all_above(h_hat, self.config.completion_threshold),
        }))
    }

    /// The current estimate, one value per subgoal.
    pub fn h_hat(&self) -> &[f64] {
        self.filter.h_hat()
    }

    /// The per-subgoal change of `h_hat` at the last decision (zeros before the first).
    pub fn delta(&self) -> &[f64] {
        &self.delta
    }

    /// Whether every subgoal's current `h_hat` exceeds the completion threshold.
    pub fn done(&self) -> bool {
        all_above(self.filter.h_hat(), self.config.completion_threshold)
    }

    pub fn counters(&self) -> TrackerCounters {
        self.counters
    }

    /// The settings in effect (with the subgoal weights of the current plan).
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// The reward weights in effect, one per subgoal.
    pub fn subgoal_weights(&self) -> &[f64] {
        self.reward.weights()
    }

    /// Number of subgoals N.
    pub fn subgoals(&self) -> usize {
        self.filter.subgoals()
    }

    pub fn filter(&self) -> &SubgoalFilter {
        &self.filter
    }

    /// Switches to a revised plan mid-episode (the Set-of-Mark re-check): subgoal j of
    /// the new plan keeps the particle states, `h_hat` and reward baseline of old
    /// subgoal `i` ([`SubgoalOrigin::Keep`]) or starts fresh at its given status.
    /// `subgoal_weights` are the new plan's reward weights (`None`: equal). Frames,
    /// decisions, totals and the random stream carry on. On error nothing changes.
    pub fn replan(
        &mut self,
        origins: &[SubgoalOrigin],
        subgoal_weights: Option<Vec<f64>>,
    ) -> Result<(), FilterConfigError> {
        check_origins(origins, self.subgoals())?;
        let n = origins.len();
        let config = FilterConfig {
            subgoal_weights,
            ..self.config.clone()
        };
        config.validate(n)?;
        let baseline = remap_values(origins, &self.baseline)?;
        self.filter.remap(origins)?;
        self.reward = RewardFunction::new(config.reward_mode, config.resolved_subgoal_weights(n));
        self.config = config;
        self.baseline = baseline;
        self.delta = vec![0.0; n];
        Ok(())
    }
}

fn all_above(h_hat: &[f64], threshold: f64) -> bool {
    h_hat.iter().all(|&h| h > threshold)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{ConfigField, RewardMode};

    fn observed(n: usize, d0: f64, d1: f64) -> Observation {
        let mut obs = Observation::new(n);
        for i in 0..n {
            obs.set(i, d0, d1).unwrap();
        }
        obs
    }

    #[test]
    fn decides_every_interval_and_compares_with_the_previous_decision() {
        let config = FilterConfig {
            decision_interval: 3,
            seed: 11,
            ..FilterConfig::default()
        };
        let mut tracker = EpisodeTracker::new(config, &[false, true]).unwrap();
        let obs = observed(2, 0.6, 0.0);
        let mut previous = vec![0.0, 1.0];
        let mut total = 0.0;
        for frame in 1..=9_u64 {
            let decision = tracker.step(&obs, false).unwrap();
            match decision {
                Some(d) => {
                    assert_eq!(frame % 3, 0);
                    assert_eq!(d.frame, frame);
                    assert_eq!(d.number, frame / 3);
                    for ((delta, h), p) in d.delta.iter().zip(d.h_hat).zip(&previous) {
                        assert_eq!(*delta, h - p);
                    }
                    assert_eq!(d.reward, 0.5 * d.delta[0] + 0.5 * d.delta[1]);
                    total += d.reward;
                    previous = d.h_hat.to_vec();
                }
                None => assert_ne!(frame % 3, 0),
            }
        }
        let counters = tracker.counters();
        assert_eq!((counters.frames, counters.decisions), (9, 3));
        assert_eq!(counters.total_reward, total);
        assert_eq!(counters.unobserved, 0);
    }

    #[test]
    fn flagged_frames_decide_and_restart_the_interval() {
        let obs = observed(1, 0.5, 0.5);
        let decided = |interval: u32| {
            let config = FilterConfig {
                decision_interval: interval,
                ..FilterConfig::default()
            };
            let mut tracker = EpisodeTracker::new(config, &[false]).unwrap();
            (1..=8_u64)
                .filter_map(|frame| {
                    let flag = frame == 3 || frame == 7;
                    tracker.step(&obs, flag).unwrap().map(|d| d.frame)
                })
                .collect::<Vec<u64>>()
        };
        assert_eq!(decided(0), vec![3, 7], "the default: only flagged frames");
        assert_eq!(decided(2), vec![2, 3, 5, 7]);
    }

    #[test]
    fn done_when_every_subgoal_is_above_the_threshold() {
        let mut tracker = EpisodeTracker::new(FilterConfig::default(), &[true, true]).unwrap();
        assert!(tracker.done());
        let d = tracker.step(&observed(2, 0.8, 0.0), true).unwrap().unwrap();
        assert!(d.done);
        let mut tracker = EpisodeTracker::new(FilterConfig::default(), &[true, false]).unwrap();
        let d = tracker.step(&Observation::new(2), true).unwrap().unwrap();
        assert!(!d.done);
        assert!(!tracker.done());
        assert_eq!(tracker.counters().unobserved, 2);
    }

    #[test]
    fn rejected_observation_counts_nothing() {
        let mut tracker = EpisodeTracker::new(FilterConfig::default(), &[false]).unwrap();
        assert!(tracker.step(&Observation::new(2), true).is_err());
        assert_eq!(tracker.counters(), TrackerCounters::default());
    }

    #[test]
    fn replan_carries_kept_baselines_and_starts_fresh_ones_at_h0() {
        let config = FilterConfig {
            reward_mode: RewardMode::Signed,
            ..FilterConfig::default()
        };
        let mut tracker = EpisodeTracker::new(config, &[false, false]).unwrap();
        let mut obs = Observation::new(2);
        obs.set(1, 0.8, 0.0).unwrap();
        for frame in 1..=20 {
            tracker.step(&obs, frame == 20).unwrap();
        }
        let kept = tracker.h_hat()[1];
        tracker
            .replan(
                &[SubgoalOrigin::Keep(1), SubgoalOrigin::Fresh(true)],
                Some(vec![1.0, 0.0]),
            )
            .unwrap();
        assert_eq!(tracker.h_hat(), &[kept, 1.0]);
        assert_eq!(tracker.subgoal_weights(), &[1.0, 0.0]);
        // Nothing observed and both held: the fresh subgoal stays exactly at its status
        // and the kept one moves only by resampling noise from its carried baseline.
        let d = tracker.step(&Observation::new(2), true).unwrap().unwrap();
        assert_eq!(d.delta[1], 0.0);
        assert!(d.delta[0].abs() < 0.05, "{:?}", d.delta);
        assert_eq!(d.number, 2, "only the flagged frames decided");
        assert_eq!(tracker.counters().frames, 21);

        let err = tracker
            .replan(&[SubgoalOrigin::Keep(0)], Some(vec![1.0, 1.0]))
            .unwrap_err();
        assert_eq!(err.field, ConfigField::SubgoalWeights);
        assert_eq!(tracker.subgoals(), 2);
        let err = tracker.replan(&[SubgoalOrigin::Keep(2)], None).unwrap_err();
        assert_eq!(err.field, ConfigField::Subgoals);
    }
}
