//! The server's integration tests, one module per behaviour, in one binary: one link of
//! tonic, hyper, reqwest and the rest instead of one per file. Each test starts its own
//! server on 127.0.0.1:0. Tests that read process-wide metrics exactly run the real
//! binary as a child process, since every in-process server shares one recorder.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

mod abuse;
mod auth_tokens;
mod frames_to_rewards;
mod health_serving;
mod invalid_frames;
mod limits_exceeded;
mod metrics_scrape;
mod open_validation;
mod recheck_revises_plan;
mod reflection_lists_services;
mod registry_limit;
mod relabel;
mod sigterm_drain;
mod soak;
mod step_batch;
mod tls_serving;
mod unknown_episode_not_found;
mod vlm_breaker;
mod vlm_faults;
