//! The pipeline records its queries, setup and re-check durations and cache hits under
//! the documented names with bounded labels, whichever planner provides the stages.

use crate::common;

use std::time::Duration;

use common::scene;
use common::tally::Tally;
use t2reward_vlm::plan::PlanLimits;
use t2reward_vlm::planner::{RecheckRequest, SetupPlanner};
use t2reward_vlm::rules::RulesPlanner;

#[tokio::test]
async fn queries_setups_and_cache_are_counted() {
    let tally = Tally::default();
    // The test runtime is single-threaded, so the thread-local recorder sees every
    // task of the setup.
    let _guard = metrics::set_default_local_recorder(&tally);
    let (_vlm, planner) = common::fake_vlm_planner().await;
    planner.plan(&scene::request()).await.unwrap();
    planner.plan(&scene::request()).await.unwrap();

    let seen = tally.counts();
    let get = |key: &str| seen.get(key).copied().unwrap_or(0);
    assert_eq!(
        get("t2reward_vlm_queries_total{backend=openai,outcome=ok,stage=objects}"),
        2,
        "the second setup takes the first one's object list from the cache"
    );
    assert_eq!(
        get("t2reward_vlm_queries_total{backend=openai,outcome=ok,stage=subgoals}"),
        1
    );
    assert_eq!(
        get("t2reward_vlm_queries_total{backend=openai,outcome=ok,stage=initial_status}"),
        6
    );
    assert_eq!(
        get("t2reward_vlm_queries_total{backend=openai,outcome=ok,stage=affordances}"),
        6
    );
    assert_eq!(
        get("t2reward_vlm_query_duration_seconds{backend=openai,stage=affordances}"),
        6
    );
    assert_eq!(get("t2reward_setup_duration_seconds{outcome=ok}"), 2);
    assert_eq!(get("t2reward_setup_cache_misses_total{}"), 1);
    assert_eq!(get("t2reward_setup_cache_hits_total{}"), 1);
    // Nothing else: the label values stay within stages, backends and outcomes.
    assert_eq!(seen.len(), 11, "{seen:#?}");
}

#[tokio::test]
async fn rules_setups_and_rechecks_are_timed_by_outcome() {
    let tally = Tally::default();
    let _guard = metrics::set_default_local_recorder(&tally);
    let planner = RulesPlanner::new();
    let mut request = scene::request();
    request.task = "Put the red cube in the red bowl".into();
    request
        .initial_detections
        .retain(|d| d.label == "red cube" || d.label == "red bowl");
    let plan = planner.plan(&request).await.unwrap().plan;
    let recheck = RecheckRequest {
        task: request.task.clone(),
        image: scene::image(),
        image_size: request.image_size,
        plan,
        boxes: scene::detections(),
        limits: PlanLimits::default(),
        deadline: tokio::time::Instant::now() + Duration::from_secs(30),
    };
    assert!(planner.recheck(&recheck).await.unwrap().changed);
    request.task = "Juggle the bowls".into();
    planner.plan(&request).await.unwrap_err();

    let seen = tally.counts();
    let get = |key: &str| seen.get(key).copied().unwrap_or(0);
    assert_eq!(get("t2reward_setup_duration_seconds{outcome=ok}"), 2);
    assert_eq!(
        get("t2reward_setup_duration_seconds{outcome=invalid_argument}"),
        1
    );
    // No VLM, no cache: nothing else is recorded.
    assert_eq!(seen.len(), 2, "{seen:#?}");
}
