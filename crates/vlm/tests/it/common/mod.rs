//! Test fixtures: the PlaceSameColor scene and planner builders over the fake VLM
//! server of `t2reward-fake-vlm`.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

pub mod scene;
pub mod tally;

use std::sync::Arc;
use std::time::Duration;

use t2reward_fake_vlm::{FakeVlm, Script};
use t2reward_vlm::config::{BackendKind, VlmConfig};
use t2reward_vlm::error::{ErrorKind, SetupError};
use t2reward_vlm::plan::Plan;
use t2reward_vlm::planner::SetupPlanner;
use t2reward_vlm::report::{SetupReport, StageSource};
use t2reward_vlm::stage::Stage;

/// Config for the `openai` backend at `url`, with fast retries.
pub fn openai_config(url: &str) -> VlmConfig {
    VlmConfig {
        backend: BackendKind::Openai,
        base_url: Some(url.to_owned()),
        model: Some(t2reward_fake_vlm::MODEL.to_owned()),
        timeout: Duration::from_secs(10),
        retries: 3,
        retry_base_delay: Duration::from_millis(5),
        retry_max_delay: Duration::from_millis(50),
        ..VlmConfig::default()
    }
}

/// A planner over the fake server.
pub fn openai_planner(url: &str) -> Arc<dyn SetupPlanner> {
    openai_planner_with(url, |_| {})
}

/// A planner over the fake server, its [`openai_config`] changed by `adjust`.
pub fn openai_planner_with(
    url: &str,
    adjust: impl FnOnce(&mut VlmConfig),
) -> Arc<dyn SetupPlanner> {
    let mut config = openai_config(url);
    adjust(&mut config);
    config.build_planner_with_key(None).unwrap()
}

/// A fake VLM server and a planner over it.
pub async fn fake_vlm_planner() -> (FakeVlm, Arc<dyn SetupPlanner>) {
    fake_vlm_planner_with(|_| {}).await
}

/// A fake VLM server and a planner over it, its [`openai_config`] changed by `adjust`.
pub async fn fake_vlm_planner_with(
    adjust: impl FnOnce(&mut VlmConfig),
) -> (FakeVlm, Arc<dyn SetupPlanner>) {
    let vlm = FakeVlm::start().await;
    let planner = openai_planner_with(&vlm.openai_url(), adjust);
    (vlm, planner)
}

/// A setup of the scene over a fake VLM scripted by `script`, which must fail: the
/// fake (to count what it was asked) and the error.
pub async fn failed_setup(script: impl FnOnce(&mut Script)) -> (FakeVlm, SetupError) {
    failed_setup_with(|_| {}, script).await
}

/// [`failed_setup`] with the planner's [`openai_config`] changed by `adjust`.
pub async fn failed_setup_with(
    adjust: impl FnOnce(&mut VlmConfig),
    script: impl FnOnce(&mut Script),
) -> (FakeVlm, SetupError) {
    let (vlm, planner) = fake_vlm_planner_with(adjust).await;
    vlm.script(script);
    let err = planner.plan(&scene::request()).await.unwrap_err();
    (vlm, err)
}

/// Per stage of `report`: the stage, its queries and where its result came from.
pub fn stages(report: &SetupReport) -> Vec<(Stage, u32, StageSource)> {
    report
        .stages
        .iter()
        .map(|s| (s.stage, s.queries, s.source))
        .collect()
}

/// Asserts that a setup failed with an error of `kind` naming `stage`.
pub fn assert_fails_at(err: &SetupError, kind: ErrorKind, stage: Stage) {
    assert_eq!((err.kind(), err.stage()), (kind, stage), "{err}");
}

/// Whether every stage of `report` came from `source`.
pub fn all_from(report: &SetupReport, source: StageSource) -> bool {
    report.stages.iter().all(|s| s.source == source)
}

/// The initial status (h0) of each subgoal of `plan`.
pub fn h0(plan: &Plan) -> Vec<bool> {
    plan.subgoals
        .iter()
        .map(|s| s.initially_satisfied)
        .collect()
}
