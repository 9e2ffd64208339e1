//! The VLM backend trait: one chat-style question in, text out.

use futures::future::BoxFuture;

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
