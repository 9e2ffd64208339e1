//! A repeated task over the same objects reuses the cached subgoals and programs: the
//! second setup asks only for the objects and the initial status.

use crate::common;

use common::scene;
use t2reward_fake_vlm::FakeStage;
use t2reward_vlm::report::StageSource;
use t2reward_vlm::stage::Stage;

#[tokio::test]
async fn cache_hit_skips_subgoal_and_affordance_stages() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let first = planner.plan(&scene::request()).await.unwrap();
    assert!(!first.report.cache_hit);
    assert_eq!(vlm.calls().len(), 12);

    let second = planner.plan(&scene::request()).await.unwrap();
    assert!(second.report.cache_hit);
    assert_eq!(second.plan, first.plan);
    // Only objects (2) and statuses (3) were asked again.
    assert_eq!(vlm.calls().len(), 17);
    assert_eq!(vlm.count(FakeStage::Subgoals), 1);
    assert_eq!(vlm.count(FakeStage::Satisfied), 3);
    assert_eq!(vlm.count(FakeStage::Unsatisfied), 3);
    assert_eq!(vlm.count(FakeStage::Status), 6);
    assert_eq!(
        common::stages(&second.report),
        [
            (Stage::Objects, 2, StageSource::Vlm),
            (Stage::Subgoals, 0, StageSource::Cache),
            (Stage::InitialStatus, 3, StageSource::Vlm),
            (Stage::Affordances, 0, StageSource::Cache),
        ]
    );
    assert_eq!(second.report.queries, 5);

    // Another task is a miss.
    let mut other = scene::request();
    other.task = "Put the red cube in the red bowl.".into();
    let third = planner.plan(&other).await.unwrap();
    assert!(!third.report.cache_hit);
    assert_eq!(vlm.count(FakeStage::Subgoals), 2);
}
