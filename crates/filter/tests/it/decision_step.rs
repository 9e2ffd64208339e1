//! The service's default model at the decision step: a clean status change is followed
//! within two frames, one contradicting frame does not move h_hat across the
//! threshold, one subgoal's change leaves the others alone, settling corrects a wrong
//! h0 without paying for it, and the paper's model follows the same change more slowly.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use t2reward_filter::{EpisodeTracker, FilterConfig, Observation, SubgoalFilter};

/// A target well inside its satisfied region: 40 px from the edge at 640 x 480.
const INSIDE: (f64, f64) = (0.05, 0.0);
/// A target 80 px outside the satisfied region.
const OUTSIDE: (f64, f64) = (0.0, 0.1);
/// A target centred on the region's edge: no evidence either way.
const AT_EDGE: (f64, f64) = (0.0, 0.0);
const SEEDS: std::ops::Range<u64> = 0..30;

fn observed(d: (f64, f64)) -> Observation {
    let mut obs = Observation::new(1);
    obs.set(0, d.0, d.1).unwrap();
    obs
}

fn seeded(base: FilterConfig, seed: u64) -> FilterConfig {
    FilterConfig { seed, ..base }
}

/// Frames after the change until h_hat is above 0.5 (1 = on the frame of the change),
/// after 20 frames of the opposite evidence.
fn frames_to_follow(base: FilterConfig, seed: u64) -> usize {
    let mut filter = SubgoalFilter::new(&seeded(base, seed), &[false]).unwrap();
    let (outside, inside) = (observed(OUTSIDE), observed(INSIDE));
    for _ in 0..20 {
        assert!(filter.update(&outside).unwrap()[0] < 0.5);
    }
    (1..=30)
        .find(|_| filter.update(&inside).unwrap()[0] > 0.5)
        .unwrap_or(usize::MAX)
}

#[test]
fn a_clean_status_change_is_followed_within_two_frames() {
    for seed in SEEDS {
        let frames = frames_to_follow(FilterConfig::default(), seed);
        assert!(frames <= 2, "seed {seed}: {frames} frames");
    }
}

#[test]
fn the_paper_model_follows_the_same_change_more_slowly() {
    let total = |base: &FilterConfig| -> usize {
        SEEDS.map(|seed| frames_to_follow(base.clone(), seed)).sum()
    };
    let (default, paper) = (
        total(&FilterConfig::default()),
        total(&FilterConfig::paper()),
    );
    assert!(
        paper > default + SEEDS.count(),
        "paper {paper} vs default {default} frames"
    );
}

#[test]
fn one_contradicting_frame_does_not_move_h_hat_across_the_threshold() {
    for (steady, wrong, h0) in [(INSIDE, OUTSIDE, true), (OUTSIDE, INSIDE, false)] {
        for seed in SEEDS {
            let mut filter =
                SubgoalFilter::new(&seeded(FilterConfig::default(), seed), &[h0]).unwrap();
            let (steady, wrong) = (observed(steady), observed(wrong));
            let mut h = Vec::new();
            for frame in 0..40 {
                let obs = if frame == 20 { &wrong } else { &steady };
                h.push(filter.update(obs).unwrap()[0]);
            }
            assert!(
                h.iter().all(|&v| (v > 0.5) == h0),
                "seed {seed}, h0 {h0}: {h:?}"
            );
        }
    }
}

#[test]
fn settling_corrects_a_wrong_h0_and_pays_no_reward_for_it() {
    for seed in SEEDS {
        let config = FilterConfig {
            decision_interval: 4,
            ..seeded(FilterConfig::default(), seed)
        };
        let mut tracker = EpisodeTracker::new(config, &[false]).unwrap();
        let inside = observed(INSIDE);
        let settled = tracker.settle(&inside).unwrap()[0];
        assert!(settled > 0.5, "seed {seed}: settled at {settled}");
        let mut rewards = Vec::new();
        for _ in 0..8 {
            if let Some(d) = tracker.step(&inside, false).unwrap() {
                rewards.push(d.reward);
            }
        }
        assert_eq!(rewards.len(), 2);
        assert!(
            rewards.iter().all(|r| r.abs() < 0.05),
            "seed {seed}: {rewards:?}"
        );
        assert!(tracker.done());
    }
}

#[test]
fn settling_keeps_h0_where_the_first_frame_is_ambiguous_or_missing() {
    for seed in SEEDS {
        for h0 in [false, true] {
            let config = seeded(FilterConfig::default(), seed);
            let mut tracker = EpisodeTracker::new(config, &[h0]).unwrap();
            let settled = tracker.settle(&observed(AT_EDGE)).unwrap()[0];
            assert_eq!(settled > 0.5, h0, "seed {seed}: {settled}");
            let mut tracker =
                EpisodeTracker::new(seeded(FilterConfig::default(), seed), &[h0]).unwrap();
            let unseen = tracker.settle(&Observation::new(1)).unwrap()[0];
            assert_eq!(unseen, if h0 { 1.0 } else { 0.0 });
        }
    }
}

#[test]
fn the_paper_model_takes_h0_as_given_and_pays_for_its_correction() {
    let config = FilterConfig {
        decision_interval: 8,
        ..seeded(FilterConfig::paper(), 3)
    };
    let mut tracker = EpisodeTracker::new(config, &[false]).unwrap();
    let inside = observed(INSIDE);
    assert_eq!(tracker.settle(&inside).unwrap(), &[0.0]);
    let reward = (0..8)
        .find_map(|_| tracker.step(&inside, false).unwrap().map(|d| d.reward))
        .unwrap();
    assert!(reward > 0.3, "{reward}");
}

#[test]
fn one_subgoals_change_leaves_the_others_estimates_where_their_evidence_is() {
    // Subgoal 0 is carried into its region after a decision; subgoals 1 and 2 sit
    // clearly satisfied and clearly not. With one joint weight, the switched particles
    // of 1 and 2 would ride along in the rows that 0's evidence favours.
    let frame = |first: (f64, f64)| {
        let mut obs = Observation::new(3);
        obs.set(0, first.0, first.1).unwrap();
        obs.set(1, INSIDE.0, INSIDE.1).unwrap();
        obs.set(2, OUTSIDE.0, OUTSIDE.1).unwrap();
        obs
    };
    for seed in SEEDS {
        let config = seeded(FilterConfig::default(), seed);
        let mut filter = SubgoalFilter::new(&config, &[false, true, false]).unwrap();
        filter.settle(&frame(OUTSIDE)).unwrap();
        filter.start_action();
        for step in 0..6 {
            let first = if step < 3 { OUTSIDE } else { INSIDE };
            let h_hat = filter.update(&frame(first)).unwrap();
            assert!(
                h_hat[1] > 0.8 && h_hat[2] < 0.2,
                "seed {seed}, frame {step}: {h_hat:?}"
            );
        }
        assert!(filter.h_hat()[0] > 0.5, "seed {seed}: {:?}", filter.h_hat());
    }
}
