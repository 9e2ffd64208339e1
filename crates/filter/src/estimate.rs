//! The state estimate `h_hat = sum_k w_k h^k` (Algorithm 1, line 9), taken with the
//! normalised weights after motion and before resampling.

use crate::particles::Particles;

/// Writes the weighted mean of every subgoal's particle values into `h_hat`.
/// `weights` are normalised, one per particle; `h_hat` has one entry per subgoal.
pub fn weighted_mean(particles: &Particles, weights: &[f64], h_hat: &mut [f64]) {
    debug_assert_eq!(weights.len(), particles.len());
    debug_assert_eq!(h_hat.len(), particles.subgoals());
    for (i, out) in h_hat.iter_mut().enumerate() {
        *out = column_mean(particles.current_column(i), weights);
    }
}

/// The weighted mean of one subgoal's particle values, clamped to `[0, 1]`.
pub fn column_mean(column: &[f32], weights: &[f64]) -> f64 {
    debug_assert_eq!(weights.len(), column.len());
    // Four running sums break the add-latency chain; the order is fixed, so the
    // result is still the same bits on every run.
    let mut lanes = [0.0_f64; 4];
    let mut w_chunks = weights.chunks_exact(4);
    let mut h_chunks = column.chunks_exact(4);
    for (w, h) in (&mut w_chunks).zip(&mut h_chunks) {
        for lane in 0..4 {
            lanes[lane] += w[lane] * f64::from(h[lane]);
        }
    }
    let mut sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    for (w, h) in w_chunks.remainder().iter().zip(h_chunks.remainder()) {
        sum += w * f64::from(*h);
    }
    // Rounding may step a hair outside [0, 1] when every particle sits at an end.
    sum.clamp(0.0, 1.0)
}

/// The unweighted mean of one subgoal's particle values: the estimate of a subgoal
/// that moved without evidence, whose weights are all equal.
pub fn plain_mean(column: &[f32]) -> f64 {
    (column_sum(column) / column.len() as f64).clamp(0.0, 1.0)
}

/// The sum of one subgoal's particle values in `f64`, in four running sums of a fixed
/// order: the same bits on every run, without one long chain of dependent additions.
pub(crate) fn column_sum(column: &[f32]) -> f64 {
    let mut lanes = [0.0_f64; 4];
    let mut chunks = column.chunks_exact(4);
    for chunk in &mut chunks {
        for (lane, &h) in lanes.iter_mut().zip(chunk) {
            *lane += f64::from(h);
        }
    }
    let rest: f64 = chunks.remainder().iter().map(|&h| f64::from(h)).sum();
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]) + rest
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn is_the_weighted_mean_per_subgoal() {
        let mut particles = Particles::new(5, &[0.0, 0.5]);
        for (k, value) in [0.0, 1.0, 0.5, 0.25, 1.0].into_iter().enumerate() {
            particles.columns_mut(0).0[k] = value;
        }
        let weights = [0.1, 0.2, 0.3, 0.2, 0.2];
        let mut h_hat = [f64::NAN; 2];
        weighted_mean(&particles, &weights, &mut h_hat);
        // 0.2 * 1 + 0.3 * 0.5 + 0.2 * 0.25 + 0.2 * 1 = 0.6
        assert!((h_hat[0] - 0.6).abs() < 1e-12, "{h_hat:?}");
        assert!((h_hat[1] - 0.5).abs() < 1e-12, "{h_hat:?}");
    }
}
