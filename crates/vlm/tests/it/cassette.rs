//! Recording a real backend's answers into a cassette, then replaying them: the same
//! plan with no HTTP call; a query the cassette lacks fails clearly.

use crate::common;

use std::path::PathBuf;

use common::scene;
use t2reward_fake_vlm::FakeVlm;
use t2reward_vlm::config::{BackendKind, VlmConfig};
use t2reward_vlm::error::ErrorKind;
use t2reward_vlm::planner::SetupOutcome;
use t2reward_vlm::stage::Stage;

/// A new cassette `name`, in a directory removed when the guard drops.
fn cassette_path(name: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::Builder::new()
        .prefix("t2reward-vlm-cassette-")
        .tempdir()
        .unwrap();
    let path = dir.path().join(name);
    (dir, path)
}

/// Records the scene's setup over a fake VLM into a new cassette `name`: its
/// directory's guard, its path, the fake and the setup's outcome.
async fn record(name: &str) -> (tempfile::TempDir, PathBuf, FakeVlm, SetupOutcome) {
    let (dir, path) = cassette_path(name);
    let vlm = FakeVlm::start().await;
    let recorded = common::openai_planner_with(&vlm.openai_url(), |c| {
        c.cassette = Some(path.clone());
        c.record = true;
    })
    .plan(&scene::request())
    .await
    .unwrap();
    (dir, path, vlm, recorded)
}

/// The config that replays the cassette at `path`.
fn replay(path: PathBuf) -> VlmConfig {
    VlmConfig {
        backend: BackendKind::Replay,
        cassette: Some(path),
        ..VlmConfig::default()
    }
}

#[tokio::test]
async fn record_then_replay_gives_the_same_plan_without_http() {
    let (_dir, path, vlm, recorded) = record("record-replay.jsonl").await;
    assert_eq!(recorded.report.backend, "record");
    let lines = std::fs::read_to_string(&path).unwrap().lines().count();
    assert_eq!(lines, 12);
    let http_calls = vlm.calls().len();

    let planner = replay(path).build_planner_with_key(None).unwrap();
    assert_eq!(
        planner.model(),
        t2reward_fake_vlm::MODEL,
        "the cassette's model"
    );
    let replayed = planner.plan(&scene::request()).await.unwrap();
    assert_eq!(replayed.plan, recorded.plan);
    assert_eq!(replayed.report.backend, "replay");
    assert_eq!(replayed.report.queries, 12);
    assert_eq!(vlm.calls().len(), http_calls, "replay made an HTTP call");
}

#[tokio::test]
async fn replay_miss_names_the_stage_and_fingerprint() {
    let (_dir, path, _vlm, _) = record("miss.jsonl").await;
    let planner = replay(path).build_planner_with_key(None).unwrap();
    let mut request = scene::request();
    request.task = "Stack the blocks in the order red, green, blue".into();
    let err = planner.plan(&request).await.unwrap_err();
    // The caption prompt does not mention the task, so the first miss is the list.
    common::assert_fails_at(&err, ErrorKind::FailedPrecondition, Stage::Objects);
    let message = err.to_string();
    for part in ["stage objects", "fingerprint ", "miss.jsonl"] {
        assert!(message.contains(part), "{part:?} not in {message}");
    }
}

#[test]
fn replay_of_a_missing_file_is_a_config_error() {
    let replay = replay(PathBuf::from("/nonexistent/cassette.jsonl"));
    let err = replay.build_planner_with_key(None).unwrap_err();
    assert!(
        err.to_string().contains("/nonexistent/cassette.jsonl"),
        "{err}"
    );
}
