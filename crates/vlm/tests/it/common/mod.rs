//! Test fixtures: the PlaceSameColor scene and planner builders over the fake VLM
//! server of `t2reward-fake-vlm`.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

pub mod scene;
pub mod tally;

use std::sync::Arc;
use std::time::Duration;

use t2reward_vlm::config::{BackendKind, VlmConfig};
use t2reward_vlm::planner::SetupPlanner;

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
    openai_config(url).build_planner_with_key(None).unwrap()
}
