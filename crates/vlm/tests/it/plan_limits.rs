//! The VLM's plan is held to the request's limits before it is used or cached: too
//! many objects or subgoals are asked again, then fail as unreadable (INTERNAL) with
//! the answer quoted, before any later stage spends queries on them; an over-long
//! program goes back as a repair prompt. Nothing refused is cached.

use crate::common;

use common::scene;
use t2reward_fake_vlm::FakeStage;
use t2reward_vlm::error::{ErrorKind, SetupError};
use t2reward_vlm::plan::PlanLimits;
use t2reward_vlm::planner::SetupRequest;
use t2reward_vlm::stage::Stage;

/// The scene's request, its default limits changed by `adjust`.
fn limited(adjust: impl FnOnce(&mut PlanLimits)) -> SetupRequest {
    let mut request = scene::request();
    adjust(&mut request.limits);
    request
}

#[tokio::test]
async fn too_many_subgoals_fail_before_any_later_query_and_are_not_cached() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let request = limited(|l| l.max_subgoals = 2);
    let err = planner.plan(&request).await.unwrap_err();
    common::assert_fails_at(&err, ErrorKind::Internal, Stage::Subgoals);
    let message = err.to_string();
    assert!(message.contains("3 subgoals, at most 2"), "{message}");
    assert!(
        message.contains("1. The red cube is inside the red bowl."),
        "{message}"
    );
    assert_eq!(vlm.count(FakeStage::Subgoals), 2, "asked once more");
    assert_eq!(vlm.count(FakeStage::Status), 0);
    assert_eq!(vlm.count(FakeStage::Satisfied), 0);

    // The VLM keeps within the limit now; the refused plan was not cached.
    vlm.script(|s| s.subgoals.truncate(2));
    let outcome = planner.plan(&request).await.unwrap();
    assert_eq!(outcome.plan.subgoals.len(), 2);
    assert!(!outcome.report.cache_hit);
}

#[tokio::test]
async fn too_many_objects_fail_at_the_objects_stage() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let request = limited(|l| l.max_objects = 3);
    let err = planner.plan(&request).await.unwrap_err();
    common::assert_fails_at(&err, ErrorKind::Internal, Stage::Objects);
    assert!(err.to_string().contains("6 objects, at most 3"), "{err}");
    assert_eq!(vlm.count(FakeStage::Subgoals), 0);
}

#[tokio::test]
async fn an_over_long_program_is_sent_back_for_repair() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    // Room for `satisfied` (about 100 bytes), not for both functions.
    let request = limited(|l| l.max_affordance_bytes = 150);
    let err = planner.plan(&request).await.unwrap_err();
    let SetupError::AffordanceRejected {
        function, message, ..
    } = &err
    else {
        panic!("unexpected {err}");
    };
    assert_eq!(*function, "unsatisfied");
    assert!(message.contains("at most 150 allowed"), "{message}");
    assert_eq!(err.kind(), ErrorKind::Internal);
    assert!(vlm.count(FakeStage::Repair) > 0, "a repair prompt was sent");
}
