//! A faulty VLM behind the real server: each fault ends OpenEpisode with its documented
//! status before the client's deadline (slow: DEADLINE_EXCEEDED naming the stage;
//! 500, 429, dropped connections: UNAVAILABLE; garbage: INTERNAL quoting the answer; a
//! plan of the wrong size: INVALID_ARGUMENT or INTERNAL), and leaves the server
//! healthy: health SERVING, an episode opened before the fault streams on, and a new
//! episode opens once the VLM recovers.
//!
//! Every call carries a `grpc-timeout`. The server's transport answers CANCELLED once
//! that runs out, so a call that ends with the documented code ended within it.

use crate::common;

use std::time::Duration;

use common::vlm_scene::{DEADLINE, VlmScene};
use t2reward_fake_vlm::{FakeStage, Fault};
use t2reward_proto::v1 as pb;
use tonic::Code;

#[tokio::test]
async fn a_slow_vlm_ends_with_deadline_exceeded_naming_the_stage() {
    let mut scene = VlmScene::start().await;
    scene.vlm.script(|s| {
        s.delay.insert(FakeStage::Subgoals, Duration::from_secs(30));
    });
    let message = scene
        .open_fails(
            Duration::from_millis(1500),
            Code::DeadlineExceeded,
            "setup_deadline_exceeded",
        )
        .await;
    assert!(
        message.contains("stage subgoals: the setup deadline ran out"),
        "{message}"
    );
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn server_errors_end_with_unavailable() {
    let mut scene = VlmScene::start().await;
    scene.vlm.script(|s| s.outage = Some(Fault::Status(500)));
    let message = scene
        .open_fails(DEADLINE, Code::Unavailable, "vlm_unavailable")
        .await;
    assert!(
        message.contains("stage objects: openai answered HTTP 500 after 3 attempt(s)"),
        "{message}"
    );
    assert_eq!(scene.vlm.requests(), 3, "one try and two retries");
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn rate_limits_end_with_unavailable() {
    let mut scene = VlmScene::start().await;
    scene.vlm.script(|s| {
        s.outage = Some(Fault::Status(429));
        s.retry_after = Some(0);
    });
    let message = scene
        .open_fails(DEADLINE, Code::Unavailable, "vlm_unavailable")
        .await;
    assert!(message.contains("HTTP 429 after 3 attempt(s)"), "{message}");
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn connections_dropped_mid_answer_end_with_unavailable() {
    let mut scene = VlmScene::start().await;
    scene.vlm.script(|s| s.outage = Some(Fault::CutShort));
    let message = scene
        .open_fails(DEADLINE, Code::Unavailable, "vlm_unavailable")
        .await;
    assert!(
        message.contains("is unreachable after 3 attempt(s)"),
        "{message}"
    );
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn a_dropped_connection_that_recovers_on_retry_still_opens_the_episode() {
    let mut scene = VlmScene::start().await;
    scene.vlm.script(|s| {
        s.faults.extend([Fault::CutShort, Fault::Status(503)]);
    });
    let opened = scene.open(DEADLINE).await.unwrap();
    assert_eq!(opened.plan.unwrap().subgoals.len(), 3);
    assert_eq!(scene.vlm.count(FakeStage::Caption), 3);
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn garbage_ends_with_internal_quoting_the_answer() {
    let mut scene = VlmScene::start().await;
    scene.vlm.script(|s| s.garbage.push(FakeStage::Subgoals));
    let message = scene
        .open_fails(DEADLINE, Code::Internal, "vlm_answer_unusable")
        .await;
    assert!(
        message.contains("stage subgoals: unreadable answer after 2 attempt(s)"),
        "{message}"
    );
    assert!(
        message.contains("answer began: \"I am a teapot. I am a teapot."),
        "{message}"
    );
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn a_body_that_is_not_json_ends_with_internal_quoting_it() {
    let mut scene = VlmScene::start().await;
    scene.vlm.script(|s| s.outage = Some(Fault::NotJson));
    let message = scene
        .open_fails(DEADLINE, Code::Internal, "vlm_answer_unusable")
        .await;
    assert!(
        message.contains("malformed response: not JSON"),
        "{message}"
    );
    assert!(message.contains("502 Bad Gateway"), "{message}");
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn subgoals_that_do_not_match_the_clients_statuses_are_invalid_argument() {
    let mut scene = VlmScene::start().await;
    // The client gives h0 for two subgoals; the VLM writes three.
    let mut request = common::place_same_color_episode();
    request.plan = Some(pb::PlanOverrides {
        initial_status: vec![false, false],
        ..Default::default()
    });
    let status = scene
        .client
        .open_episode(common::with_deadline(request, DEADLINE))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{}", status.message());
    assert!(
        status
            .message()
            .contains("stage initial_status: 2 initial statuses given for 3 subgoals"),
        "{}",
        status.message()
    );
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn more_subgoals_than_the_limit_end_with_internal() {
    let mut scene = VlmScene::start_with(|c| c.limits.max_subgoals = 2).await;
    let message = scene
        .open_fails(DEADLINE, Code::Internal, "vlm_answer_unusable")
        .await;
    assert!(
        message.contains("stage subgoals: unreadable answer after 2 attempt(s)")
            && message.contains("3 subgoals, at most 2"),
        "{message}"
    );
    assert!(
        message.contains("answer began: \"1. The red cube is inside the red bowl."),
        "{message}"
    );
    assert_eq!(
        scene.vlm.count(FakeStage::Status) + scene.vlm.count(FakeStage::Satisfied),
        0,
        "no query was spent on a plan over the limit"
    );
    scene.assert_healthy().await;
    // Back within the limit, the same server plans again.
    scene.vlm.script(|s| s.subgoals.truncate(2));
    let opened = scene.open(DEADLINE).await.unwrap();
    assert_eq!(opened.plan.unwrap().subgoals.len(), 2);
    scene.server.shutdown().await;
}

#[tokio::test]
async fn a_wrong_number_of_batched_answers_ends_with_internal_quoting_it() {
    let mut scene = VlmScene::start_with(|c| {
        c.vlm.vqa_mode = t2reward_vlm::config::VqaMode::Batched;
    })
    .await;
    scene.vlm.script(|s| s.batched_answers = Some(5));
    let message = scene
        .open_fails(DEADLINE, Code::Internal, "vlm_answer_unusable")
        .await;
    assert!(
        message.contains("stage initial_status")
            && message.contains("5 numbered answers for 3 subgoals"),
        "{message}"
    );
    assert!(
        message.contains("1. No\\n2. No\\n3. Yes\\n4. No\\n5. No"),
        "{message}"
    );
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn a_slow_recheck_ends_with_deadline_exceeded_within_the_calls_deadline() {
    let mut scene = VlmScene::start().await;
    let id = scene.open(DEADLINE).await.unwrap().episode_id;
    scene.vlm.script(|s| {
        s.delay.insert(FakeStage::Recheck, Duration::from_secs(30));
    });
    let request = pb::RecheckRequest {
        episode_id: id,
        image: common::png(640, 480),
        detections: Vec::new(),
    };
    let status = scene
        .client
        .recheck(common::with_deadline(request, Duration::from_millis(1500)))
        .await
        .unwrap_err();
    assert_eq!(
        status.code(),
        Code::DeadlineExceeded,
        "{}",
        status.message()
    );
    assert!(
        status
            .message()
            .contains("stage recheck: the setup deadline ran out"),
        "{}",
        status.message()
    );
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}
