//! The paper model's behaviour over whole episodes: evidence of a satisfied subgoal
//! raises its h_hat, a hidden target leaves it steady, undoing a subgoal is punished in
//! `signed` mode and paid in the paper's `abs` mode. `decision_step` has the
//! service's default model.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use t2reward_filter::{
    EpisodeTracker, FilterConfig, Observation, RewardMode, SubgoalFilter, UnobservedMotion,
};

/// The target sits in the satisfied region (d1 = 0) far from the unsatisfied one.
const SATISFIED: (f64, f64) = (0.8, 0.0);
/// The target sits in the unsatisfied region, far from the satisfied one.
const UNSATISFIED: (f64, f64) = (0.0, 0.8);
const SEEDS: std::ops::Range<u64> = 0..20;

fn config(seed: u64) -> FilterConfig {
    FilterConfig {
        seed,
        ..FilterConfig::paper()
    }
}

fn observation(entries: &[Option<(f64, f64)>]) -> Observation {
    let mut obs = Observation::new(entries.len());
    for (i, entry) in entries.iter().enumerate() {
        if let Some((d0, d1)) = entry {
            obs.set(i, *d0, *d1).unwrap();
        }
    }
    obs
}

/// h_hat of subgoal `i` after each of `frames` frames of `obs`.
fn trajectory(filter: &mut SubgoalFilter, obs: &Observation, frames: usize, i: usize) -> Vec<f64> {
    (0..frames)
        .map(|_| filter.update(obs).unwrap()[i])
        .collect()
}

#[test]
fn satisfied_evidence_raises_h_hat_from_zero_above_the_threshold_within_30_frames() {
    let threshold = FilterConfig::default().completion_threshold;
    let obs = observation(&[Some(SATISFIED)]);
    let mut crossings = Vec::new();
    for seed in SEEDS {
        let mut filter = SubgoalFilter::new(&config(seed), &[false]).unwrap();
        let h = trajectory(&mut filter, &obs, 30, 0);
        // Starts near h0 = 0: one frame of noise of 0.04 cannot move the mean far.
        assert!(h[0] < 0.1, "seed {seed}: {h:?}");
        let crossing = h.iter().position(|&v| v > threshold);
        assert!(crossing.is_some(), "seed {seed} never crosses: {h:?}");
        let crossing = crossing.unwrap();
        // Once above, it stays above while the evidence lasts.
        assert!(
            h[crossing..].iter().all(|&v| v > threshold),
            "seed {seed}: {h:?}"
        );
        crossings.push(crossing + 1);
    }
    println!("frames to cross {threshold}: {crossings:?}");
}

#[test]
fn evidence_moves_only_the_subgoal_it_is_about() {
    let obs = observation(&[Some(UNSATISFIED), Some(SATISFIED), Some(UNSATISFIED), None]);
    for seed in SEEDS {
        let mut filter = SubgoalFilter::new(&config(seed), &[false, false, true, false]).unwrap();
        for _ in 0..30 {
            filter.update(&obs).unwrap();
        }
        let h = filter.h_hat();
        // Motion noise clipped at 0 keeps an unsatisfied subgoal's cloud a little above
        // it (and a satisfied one's a little below 1).
        assert!(h[0] < 0.2, "seed {seed}: {h:?}");
        assert!(h[1] > 0.8, "seed {seed}: {h:?}");
        // Subgoal 2 started satisfied and is seen unsatisfied: it falls.
        assert!(h[2] < 0.2, "seed {seed}: {h:?}");
        // Subgoal 3 is never seen and keeps h0 = 0 up to resampling of the others.
        assert!(h[3] < 0.05, "seed {seed}: {h:?}");
    }
}

/// Thirty frames that establish subgoal 0 as satisfied (subgoal 1 unsatisfied), then
/// twenty with subgoal 0's target hidden. Returns h_hat of subgoal 0 before the hidden
/// frames and after each of them.
fn hidden_target(motion: UnobservedMotion, seed: u64) -> (f64, Vec<f64>) {
    let config = FilterConfig {
        unobserved_motion: motion,
        ..config(seed)
    };
    let mut filter = SubgoalFilter::new(&config, &[false, false]).unwrap();
    let seen = observation(&[Some(SATISFIED), Some(UNSATISFIED)]);
    let hidden = observation(&[None, Some(UNSATISFIED)]);
    let before = *trajectory(&mut filter, &seen, 30, 0).last().unwrap();
    (before, trajectory(&mut filter, &hidden, 20, 0))
}

#[test]
fn hidden_target_holds_h_hat_steady() {
    let mut worst: f64 = 0.0;
    let mut net = Vec::new();
    for seed in SEEDS {
        let (before, hidden) = hidden_target(UnobservedMotion::Hold, seed);
        let drift = hidden
            .iter()
            .map(|h| (h - before).abs())
            .fold(0.0, f64::max);
        worst = worst.max(drift);
        net.push(hidden.last().unwrap() - before);
        // What still moves it is resampling driven by subgoal 1, which picks particles
        // without regard to subgoal 0: a random walk of a few hundredths.
        assert!(drift < 0.08, "seed {seed}: from {before} to {hidden:?}");
    }
    // No direction: over the seeds the net change averages out.
    let mean = net.iter().sum::<f64>() / net.len() as f64;
    println!("Hold: largest excursion {worst}, mean net change {mean}, {net:?}");
    assert!(mean.abs() < 0.02, "{net:?}");
}

#[test]
fn hidden_targets_hold_exactly_when_nothing_is_observed() {
    for seed in SEEDS {
        let mut filter = SubgoalFilter::new(&config(seed), &[false]).unwrap();
        let seen = observation(&[Some(SATISFIED)]);
        trajectory(&mut filter, &seen, 30, 0);
        let particles = filter.particles().clone();
        let hidden = observation(&[None]);
        let h = trajectory(&mut filter, &hidden, 20, 0);
        // No weights, no motion: every particle stays, h_hat is their plain mean.
        assert_eq!(filter.particles(), &particles);
        assert!(h.iter().all(|&v| v == h[0]), "seed {seed}: {h:?}");
    }
}

#[test]
fn propagating_hidden_targets_drift_towards_the_middle() {
    // Algorithm 1 read literally (motion for every particle, every frame): the cloud of
    // a hidden subgoal diffuses and is clipped at 1, so its mean sinks. This is why
    // Hold is the default.
    let mut drifts = Vec::new();
    for seed in SEEDS {
        let (before, hidden) = hidden_target(UnobservedMotion::Propagate, seed);
        drifts.push(before - hidden.last().unwrap());
    }
    let mean = drifts.iter().sum::<f64>() / drifts.len() as f64;
    println!("drift over 20 hidden frames with Propagate: mean {mean}, {drifts:?}");
    assert!(mean > 0.15, "{drifts:?}");
    assert!(drifts.iter().all(|&d| d > 0.05), "{drifts:?}");
}

/// Thirty frames satisfied then thirty undone, decisions flagged at frames 30 and 60.
/// Returns the two rewards, the total and h_hat after each decision.
fn do_then_undo(mode: RewardMode, seed: u64) -> ([f64; 2], f64, [f64; 2]) {
    let config = FilterConfig {
        reward_mode: mode,
        decision_interval: 1000,
        ..config(seed)
    };
    let mut tracker = EpisodeTracker::new(config, &[false]).unwrap();
    let done = observation(&[Some(SATISFIED)]);
    let undone = observation(&[Some(UNSATISFIED)]);
    let mut rewards = [0.0; 2];
    let mut h = [0.0; 2];
    for frame in 1..=60 {
        let obs = if frame <= 30 { &done } else { &undone };
        let decision = tracker.step(obs, frame % 30 == 0).unwrap();
        assert_eq!(decision.is_some(), frame % 30 == 0, "frame {frame}");
        if let Some(d) = decision {
            let n = d.number as usize - 1;
            rewards[n] = d.reward;
            h[n] = d.h_hat[0];
            assert_eq!(d.done, d.h_hat[0] > 0.5);
        }
    }
    (rewards, tracker.counters().total_reward, h)
}

#[test]
fn completed_then_undone_is_negative_in_signed_and_positive_in_abs() {
    for seed in SEEDS {
        let (signed, signed_total, h_signed) = do_then_undo(RewardMode::Signed, seed);
        let (abs, abs_total, h_abs) = do_then_undo(RewardMode::Abs, seed);
        // The reward mode does not touch the filter.
        assert_eq!(h_signed.map(f64::to_bits), h_abs.map(f64::to_bits));
        assert!(
            h_signed[0] > 0.5 && h_signed[1] < 0.5,
            "seed {seed}: {h_signed:?}"
        );
        // Doing pays in both modes.
        assert!(signed[0] > 0.5 && abs[0] == signed[0], "seed {seed}");
        // Undoing: negative in signed, positive (the same size) in abs.
        assert!(signed[1] < -0.5, "seed {seed}: {signed:?}");
        assert_eq!(abs[1], -signed[1]);
        // Signed rewards telescope to h_hat(end) - h0, so a do/undo cycle earns about
        // nothing; abs pays for both halves.
        assert!((signed_total - h_signed[1]).abs() < 1e-12, "seed {seed}");
        assert!(abs_total > 1.0, "seed {seed}: {abs_total}");
    }
}

#[test]
fn episode_ends_done_when_every_subgoal_is_completed() {
    let config = FilterConfig {
        decision_interval: 10,
        ..config(3)
    };
    let mut tracker = EpisodeTracker::new(config, &[false, true]).unwrap();
    let obs = observation(&[Some(SATISFIED), Some(SATISFIED)]);
    let mut done = Vec::new();
    for _ in 0..60 {
        if let Some(d) = tracker.step(&obs, false).unwrap() {
            done.push(d.done);
        }
    }
    assert_eq!(done.len(), 6);
    assert!(*done.last().unwrap(), "{done:?}");
    assert!(tracker.done());
    let counters = tracker.counters();
    assert_eq!(
        (
            counters.frames,
            counters.decisions,
            counters.degenerate_weights
        ),
        (60, 6, 0)
    );
}
