//! Replays recorded per-frame evidence through the filter, for choosing settings
//! offline (`bench/accuracy/tune.py`): the same tracker the server runs, without the
//! server around it.
//!
//! ```text
//! cargo run --release -p t2reward-filter --example replay -- EVIDENCE.json \
//!     [NAME=VALUE ...]  > RESULT.json
//! ```
//!
//! EVIDENCE.json: `{"episodes": [{"h0": [bool], "initial": [[d0, d1] | null],
//! "frames": [[[d0, d1] | null, ...], ...], "decisions": [bool], "seed": u64}]}`;
//! `initial` (the first frame's evidence, settled on) may be empty. Settings:
//! `motion=paper|switching`, `likelihood=paper|calibrated`, and the numbers `alpha`,
//! `beta`, `epsilon`, `switch_rate`, `moving_switch_rate`, `motion_threshold`,
//! `evidence_scale`, `outlier_rate`,
//! `initial_status_error`, `particles`. The result has per episode the settled
//! `start`, `h_hat` of every frame and the `rewards` of the decisions (signed mode).

#![allow(
    clippy::expect_used,
    clippy::unwrap_used,
    clippy::print_stdout,
    clippy::print_stderr
)]

use serde::Deserialize;
use t2reward_filter::{
    EpisodeTracker, FilterConfig, LikelihoodModel, MotionModel, Observation, RewardMode,
};

#[derive(Deserialize)]
struct Evidence {
    episodes: Vec<Episode>,
}

#[derive(Deserialize)]
struct Episode {
    h0: Vec<bool>,
    initial: Vec<Option<[f64; 2]>>,
    frames: Vec<Vec<Option<[f64; 2]>>>,
    decisions: Vec<bool>,
    seed: u64,
}

fn config(settings: &[String]) -> Result<FilterConfig, String> {
    // `motion=paper` starts from the paper's settings, as the server does.
    let mut config = if settings.iter().any(|s| s == "motion=paper") {
        FilterConfig::paper()
    } else {
        FilterConfig::default()
    };
    for setting in settings {
        let (name, value) = setting.split_once('=').expect("settings are NAME=VALUE");
        let number = || value.parse::<f64>().expect("a number");
        match name {
            "motion" => {
                config.motion = match value {
                    "paper" => MotionModel::Paper,
                    _ => MotionModel::Switching,
                };
                if config.motion == MotionModel::Paper {
                    config.likelihood = LikelihoodModel::Paper;
                }
            }
            "likelihood" => {
                config.likelihood = match value {
                    "paper" => LikelihoodModel::Paper,
                    _ => LikelihoodModel::Calibrated,
                }
            }
            "alpha" => config.alpha = number(),
            "beta" => config.beta = number(),
            "epsilon" => config.epsilon = number(),
            "switch_rate" => config.switch_rate = number(),
            "moving_switch_rate" => config.moving_switch_rate = number(),
            "motion_threshold" => config.motion_threshold = number(),
            "evidence_scale" => config.evidence_scale = number(),
            "outlier_rate" => config.outlier_rate = number(),
            "initial_status_error" => config.initial_status_error = number(),
            "particles" => config.particles = number() as usize,
            other => return Err(format!("unknown setting {other}")),
        }
    }
    config.reward_mode = RewardMode::Signed;
    Ok(config)
}

fn fill(obs: &mut Observation, entries: &[Option<[f64; 2]>]) {
    obs.clear();
    for (i, entry) in entries.iter().enumerate() {
        if let Some([d0, d1]) = entry {
            obs.set(i, *d0, *d1)
                .expect("finite, non-negative distances");
        }
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: replay EVIDENCE.json [NAME=VALUE ...]");
    let settings: Vec<String> = args.collect();
    let base = config(&settings).unwrap_or_else(|message| {
        eprintln!("replay: {message}");
        std::process::exit(2)
    });
    base.validate(1).expect("valid settings");
    let evidence: Evidence =
        serde_json::from_str(&std::fs::read_to_string(path).expect("readable evidence"))
            .expect("evidence JSON");
    let mut out = Vec::new();
    for episode in &evidence.episodes {
        let config = FilterConfig {
            seed: episode.seed,
            ..base.clone()
        };
        let mut tracker = EpisodeTracker::new(config, &episode.h0).expect("valid episode");
        let mut obs = Observation::new(episode.h0.len());
        if !episode.initial.is_empty() {
            fill(&mut obs, &episode.initial);
            tracker.settle(&obs).expect("sized observation");
        }
        let start = tracker.h_hat().to_vec();
        let mut h_hat = Vec::with_capacity(episode.frames.len());
        let mut rewards = Vec::new();
        for (frame, &decision) in episode.frames.iter().zip(&episode.decisions) {
            fill(&mut obs, frame);
            if let Some(d) = tracker.step(&obs, decision).expect("sized observation") {
                rewards.push(d.reward);
            }
            h_hat.push(tracker.h_hat().to_vec());
        }
        out.push(serde_json::json!({"start": start, "h_hat": h_hat, "rewards": rewards}));
    }
    println!("{}", serde_json::json!({ "episodes": out }));
}
