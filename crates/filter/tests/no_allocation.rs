//! Once an episode is open, a frame allocates nothing: this binary counts every heap
//! allocation of the process while a tracker runs hundreds of frames, decisions and
//! degenerate steps included. It runs without libtest's harness (a plain `main`), so
//! that no other thread allocates while the count runs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::alloc::System;

use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use t2reward_filter::{EpisodeTracker, FilterConfig, Observation, UnobservedMotion};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

fn run(tracker: &mut EpisodeTracker, obs: &mut Observation, frames: u64) -> f64 {
    let mut sum = 0.0;
    for frame in 0..frames {
        obs.clear();
        for i in 0..obs.len() {
            match (frame + i as u64) % 5 {
                0 => obs.set_unobserved(i).unwrap(),
                // Overflows every weight to infinity: the degenerate path.
                1 if frame % 50 == 0 => obs.set(i, f64::MAX, f64::MAX).unwrap(),
                1 | 2 => obs.set(i, 0.6, 0.01).unwrap(),
                _ => obs.set(i, 0.01, 0.6).unwrap(),
            }
        }
        if let Some(d) = tracker.step(obs, frame % 7 == 0).unwrap() {
            sum += d.reward + d.h_hat[0] + d.delta[0];
        }
    }
    sum
}

fn main() {
    frames_allocate_nothing_once_the_episode_is_open();
    println!("test frames_allocate_nothing_once_the_episode_is_open ... ok");
}

fn frames_allocate_nothing_once_the_episode_is_open() {
    let mut trackers = Vec::new();
    for (base, motion, particles) in [
        (FilterConfig::paper(), UnobservedMotion::Hold, 100),
        (FilterConfig::paper(), UnobservedMotion::Propagate, 1000),
        (FilterConfig::default(), UnobservedMotion::Hold, 100),
        (FilterConfig::default(), UnobservedMotion::Propagate, 1000),
    ] {
        let config = FilterConfig {
            particles,
            unobserved_motion: motion,
            decision_interval: 3,
            ..base
        };
        let n = 4;
        let tracker = EpisodeTracker::new(config, &[true, false, false, true]).unwrap();
        trackers.push((tracker, Observation::new(n)));
    }
    let region = Region::new(GLOBAL);
    let mut sum = 0.0;
    for (tracker, obs) in &mut trackers {
        obs.clear();
        obs.set(0, 0.3, 0.0).unwrap();
        sum += tracker.settle(obs).unwrap()[0];
        sum += run(tracker, obs, 500);
    }
    let change = region.change();
    assert!(sum.is_finite());
    // Reached the paths the count is meant to cover.
    for (tracker, _) in &trackers {
        let counters = tracker.counters();
        assert_eq!(counters.frames, 500);
        assert!(counters.decisions > 70);
        // Only the paper's unbounded factors can overflow to degenerate weights.
        if tracker.config().motion == t2reward_filter::MotionModel::Paper {
            assert!(counters.degenerate_weights > 0);
        }
        assert!(counters.unobserved > 0);
    }
    assert_eq!(
        (change.allocations, change.reallocations),
        (0, 0),
        "heap activity while stepping: {change:?}"
    );
}
