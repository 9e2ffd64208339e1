//! The motion module: constant velocity with Gaussian noise, clipped to `[0, 1]`
//! (paper Section 3.2, "Motion Module"), and the regime switch this crate adds to it
//! ([`RegimeSwitch`], used by [`crate::MotionModel::Switching`]).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// `h_t = clip(h_{t-1} + alpha (h_{t-1} - h_{t-2}) + n, 0, 1)` with `n ~ N(0, beta^2)`
/// drawn per particle and subgoal, i.e. covariance `beta^2 I`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantVelocityMotion {
    alpha: f32,
}

impl ConstantVelocityMotion {
    pub fn new(alpha: f64) -> Self {
        Self {
            alpha: alpha as f32,
        }
    }

    /// Moves one subgoal's value in every particle one frame on. `current` holds
    /// `h_{t-1}` and becomes `h_t`; `previous` holds `h_{t-2}` and becomes `h_{t-1}`;
    /// `noise[k]` is particle k's draw. Taking the draws as a slice keeps the random
    /// generator out of this loop, so it vectorises.
    #[inline]
    pub fn propagate(&self, current: &mut [f32], previous: &mut [f32], noise: &[f32]) {
        debug_assert!(current.len() == previous.len() && current.len() == noise.len());
        for ((h, h_prev), n) in current.iter_mut().zip(previous.iter_mut()).zip(noise) {
            let last = *h;
            let moved = last + self.alpha * (last - *h_prev) + n;
            *h = moved.clamp(0.0, 1.0);
            *h_prev = last;
        }
    }
}

/// Zero-mean Gaussian motion noise with standard deviation beta.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianNoise {
    beta: f64,
}

impl GaussianNoise {
    pub fn new(beta: f64) -> Self {
        Self { beta }
    }

    #[inline]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f32 {
        let z: f64 = StandardNormal.sample(rng);
        (self.beta * z) as f32
    }

    /// Fills `out` with independent draws, in order.
    #[inline]
    pub fn fill<R: Rng + Clone>(&self, rng: &mut R, out: &mut [f32]) {
        // Drawing from a local copy lets the generator's state live in registers; through
        // the reference it is stored back after every draw, as `out` might alias it.
        let mut local = rng.clone();
        for n in out {
            *n = self.sample(&mut local);
        }
        *rng = local;
    }
}

/// Moves a fixed number of particles of one subgoal to the other end of `[0, 1]`
/// (`h -> 1 - h`, at rest), as the hypothesis that the subgoal's status has just
/// changed.
///
/// The subgoal's status is discrete, but constant-velocity motion only diffuses: from
/// `h = 0` a particle needs several frames of noise to reach the satisfied end, so the
/// evidence of a real change has nothing to pick until then. Keeping a share of the
/// particles at the other end every frame lets the likelihood choose between "as
/// before" and "changed" at once. Which particles jump is stratified (every
/// `K / count`-th from a random offset) rather than drawn one by one: after
/// resampling the particle order follows the cumulative weights, so a stride takes
/// the same share of every cluster, and the share does not fluctuate with K = 100.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegimeSwitch {
    count: usize,
}

impl RegimeSwitch {
    /// `round(rate * k)` particles of `k` jump, at least one when `rate > 0`.
    pub fn new(rate: f64, k: usize) -> Self {
        let count = if rate > 0.0 {
            ((rate * k as f64).round() as usize).clamp(1, k)
        } else {
            0
        };
        Self { count }
    }

    /// How many particles jump per subgoal and frame.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Jumps `count` of the particles in `current` (and `previous`, so they start at
    /// rest), every `K / count`-th from offset `u * K / count`, `u` in `[0, 1)`.
    #[inline]
    pub fn apply(&self, current: &mut [f32], previous: &mut [f32], u: f64) {
        debug_assert_eq!(current.len(), previous.len());
        let k = current.len();
        if self.count == 0 || k == 0 {
            return;
        }
        let stride = k as f64 / self.count as f64;
        for j in 0..self.count {
            let index = (((j as f64 + u) * stride) as usize).min(k - 1);
            let flipped = 1.0 - current[index];
            current[index] = flipped;
            previous[index] = flipped;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    #[test]
    fn mean_without_noise_is_constant_velocity_and_clipped() {
        let motion = ConstantVelocityMotion::new(0.7);
        let mut current = [0.5, 0.9, 0.1, 0.3];
        let mut previous = [0.4, 0.5, 0.3, 0.3];
        motion.propagate(&mut current, &mut previous, &[0.0; 4]);
        // 0.5 + 0.7 * 0.1 = 0.57; 0.9 + 0.7 * 0.4 = 1.18 -> 1; 0.1 - 0.14 -> 0; at rest.
        let expected = [0.57, 1.0, 0.0, 0.3];
        for (h, e) in current.iter().zip(expected) {
            assert!((h - e).abs() < 1e-6, "{current:?}");
        }
        assert_eq!(previous, [0.5, 0.9, 0.1, 0.3]);
        // The next step uses the clipped velocity: 1.0 + 0.7 * (1.0 - 0.9) -> 1.
        motion.propagate(&mut current, &mut previous, &[0.0; 4]);
        assert_eq!(current[1], 1.0);
        assert!((current[0] - (0.57 + 0.7 * 0.07)).abs() < 1e-6);
    }

    #[test]
    fn noise_is_added_per_particle() {
        let motion = ConstantVelocityMotion::new(0.0);
        let mut current = [0.5, 0.5, 0.5];
        let mut previous = [0.5, 0.5, 0.5];
        motion.propagate(&mut current, &mut previous, &[0.01, -0.02, 0.03]);
        for (h, e) in current.iter().zip([0.51, 0.48, 0.53]) {
            assert!((h - e).abs() < 1e-6, "{current:?}");
        }
    }

    #[test]
    fn alpha_zero_is_a_random_walk() {
        let motion = ConstantVelocityMotion::new(0.0);
        let mut current = [0.5];
        let mut previous = [0.1];
        motion.propagate(&mut current, &mut previous, &[0.0]);
        assert_eq!(current, [0.5]);
    }

    #[test]
    fn regime_switch_moves_a_stratified_share_to_the_other_end_at_rest() {
        let switch = RegimeSwitch::new(0.05, 100);
        assert_eq!(switch.count(), 5);
        let mut current = [0.0_f32; 100];
        let mut previous = [0.0_f32; 100];
        current[..50].fill(1.0);
        previous[..50].fill(0.9);
        switch.apply(&mut current, &mut previous, 0.5);
        // Every 20th particle from index 10: 10 and 30 were at 1, 50, 70, 90 at 0.
        let jumped: Vec<usize> = (0..100)
            .filter(|&k| current[k] != if k < 50 { 1.0 } else { 0.0 })
            .collect();
        assert_eq!(jumped, vec![10, 30, 50, 70, 90]);
        assert_eq!((current[10], current[50]), (0.0, 1.0));
        assert_eq!(
            previous[10], current[10],
            "a jumped particle starts at rest"
        );
        assert_eq!(previous[0], 0.9, "the others keep their velocity");
    }

    #[test]
    fn regime_switch_counts_at_least_one_and_none_at_rate_zero() {
        assert_eq!(RegimeSwitch::new(0.05, 4).count(), 1);
        assert_eq!(RegimeSwitch::new(0.5, 1).count(), 1);
        let off = RegimeSwitch::new(0.0, 100);
        assert_eq!(off.count(), 0);
        let mut current = [0.25_f32; 8];
        let mut previous = [0.25_f32; 8];
        off.apply(&mut current, &mut previous, 0.9);
        assert_eq!(current, [0.25; 8]);
        // u close to 1 stays inside the slice.
        RegimeSwitch::new(0.5, 8).apply(&mut current, &mut previous, 0.999_999);
        assert_eq!(current.iter().filter(|&&h| h == 0.75).count(), 4);
    }

    #[test]
    fn gaussian_noise_has_the_configured_spread() {
        let noise = GaussianNoise::new(0.04);
        let mut rng = Pcg64Mcg::seed_from_u64(7);
        let n = 20_000;
        let mut draws = vec![0.0_f32; n];
        noise.fill(&mut rng, &mut draws);
        let mean = draws.iter().map(|&x| f64::from(x)).sum::<f64>() / n as f64;
        let var = draws
            .iter()
            .map(|&x| (f64::from(x) - mean).powi(2))
            .sum::<f64>()
            / n as f64;
        // Standard error of the mean is 0.04 / sqrt(20000) ~ 3e-4.
        assert!(mean.abs() < 1.5e-3, "mean {mean}");
        assert!((var.sqrt() - 0.04).abs() < 1e-3, "std {}", var.sqrt());
    }
}
