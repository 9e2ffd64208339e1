//! Client plan overrides skip their stages; invalid ones are INVALID_ARGUMENT naming
//! the stage.

use crate::common;

use common::scene;
use t2reward_fake_vlm::{FakeStage, satisfied_program};
use t2reward_vlm::error::ErrorKind;
use t2reward_vlm::plan::{PlanOverrides, SubgoalSpec};
use t2reward_vlm::report::StageSource;
use t2reward_vlm::stage::Stage;

fn spec() -> SubgoalSpec {
    SubgoalSpec {
        text: "The red cube is inside the red bowl.".into(),
        target: "red cube".into(),
        references: vec!["red bowl".into()],
    }
}

#[tokio::test]
async fn a_fully_overridden_plan_needs_no_vlm_and_no_image() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let mut request = scene::request();
    request.image = None;
    request.overrides = PlanOverrides {
        objects: vec!["red cube".into(), "red bowl".into()],
        subgoals: vec![spec()],
        initial_status: vec![true],
        affordances: vec![satisfied_program("red bowl")],
    };
    let outcome = planner.plan(&request).await.unwrap();
    assert!(vlm.calls().is_empty());
    assert!(
        common::all_from(&outcome.report, StageSource::Override),
        "{:?}",
        outcome.report.stages
    );
    assert!(outcome.plan.subgoals[0].initially_satisfied);
}

#[tokio::test]
async fn subgoal_overrides_skip_only_their_stage() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let mut request = scene::request();
    request.overrides.subgoals = vec![spec()];
    request.overrides.objects = vec!["red cube".into(), "red bowl".into()];
    let outcome = planner.plan(&request).await.unwrap();
    assert_eq!(vlm.count(FakeStage::Subgoals), 0);
    assert_eq!(vlm.count(FakeStage::Caption), 0);
    assert_eq!(vlm.count(FakeStage::Status), 1);
    assert_eq!(vlm.count(FakeStage::Satisfied), 1);
    assert!(!outcome.report.cache_hit);
}

#[tokio::test]
async fn invalid_overrides_are_invalid_argument() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let objects = vec!["red cube".to_owned(), "red bowl".to_owned()];

    let mut unknown = scene::request();
    unknown.overrides.objects = objects.clone();
    unknown.overrides.subgoals = vec![SubgoalSpec {
        target: "blue cube".into(),
        ..spec()
    }];
    let err = planner.plan(&unknown).await.unwrap_err();
    common::assert_fails_at(&err, ErrorKind::InvalidArgument, Stage::Subgoals);
    assert!(err.to_string().contains("\"blue cube\""), "{err}");

    let mut lengths = scene::request();
    lengths.overrides.objects = objects.clone();
    lengths.overrides.subgoals = vec![spec()];
    lengths.overrides.initial_status = vec![true, false];
    let err = planner.plan(&lengths).await.unwrap_err();
    common::assert_fails_at(&err, ErrorKind::InvalidArgument, Stage::InitialStatus);

    let mut broken = scene::request();
    broken.overrides.objects = objects.clone();
    broken.overrides.subgoals = vec![spec()];
    broken.overrides.initial_status = vec![false];
    broken.overrides.affordances =
        vec!["def satisfied(boxes):\n    return boxes[\"plate\"]".into()];
    let err = planner.plan(&broken).await.unwrap_err();
    common::assert_fails_at(&err, ErrorKind::InvalidArgument, Stage::Affordances);
    assert!(err.to_string().contains("subgoal 0: 2:"), "{err}");

    let mut duplicate = scene::request();
    duplicate.overrides.objects = vec!["red cube".into(), "red cube".into()];
    let err = planner.plan(&duplicate).await.unwrap_err();
    common::assert_fails_at(&err, ErrorKind::InvalidArgument, Stage::Objects);

    let mut no_image = scene::request();
    no_image.image = None;
    let err = planner.plan(&no_image).await.unwrap_err();
    common::assert_fails_at(&err, ErrorKind::InvalidArgument, Stage::Objects);
    assert!(vlm.calls().is_empty());
}
