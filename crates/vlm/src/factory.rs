//! Builds what a [`VlmConfig`] names: the backend (wrapped for recording when asked),
//! the prompt set, and the planner over them, the VLM pipeline or the rules planner.
//! The configuration itself knows nothing of planners; this module is the one place
//! that puts them together.

use std::sync::Arc;

use crate::anthropic::AnthropicBackend;
use crate::api_key::ApiKey;
use crate::backend::Sampling;
use crate::backend::VlmBackend;
use crate::cassette::{RecordingBackend, ReplayBackend};
use crate::config::TokenLimitField;
use crate::config::{BackendKind, VlmConfig, VlmConfigError};
use crate::http_transport::{HttpTransport, RetryPolicy};
use crate::openai::OpenAiBackend;
use crate::planner::SetupPlanner;
use crate::prompts::PromptSet;
use crate::rules::RulesPlanner;
use crate::vlm_planner::{PipelineOptions, VlmPlanner};

impl VlmConfig {
    /// The backend this config names, wrapped for recording when asked; `None` for
    /// `rules`, which is not a VLM. The API key comes from `T2REWARD_VLM_API_KEY`.
    pub fn build_backend(&self) -> Result<Option<Arc<dyn VlmBackend>>, VlmConfigError> {
        self.build_backend_with_key(ApiKey::from_env())
    }

    /// [`build_backend`](Self::build_backend) with the API key given.
    pub fn build_backend_with_key(
        &self,
        api_key: Option<ApiKey>,
    ) -> Result<Option<Arc<dyn VlmBackend>>, VlmConfigError> {
        let retry = RetryPolicy {
            retries: self.retries,
            base_delay: self.retry_base_delay,
            max_delay: self.retry_max_delay,
        };
        let transport = |name| {
            HttpTransport::new(name, self.timeout, retry, self.concurrency, self.breaker)
                .map_err(|err| VlmConfigError::Invalid(format!("HTTP client: {err}")))
        };
        let backend: Arc<dyn VlmBackend> = match self.backend {
            BackendKind::Rules => {
                if self.record {
                    return Err(VlmConfigError::RulesCannotRecord);
                }
                return Ok(None);
            }
            BackendKind::Replay => {
                let path = self
                    .cassette
                    .clone()
                    .ok_or(VlmConfigError::MissingCassette)?;
                let model = self.model.clone().unwrap_or_default();
                return Ok(Some(Arc::new(ReplayBackend::load(path, &model)?)));
            }
            BackendKind::Openai => Arc::new(
                OpenAiBackend::new(
                    self.base_url
                        .as_deref()
                        .unwrap_or("http://127.0.0.1:8000/v1"),
                    self.model
                        .clone()
                        .unwrap_or_else(|| "Qwen/Qwen2-VL-72B-Instruct".to_owned()),
                    Sampling {
                        max_tokens: self.max_tokens,
                        token_limit_field: self.token_limit_field,
                        temperature: self.temperature,
                    },
                    api_key.as_ref(),
                    transport("openai")?,
                )
                .map_err(VlmConfigError::Invalid)?,
            ),
            BackendKind::Anthropic => {
                let key = api_key.ok_or(VlmConfigError::MissingApiKey {
                    backend: "anthropic",
                })?;
                Arc::new(
                    AnthropicBackend::new(
                        self.base_url
                            .as_deref()
                            .unwrap_or("https://api.anthropic.com"),
                        self.model
                            .clone()
                            .unwrap_or_else(|| "claude-sonnet-4-5".to_owned()),
                        Sampling {
                            max_tokens: self.max_tokens,
                            token_limit_field: TokenLimitField::MaxTokens,
                            temperature: self.temperature,
                        },
                        &key,
                        transport("anthropic")?,
                    )
                    .map_err(VlmConfigError::Invalid)?,
                )
            }
        };
        if !self.record {
            return Ok(Some(backend));
        }
        let path = self
            .cassette
            .clone()
            .ok_or(VlmConfigError::RecordWithoutCassette)?;
        Ok(Some(Arc::new(RecordingBackend::open(backend, path)?)))
    }

    /// The prompt templates: built in, overridden from `prompt_dir` when set.
    pub fn prompts(&self) -> Result<PromptSet, VlmConfigError> {
        let prompts = match &self.prompt_dir {
            Some(dir) => PromptSet::with_overrides(dir)?,
            None => PromptSet::embedded()?,
        };
        Ok(prompts.with_language_reference(self.language_reference))
    }

    /// The planner this config names: the VLM pipeline over the backend, or the rules
    /// planner.
    pub fn build_planner(&self) -> Result<Arc<dyn SetupPlanner>, VlmConfigError> {
        self.build_planner_with_key(ApiKey::from_env())
    }

    /// [`build_planner`](Self::build_planner) with the API key given.
    pub fn build_planner_with_key(
        &self,
        api_key: Option<ApiKey>,
    ) -> Result<Arc<dyn SetupPlanner>, VlmConfigError> {
        match self.build_backend_with_key(api_key)? {
            None => Ok(Arc::new(RulesPlanner::new())),
            Some(backend) => Ok(Arc::new(VlmPlanner::new(
                backend,
                self.prompts()?,
                PipelineOptions::from_config(self),
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_is_the_default_planner() {
        let planner = VlmConfig::default().build_planner().unwrap();
        assert_eq!(planner.backend(), "rules");
    }

    #[test]
    fn the_api_key_never_shows_in_debug_output() {
        let config = VlmConfig {
            backend: BackendKind::Openai,
            ..VlmConfig::default()
        };
        let backend = config
            .build_backend_with_key(Some(ApiKey::new("sk-very-secret")))
            .unwrap()
            .unwrap();
        let printed = format!("{backend:?} {config:?}");
        assert!(!printed.contains("very-secret"), "{printed}");
        let anthropic = VlmConfig {
            backend: BackendKind::Anthropic,
            ..VlmConfig::default()
        };
        let backend = anthropic
            .build_backend_with_key(Some(ApiKey::new("sk-very-secret")))
            .unwrap()
            .unwrap();
        assert!(!format!("{backend:?}").contains("very-secret"));
    }

    #[test]
    fn replay_and_record_need_a_cassette() {
        let replay = VlmConfig {
            backend: BackendKind::Replay,
            ..VlmConfig::default()
        };
        assert!(matches!(
            replay.build_backend(),
            Err(VlmConfigError::MissingCassette)
        ));
        let record = VlmConfig {
            backend: BackendKind::Openai,
            record: true,
            ..VlmConfig::default()
        };
        assert!(matches!(
            record.build_backend(),
            Err(VlmConfigError::RecordWithoutCassette)
        ));
    }
}
