//! Transient failures are retried; lasting ones and unreadable answers fail with the
//! kind the server maps to a status code, naming the stage.

use crate::common;

use std::time::Duration;

use common::scene;
use t2reward_fake_vlm::{FakeStage, Fault};
use t2reward_vlm::error::{ErrorKind, SetupError, VlmError};
use t2reward_vlm::stage::Stage;

#[tokio::test]
async fn retries_on_429_then_succeeds() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    vlm.script(|s| {
        s.faults.extend([Fault::Status(429); 2]);
        s.retry_after = Some(0);
    });
    let outcome = planner.plan(&scene::request()).await.unwrap();
    assert_eq!(outcome.plan.subgoals.len(), 3);
    // The first call (the caption) was answered on its third attempt.
    assert_eq!(vlm.count(FakeStage::Caption), 3);
    assert_eq!(vlm.calls().len(), 14);
}

#[tokio::test]
async fn retries_on_500_run_out_as_unavailable() {
    let (vlm, err) = common::failed_setup(|s| s.faults.extend([Fault::Status(500); 10])).await;
    common::assert_fails_at(&err, ErrorKind::Unavailable, Stage::Objects);
    assert!(
        err.to_string().contains("HTTP 500 after 4 attempt(s)"),
        "{err}"
    );
    assert_eq!(vlm.calls().len(), 4, "one try and three retries");
}

#[tokio::test]
async fn garbage_after_retries_is_internal_with_a_quote() {
    let (vlm, err) = common::failed_setup(|s| s.garbage.push(FakeStage::Subgoals)).await;
    common::assert_fails_at(&err, ErrorKind::Internal, Stage::Subgoals);
    let SetupError::Unparseable {
        attempts, quote, ..
    } = &err
    else {
        panic!("unexpected {err}");
    };
    assert_eq!(*attempts, 2);
    assert_eq!(quote.chars().count(), 200);
    assert!(quote.starts_with("I am a teapot."));
    assert!(err.to_string().contains("I am a teapot."), "{err}");
    assert_eq!(vlm.count(FakeStage::Subgoals), 2, "asked once more");
    let retry = &vlm
        .calls()
        .into_iter()
        .filter(|c| c.stage == FakeStage::Subgoals)
        .nth(1)
        .unwrap();
    assert!(retry.user.contains("could not be read"));
}

#[tokio::test]
async fn unreachable_server_is_unavailable() {
    // A port that was just free: nothing listens there.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", listener.local_addr().unwrap());
    drop(listener);
    let planner = common::openai_planner(&url);
    let err = planner.plan(&scene::request()).await.unwrap_err();
    common::assert_fails_at(&err, ErrorKind::Unavailable, Stage::Objects);
}

#[tokio::test]
async fn the_deadline_bounds_the_setup_and_names_the_stage() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    vlm.script(|s| {
        s.delay.insert(FakeStage::Subgoals, Duration::from_secs(5));
    });
    let mut request = scene::request();
    request.deadline = tokio::time::Instant::now() + Duration::from_millis(400);
    let err = planner.plan(&request).await.unwrap_err();
    common::assert_fails_at(&err, ErrorKind::DeadlineExceeded, Stage::Subgoals);
}

#[tokio::test]
async fn a_slow_answer_hits_the_request_timeout() {
    let (vlm, err) = common::failed_setup_with(
        |c| {
            c.timeout = Duration::from_millis(100);
            c.retries = 1;
        },
        |s| {
            s.delay.insert(FakeStage::Caption, Duration::from_secs(5));
        },
    )
    .await;
    assert_eq!(err.kind(), ErrorKind::DeadlineExceeded);
    assert!(
        matches!(
            err,
            SetupError::Backend {
                stage: Stage::Objects,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(vlm.count(FakeStage::Caption), 2);
}

#[tokio::test]
async fn a_connection_dropped_mid_answer_is_retried() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    vlm.script(|s| s.faults.push_back(Fault::CutShort));
    let outcome = planner.plan(&scene::request()).await.unwrap();
    assert_eq!(outcome.plan.subgoals.len(), 3);
    assert_eq!(
        vlm.count(FakeStage::Caption),
        2,
        "the cut answer was asked again"
    );
}

#[tokio::test]
async fn connections_that_keep_dropping_are_unavailable() {
    let (_vlm, err) = common::failed_setup(|s| s.outage = Some(Fault::CutShort)).await;
    common::assert_fails_at(&err, ErrorKind::Unavailable, Stage::Objects);
    assert!(
        matches!(
            err,
            SetupError::Backend {
                source: VlmError::Unreachable { attempts: 4, .. },
                ..
            }
        ),
        "{err}"
    );
}

#[tokio::test]
async fn a_body_that_is_not_json_is_internal_with_a_quote() {
    let (vlm, err) = common::failed_setup(|s| s.outage = Some(Fault::NotJson)).await;
    assert_eq!(err.kind(), ErrorKind::Internal);
    assert!(err.to_string().contains("502 Bad Gateway"), "{err}");
    assert_eq!(vlm.requests(), 1, "a malformed answer is not retried");
}

#[tokio::test]
async fn a_batched_status_with_the_wrong_count_is_internal_with_a_quote() {
    let (vlm, err) = common::failed_setup_with(
        |c| c.vqa_mode = t2reward_vlm::config::VqaMode::Batched,
        |s| s.batched_answers = Some(2),
    )
    .await;
    common::assert_fails_at(&err, ErrorKind::Internal, Stage::InitialStatus);
    let message = err.to_string();
    assert!(
        message.contains("2 numbered answers for 3 subgoals"),
        "{message}"
    );
    assert!(message.contains("1. No\\n2. No"), "{message}");
    assert_eq!(vlm.count(FakeStage::BatchedStatus), 2, "asked once more");
}

#[tokio::test]
async fn a_failing_stage_ends_the_one_beside_it() {
    let (vlm, err) = common::failed_setup(|s| {
        s.garbage.push(FakeStage::Status);
        s.delay.insert(FakeStage::Satisfied, Duration::from_secs(5));
    })
    .await;
    common::assert_fails_at(&err, ErrorKind::Internal, Stage::InitialStatus);
    // The affordance stage was still waiting 5 s for its first answers; dropped with
    // the failed setup, it never asked for the second function.
    assert_eq!(vlm.count(FakeStage::Unsatisfied), 0);
}
