//! What a load run measured, as text or JSON.

use std::fmt;

use serde::Serialize;

use crate::latency::LatencySummary;
use crate::noisy_neighbour::NoisyReport;
use crate::server_latency::ServerLatency;

/// The settings a run used.
#[derive(Debug, Clone, Serialize)]
pub struct RunSettings {
    pub episodes: usize,
    pub subgoals: usize,
    pub particles: u32,
    pub frames_per_episode: u64,
    /// `max` or frames per second over all episodes.
    pub rate: String,
    pub connections: usize,
    pub concurrency: usize,
    pub window: u32,
    pub decision_every: u64,
    pub client_threads: usize,
    pub trace_length: Option<u32>,
    /// Episodes per StepBatch stream; 0 for one StreamFrames stream per episode.
    pub batch: usize,
}

/// OpenEpisode cost.
#[derive(Debug, Clone, Serialize)]
pub struct SetupSummary {
    /// Wall time to open every episode.
    pub seconds: f64,
    pub episodes_per_second: f64,
    /// Per OpenEpisode call.
    pub per_call: LatencySummary,
}

/// The server's resident memory at the points of the run, and per episode.
#[derive(Debug, Clone, Serialize)]
pub struct MemoryReport {
    pub server_pid: u32,
    pub rss_before_bytes: u64,
    /// Every episode open, nothing streamed yet.
    pub rss_after_open_bytes: u64,
    /// Every episode open and streamed, streams ended.
    pub rss_after_stream_bytes: u64,
    /// Every episode closed.
    pub rss_after_close_bytes: u64,
    /// (after open - before) / E.
    pub per_episode_open_bytes: f64,
    /// (after stream - before) / E: the memory of an open episode that has run.
    pub per_episode_bytes: f64,
}

/// Everything one run measured.
#[derive(Debug, Clone, Serialize)]
pub struct LoadReport {
    pub target: String,
    pub addr: String,
    pub settings: RunSettings,
    pub frames_sent: u64,
    /// Frames the server says it applied (the sum of the CloseEpisode summaries).
    pub frames_applied: u64,
    pub rewards: u64,
    /// Setting every stream up (each with its first frame), until the common start.
    pub stream_setup_seconds: f64,
    /// From the common start to the end of the last stream.
    pub streaming_seconds: f64,
    /// Frames sent after the start (every frame but each stream's first) per second
    /// of `streaming_seconds`.
    pub frames_per_second: f64,
    /// Frame-to-reward latency of every decision frame but each stream's first.
    pub latency: LatencySummary,
    /// Each stream's first reward, counted from the start of the call.
    pub first_reward: LatencySummary,
    /// How late a plain thread's 1 ms sleeps woke during the streaming: the machine's
    /// own stalls, which bound every latency above.
    pub sleep_lateness: LatencySummary,
    /// The server's own frame latency over the run (`--metrics-addr`).
    pub server_latency: Option<ServerLatency>,
    pub setup: SetupSummary,
    pub memory: Option<MemoryReport>,
    /// The costly episode and the health probe beside the run (`--noisy-neighbour`).
    pub noisy_neighbour: Option<NoisyReport>,
    /// Whether --duration stopped the streams before every frame was sent.
    pub stopped_by_duration: bool,
    /// What went wrong; empty for a clean run.
    pub problems: Vec<String>,
}

impl fmt::Display for LoadReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.settings;
        writeln!(
            f,
            "{} at {}: {} episodes x {} subgoals, K = {}, {} frames each, rate {}, \
             {} connections, window {}, decision every {}{}",
            self.target,
            self.addr,
            s.episodes,
            s.subgoals,
            s.particles,
            s.frames_per_episode,
            s.rate,
            s.connections,
            s.window,
            s.decision_every,
            if s.batch > 0 {
                format!(", batches of {}", s.batch)
            } else {
                String::new()
            }
        )?;
        writeln!(
            f,
            "frames: {} sent, {} applied, {} rewards; streams set up in {:.3} s, then {:.3} s: \
             {:.0} frames/s{}",
            self.frames_sent,
            self.frames_applied,
            self.rewards,
            self.stream_setup_seconds,
            self.streaming_seconds,
            self.frames_per_second,
            if self.stopped_by_duration {
                " (stopped by --duration)"
            } else {
                ""
            }
        )?;
        let l = &self.latency;
        writeln!(
            f,
            "frame-to-reward latency (us): p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}  mean {:.1}  ({} samples)",
            l.p50_us, l.p99_us, l.p999_us, l.max_us, l.mean_us, l.count
        )?;
        if let Some(l) = &self.server_latency {
            writeln!(
                f,
                "server-side ({} path, received to answered, us): p50 {:.1}  p90 {:.1}  p99 {:.1}  p99.9 {:.1}  ({} frames)",
                l.path, l.p50_us, l.p90_us, l.p99_us, l.p999_us, l.count
            )?;
        }
        let z = &self.sleep_lateness;
        writeln!(
            f,
            "machine: 1 ms sleeps woke late by p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1} us",
            z.p50_us, z.p99_us, z.p999_us, z.max_us
        )?;
        let o = &self.setup.per_call;
        writeln!(
            f,
            "setup: {} episodes in {:.3} s ({:.0}/s); OpenEpisode p50 {:.1} us, p99 {:.1} us",
            s.episodes, self.setup.seconds, self.setup.episodes_per_second, o.p50_us, o.p99_us
        )?;
        if let Some(m) = &self.memory {
            writeln!(
                f,
                "server RSS (pid {}): {:.1} MiB before, {:.1} after open, {:.1} after streaming, \
                 {:.1} after close; per open episode {:.1} KiB ({:.1} KiB before streaming)",
                m.server_pid,
                mib(m.rss_before_bytes),
                mib(m.rss_after_open_bytes),
                mib(m.rss_after_stream_bytes),
                mib(m.rss_after_close_bytes),
                m.per_episode_bytes / 1024.0,
                m.per_episode_open_bytes / 1024.0
            )?;
        }
        if let Some(n) = &self.noisy_neighbour {
            let (b, h) = (&n.batch_latency, &n.health);
            writeln!(
                f,
                "noisy neighbour ({} costly subgoals, K = {}): {} frames applied, {} frames per \
                 call in p50 {:.1} ms; health p50 {:.2} ms  p99 {:.2} ms  max {:.2} ms  \
                 ({} checks, {} failed or over 1 s)",
                n.subgoals,
                n.particles,
                n.frames_applied,
                n.batch,
                b.p50_us / 1000.0,
                h.p50_us / 1000.0,
                h.p99_us / 1000.0,
                h.max_us / 1000.0,
                h.count,
                n.health_failures
            )?;
        }
        for problem in &self.problems {
            writeln!(f, "problem: {problem}")?;
        }
        Ok(())
    }
}

fn mib(bytes: u64) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}
