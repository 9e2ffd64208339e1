//! VLM backends, prompt rendering, answer parsing and the episode setup pipeline
//! (paper Section 3.1 and the appendix prompts).
//!
//! The server builds one [`SetupPlanner`] per configured backend from a [`VlmConfig`]
//! ([`VlmConfig::build_planner`], in [`factory`]) and calls [`SetupPlanner::plan`] from OpenEpisode and
//! [`SetupPlanner::recheck`] from Recheck. Every error has a stable [`ErrorKind`] that
//! maps to one gRPC code and names the [`Stage`] that failed.
//!
//! - The setup pipeline (`pipeline`, crate-private) is the one place where client
//!   [`PlanOverrides`] skip stages and are checked, per-subgoal overrides are matched
//!   to the subgoals, the bounded [`SetupCache`] skips subgoals and affordances for a
//!   repeated task, the caller's deadline bounds every stage, stage reports are
//!   written and setup durations recorded. Planners provide only the stages.
//! - [`VlmPlanner`]'s stages ask a [`VlmBackend`]: objects (caption, then the
//!   task-relevant objects, matched to the initial detections' labels), subgoals
//!   (numbered, matched to the objects), then the initial status (yes/no per subgoal,
//!   concurrent, or one batched query) and the affordance programs (satisfied, then
//!   unsatisfied showing it; each compiled by `t2reward-affordance`, compile errors sent
//!   back as repair prompts) side by side.
//! - Backends: [`OpenAiBackend`] (OpenAI-compatible chat completions),
//!   [`AnthropicBackend`] (Messages API), [`RecordingBackend`] and [`ReplayBackend`]
//!   (a JSONL cassette keyed by [`VlmQuery::fingerprint`]). HTTP backends retry 429,
//!   5xx, timeouts and connection errors with jittered exponential backoff, honour
//!   `Retry-After`, limit their requests in flight, and fail fast behind a circuit
//!   breaker ([`BreakerConfig`]) after consecutive failures.
//! - [`RulesPlanner`] is not a VLM: a deterministic offline planner over a controlled
//!   task language (the demo tasks of docs/demo-tasks.md), the default when no VLM is
//!   configured.
//! - [`PromptSet`]: the templates of this crate's `prompts/`, embedded with the
//!   affordance language reference and overridable from a directory; their hash is the
//!   prompt version in cache keys and fingerprints.
//! - [`parse`]: readers for real-world answers; [`label_match`]: names to labels.
//! - [`set_of_mark`]: numbered boxes drawn on an image for the re-check.
//! - [`metrics`]: `t2reward_vlm_queries_total`, `t2reward_vlm_query_duration_seconds`,
//!   `t2reward_setup_duration_seconds`, `t2reward_setup_cache_{hits,misses}_total`,
//!   `t2reward_vlm_breaker_state`, `t2reward_vlm_breaker_opens_total`.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod affordance_check;
pub mod anthropic;
pub mod api_key;
pub mod backend;
pub mod cassette;
pub mod circuit_breaker;
pub mod config;
pub mod error;
pub mod factory;
pub mod fingerprint;
mod http_transport;
pub mod label_match;
pub mod metrics;
pub mod openai;
pub mod parse;
mod pipeline;
pub mod plan;
mod plan_check;
pub mod planner;
pub mod prompts;
pub mod query;
mod redact;
pub mod report;
pub mod rules;
pub mod set_of_mark;
pub mod setup_cache;
pub mod stage;
mod stage_run;
pub mod vlm_planner;

pub use anthropic::AnthropicBackend;
pub use api_key::{API_KEY_ENV, ApiKey};
pub use backend::VlmBackend;
pub use cassette::{RecordingBackend, ReplayBackend};
pub use circuit_breaker::{BreakerConfig, BreakerState};
pub use config::{BackendKind, VlmConfig, VlmConfigError, VqaMode};
pub use error::{ErrorKind, SetupError, VlmError};
pub use openai::OpenAiBackend;
pub use plan::{Plan, PlanLimits, PlanOverrides, Subgoal, SubgoalSpec};
pub use planner::{RecheckOutcome, RecheckRequest, SetupOutcome, SetupPlanner, SetupRequest};
pub use prompts::PromptSet;
pub use query::{ImageFormatError, PromptImage, VlmQuery};
pub use report::{SetupReport, StageReport, StageSource};
pub use rules::RulesPlanner;
pub use setup_cache::{CacheStats, SetupCache};
pub use stage::Stage;
pub use vlm_planner::{PipelineOptions, VlmPlanner};
