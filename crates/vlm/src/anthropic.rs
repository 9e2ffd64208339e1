//! The Anthropic Messages API: a base64 image block, `x-api-key`, `anthropic-version`.

use futures::FutureExt as _;
use futures::future::BoxFuture;
use reqwest::header::{HeaderMap, HeaderName, HeaderValue};
use serde_json::{Value, json};

use crate::api_key::ApiKey;
use crate::backend::{Sampling, VlmBackend};
use crate::error::VlmError;
use crate::http_transport::HttpTransport;
use crate::query::VlmQuery;

const NAME: &str = "anthropic";

/// The Messages API refuses an image over 5 MB of base64.
pub const MAX_IMAGE_BASE64_BYTES: usize = 5 * 1024 * 1024;
/// The Messages API version this backend speaks.
pub const ANTHROPIC_VERSION: &str = "2023-06-01";

/// A backend speaking `POST {base_url}/v1/messages`.
#[derive(Debug)]
pub struct AnthropicBackend {
    url: String,
    model: String,
    sampling: Sampling,
    headers: HeaderMap,
    transport: HttpTransport,
}

impl AnthropicBackend {
    /// `base_url` is the API root, e.g. `https://api.anthropic.com`.
    pub(crate) fn new(
        base_url: &str,
        model: String,
        sampling: Sampling,
        api_key: &ApiKey,
        transport: HttpTransport,
    ) -> Result<Self, String> {
        let mut headers = HeaderMap::new();
        let mut key = HeaderValue::from_str(api_key.expose())
            .map_err(|_| "the API key is not a valid header value".to_owned())?;
        key.set_sensitive(true);
        headers.insert(HeaderName::from_static("x-api-key"), key);
        headers.insert(
            HeaderName::from_static("anthropic-version"),
            HeaderValue::from_static(ANTHROPIC_VERSION),
        );
        Ok(Self {
            url: format!("{}/v1/messages", base_url.trim_end_matches('/')),
            model,
            sampling,
            headers,
            transport,
        })
    }

    fn body(&self, query: &VlmQuery, max_tokens: u32) -> Value {
        let mut content = Vec::with_capacity(2);
        if let Some(image) = &query.image {
            content.push(json!({
                "type": "image",
                "source": {"type": "base64", "media_type": image.mime(), "data": image.base64()},
            }));
        }
        content.push(json!({"type": "text", "text": query.user}));
        let mut body = json!({
            "model": self.model,
            "max_tokens": max_tokens,
            "temperature": self.sampling.temperature,
            "messages": [{"role": "user", "content": content}],
        });
        if let Some(system) = &query.system {
            body["system"] = Value::String(system.clone());
        }
        body
    }

    async fn ask(&self, query: &VlmQuery) -> Result<String, VlmError> {
        if let Some(image) = &query.image {
            // Base64 makes 4 bytes of every 3.
            let base64_bytes = image.bytes().len().div_ceil(3) * 4;
            if base64_bytes > MAX_IMAGE_BASE64_BYTES {
                return Err(VlmError::ImageTooLarge {
                    backend: NAME,
                    base64_bytes,
                    max: MAX_IMAGE_BASE64_BYTES,
                });
            }
        }
        let response = self
            .sampling
            .untruncated(
                NAME,
                |max_tokens| async move {
                    let body = self.body(query, max_tokens);
                    self.transport
                        .post_json(&self.url, &self.headers, &body)
                        .await
                },
                |response| {
                    response.pointer("/stop_reason").and_then(Value::as_str) == Some("max_tokens")
                },
            )
            .await?;
        answer_text(&response).ok_or_else(|| VlmError::Malformed {
            backend: NAME,
            message: format!(
                "no text block in content of {}",
                crate::error::quote(&response.to_string(), 200)
            ),
        })
    }
}

/// The concatenated `text` blocks of `content`.
fn answer_text(response: &Value) -> Option<String> {
    let blocks = response.get("content")?.as_array()?;
    let texts: Vec<&str> = blocks
        .iter()
        .filter(|block| block.get("type").and_then(Value::as_str) == Some("text"))
        .filter_map(|block| block.get("text").and_then(Value::as_str))
        .collect();
    (!texts.is_empty()).then(|| texts.join(""))
}

impl VlmBackend for AnthropicBackend {
    fn name(&self) -> &'static str {
        NAME
    }

    fn model(&self) -> &str {
        &self.model
    }

    fn query<'a>(&'a self, query: &'a VlmQuery) -> BoxFuture<'a, Result<String, VlmError>> {
        self.ask(query).boxed()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joins_text_blocks() {
        let response = json!({"content": [
            {"type": "text", "text": "1. The red cube"},
            {"type": "tool_use", "id": "x"},
            {"type": "text", "text": " is inside the red bowl."}
        ]});
        assert_eq!(
            answer_text(&response).as_deref(),
            Some("1. The red cube is inside the red bowl.")
        );
        assert_eq!(answer_text(&json!({"content": []})), None);
    }
}
