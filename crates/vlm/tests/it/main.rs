//! The integration tests of t2reward-vlm as one binary (one link instead of one per
//! file), a module per behaviour; `common` holds the fixtures and the fake VLM setup.

#![allow(clippy::expect_used, clippy::panic, clippy::unwrap_used)]

mod common;

mod affordance_repair;
mod anthropic;
mod cassette;
mod circuit_breaker;
mod metrics;
mod overrides;
mod plan_limits;
mod recheck;
mod retries;
mod rules_demo_tasks;
mod rules_phrasings;
mod setup_cache;
mod setup_plan;
mod vqa_concurrency;
