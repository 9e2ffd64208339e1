//! The subgoal particle filter: Algorithm 1 of the paper, one frame per `update`.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::activity::EvidenceActivity;
use crate::config::{ConfigField, FilterConfig, FilterConfigError, MotionModel, UnobservedMotion};
use crate::estimate::{column_mean, plain_mean, weighted_mean};
use crate::likelihood::Likelihood;
use crate::motion::{ConstantVelocityMotion, GaussianNoise, RegimeSwitch};
use crate::observation::{Observation, ObservationError, SubgoalDistances};
use crate::particles::Particles;
use crate::resampling::{SystematicResampler, WeightStatus, normalize_weights};
use crate::subgoal_origin::SubgoalOrigin;

/// Tracks the completion `h_hat` of N subgoals from per-frame distances.
///
/// Each [`update`](Self::update) runs, in the paper's order: motion of every particle,
/// the likelihood, normalisation, `h_hat` as the weighted mean, and systematic
/// resampling. With [`FilterConfig::paper`] it is Algorithm 1 exactly: one product
/// weight per particle over all subgoals. With [`MotionModel::Switching`] the motion
/// adds a regime switch and each subgoal is weighed and resampled on its own. All
/// buffers are allocated in [`new`](Self::new), so an update allocates nothing.
/// Randomness comes from one PCG-64 (MCG) generator seeded from the configuration: the
/// same seed, `h0` and observations give bit-identical results.
#[derive(Debug, Clone)]
pub struct SubgoalFilter {
    motion: ConstantVelocityMotion,
    noise: GaussianNoise,
    likelihood: Likelihood,
    // `None` with the paper's motion.
    switches: Option<Switches>,
    activity: EvidenceActivity,
    unobserved_motion: UnobservedMotion,
    particles: Particles,
    weights: Vec<f64>,
    resampler: SystematicResampler,
    h_hat: Vec<f64>,
    rng: Pcg64Mcg,
    degenerate_weights: u64,
}

/// The switching model's regime switches: the share of a subgoal's particles that
/// jumps each frame while its evidence is at rest and while it moves, and the share set
/// to the other end of `h0` when settling.
#[derive(Debug, Clone, Copy)]
struct Switches {
    at_rest: RegimeSwitch,
    moving: RegimeSwitch,
    settle: RegimeSwitch,
}

impl SubgoalFilter {
    /// A filter whose K particles all start at `h0` (`true` = satisfied) with zero
    /// velocity. `h_hat` is `h0` until the first update.
    pub fn new(config: &FilterConfig, h0: &[bool]) -> Result<Self, FilterConfigError> {
        config.validate(h0.len())?;
        let k = config.particles;
        let start: Vec<f32> = h0.iter().map(|&s| if s { 1.0 } else { 0.0 }).collect();
        Ok(Self {
            motion: ConstantVelocityMotion::new(config.alpha),
            noise: GaussianNoise::new(config.beta),
            likelihood: Likelihood::from_config(config),
            switches: match config.motion {
                MotionModel::Paper => None,
                MotionModel::Switching => Some(Switches {
                    at_rest: RegimeSwitch::new(config.switch_rate, k),
                    moving: RegimeSwitch::new(config.moving_switch_rate, k),
                    settle: RegimeSwitch::new(config.initial_status_error, k),
                }),
            },
            activity: EvidenceActivity::new(config.motion_threshold, h0.len()),
            unobserved_motion: config.unobserved_motion,
            particles: Particles::new(k, &start),
            weights: vec![1.0 / k as f64; k],
            resampler: SystematicResampler::new(k),
            h_hat: start.iter().map(|&s| f64::from(s)).collect(),
            rng: Pcg64Mcg::seed_from_u64(config.seed),
            degenerate_weights: 0,
        })
    }

    /// Advances one frame and returns the new `h_hat`, one value in `[0, 1]` per
    /// subgoal. The observation must have one entry per subgoal; if not, nothing
    /// changes.
    pub fn update(&mut self, observation: &Observation) -> Result<&[f64], ObservationError> {
        self.check_len(observation)?;
        match self.switches {
            Some(switches) => {
                self.update_factored(observation, switches);
                self.activity.record(observation);
            }
            None => self.update_joint(observation),
        }
        Ok(&self.h_hat)
    }

    /// Algorithm 1 as the paper states it: every subgoal moves, then one product
    /// weight per particle, one estimate and one resampling for the whole state.
    fn update_joint(&mut self, observation: &Observation) {
        for (i, entry) in observation.entries().iter().enumerate() {
            if entry.is_none() && self.unobserved_motion == UnobservedMotion::Hold {
                continue;
            }
            self.move_subgoal(i);
        }
        self.likelihood
            .weigh(&self.particles, observation, &mut self.weights);
        if normalize_weights(&mut self.weights) == WeightStatus::Degenerate {
            self.degenerate_weights += 1;
        }
        weighted_mean(&self.particles, &self.weights, &mut self.h_hat);
        let u: f64 = self.rng.random();
        let resampled = self.resampler.resample(&self.weights, u);
        self.particles.resample(resampled.indices);
    }

    /// The switching model treats the subgoals as independent: each observed subgoal
    /// moves, switches, is weighed by its own factor and resampled on its own. With
    /// one joint weight, a subgoal with clear evidence would carry the particles of
    /// the others with it, and their estimates would drift whenever a switched
    /// particle happened to sit in a heavily weighted row.
    fn update_factored(&mut self, observation: &Observation, switches: Switches) {
        let mut degenerate = false;
        for (i, entry) in observation.entries().iter().enumerate() {
            match entry {
                None if self.unobserved_motion == UnobservedMotion::Hold => {}
                None => {
                    self.move_subgoal(i);
                    self.h_hat[i] = plain_mean(self.particles.current_column(i));
                }
                Some(d) => {
                    self.move_subgoal(i);
                    // A hidden target is no evidence of a change: only observed
                    // subgoals switch, more of them right after their evidence moved.
                    let switch = if self.activity.moving(i) {
                        switches.moving
                    } else {
                        switches.at_rest
                    };
                    let (current, previous, _) = self.particles.columns_and_scratch_mut(i);
                    switch.apply(current, previous, self.rng.random());
                    degenerate |= self.observe_subgoal(i, *d);
                }
            }
        }
        self.degenerate_weights += u64::from(degenerate);
    }

    /// Constant-velocity motion with Gaussian noise for subgoal `i`'s particles.
    fn move_subgoal(&mut self, i: usize) {
        let (current, previous, draws) = self.particles.columns_and_scratch_mut(i);
        self.noise.fill(&mut self.rng, draws);
        self.motion.propagate(current, previous, draws);
    }

    /// Weighs subgoal `i`'s particles by its factor alone, takes the estimate and
    /// resamples that column. Returns whether the weights were degenerate.
    fn observe_subgoal(&mut self, i: usize, d: SubgoalDistances) -> bool {
        let status =
            self.likelihood
                .weigh_subgoal(self.particles.current_column(i), d, &mut self.weights);
        let degenerate = status == WeightStatus::Degenerate;
        self.h_hat[i] = column_mean(self.particles.current_column(i), &self.weights);
        let u: f64 = self.rng.random();
        let resampled = self.resampler.resample(&self.weights, u);
        self.particles.resample_column(i, resampled.indices);
        degenerate
    }

    fn check_len(&self, observation: &Observation) -> Result<(), ObservationError> {
        let n = self.particles.subgoals();
        if observation.len() != n {
            return Err(ObservationError::LengthMismatch {
                expected: n,
                actual: observation.len(),
            });
        }
        Ok(())
    }

    /// Weighs `h0` against the first frame (OpenEpisode's detections) before anything
    /// has moved: with [`MotionModel::Switching`], a share `initial_status_error` of
    /// each observed subgoal's particles is set to the opposite of `h0`, the frame
    /// weighs them, and the estimate and particles become the posterior; then the
    /// frame is applied [`SETTLE_FRAMES`](Self::SETTLE_FRAMES) - 1 more times, as if
    /// the scene had stood still that long, so the estimate starts where streaming
    /// that scene would keep it and the first reward measures only what changed. A
    /// wrong VQA answer is overturned when the frame is clear enough to outweigh the
    /// prior odds `(1 - e) / e`; a frame at a region's edge leaves `h0`. With the
    /// paper's motion nothing changes: Algorithm 1 takes `h0` as given.
    pub fn settle(&mut self, observation: &Observation) -> Result<&[f64], ObservationError> {
        self.check_len(observation)?;
        let Some(switches) = self.switches else {
            return Ok(&self.h_hat);
        };
        let mut degenerate = false;
        for (i, entry) in observation.entries().iter().enumerate() {
            if let Some(d) = entry {
                let (current, previous, _) = self.particles.columns_and_scratch_mut(i);
                switches.settle.apply(current, previous, self.rng.random());
                degenerate |= self.observe_subgoal(i, *d);
            }
        }
        self.degenerate_weights += u64::from(degenerate);
        self.activity.settle(observation);
        for _ in 1..Self::SETTLE_FRAMES {
            self.update(observation)?;
        }
        // The first action follows.
        self.activity.start_action();
        Ok(&self.h_hat)
    }

    /// Tells the motion model that an action starts with the next frame (the tracker
    /// calls it after each decision): status changes become likely. No effect with the
    /// paper's motion.
    pub fn start_action(&mut self) {
        self.activity.start_action();
    }

    /// How many times [`settle`](Self::settle) applies the first frame.
    pub const SETTLE_FRAMES: usize = 8;

    /// The current estimate, one value per subgoal.
    pub fn h_hat(&self) -> &[f64] {
        &self.h_hat
    }

    /// The normalised particle weights of the last update (before resampling). With
    /// the switching model, whose subgoals are weighed one by one, they are the last
    /// observed subgoal's.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The particles after the last resampling.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// Number of subgoals N.
    pub fn subgoals(&self) -> usize {
        self.particles.subgoals()
    }

    /// Updates whose weights were all zero or not finite, so uniform weights were used.
    pub fn degenerate_weights(&self) -> u64 {
        self.degenerate_weights
    }

    /// Switches to a revised plan: new subgoal j takes its particle states and `h_hat`
    /// from old subgoal `i` ([`SubgoalOrigin::Keep`]) or starts fresh. The random
    /// stream and counters carry on. On error nothing changes.
    pub fn remap(&mut self, origins: &[SubgoalOrigin]) -> Result<(), FilterConfigError> {
        check_origins(origins, self.subgoals())?;
        let particles = self
            .particles
            .remap(origins)
            .ok_or_else(|| origins_error(origins, self.subgoals()))?;
        self.h_hat = remap_values(origins, &self.h_hat)?;
        self.activity = self.activity.remap(origins);
        self.particles = particles;
        Ok(())
    }
}

/// Checks that a revised plan has subgoals and keeps only existing ones.
pub(crate) fn check_origins(
    origins: &[SubgoalOrigin],
    n_old: usize,
) -> Result<(), FilterConfigError> {
    if origins.is_empty() {
        return Err(FilterConfigError::new(
            ConfigField::Subgoals,
            "at least one subgoal",
            "0",
        ));
    }
    if origins
        .iter()
        .any(|o| matches!(o, SubgoalOrigin::Keep(i) if *i >= n_old))
    {
        return Err(origins_error(origins, n_old));
    }
    Ok(())
}

fn origins_error(origins: &[SubgoalOrigin], n_old: usize) -> FilterConfigError {
    let bad = origins.iter().find_map(|o| match o {
        SubgoalOrigin::Keep(i) if *i >= n_old => Some(*i),
        _ => None,
    });
    FilterConfigError::new(
        ConfigField::Subgoals,
        "kept subgoals to refer to existing subgoals",
        format!("index {} of {n_old} subgoals", bad.unwrap_or(n_old)),
    )
}

/// One value per new subgoal, carried from `old` per origin.
pub(crate) fn remap_values(
    origins: &[SubgoalOrigin],
    old: &[f64],
) -> Result<Vec<f64>, FilterConfigError> {
    origins
        .iter()
        .map(|o| {
            o.carry(old)
                .ok_or_else(|| origins_error(origins, old.len()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(particles: usize, seed: u64) -> FilterConfig {
        FilterConfig {
            particles,
            seed,
            ..FilterConfig::paper()
        }
    }

    #[test]
    fn rejects_invalid_settings_and_empty_plans() {
        let bad = FilterConfig {
            alpha: 2.0,
            ..FilterConfig::default()
        };
        assert_eq!(
            SubgoalFilter::new(&bad, &[false]).unwrap_err().field,
            ConfigField::Alpha
        );
        let err = SubgoalFilter::new(&FilterConfig::default(), &[]).unwrap_err();
        assert_eq!(err.field, ConfigField::Subgoals);
    }

    #[test]
    fn h_hat_is_h0_before_the_first_frame() {
        let filter = SubgoalFilter::new(&config(10, 1), &[true, false]).unwrap();
        assert_eq!(filter.h_hat(), &[1.0, 0.0]);
        assert_eq!(filter.degenerate_weights(), 0);
    }

    #[test]
    fn wrong_observation_size_changes_nothing() {
        let mut filter = SubgoalFilter::new(&config(10, 1), &[true, false]).unwrap();
        let before = filter.particles().clone();
        let err = filter.update(&Observation::new(3)).unwrap_err();
        assert_eq!(
            err,
            ObservationError::LengthMismatch {
                expected: 2,
                actual: 3
            }
        );
        assert_eq!(filter.particles(), &before);
    }

    #[test]
    fn held_subgoals_do_not_move_when_nothing_is_observed() {
        let mut filter = SubgoalFilter::new(&config(50, 3), &[true, false]).unwrap();
        let before = filter.particles().clone();
        let obs = Observation::new(2);
        for _ in 0..5 {
            filter.update(&obs).unwrap();
        }
        // Uniform weights make systematic resampling the identity; the mean of fifty
        // 1.0 weighted 0.02 each is 1 up to rounding.
        assert_eq!(filter.particles(), &before);
        assert!(
            (filter.h_hat()[0] - 1.0).abs() < 1e-12,
            "{:?}",
            filter.h_hat()
        );
        assert_eq!(filter.h_hat()[1], 0.0);
    }

    #[test]
    fn propagated_subgoals_move_when_unobserved() {
        let cfg = FilterConfig {
            unobserved_motion: UnobservedMotion::Propagate,
            ..config(50, 3)
        };
        let mut filter = SubgoalFilter::new(&cfg, &[true]).unwrap();
        filter.update(&Observation::new(1)).unwrap();
        assert!(filter.h_hat()[0] < 1.0);
    }

    #[test]
    fn degenerate_frames_are_counted() {
        // Distances at f64::MAX overflow the product to infinity for every particle.
        let cfg = config(4, 9);
        let mut filter = SubgoalFilter::new(&cfg, &[false; 2]).unwrap();
        let mut obs = Observation::new(2);
        obs.set(0, f64::MAX, f64::MAX).unwrap();
        obs.set(1, f64::MAX, f64::MAX).unwrap();
        filter.update(&obs).unwrap();
        assert_eq!(filter.degenerate_weights(), 1);
        assert!(filter.weights().iter().all(|&w| w == 0.25));
        obs.set(0, 0.5, 0.1).unwrap();
        obs.set(1, 0.5, 0.1).unwrap();
        filter.update(&obs).unwrap();
        assert_eq!(filter.degenerate_weights(), 1);
    }

    #[test]
    fn remap_keeps_and_starts_fresh() {
        let mut filter = SubgoalFilter::new(&config(20, 5), &[true, false]).unwrap();
        let mut obs = Observation::new(2);
        obs.set(0, 0.7, 0.0).unwrap();
        obs.set(1, 0.0, 0.7).unwrap();
        filter.update(&obs).unwrap();
        let kept = filter.particles().current_column(0).to_vec();
        let h_kept = filter.h_hat()[0];
        filter
            .remap(&[
                SubgoalOrigin::Fresh(false),
                SubgoalOrigin::Keep(0),
                SubgoalOrigin::Fresh(true),
            ])
            .unwrap();
        assert_eq!(filter.subgoals(), 3);
        assert_eq!(filter.h_hat(), &[0.0, h_kept, 1.0]);
        assert_eq!(filter.particles().current_column(1), kept.as_slice());
        assert!(
            filter
                .particles()
                .current_column(2)
                .iter()
                .all(|&h| h == 1.0)
        );
        filter.update(&Observation::new(3)).unwrap();

        let err = filter.remap(&[SubgoalOrigin::Keep(3)]).unwrap_err();
        assert_eq!(err.field, ConfigField::Subgoals);
        assert_eq!(filter.subgoals(), 3);
        assert_eq!(filter.remap(&[]).unwrap_err().field, ConfigField::Subgoals);
    }
}
