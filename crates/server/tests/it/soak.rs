//! A bounded soak of the real `t2reward` binary on loopback: several clients, each on
//! its own connection, open an episode (client-given plan), stream its frames, close
//! it, and go again until the episode budget is spent. Afterwards no episode is open
//! (`t2reward_episodes_active` 0, every opened episode closed by its client, every
//! frame applied) and the server's resident memory is back near where it stood after a
//! warm-up.
//!
//! `soak_500_episodes` runs in CI against the binary of the test profile. The full run
//! is by hand (`scripts/soak`: 10,000 episodes against the release binary); it prints
//! its numbers for docs/benchmarks.md.

use crate::common;

use common::served_binary::ServedBinary;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tonic::transport::{Channel, Endpoint};

/// Frames per episode; every fifth is a decision.
const FRAMES: u64 = 20;

/// The binary under test, started on ephemeral loopback ports.
struct ServerProcess {
    served: ServedBinary,
}

impl ServerProcess {
    async fn start(binary: &str) -> Self {
        // Only the line saying where it listens, and warnings: twenty thousand open and
        // close lines would cost the server more than the soak itself.
        let env = [("RUST_LOG", "warn,t2reward_server::server=info")];
        Self {
            served: ServedBinary::start(binary, &env).await,
        }
    }

    /// VmRSS and VmHWM (peak) in KiB, from /proc/<pid>/status.
    fn memory_kib(&self) -> (u64, u64) {
        let pid = self.served.child.id().unwrap();
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
        let field = |name: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(name))
                .and_then(|rest| rest.trim().trim_end_matches("kB").trim().parse().ok())
                .unwrap_or_else(|| panic!("{name} not in /proc/{pid}/status"))
        };
        (field("VmRSS:"), field("VmHWM:"))
    }

    /// One series of GET /metrics.
    async fn metric(&self, series: &str) -> f64 {
        let page = common::scrape_addr(&self.served.metrics_addr).await;
        page.lines()
            .find_map(|line| line.strip_prefix(series)?.strip_prefix(' '))
            .and_then(|value| value.parse().ok())
            .unwrap_or_else(|| panic!("{series} not in\n{page}"))
    }

    async fn stop(mut self) {
        self.served.sigterm().await;
        let exit = tokio::time::timeout(Duration::from_secs(30), self.served.child.wait())
            .await
            .unwrap()
            .unwrap();
        assert!(exit.success(), "{exit:?}");
    }
}

/// Opens an episode and streams its frames; returns its id and the rewards it got.
async fn open_and_stream(client: &mut RewardServiceClient<Channel>, seed: u64) -> (String, u64) {
    let id = common::open_inside(client, seed).await;
    let requests = common::moving_frame_requests(&id, FRAMES);
    let updates = common::stream_all(client, requests).await;
    assert!(updates.iter().all(|u| u.reward.is_finite()), "{updates:?}");
    (id, updates.len() as u64)
}

/// Closes an episode that took all its frames.
async fn close(client: &mut RewardServiceClient<Channel>, id: &str) {
    let summary = common::close_summary(client, id).await;
    assert_eq!(summary.frames, FRAMES, "every frame was applied");
}

/// Opens, streams and closes one episode; returns the rewards it got.
async fn one_episode(client: &mut RewardServiceClient<Channel>, seed: u64) -> u64 {
    let (id, rewards) = open_and_stream(client, seed).await;
    close(client, &id).await;
    rewards
}

/// Episodes held open at once to measure what one costs.
const HELD: usize = 100;

/// Resident KiB one open, streamed episode costs: [`HELD`] of them opened and kept,
/// then closed.
async fn episode_footprint_kib(server: &ServerProcess) -> f64 {
    let mut client = RewardServiceClient::new(connect(server).await);
    let (before, _) = server.memory_kib();
    let mut ids = Vec::with_capacity(HELD);
    for seed in 0..HELD {
        ids.push(open_and_stream(&mut client, seed as u64).await.0);
    }
    let (held, _) = server.memory_kib();
    for id in ids {
        close(&mut client, &id).await;
    }
    held.saturating_sub(before) as f64 / HELD as f64
}

async fn connect(server: &ServerProcess) -> Channel {
    Endpoint::from_shared(format!("http://{}", server.served.grpc_addr))
        .unwrap()
        .tcp_nodelay(true)
        .connect()
        .await
        .unwrap()
}

/// `episodes` episodes from `clients` clients, each on its own connection.
async fn churn(server: &ServerProcess, episodes: usize, clients: usize) -> u64 {
    let next = Arc::new(AtomicUsize::new(0));
    let mut tasks = Vec::new();
    for _ in 0..clients {
        let channel = connect(server).await;
        let next = Arc::clone(&next);
        tasks.push(tokio::spawn(async move {
            let mut client = RewardServiceClient::new(channel);
            let mut rewards = 0;
            loop {
                let n = next.fetch_add(1, Ordering::Relaxed);
                if n >= episodes {
                    return rewards;
                }
                rewards += one_episode(&mut client, n as u64).await;
            }
        }));
    }
    let mut rewards = 0;
    for task in tasks {
        rewards += task.await.unwrap();
    }
    rewards
}

/// What a soak measured.
#[derive(Debug)]
struct SoakReport {
    episodes: usize,
    clients: usize,
    seconds: f64,
    rewards: u64,
    /// Resident KiB: just started, after the warm-up (and the held episodes), at the
    /// end, and the peak.
    rss_started_kib: u64,
    rss_warm_kib: u64,
    rss_end_kib: u64,
    rss_peak_kib: u64,
    /// Resident KiB after each quarter of the episodes: growth that levels off is the
    /// allocator and bounded buffers settling, growth that keeps on is a leak.
    rss_rounds_kib: Vec<u64>,
    /// Resident KiB per open episode, measured after the warm-up.
    episode_kib: f64,
    episodes_active: f64,
    episodes_opened: f64,
    episodes_closed: f64,
    frames: f64,
}

impl std::fmt::Display for SoakReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} episodes x {FRAMES} frames from {} clients in {:.1} s ({:.0} episodes/s, {} rewards)",
            self.episodes,
            self.clients,
            self.seconds,
            self.episodes as f64 / self.seconds,
            self.rewards
        )?;
        writeln!(
            f,
            "t2reward_episodes_active after: {} (opened {}, closed {}, frames {})",
            self.episodes_active, self.episodes_opened, self.episodes_closed, self.frames
        )?;
        write!(
            f,
            "server RSS: {} KiB started, {} KiB after warm-up, {} KiB at the end ({:+} KiB), peak {} KiB",
            self.rss_started_kib,
            self.rss_warm_kib,
            self.rss_end_kib,
            self.rss_end_kib as i64 - self.rss_warm_kib as i64,
            self.rss_peak_kib
        )?;
        let rounds: Vec<String> = self.rss_rounds_kib.iter().map(u64::to_string).collect();
        write!(f, "\nRSS after each quarter: {} KiB", rounds.join(", "))?;
        write!(
            f,
            "\none open episode ({FRAMES} frames streamed) holds {:.1} KiB",
            self.episode_kib
        )
    }
}

/// Episodes of the warm-up, which brings the allocator's arenas, the connections'
/// buffers and the lazily built parts of the server to their working size; then
/// [`HELD`] episodes are held open at once to measure what one costs.
const WARM_UP: usize = 50;

/// The soak's episodes run in this many rounds, with the RSS read after each.
const ROUNDS: usize = 4;

async fn soak(binary: &str, episodes: usize, clients: usize) -> SoakReport {
    let server = ServerProcess::start(binary).await;
    let (rss_started_kib, _) = server.memory_kib();
    churn(&server, WARM_UP, clients).await;
    // Measured before the soak, while the allocator holds little free memory that
    // the held episodes could reuse unseen.
    let episode_kib = episode_footprint_kib(&server).await;
    let (rss_warm_kib, _) = server.memory_kib();
    let started = Instant::now();
    let mut rewards = 0;
    let mut rss_rounds_kib = Vec::with_capacity(ROUNDS);
    for round in 0..ROUNDS {
        let share = episodes * (round + 1) / ROUNDS - episodes * round / ROUNDS;
        rewards += churn(&server, share, clients).await;
        rss_rounds_kib.push(server.memory_kib().0);
    }
    let seconds = started.elapsed().as_secs_f64();
    let (rss_end_kib, rss_peak_kib) = server.memory_kib();
    let episodes_active = server.metric("t2reward_episodes_active").await;
    let report = SoakReport {
        episodes,
        clients,
        seconds,
        rewards,
        rss_started_kib,
        rss_warm_kib,
        rss_end_kib,
        rss_peak_kib,
        rss_rounds_kib,
        episode_kib,
        episodes_active,
        episodes_opened: server.metric("t2reward_episodes_opened_total").await,
        episodes_closed: server
            .metric("t2reward_episodes_closed_total{reason=\"closed\"}")
            .await,
        frames: server.metric("t2reward_frames_total").await,
    };
    let active_at_end = server.metric("t2reward_episodes_active").await;
    server.stop().await;
    let total = (WARM_UP + episodes + HELD) as f64;
    assert_eq!(report.episodes_active, 0.0, "{report}");
    assert_eq!(report.episodes_opened, total, "{report}");
    assert_eq!(report.episodes_closed, total, "{report}");
    assert_eq!(report.frames, total * FRAMES as f64, "{report}");
    assert_eq!(active_at_end, 0.0, "after the held episodes too");
    assert_eq!(report.rewards, episodes as u64 * FRAMES / 5, "{report}");
    report
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn soak_500_episodes() {
    let report = soak(env!("CARGO_BIN_EXE_t2reward"), 500, 4).await;
    eprintln!("{report}");
    // Generous: keeping half of every closed episode's state would grow the server by
    // 250 episodes' worth; the allocator settling grows it by far less.
    assert!(report.episode_kib > 0.0, "{report}");
    let growth = report.rss_end_kib.saturating_sub(report.rss_warm_kib) as f64;
    let leak = report.episode_kib * report.episodes as f64 / 2.0;
    assert!(
        growth < leak,
        "RSS grew by {growth} KiB, half a leak is {leak:.0} KiB: {report}"
    );
}

/// The full soak, by hand: `scripts/soak` (episodes and clients from
/// `T2REWARD_SOAK_EPISODES`, default 10000, and `T2REWARD_SOAK_CLIENTS`, default 8).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "the full soak; run by scripts/soak against the release binary"]
async fn soak_by_hand() {
    let from_env = |name: &str, default: usize| {
        std::env::var(name)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let episodes = from_env("T2REWARD_SOAK_EPISODES", 10_000);
    let clients = from_env("T2REWARD_SOAK_CLIENTS", 8);
    let report = soak(env!("CARGO_BIN_EXE_t2reward"), episodes, clients).await;
    println!("{report}");
}
