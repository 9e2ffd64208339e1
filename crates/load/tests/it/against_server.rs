//! Runs the load generator against a real t2reward server started in this process on
//! 127.0.0.1:0: every frame sent is applied, every decision frame answered, and the
//! report's fields are filled in. No timing is asserted.

use std::net::SocketAddr;

use clap::Parser;
use t2reward_load::{LoadArgs, LoadReport};
use t2reward_server::config::Config;
use t2reward_server::server::{BoundServer, ServerHandle};

async fn server() -> ServerHandle {
    let config = Config {
        grpc_addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        metrics_addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        ..Config::default()
    };
    BoundServer::bind(config).await.unwrap().start().unwrap()
}

async fn load(server: &ServerHandle, flags: &[&str]) -> LoadReport {
    let addr = server.grpc_addr().to_string();
    let pid = std::process::id().to_string();
    let mut argv = vec!["t2reward-load", "--addr", &addr, "--server-pid", &pid];
    argv.extend_from_slice(flags);
    t2reward_load::run(&LoadArgs::try_parse_from(argv).unwrap())
        .await
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_frame_is_applied_and_every_frame_answered_at_max_rate() {
    let server = server().await;
    let report = load(
        &server,
        &[
            "--episodes",
            "5",
            "--frames-per-episode",
            "20",
            "--connections",
            "2",
        ],
    )
    .await;
    assert!(report.problems.is_empty(), "{:?}", report.problems);
    assert_eq!(report.frames_sent, 100);
    assert_eq!(report.frames_applied, 100);
    assert_eq!(report.rewards, 100);
    assert!(!report.stopped_by_duration);
    // Each stream's first reward is timed apart from the rest.
    assert_eq!(report.latency.count, 95);
    assert_eq!(report.first_reward.count, 5);
    assert!(report.latency.min_us > 0.0);
    assert!(report.latency.p50_us <= report.latency.p99_us);
    assert!(report.latency.p99_us <= report.latency.max_us);
    assert!(report.frames_per_second > 0.0);
    assert!(report.stream_setup_seconds > 0.0);
    assert!(report.sleep_lateness.count > 0);
    assert_eq!(report.setup.per_call.count, 5);
    assert!(report.setup.seconds > 0.0);
    let memory = report.memory.as_ref().unwrap();
    assert!(memory.rss_before_bytes > 0 && memory.rss_after_stream_bytes > 0);
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["settings"]["episodes"], 5);
    assert!(json["latency"]["p999_us"].as_f64().unwrap() > 0.0);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_decision_frames_are_answered_at_a_fixed_rate() {
    let server = server().await;
    let report = load(
        &server,
        &[
            "--episodes",
            "3",
            "--subgoals",
            "8",
            "--frames-per-episode",
            "10",
            "--decision-every",
            "4",
            "--window",
            "2",
            "--rate",
            "300",
        ],
    )
    .await;
    assert!(report.problems.is_empty(), "{:?}", report.problems);
    assert_eq!(report.frames_sent, 30);
    assert_eq!(report.frames_applied, 30);
    // Frames 1 (the first), 4, 8 and 10 (the last) of each episode.
    assert_eq!(report.rewards, 12);
    assert_eq!(report.latency.count, 9);
    assert_eq!(report.settings.rate, "300");
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_short_duration_stops_sending_and_still_accounts_for_every_frame() {
    let server = server().await;
    let report = load(
        &server,
        &[
            "--episodes",
            "2",
            "--frames-per-episode",
            "100000",
            "--rate",
            "200",
            "--duration",
            "300ms",
        ],
    )
    .await;
    assert!(report.problems.is_empty(), "{:?}", report.problems);
    assert!(report.stopped_by_duration);
    assert!(report.frames_sent < 200_000);
    assert_eq!(report.frames_applied, report.frames_sent);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_noisy_neighbour_runs_beside_the_measured_streams() {
    let server = server().await;
    let report = load(
        &server,
        &[
            "--episodes",
            "2",
            "--frames-per-episode",
            "200",
            "--rate",
            "200",
            "--noisy-neighbour",
        ],
    )
    .await;
    assert!(report.problems.is_empty(), "{:?}", report.problems);
    // The measured episodes are counted alone; the neighbour has its own report.
    assert_eq!(report.frames_applied, 400);
    let noisy = report.noisy_neighbour.as_ref().expect("a neighbour report");
    assert!(noisy.frames_applied > 0, "{noisy:?}");
    assert!(noisy.health.count > 0, "{noisy:?}");
    assert_eq!(noisy.health_failures, 0, "{noisy:?}");
    let json = serde_json::to_value(&report).unwrap();
    assert!(
        json["noisy_neighbour"]["health"]["max_us"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn batched_actors_step_every_episode_and_read_the_servers_histogram() {
    let server = server().await;
    let metrics = server.metrics_addr().to_string();
    // 7 episodes in batches of 3: actors of 3, 3 and 1 episodes.
    let report = load(
        &server,
        &[
            "--episodes",
            "7",
            "--frames-per-episode",
            "10",
            "--batch",
            "3",
            "--decision-every",
            "2",
            "--metrics-addr",
            &metrics,
        ],
    )
    .await;
    assert!(report.problems.is_empty(), "{:?}", report.problems);
    assert_eq!(report.settings.batch, 3);
    assert_eq!((report.frames_sent, report.frames_applied), (70, 70));
    // Decisions: frames 1, 2, 4, 6, 8 and 10 of each episode.
    assert_eq!(report.rewards, 42);
    // One latency sample per vector step after the first: 9 steps of 3 actors.
    assert_eq!(report.latency.count, 27);
    assert_eq!(report.first_reward.count, 3);
    let server_side = report.server_latency.as_ref().unwrap();
    assert_eq!(server_side.path, "batch");
    // Every frame of the 27 measured and 3 first steps, whatever other tests add to
    // this process's recorder under other paths.
    assert!(server_side.count >= 70, "{server_side:?}");
    assert!(server_side.p50_us <= server_side.p99_us);
    server.shutdown().await;
}

#[test]
fn batches_step_in_lock_step() {
    let args =
        LoadArgs::try_parse_from(["t2reward-load", "--batch", "8", "--window", "2"]).unwrap();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let error = runtime.block_on(t2reward_load::run(&args)).unwrap_err();
    assert!(error.to_string().contains("--window"), "{error}");
}
