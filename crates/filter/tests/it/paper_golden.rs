//! The `paper` model reproduces Algorithm 1 bit for bit: h_hat and rewards of a long
//! pseudo-random episode are compared with a fixture recorded before any other model
//! existed. `T2REWARD_BLESS=1 cargo test -p t2reward-filter --test it paper_golden`
//! rewrites the fixture (only ever on purpose: the point is that it does not change).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fmt::Write as _;
use std::path::PathBuf;

use t2reward_filter::{EpisodeTracker, FilterConfig, Observation, RewardMode, UnobservedMotion};

const FRAMES: usize = 240;
const SUBGOALS: usize = 3;

/// xorshift64*: a fixed stream independent of the crate's own generator.
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn record(config: FilterConfig, h0: &[bool], stream_seed: u64) -> String {
    let mut tracker = EpisodeTracker::new(config, h0).unwrap();
    let mut stream = Stream(stream_seed);
    let mut obs = Observation::new(SUBGOALS);
    let mut out = String::new();
    for frame in 0..FRAMES {
        obs.clear();
        // Each subgoal's truth flips every 40 frames (offset per subgoal); the
        // evidence follows it with noise, sometimes contradicts it, sometimes is absent.
        for i in 0..SUBGOALS {
            let r = stream.next();
            if r < 0.1 {
                continue;
            }
            let truth = ((frame + 13 * i) / 40) % 2 == 1;
            let wrong = r > 0.93;
            let near = 0.05 * stream.next();
            let far = 0.05 + 0.3 * stream.next();
            let (d0, d1) = if truth != wrong {
                (far, near)
            } else {
                (near, far)
            };
            obs.set(i, d0, d1).unwrap();
        }
        let decision = frame % 8 == 7;
        if let Some(d) = tracker.step(&obs, decision).unwrap() {
            write!(
                out,
                "decision {} reward {:016x}",
                d.number,
                d.reward.to_bits()
            )
            .unwrap();
            writeln!(out).unwrap();
        }
        let bits: Vec<String> = tracker
            .h_hat()
            .iter()
            .map(|h| format!("{:016x}", h.to_bits()))
            .collect();
        writeln!(out, "frame {frame} {}", bits.join(" ")).unwrap();
    }
    out
}

fn paper(seed: u64, reward_mode: RewardMode, unobserved_motion: UnobservedMotion) -> FilterConfig {
    FilterConfig {
        seed,
        reward_mode,
        unobserved_motion,
        ..FilterConfig::paper()
    }
}

#[test]
fn paper_model_is_bit_identical_to_the_recorded_algorithm_1() {
    let runs = [
        (
            paper(7, RewardMode::Signed, UnobservedMotion::Hold),
            [false, true, false],
            1,
        ),
        (
            paper(11, RewardMode::Abs, UnobservedMotion::Hold),
            [true, true, false],
            2,
        ),
        (
            paper(3, RewardMode::Signed, UnobservedMotion::Propagate),
            [false, false, false],
            3,
        ),
    ];
    let mut actual = String::new();
    for (config, h0, stream) in runs {
        actual += &record(config, &h0, stream);
    }
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/it/fixtures/paper_golden.txt");
    if std::env::var_os("T2REWARD_BLESS").is_some() {
        std::fs::write(&path, &actual).unwrap();
    }
    let expected =
        std::fs::read_to_string(&path).expect("fixture tests/it/fixtures/paper_golden.txt");
    assert!(
        actual == expected,
        "the paper model's output changed (first difference at line {})",
        actual
            .lines()
            .zip(expected.lines())
            .position(|(a, b)| a != b)
            .map_or(0, |l| l + 1)
    );
}
