//! Recording a real backend's answers into a cassette, then replaying them: the same
//! plan with no HTTP call; a query the cassette lacks fails clearly.

use crate::common;

use std::path::PathBuf;

use common::scene;
use t2reward_fake_vlm::FakeVlm;
use t2reward_vlm::config::{BackendKind, VlmConfig};
use t2reward_vlm::error::ErrorKind;
use t2reward_vlm::stage::Stage;

fn cassette_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("t2reward-vlm-cassette-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    let _ = std::fs::remove_file(&path);
    path
}

#[tokio::test]
async fn record_then_replay_gives_the_same_plan_without_http() {
    let path = cassette_path("record-replay.jsonl");
    let vlm = FakeVlm::start().await;
    let record = VlmConfig {
        cassette: Some(path.clone()),
        record: true,
        ..common::openai_config(&vlm.openai_url())
    };
    let recorded = record
        .build_planner_with_key(None)
        .unwrap()
        .plan(&scene::request())
        .await
        .unwrap();
    assert_eq!(recorded.report.backend, "record");
    let lines = std::fs::read_to_string(&path).unwrap().lines().count();
    assert_eq!(lines, 12);
    let http_calls = vlm.calls().len();

    let replay = VlmConfig {
        backend: BackendKind::Replay,
        cassette: Some(path.clone()),
        ..VlmConfig::default()
    };
    let planner = replay.build_planner_with_key(None).unwrap();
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
    let path = cassette_path("miss.jsonl");
    let vlm = FakeVlm::start().await;
    let record = VlmConfig {
        cassette: Some(path.clone()),
        record: true,
        ..common::openai_config(&vlm.openai_url())
    };
    record
        .build_planner_with_key(None)
        .unwrap()
        .plan(&scene::request())
        .await
        .unwrap();

    let replay = VlmConfig {
        backend: BackendKind::Replay,
        cassette: Some(path.clone()),
        ..VlmConfig::default()
    };
    let planner = replay.build_planner_with_key(None).unwrap();
    let mut request = scene::request();
    request.task = "Stack the blocks in the order red, green, blue".into();
    let err = planner.plan(&request).await.unwrap_err();
    assert_eq!(err.kind(), ErrorKind::FailedPrecondition);
    // The caption prompt does not mention the task, so the first miss is the list.
    assert_eq!(err.stage(), Stage::Objects);
    let message = err.to_string();
    assert!(message.contains("stage objects"), "{message}");
    assert!(message.contains("fingerprint "), "{message}");
    assert!(message.contains("miss.jsonl"), "{message}");
}

#[test]
fn replay_of_a_missing_file_is_a_config_error() {
    let replay = VlmConfig {
        backend: BackendKind::Replay,
        cassette: Some(PathBuf::from("/nonexistent/cassette.jsonl")),
        ..VlmConfig::default()
    };
    let err = replay.build_planner_with_key(None).unwrap_err();
    assert!(
        err.to_string().contains("/nonexistent/cassette.jsonl"),
        "{err}"
    );
}
