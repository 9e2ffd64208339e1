//! Properties that hold for any settings, particle counts and observations.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;
use t2reward_filter::{
    EpisodeTracker, FilterConfig, Observation, RewardMode, SubgoalFilter, SystematicResampler,
    UnobservedMotion,
};

/// One subgoal's entry of a frame: distances up to twice the image diagonal, or hidden.
fn entry() -> impl Strategy<Value = Option<(f64, f64)>> {
    prop_oneof![
        1 => Just(None),
        1 => Just(Some((0.0, 0.0))),
        6 => (0.0..2.0_f64, 0.0..2.0_f64).prop_map(Some),
    ]
}

/// One frame: an entry per subgoal.
type Frame = Vec<Option<(f64, f64)>>;

/// An episode: N subgoals, h0, and up to 12 frames of entries.
fn episode() -> impl Strategy<Value = (Vec<bool>, Vec<Frame>)> {
    (1_usize..6).prop_flat_map(|n| {
        (
            prop::collection::vec(any::<bool>(), n),
            prop::collection::vec(prop::collection::vec(entry(), n), 1..12),
        )
    })
}

fn config() -> impl Strategy<Value = FilterConfig> {
    (
        1_usize..150,
        0.0..=1.0_f64,
        1e-4..0.5_f64,
        1e-9..0.1_f64,
        any::<u64>(),
        prop_oneof![
            Just(UnobservedMotion::Hold),
            Just(UnobservedMotion::Propagate)
        ],
        prop_oneof![Just(FilterConfig::paper()), Just(FilterConfig::default())],
        0.0..=0.5_f64,
    )
        .prop_map(
            |(particles, alpha, beta, epsilon, seed, unobserved_motion, base, switch_rate)| {
                FilterConfig {
                    particles,
                    alpha,
                    beta,
                    epsilon,
                    seed,
                    unobserved_motion,
                    switch_rate,
                    ..base
                }
            },
        )
}

fn fill(obs: &mut Observation, entries: &[Option<(f64, f64)>]) {
    obs.clear();
    for (i, entry) in entries.iter().enumerate() {
        if let Some((d0, d1)) = entry {
            obs.set(i, *d0, *d1).unwrap();
        }
    }
}

/// Finite weights of every kind: zeros, tiny, ordinary and huge positive values, and
/// negative ones (which are not weights and must make the step degenerate).
fn weight() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => Just(0.0),
        4 => 0.0..1.0_f64,
        1 => 0.0..f64::MAX,
        1 => Just(f64::MIN_POSITIVE),
        1 => -1.0..0.0_f64,
    ]
}

/// Eqs. (reweight1) and (reweight2) as written: walk the points `(k + u) / K` and the
/// cumulative weights side by side, each interval half-open, the last sum set to 1.
fn textbook_systematic(weights: &[f64], u: f64) -> Vec<usize> {
    let k = weights.len();
    let total: f64 = weights.iter().sum();
    let mut cumulative: Vec<f64> = weights
        .iter()
        .scan(0.0, |running, &w| {
            *running += w;
            Some(*running / total)
        })
        .collect();
    cumulative[k - 1] = 1.0;
    let mut i = 0;
    (0..k)
        .map(|j| {
            let point = (j as f64 + u) / k as f64;
            while i < k - 1 && cumulative[i] <= point {
                i += 1;
            }
            i
        })
        .collect()
}

proptest! {
    #[test]
    fn weights_are_normalised_after_every_update(config in config(), (h0, frames) in episode()) {
        let mut filter = SubgoalFilter::new(&config, &h0).unwrap();
        let mut obs = Observation::new(h0.len());
        for entries in &frames {
            fill(&mut obs, entries);
            filter.update(&obs).unwrap();
            let w = filter.weights();
            prop_assert_eq!(w.len(), config.particles);
            prop_assert!(w.iter().all(|&w| w.is_finite() && w >= 0.0), "{:?}", w);
            let sum: f64 = w.iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-9, "sum {}", sum);
        }
    }

    #[test]
    fn states_and_estimate_stay_in_the_unit_interval(config in config(), (h0, frames) in episode()) {
        let mut filter = SubgoalFilter::new(&config, &h0).unwrap();
        let mut obs = Observation::new(h0.len());
        for entries in &frames {
            fill(&mut obs, entries);
            let h_hat = filter.update(&obs).unwrap();
            prop_assert!(h_hat.iter().all(|h| (0.0..=1.0).contains(h)), "{:?}", h_hat);
            let p = filter.particles();
            prop_assert!(p.current().iter().all(|h| (0.0..=1.0).contains(h)));
            prop_assert!(p.previous().iter().all(|h| (0.0..=1.0).contains(h)));
        }
    }

    #[test]
    fn resampling_returns_k_valid_indices_for_any_finite_weights(
        weights in prop::collection::vec(weight(), 1..300),
        u in 0.0..1.0_f64,
    ) {
        let k = weights.len();
        let mut resampler = SystematicResampler::new(k);
        let out = resampler.resample(&weights, u);
        prop_assert_eq!(out.indices.len(), k);
        prop_assert!(out.indices.iter().all(|&i| i < k));
        prop_assert!(out.indices.windows(2).all(|p| p[0] <= p[1]), "systematic order");
        let total: f64 = weights.iter().sum();
        let proper = weights.iter().all(|&w| w >= 0.0) && total.is_finite() && total > 0.0;
        prop_assert_eq!(out.degenerate, !proper);
        if proper {
            // A particle is picked floor(K w) or ceil(K w) times, never with zero weight.
            let mut counts = vec![0_usize; k];
            out.indices.iter().for_each(|&i| counts[i] += 1);
            for (i, (&count, &w)) in counts.iter().zip(&weights).enumerate() {
                let expected = w / total * k as f64;
                prop_assert!((count as f64 - expected).abs() < 1.0 + 1e-6,
                    "particle {} picked {} times, expected {}", i, count, expected);
                prop_assert!(w > 0.0 || count == 0, "zero-weight particle {} picked", i);
            }
        } else {
            prop_assert_eq!(out.indices.to_vec(), (0..k).collect::<Vec<_>>());
        }
    }

    #[test]
    fn resampling_agrees_with_the_textbook_walk(
        weights in prop::collection::vec(prop_oneof![1 => Just(0.0), 4 => 1e-6..1.0_f64], 2..300),
        u in 0.0..1.0_f64,
    ) {
        prop_assume!(weights.iter().any(|&w| w > 0.0));
        prop_assume!(weights.iter().any(|&w| w != weights[0]));
        let k = weights.len();
        let mut resampler = SystematicResampler::new(k);
        let fast = resampler.resample(&weights, u).indices.to_vec();
        prop_assert_eq!(fast, textbook_systematic(&weights, u));
    }

    #[test]
    fn one_hot_and_all_zero_weights(k in 1_usize..300, hot in any::<prop::sample::Index>(), u in 0.0..1.0_f64) {
        let hot = hot.index(k);
        let mut weights = vec![0.0; k];
        let mut resampler = SystematicResampler::new(k);
        let out = resampler.resample(&weights, u);
        prop_assert!(out.degenerate);
        prop_assert_eq!(out.indices.to_vec(), (0..k).collect::<Vec<_>>());
        weights[hot] = 0.3;
        let out = resampler.resample(&weights, u);
        prop_assert!(!out.degenerate);
        prop_assert!(out.indices.iter().all(|&i| i == hot));
    }

    #[test]
    fn same_seed_h0_and_frames_give_identical_bits(
        config in config(),
        (h0, frames) in episode(),
        flags in prop::collection::vec(any::<bool>(), 12),
        abs in any::<bool>(),
    ) {
        let config = FilterConfig {
            reward_mode: if abs { RewardMode::Abs } else { RewardMode::Signed },
            decision_interval: 2,
            ..config
        };
        let run = || {
            let mut tracker = EpisodeTracker::new(config.clone(), &h0).unwrap();
            let mut obs = Observation::new(h0.len());
            let mut trace = Vec::new();
            for (entries, &flag) in frames.iter().zip(&flags) {
                fill(&mut obs, entries);
                let decision = tracker.step(&obs, flag).unwrap();
                if let Some(d) = decision {
                    trace.push(d.reward.to_bits());
                    trace.extend(d.delta.iter().map(|x| x.to_bits()));
                }
                trace.extend(tracker.h_hat().iter().map(|x| x.to_bits()));
            }
            trace
        };
        prop_assert_eq!(run(), run());
    }
}
