//! The VLM configuration the server fills from its file, environment and flags. What
//! it builds is in [`crate::factory`]. API keys come only from the environment
//! (`T2REWARD_VLM_API_KEY`), never from this struct.

use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::api_key::API_KEY_ENV;
use crate::circuit_breaker::BreakerConfig;

/// Which backend answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackendKind {
    /// The offline rules planner: no VLM (the default).
    #[default]
    Rules,
    /// An OpenAI-compatible chat-completions server.
    Openai,
    /// The Anthropic Messages API.
    Anthropic,
    /// Answers from a cassette, no network.
    Replay,
}

/// How the initial status is asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VqaMode {
    /// One yes/no query per subgoal, concurrently (the paper).
    #[default]
    PerSubgoal,
    /// One query listing every subgoal.
    Batched,
}

/// Which affordance language reference the affordance prompts show.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LanguageReference {
    /// Every rule with its explanation and examples (about 3,000 tokens).
    #[default]
    Full,
    /// Every built-in and rule in brief (about 400 tokens), for small contexts.
    Compact,
}

impl LanguageReference {
    /// The reference's text.
    pub const fn text(self) -> &'static str {
        match self {
            Self::Full => t2reward_affordance::LANGUAGE_REFERENCE,
            Self::Compact => t2reward_affordance::LANGUAGE_REFERENCE_COMPACT,
        }
    }
}

/// The name of the answer-length field in an OpenAI-style request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TokenLimitField {
    #[default]
    MaxTokens,
    MaxCompletionTokens,
}

impl TokenLimitField {
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::MaxTokens => "max_tokens",
            Self::MaxCompletionTokens => "max_completion_tokens",
        }
    }
}

/// VLM settings. Every field has a default (see [`VlmConfig::default`]); a config file
/// may give any subset. Durations are written like `"60s"` or `"500ms"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VlmConfig {
    /// Backend (`--vlm`): `rules` (default), `openai`, `anthropic`, `replay`.
    pub backend: BackendKind,
    /// Base URL (`--vlm-url`). Default `http://127.0.0.1:8000/v1` for `openai` (vLLM's
    /// default; the path ends before `/chat/completions`), `https://api.anthropic.com`
    /// for `anthropic`.
    pub base_url: Option<String>,
    /// Model (`--vlm-model`). Default `Qwen/Qwen2-VL-72B-Instruct` (the paper's) for
    /// `openai`, `claude-sonnet-4-5` for `anthropic`; for `replay`, the
    /// cassette's only model.
    pub model: Option<String>,
    /// Per-request timeout (`--vlm-timeout`), default 60 s.
    #[serde(with = "humantime_serde")]
    pub timeout: Duration,
    /// Answer length limit in tokens, default 1024.
    pub max_tokens: u32,
    /// The request field `max_tokens` goes in for `openai`: `max_tokens` (default;
    /// vLLM, SGLang, Ollama and most servers) or `max_completion_tokens` (OpenAI's
    /// newest models, which refuse `max_tokens`).
    pub token_limit_field: TokenLimitField,
    /// Sampling temperature sent with every request, default 0 (the most likely
    /// answer). Models that accept only their own default (OpenAI's reasoning models)
    /// need `temperature = 1`.
    pub temperature: f64,
    /// Retries of a request after 429, 5xx, a timeout or a connection error, default 3.
    pub retries: u32,
    /// Backoff before the first retry, doubling and jittered; default 500 ms.
    #[serde(with = "humantime_serde")]
    pub retry_base_delay: Duration,
    /// Longest single backoff, `Retry-After` included; default 10 s.
    #[serde(with = "humantime_serde")]
    pub retry_max_delay: Duration,
    /// Requests in flight per backend, default 8.
    pub concurrency: usize,
    /// The backend's circuit breaker (`[vlm.breaker]`): opens after `failures` (default
    /// 5) consecutive failed requests within `window` (default 60 s), then fails
    /// requests fast (UNAVAILABLE) for `cool_down` (default 30 s) before one trial
    /// request. `failures = 0` turns it off.
    pub breaker: BreakerConfig,
    /// Cassette file (`--vlm-cassette`): read by `replay`, written by a real backend
    /// when `record` is set.
    pub cassette: Option<PathBuf>,
    /// Record every answer into `cassette` (`--vlm-record`), default off.
    pub record: bool,
    /// Plans kept in the setup cache, default 1024; 0 disables it.
    pub cache_capacity: u64,
    /// Initial status per subgoal (default) or batched.
    pub vqa_mode: VqaMode,
    /// Repair prompts per affordance function after a compile error, default 2.
    pub repair_attempts: u32,
    /// Re-asks after an unreadable answer, default 1.
    pub answer_retries: u32,
    /// Directory of prompt templates overriding the built-in ones file by file.
    pub prompt_dir: Option<PathBuf>,
    /// The affordance language reference the affordance prompts show: `full`
    /// (default) or `compact`, for models with a context of 4k tokens or less.
    pub language_reference: LanguageReference,
}

impl Default for VlmConfig {
    fn default() -> Self {
        Self {
            backend: BackendKind::Rules,
            base_url: None,
            model: None,
            timeout: Duration::from_secs(60),
            max_tokens: 1024,
            token_limit_field: TokenLimitField::MaxTokens,
            temperature: 0.0,
            retries: 3,
            retry_base_delay: Duration::from_millis(500),
            retry_max_delay: Duration::from_secs(10),
            concurrency: 8,
            breaker: BreakerConfig::default(),
            cassette: None,
            record: false,
            cache_capacity: 1024,
            vqa_mode: VqaMode::PerSubgoal,
            language_reference: LanguageReference::Full,
            repair_attempts: 2,
            answer_retries: 1,
            prompt_dir: None,
        }
    }
}

/// The configuration cannot make a backend.
#[derive(Debug, thiserror::Error)]
pub enum VlmConfigError {
    #[error("the {backend} backend needs an API key in {API_KEY_ENV}")]
    MissingApiKey { backend: &'static str },
    #[error("the replay backend needs a cassette file (--vlm-cassette)")]
    MissingCassette,
    #[error("recording needs a cassette file (--vlm-cassette)")]
    RecordWithoutCassette,
    #[error("the rules planner cannot record or replay: choose openai or anthropic to record")]
    RulesCannotRecord,
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Prompts(#[from] crate::prompts::PromptError),
    #[error(transparent)]
    Cassette(#[from] crate::error::VlmError),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_partial_files() {
        let config: VlmConfig = serde_json::from_str("{}").unwrap();
        assert_eq!(config, VlmConfig::default());
        assert_eq!(config.backend, BackendKind::Rules);
        let config: VlmConfig = serde_json::from_str(
            r#"{"backend": "openai", "timeout": "2s", "vqa_mode": "batched", "model": "qwen"}"#,
        )
        .unwrap();
        assert_eq!(config.backend, BackendKind::Openai);
        assert_eq!(config.timeout, Duration::from_secs(2));
        assert_eq!(config.vqa_mode, VqaMode::Batched);
        assert_eq!(config.retries, 3);
        assert_eq!(config.breaker, BreakerConfig::default());
        assert!(serde_json::from_str::<VlmConfig>(r#"{"api_key": "x"}"#).is_err());
        let config: VlmConfig =
            serde_json::from_str(r#"{"breaker": {"failures": 2, "cool_down": "1500ms"}}"#).unwrap();
        assert_eq!(config.breaker.failures, 2);
        assert_eq!(config.breaker.cool_down, Duration::from_millis(1500));
        assert_eq!(config.breaker.window, Duration::from_secs(60));
        assert!(serde_json::from_str::<VlmConfig>(r#"{"breaker": {"open": true}}"#).is_err());
    }
}
