//! The VLM backend trait: one chat-style question in, text out.

use std::future::Future;

use futures::future::BoxFuture;
use serde_json::Value;

use crate::error::VlmError;
use crate::query::VlmQuery;

/// How an HTTP backend asks for its answers: their length limit, the name of that
/// limit's field, and the sampling temperature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampling {
    pub max_tokens: u32,
    pub token_limit_field: crate::config::TokenLimitField,
    pub temperature: f64,
}

impl Sampling {
    /// The response of `post(max_tokens)` whose answer was not cut at the token limit
    /// (`cut` says whether it was): asked once with `max_tokens`, and once more with
    /// twice the room. A truncated answer is never parsed as if it were whole.
    pub(crate) async fn untruncated<F, Fut>(
        &self,
        backend: &'static str,
        mut post: F,
        cut: impl Fn(&Value) -> bool,
    ) -> Result<Value, VlmError>
    where
        F: FnMut(u32) -> Fut,
        Fut: Future<Output = Result<Value, VlmError>>,
    {
        let retried_with = self.max_tokens.saturating_mul(2);
        for max_tokens in [self.max_tokens, retried_with] {
            let response = post(max_tokens).await?;
            if !cut(&response) {
                return Ok(response);
            }
            tracing::debug!(backend, max_tokens, "answer cut at the token limit");
        }
        Err(VlmError::Truncated {
            backend,
            max_tokens: self.max_tokens,
            retried_with,
        })
    }
}

/// A vision-language model that answers one question at a time. Implementations limit
/// their own concurrency and retry transient failures; the pipeline bounds the time.
pub trait VlmBackend: Send + Sync + std::fmt::Debug {
    /// Stable backend name (a metric label): `openai`, `anthropic`, `record`, `replay`.
    fn name(&self) -> &'static str;

    /// The model that answers.
    fn model(&self) -> &str;

    /// Asks one question; returns the answer's text.
    fn query<'a>(&'a self, query: &'a VlmQuery) -> BoxFuture<'a, Result<String, VlmError>>;
}
