//! A repeated task over the same objects reuses the cached subgoals and programs, and
//! on the same first image its object list too: the second setup asks only for the
//! initial status.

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
    // Only the statuses (3, one per subgoal) were asked again: N queries.
    assert_eq!(vlm.calls().len(), 15);
    assert_eq!(vlm.count(FakeStage::Subgoals), 1);
    assert_eq!(vlm.count(FakeStage::Satisfied), 3);
    assert_eq!(vlm.count(FakeStage::Unsatisfied), 3);
    assert_eq!(vlm.count(FakeStage::Status), 6);
    assert_eq!(
        common::stages(&second.report),
        [
            (Stage::Objects, 0, StageSource::Cache),
            (Stage::Subgoals, 0, StageSource::Cache),
            (Stage::InitialStatus, 3, StageSource::Vlm),
            (Stage::Affordances, 0, StageSource::Cache),
        ]
    );
    assert_eq!(second.report.queries, 3);
    // Another first image asks for its objects again, and still finds the plan.
    let mut moved = scene::request();
    let mut pixels = image::RgbImage::from_pixel(640, 480, image::Rgb([1, 2, 3]));
    pixels.put_pixel(0, 0, image::Rgb([9, 9, 9]));
    let mut png = std::io::Cursor::new(Vec::new());
    pixels.write_to(&mut png, image::ImageFormat::Png).unwrap();
    moved.image = Some(t2reward_vlm::query::PromptImage::from_encoded(png.into_inner()).unwrap());
    let again = planner.plan(&moved).await.unwrap();
    assert_eq!(
        common::stages(&again.report)[0],
        (Stage::Objects, 2, StageSource::Vlm)
    );
    assert!(again.report.cache_hit);

    // Another task is a miss.
    let mut other = scene::request();
    other.task = "Put the red cube in the red bowl.".into();
    let third = planner.plan(&other).await.unwrap();
    assert!(!third.report.cache_hit);
    assert_eq!(vlm.count(FakeStage::Subgoals), 2);
}

#[tokio::test]
async fn a_failed_setup_keeps_the_stages_that_succeeded_for_its_retry() {
    // The affordance stage fails: no repairs, and relations the rules planner cannot
    // stand in for.
    let (vlm, planner) = common::fake_vlm_planner_with(|c| c.repair_attempts = 0).await;
    vlm.script(|s| {
        s.broken_satisfied = true;
        s.subgoals = scene::SUBGOALS
            .iter()
            .map(|sentence| sentence.replace("inside", "near"))
            .collect();
    });
    assert!(planner.plan(&scene::request()).await.is_err());
    assert_eq!(vlm.count(FakeStage::Subgoals), 1);

    // The retry asks again only for what failed and what depends on it.
    let asked_before = vlm.calls().len();
    let retried = planner.plan(&scene::request()).await.unwrap();
    assert_eq!(vlm.count(FakeStage::Subgoals), 1, "the subgoals were kept");
    let stages = common::stages(&retried.report);
    assert_eq!(stages[0], (Stage::Objects, 0, StageSource::Cache));
    assert_eq!(stages[1], (Stage::Subgoals, 0, StageSource::Cache));
    assert_eq!(
        stages[3].2,
        StageSource::Vlm,
        "the affordances are asked again"
    );
    assert!(!retried.report.cache_hit, "no whole plan was cached");
    assert_eq!(
        vlm.calls().len() - asked_before,
        retried.report.queries as usize
    );
}
