//! The observation likelihood: the paper's product weight, Eq. (weight), and the
//! calibrated factor this crate offers beside it ([`crate::LikelihoodModel`]).

use crate::config::{FilterConfig, LikelihoodModel};
use crate::estimate::column_sum;
use crate::observation::{Observation, SubgoalDistances};
use crate::particles::Particles;
use crate::resampling::WeightStatus;

/// The weight of a particle: a product over the observed subgoals of a factor that is
/// linear in the particle's value, `offset + slope * h`. Only the factor differs
/// between the models, so the per-particle loop is shared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Likelihood {
    Paper(ProductLikelihood),
    Calibrated(CalibratedLikelihood),
}

impl Likelihood {
    pub fn from_config(config: &FilterConfig) -> Self {
        match config.likelihood {
            LikelihoodModel::Paper => Self::Paper(ProductLikelihood::new(config.epsilon)),
            LikelihoodModel::Calibrated => Self::Calibrated(CalibratedLikelihood::new(
                config.evidence_scale,
                config.outlier_rate,
            )),
        }
    }

    #[inline]
    fn line(&self, d: SubgoalDistances) -> (f64, f64) {
        match self {
            Self::Paper(paper) => paper.line(d),
            Self::Calibrated(calibrated) => calibrated.line(d),
        }
    }

    /// One subgoal's factor for a particle whose value is `h`.
    pub fn factor(&self, h: f64, d: SubgoalDistances) -> f64 {
        let (offset, slope) = self.line(d);
        offset + slope * h
    }

    /// Writes the unnormalised weight of every particle into `weights` (length K).
    /// `observation` must have one entry per subgoal of `particles`; a subgoal whose
    /// target was not detected contributes no factor.
    pub fn weigh(&self, particles: &Particles, observation: &Observation, weights: &mut [f64]) {
        debug_assert_eq!(weights.len(), particles.len());
        debug_assert_eq!(observation.len(), particles.subgoals());
        weights.fill(1.0);
        for (i, entry) in observation.entries().iter().enumerate() {
            let Some(d) = entry else { continue };
            let (offset, slope) = self.line(*d);
            for (w, &h) in weights.iter_mut().zip(particles.current_column(i)) {
                *w *= offset + slope * f64::from(h);
            }
        }
    }

    /// Writes one subgoal's factor for every particle into `weights`, normalised: the
    /// weights of a filter whose subgoals are independent. The factor is linear in
    /// `h`, so its total is `K offset + slope sum(h)` and the weights are normalised
    /// as they are written. When the total is not positive and finite (distances so
    /// large that it overflows), uniform weights are written instead.
    pub fn weigh_subgoal(
        &self,
        column: &[f32],
        d: SubgoalDistances,
        weights: &mut [f64],
    ) -> WeightStatus {
        debug_assert_eq!(weights.len(), column.len());
        let (offset, slope) = self.line(d);
        let total = column.len() as f64 * offset + slope * column_sum(column);
        if !(total.is_finite() && total > 0.0) {
            weights.fill(1.0 / column.len() as f64);
            return WeightStatus::Degenerate;
        }
        let (offset, slope) = (offset / total, slope / total);
        for (w, &h) in weights.iter_mut().zip(column) {
            *w = offset + slope * f64::from(h);
        }
        WeightStatus::Normalized
    }
}

/// `h p + (1 - h)(1 - p)` with `p = clamp(logistic((d0 - d1) / scale), rho, 1 - rho)`:
/// the chance that the frame shows the subgoal satisfied, from how far inside one
/// region and outside the other the target is.
///
/// `d1 < d0` (what per-frame geometry calls satisfied) is `p > 1/2`, so the two agree
/// on the side; they differ in how much one frame counts. At a region's edge, where
/// box jitter decides the side, `p` is near 1/2 and the filter keeps its state; deep
/// inside, `p` reaches `1 - rho`, and one frame moves the odds by at most
/// `(1 - rho) / rho`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibratedLikelihood {
    inv_scale: f64,
    floor: f64,
}

impl CalibratedLikelihood {
    pub fn new(scale: f64, outlier_rate: f64) -> Self {
        Self {
            inv_scale: scale.recip(),
            floor: outlier_rate,
        }
    }

    /// The chance `p` that a frame with these distances shows the subgoal satisfied.
    pub fn satisfied_probability(&self, d: SubgoalDistances) -> f64 {
        let margin = (d.d0 - d.d1) * self.inv_scale;
        let p = 1.0 / (1.0 + (-margin).exp());
        p.clamp(self.floor, 1.0 - self.floor)
    }

    #[inline]
    fn line(&self, d: SubgoalDistances) -> (f64, f64) {
        let p = self.satisfied_probability(d);
        (1.0 - p, 2.0 * p - 1.0)
    }
}

/// `w_k = prod_i (h_i^k d0_i + (1 - h_i^k) d1_i + epsilon)` over the subgoals observed
/// in the frame; a subgoal whose target was not detected contributes no factor.
///
/// `epsilon` is this crate's addition to Eq. (weight): without it a target sitting
/// exactly on an affordance (`d1 = 0`) gives every particle with `h = 0` a weight of
/// exactly zero, whatever the other subgoals say, and a frame where every particle
/// hits such a zero leaves nothing to resample from. With it each factor is at least
/// `epsilon`, so the weight ratio one subgoal can impose is bounded by
/// `(max(d0, d1) + epsilon) / epsilon`.
///
/// Factors are multiplied in `f64`. With distances up to about 1 (the image diagonal)
/// and the default `epsilon = 1e-3`, a product can only underflow past ~100 observed
/// subgoals; if it does, every weight is zero and resampling falls back to uniform
/// weights (counted as degenerate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProductLikelihood {
    epsilon: f64,
}

impl ProductLikelihood {
    pub fn new(epsilon: f64) -> Self {
        Self { epsilon }
    }

    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// One subgoal's factor for a particle whose value is `h`.
    #[inline]
    pub fn factor(&self, h: f64, d: SubgoalDistances) -> f64 {
        let (offset, slope) = self.line(d);
        offset + slope * h
    }

    /// The factor as `offset + slope * h`: `h d0 + (1 - h) d1 + eps` rearranged, so the
    /// per-particle work is one multiply-add.
    #[inline]
    pub(crate) fn line(&self, d: SubgoalDistances) -> (f64, f64) {
        (d.d1 + self.epsilon, d.d0 - d.d1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn factor_is_the_papers_term_plus_epsilon() {
        let lik = ProductLikelihood::new(1e-3);
        let d = SubgoalDistances { d0: 0.8, d1: 0.2 };
        // 0.25 * 0.8 + 0.75 * 0.2 + 0.001
        assert!(close(lik.factor(0.25, d), 0.351));
        // Satisfied particle is weighed by d0, unsatisfied one by d1.
        assert!(close(lik.factor(1.0, d), 0.801));
        assert!(close(lik.factor(0.0, d), 0.201));
    }

    #[test]
    fn weight_multiplies_observed_factors_and_skips_unobserved() {
        let lik = Likelihood::Paper(ProductLikelihood::new(1e-3));
        let mut particles = Particles::new(2, &[0.25, 1.0, 0.5]);
        // Second particle: h = (0, 0, 0.5).
        particles.columns_mut(0).0[1] = 0.0;
        particles.columns_mut(1).0[1] = 0.0;
        let mut obs = Observation::new(3);
        obs.set(0, 0.8, 0.2).unwrap();
        obs.set(1, 0.5, 0.1).unwrap();
        // Subgoal 2 unobserved: no factor, whatever its value.
        let mut w = [0.0; 2];
        lik.weigh(&particles, &obs, &mut w);
        // (0.25*0.8 + 0.75*0.2 + 0.001) * (1*0.5 + 0.001) = 0.351 * 0.501
        assert!(close(w[0], 0.175851), "{w:?}");
        // (0.2 + 0.001) * (0.1 + 0.001)
        assert!(close(w[1], 0.201 * 0.101), "{w:?}");
    }

    #[test]
    fn zero_distance_does_not_erase_a_particle() {
        let lik = Likelihood::Paper(ProductLikelihood::new(1e-3));
        let particles = Particles::new(1, &[0.0]);
        let mut obs = Observation::new(1);
        obs.set(0, 0.9, 0.0).unwrap();
        let mut w = [0.0];
        lik.weigh(&particles, &obs, &mut w);
        assert!(close(w[0], 1e-3));
    }

    #[test]
    fn nothing_observed_weighs_every_particle_one() {
        let lik = Likelihood::Calibrated(CalibratedLikelihood::new(0.01, 0.05));
        let particles = Particles::new(3, &[0.3, 0.9]);
        let mut w = [0.0; 3];
        lik.weigh(&particles, &Observation::new(2), &mut w);
        assert_eq!(w, [1.0; 3]);
    }

    #[test]
    fn calibrated_evidence_is_even_at_the_edge_and_bounded_deep_inside() {
        let lik = CalibratedLikelihood::new(0.01, 0.05);
        let at_edge = SubgoalDistances { d0: 0.001, d1: 0.0 };
        let p = lik.satisfied_probability(at_edge);
        assert!((p - 0.525).abs() < 1e-3, "{p}");
        let one_scale = SubgoalDistances { d0: 0.01, d1: 0.0 };
        assert!(close(
            lik.satisfied_probability(one_scale),
            1.0 / (1.0 + (-1.0_f64).exp())
        ));
        let deep = SubgoalDistances { d0: 0.3, d1: 0.0 };
        assert_eq!(lik.satisfied_probability(deep), 0.95);
        let far_out = SubgoalDistances { d0: 0.0, d1: 0.3 };
        assert!(close(lik.satisfied_probability(far_out), 0.05));
        // The factor: h p + (1 - h)(1 - p); the ratio between the ends is p / (1 - p).
        let wrapped = Likelihood::Calibrated(lik);
        assert!(close(wrapped.factor(1.0, deep), 0.95));
        assert!(close(wrapped.factor(0.0, deep), 0.05));
        assert!(close(wrapped.factor(0.5, deep), 0.5));
    }

    #[test]
    fn calibrated_and_geometry_agree_on_the_side() {
        let lik = CalibratedLikelihood::new(0.02, 0.1);
        for (d0, d1) in [(0.2, 0.1), (0.0, 0.05), (0.3, 0.0), (0.01, 0.011)] {
            let p = lik.satisfied_probability(SubgoalDistances { d0, d1 });
            assert_eq!(p > 0.5, d1 < d0, "d0 {d0} d1 {d1} p {p}");
        }
    }
}
