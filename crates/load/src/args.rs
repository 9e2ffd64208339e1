//! The `t2reward-load` command line.

use std::fmt;
use std::str::FromStr;
use std::time::Duration;

use clap::Parser;

/// Opens episodes on a t2reward server (or anything serving the same API) on this
/// machine, streams frames on one bidirectional stream per episode and reports frames
/// per second, frame-to-reward latency, setup time and the server's memory per episode.
#[derive(Debug, Clone, Parser)]
#[command(name = "t2reward-load", version)]
pub struct LoadArgs {
    /// Server address, host:port; must be loopback.
    #[arg(long, default_value = "127.0.0.1:50051")]
    pub addr: String,
    /// Episodes to open (E); all of them stream at once unless --concurrency is lower.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Subgoals per episode (N): cube-in-bowl subgoals, 1..=11.
    #[arg(long, default_value_t = 4)]
    pub subgoals: usize,
    /// Particles per episode (K).
    #[arg(long, default_value_t = 100)]
    pub particles: u32,
    /// Frames each episode streams; the first sets its stream up and is not counted
    /// in the frames per second.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..))]
    pub frames_per_episode: u64,
    /// Total frames per second over all episodes, or `max` to send each frame as soon
    /// as the in-flight window allows.
    #[arg(long, default_value = "max")]
    pub rate: Rate,
    /// HTTP/2 connections; episodes are spread over them round-robin.
    #[arg(long, default_value_t = 4)]
    pub connections: usize,
    /// Episodes streaming at the same time (default: all of them).
    #[arg(long)]
    pub concurrency: Option<usize>,
    /// OpenEpisode and CloseEpisode calls in flight at once.
    #[arg(long, default_value_t = 64)]
    pub open_concurrency: usize,
    /// Decision frames in flight per episode, 1..=64: with 1 each episode waits for a
    /// reward before sending past the next decision frame, as an RL actor does.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub window: u32,
    /// Step the episodes B at a time as vectorised actors do: one StepBatch stream per
    /// B episodes, each message one frame for each of them, in lock-step (0: one
    /// StreamFrames stream per episode).
    #[arg(long, default_value_t = 0)]
    pub batch: usize,
    /// The server's metrics endpoint (host:port): its `t2reward_frame_seconds`
    /// histogram is read before and after streaming and reported.
    #[arg(long)]
    pub metrics_addr: Option<String>,
    /// Every n-th frame is a decision (gets a reward back); the last frame always is.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub decision_every: u64,
    /// Stop sending new frames after this long (e.g. 30s, 500ms; plain numbers are
    /// seconds). The run ends by itself within this bound plus a grace period.
    #[arg(long, default_value = "60s", value_parser = parse_duration)]
    pub duration: Duration,
    /// The server's process id: its VmRSS is read before opening, after opening and
    /// after streaming, to report memory per open episode.
    #[arg(long)]
    pub server_pid: Option<u32>,
    /// Seed of episode 0's filter; episode i uses seed + i.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// h_hat rows the server keeps per episode (its default when not given).
    #[arg(long)]
    pub trace_length: Option<u32>,
    /// Worker threads of the load generator's own runtime.
    #[arg(long, default_value_t = 1)]
    pub client_threads: usize,
    /// A name for the server under test, copied into the report.
    #[arg(long, default_value = "server")]
    pub target: String,
    /// Print the report as one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Beside the measured episodes, push one episode whose frames cost about as much
    /// as the server's default per-frame limit allows, flat out on its own connection,
    /// and time a health check every 50 ms; both are reported.
    #[arg(long)]
    pub noisy_neighbour: bool,
    /// The filter model of every episode: the server's default, the paper's
    /// Algorithm 1, or regime switching (a peer running Algorithm 1 wants `paper`).
    #[arg(long, value_enum, default_value = "server")]
    pub motion: Motion,
}

/// `--motion`: FilterSettings.motion of every episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Motion {
    /// Leave it unset: the server's `[filter] motion`.
    Server,
    Paper,
    Switching,
}

impl Motion {
    /// The FilterSettings.motion value.
    pub fn proto(self) -> t2reward_proto::v1::MotionModel {
        use t2reward_proto::v1::MotionModel;
        match self {
            Self::Server => MotionModel::Unspecified,
            Self::Paper => MotionModel::Paper,
            Self::Switching => MotionModel::Switching,
        }
    }
}

/// Frames per second over all episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rate {
    Max,
    PerSecond(f64),
}

impl FromStr for Rate {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.eq_ignore_ascii_case("max") {
            return Ok(Self::Max);
        }
        match s.parse::<f64>() {
            Ok(rate) if rate.is_finite() && rate > 0.0 => Ok(Self::PerSecond(rate)),
            _ => Err(format!(
                "expected `max` or a positive number of frames per second, got {s:?}"
            )),
        }
    }
}

impl fmt::Display for Rate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Max => f.write_str("max"),
            Self::PerSecond(rate) => write!(f, "{rate}"),
        }
    }
}

/// `30s`, `500ms`, `2m` or plain seconds (`1.5`).
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let split = s
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(s.len());
    let (number, unit) = s.split_at(split);
    let value: f64 = number
        .parse()
        .map_err(|_| format!("expected a duration such as 30s or 500ms, got {s:?}"))?;
    let seconds = match unit.trim() {
        "" | "s" => value,
        "ms" => value / 1000.0,
        "m" | "min" => value * 60.0,
        other => return Err(format!("unknown unit {other:?} in {s:?} (ms, s or m)")),
    };
    Duration::try_from_secs_f64(seconds).map_err(|e| format!("{s:?}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_durations_parse() {
        assert_eq!("max".parse::<Rate>(), Ok(Rate::Max));
        assert_eq!("25000".parse::<Rate>(), Ok(Rate::PerSecond(25000.0)));
        assert!("0".parse::<Rate>().is_err());
        assert!("fast".parse::<Rate>().is_err());
        assert_eq!(parse_duration("30s"), Ok(Duration::from_secs(30)));
        assert_eq!(parse_duration("500ms"), Ok(Duration::from_millis(500)));
        assert_eq!(parse_duration("2m"), Ok(Duration::from_secs(120)));
        assert_eq!(parse_duration("1.5"), Ok(Duration::from_millis(1500)));
        assert!(parse_duration("5h").is_err());
        assert!(parse_duration("s").is_err());
    }

    #[test]
    fn the_window_is_bounded() {
        let parse = |window: &str| {
            LoadArgs::try_parse_from(["t2reward-load", "--window", window]).map(|a| a.window)
        };
        assert_eq!(parse("8").unwrap(), 8);
        assert!(parse("0").is_err());
        assert!(parse("65").is_err());
    }
}
