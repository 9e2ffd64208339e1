//! Weight normalisation and systematic resampling, Eqs. (reweight1) and (reweight2).

/// Whether a set of weights could be normalised or fell back to uniform weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightStatus {
    /// The weights were divided by their (finite, positive) sum.
    Normalized,
    /// Every weight was zero, or one was negative or not finite, or the sum overflowed:
    /// the weights were replaced by `1 / K` each.
    Degenerate,
}

/// Normalises `weights` in place to sum to 1, or replaces them by uniform weights when
/// they carry no usable information (see [`WeightStatus::Degenerate`]).
pub fn normalize_weights(weights: &mut [f64]) -> WeightStatus {
    match proper_total(weights) {
        Some(total) => {
            let scale = total.recip();
            weights.iter_mut().for_each(|w| *w *= scale);
            WeightStatus::Normalized
        }
        None => {
            let uniform = 1.0 / weights.len() as f64;
            weights.fill(uniform);
            WeightStatus::Degenerate
        }
    }
}

/// The sum of the weights when every weight is finite and non-negative and the sum is
/// finite and positive.
fn proper_total(weights: &[f64]) -> Option<f64> {
    // Four running sums in a fixed order: the same bits on every run, without one long
    // chain of dependent additions.
    let mut lanes = [0.0_f64; 4];
    let mut proper = true;
    let mut chunks = weights.chunks_exact(4);
    for chunk in &mut chunks {
        for (lane, &w) in lanes.iter_mut().zip(chunk) {
            // `w >= 0.0` is false for NaN, so one test covers negative and NaN.
            proper &= w >= 0.0;
            *lane += w;
        }
    }
    for (lane, &w) in lanes.iter_mut().zip(chunks.remainder()) {
        proper &= w >= 0.0;
        *lane += w;
    }
    let total = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    (proper && total.is_finite() && total > 0.0).then_some(total)
}

/// Systematic resampling as the paper (after Yang et al. 2022) describes it: one
/// `u ~ U[0, 1)` per step, `u^k = (k - 1 + u) / K`, and particle k takes the state of
/// the particle `i` whose cumulative-weight interval holds `u^k`.
///
/// Each interval is taken half-open, `[c_{i-1}, c_i)`, so a zero-weight particle (an
/// empty interval) is never picked. The last cumulative weight counts as exactly 1:
/// rounding can leave the running sum just below 1 while `u^K` lies above it, which
/// sends the classic implementation one index past the end.
///
/// Rather than walking the points and the intervals side by side (a loop whose
/// data-dependent branch mispredicts about once per particle), it counts for each
/// particle how many points lie below its cumulative weight, `n_i = ceil(K c_i - u)`,
/// and then `index(k) = #{i : n_i <= k}`: two branch-free passes. The `n_i` never
/// decrease with i, so that count is one more than the last i with `n_i <= k`: the
/// first pass marks, for each n, the last particle with `n_i = n` (a plain store; a
/// count incremented in memory would chain every particle of a heavy cluster through
/// one address), the second takes the running maximum. The marks are kept in the
/// index buffer and turned into indices in place, so one buffer of K indices is all
/// the state; it is allocated once and reused.
#[derive(Debug, Clone, Default)]
pub struct SystematicResampler {
    // First marks[n] = 1 + the last particle i with n_i = n (0 if none), for n in
    // 0..=K, then the first K of them as a running maximum in place: the indices.
    indices: Vec<usize>,
}

/// The outcome of one resampling step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resampled<'a> {
    /// Particle k takes the state of particle `indices[k]`; one index per weight.
    pub indices: &'a [usize],
    /// The weights could not be normalised and uniform weights were used instead.
    pub degenerate: bool,
}

impl SystematicResampler {
    /// A resampler whose buffers hold `k` particles; larger inputs grow them.
    pub fn new(k: usize) -> Self {
        Self {
            indices: Vec::with_capacity(k + 1),
        }
    }

    /// Draws one index per weight. `weights` need not be normalised; when they cannot
    /// be (see [`WeightStatus::Degenerate`]) uniform weights are used, which keeps every
    /// particle once. `u` is the step's uniform draw in `[0, 1)`.
    pub fn resample(&mut self, weights: &[f64], u: f64) -> Resampled<'_> {
        debug_assert!((0.0..1.0).contains(&u), "u = {u} outside [0, 1)");
        let k = weights.len();
        self.indices.clear();
        if k == 0 {
            return Resampled {
                indices: &self.indices,
                degenerate: false,
            };
        }
        let total = proper_total(weights);
        let Some(total) = total.filter(|_| !all_equal(weights)) else {
            // Equal weights keep every particle once. Computed through the cumulative
            // sum, rounding at the interval ends could instead duplicate one particle
            // and drop its neighbour when u is close to 1.
            self.indices.extend(0..k);
            return Resampled {
                indices: &self.indices,
                degenerate: total.is_none(),
            };
        };
        let scale = total.recip();
        let k_f = k as f64;
        self.indices.resize(k + 1, 0);
        let mut running = 0.0;
        for (i, &w) in weights[..k - 1].iter().enumerate() {
            running += w;
            let c = running * scale;
            // Points below c: j with (j + u) / K < c, clamped to 0..=K; c at (or rounded
            // up to) 1 takes every remaining point.
            let below = if c >= 1.0 {
                k
            } else {
                ceil_at_least_zero(k_f * c - u).min(k)
            };
            self.indices[below] = i + 1;
        }
        // The last cumulative weight is 1 by definition, whatever the rounding: its n_i
        // is K, which moves no index.
        let mut picked = 0;
        for mark in &mut self.indices[..k] {
            // Which marks are set follows the weights: a branch here mispredicts.
            picked = std::hint::select_unpredictable(*mark > picked, *mark, picked);
            *mark = picked;
        }
        Resampled {
            indices: &self.indices[..k],
            degenerate: false,
        }
    }
}

/// `max(ceil(x), 0)` for finite `x` in `(-1, 2^51)`, without the libm call `f64::ceil`
/// becomes on x86-64 targets lacking SSE4.1 and without the range checks of an `as`
/// conversion.
#[inline]
fn ceil_at_least_zero(x: f64) -> usize {
    // Between 2^52 and 2^53 consecutive doubles are one apart, so adding 1.5 * 2^52
    // rounds x to the nearest integer r, and r is then the difference of the bit
    // patterns; r, or r + 1 when r < x, is the ceiling. On (-1, 0) that gives 0.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let shifted = x + SHIFT;
    let nearest = shifted - SHIFT;
    let r = shifted.to_bits().wrapping_sub(SHIFT.to_bits()) as i64;
    (r + i64::from(nearest < x)) as usize
}

fn all_equal(weights: &[f64]) -> bool {
    weights
        .split_first()
        .is_some_and(|(first, rest)| rest.iter().all(|w| w == first))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The largest `f64` below 1.
    const BELOW_ONE: f64 = 1.0 - f64::EPSILON / 2.0;

    fn indices(weights: &[f64], u: f64) -> (Vec<usize>, bool) {
        let mut r = SystematicResampler::new(weights.len());
        let out = r.resample(weights, u);
        (out.indices.to_vec(), out.degenerate)
    }

    #[test]
    fn picks_the_interval_holding_each_point() {
        // Cumulative 0.1, 0.3, 0.6, 1.0; points (k + u) / 4.
        let w = [0.1, 0.2, 0.3, 0.4];
        // u = 0.5: 0.125, 0.375, 0.625, 0.875.
        assert_eq!(indices(&w, 0.5), (vec![1, 2, 3, 3], false));
        // u = 0: 0, 0.25, 0.5, 0.75.
        assert_eq!(indices(&w, 0.0), (vec![0, 1, 2, 3], false));
        // u = 0.9: 0.225, 0.475, 0.725, 0.975.
        assert_eq!(indices(&w, 0.9), (vec![1, 2, 3, 3], false));
    }

    #[test]
    fn unnormalised_weights_give_the_same_indices() {
        assert_eq!(
            indices(&[1.0, 2.0, 3.0, 4.0], 0.5),
            (vec![1, 2, 3, 3], false)
        );
    }

    #[test]
    fn zero_weight_particles_are_never_picked() {
        // A point on an interval boundary belongs to the next, non-empty interval.
        assert_eq!(indices(&[0.0, 1.0], 0.0), (vec![1, 1], false));
        assert_eq!(indices(&[0.5, 0.0, 0.5], 0.0), (vec![0, 0, 2], false));
        // u just below 1 with a zero-weight last particle.
        assert_eq!(indices(&[1.0, 1.0, 0.0], BELOW_ONE), (vec![0, 1, 1], false));
    }

    #[test]
    fn last_cumulative_weight_is_clamped() {
        // These weights sum to 0.9999999999999999 in f64, below the last point
        // (3 + u) / 4 for u close to 1; the last particle must still be found.
        let w = [0.3, 0.3, 0.3, 0.1];
        assert!(w.iter().sum::<f64>() < 1.0);
        assert_eq!(indices(&w, BELOW_ONE), (vec![0, 1, 2, 3], false));
    }

    #[test]
    fn equal_weights_keep_every_particle_once() {
        // Through the cumulative sum, rounding would pick [.., 4, 6, 7, 7, ..] here.
        let (idx, degenerate) = indices(&[0.1; 10], BELOW_ONE);
        assert_eq!(idx, (0..10).collect::<Vec<_>>());
        assert!(!degenerate);
    }

    #[test]
    fn degenerate_weights_fall_back_to_uniform() {
        for w in [
            [0.0; 4],
            [1.0, f64::NAN, 1.0, 1.0],
            [1.0, -1.0, 1.0, 1.0],
            [f64::MAX; 4],
        ] {
            assert_eq!(indices(&w, 0.3), (vec![0, 1, 2, 3], true), "{w:?}");
        }
    }

    #[test]
    fn one_hot_weight_takes_every_particle() {
        assert_eq!(
            indices(&[0.0, 0.0, 5.0, 0.0], 0.7),
            (vec![2, 2, 2, 2], false)
        );
    }

    #[test]
    fn reuses_its_buffers_across_sizes() {
        let mut r = SystematicResampler::new(2);
        assert_eq!(r.resample(&[1.0, 1.0, 1.0], 0.5).indices, &[0, 1, 2]);
        assert_eq!(r.resample(&[1.0], 0.5).indices, &[0]);
        assert!(r.resample(&[], 0.5).indices.is_empty());
    }

    #[test]
    fn ceiling_matches_the_library_ceiling() {
        let mut values = vec![-0.999_999, -0.5, -1e-300, 0.0, 1e-300, 0.5, 1.0, 99.0];
        values.extend([2.5, 99.999_999_999_999_99, 1e6 + 0.25, (1u64 << 40) as f64]);
        values.extend((0..2000).map(|i| f64::from(i) * 0.0503 - 0.99));
        for x in values {
            let expected = x.ceil().max(0.0) as usize;
            assert_eq!(ceil_at_least_zero(x), expected, "x = {x}");
        }
        let just_above = |x: f64| f64::from_bits(x.to_bits() + 1);
        assert_eq!(ceil_at_least_zero(just_above(3.0)), 4);
        assert_eq!(ceil_at_least_zero(3.0), 3);
    }

    #[test]
    fn normalisation_sums_to_one_or_falls_back() {
        let mut w = [1.0, 3.0];
        assert_eq!(normalize_weights(&mut w), WeightStatus::Normalized);
        assert_eq!(w, [0.25, 0.75]);
        let mut w = [0.0, 0.0, 0.0, 0.0];
        assert_eq!(normalize_weights(&mut w), WeightStatus::Degenerate);
        assert_eq!(w, [0.25; 4]);
        let mut w = [1.0, f64::INFINITY];
        assert_eq!(normalize_weights(&mut w), WeightStatus::Degenerate);
        assert_eq!(w, [0.5; 2]);
    }
}
