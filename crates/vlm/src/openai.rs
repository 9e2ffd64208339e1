//! OpenAI-compatible chat completions (vLLM, SGLang, Ollama, llama.cpp server,
//! LM Studio, OpenAI, DashScope compatible mode): the image as a base64 data URL.

use futures::FutureExt as _;
use futures::future::BoxFuture;
use reqwest::header::{AUTHORIZATION, HeaderMap, HeaderValue};
use serde_json::{Value, json};

use crate::api_key::ApiKey;
use crate::backend::{Sampling, VlmBackend};
use crate::error::VlmError;
use crate::http_transport::HttpTransport;
use crate::query::VlmQuery;

const NAME: &str = "openai";

/// A backend speaking `POST {base_url}/chat/completions`.
#[derive(Debug)]
pub struct OpenAiBackend {
    url: String,
    model: String,
    sampling: Sampling,
    headers: HeaderMap,
    transport: HttpTransport,
}

impl OpenAiBackend {
    /// `base_url` ends before `/chat/completions`, e.g. `http://127.0.0.1:8000/v1`.
    pub(crate) fn new(
        base_url: &str,
        model: String,
        sampling: Sampling,
        api_key: Option<&ApiKey>,
        transport: HttpTransport,
    ) -> Result<Self, String> {
        let mut headers = HeaderMap::new();
        if let Some(key) = api_key {
            let mut value = HeaderValue::from_str(&format!("Bearer {}", key.expose()))
                .map_err(|_| "the API key is not a valid header value".to_owned())?;
            value.set_sensitive(true);
            headers.insert(AUTHORIZATION, value);
        }
        Ok(Self {
            url: format!("{}/chat/completions", base_url.trim_end_matches('/')),
            model,
            sampling,
            headers,
            transport,
        })
    }

    fn body(&self, query: &VlmQuery, max_tokens: u32) -> Value {
        let mut messages = Vec::with_capacity(2);
        if let Some(system) = &query.system {
            messages.push(json!({"role": "system", "content": system}));
        }
        let mut content = vec![json!({"type": "text", "text": query.user})];
        if let Some(image) = &query.image {
            content.push(json!({"type": "image_url", "image_url": {"url": image.data_url()}}));
        }
        messages.push(json!({"role": "user", "content": content}));
        let mut body = json!({
            "model": self.model,
            "messages": messages,
            "temperature": self.sampling.temperature,
        });
        body[self.sampling.token_limit_field.as_str()] = json!(max_tokens);
        body
    }

    async fn ask(&self, query: &VlmQuery) -> Result<String, VlmError> {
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
                    response
                        .pointer("/choices/0/finish_reason")
                        .and_then(Value::as_str)
                        == Some("length")
                },
            )
            .await?;
        answer_text(&response).ok_or_else(|| VlmError::Malformed {
            backend: NAME,
            message: format!(
                "no choices[0].message.content in {}",
                crate::error::quote(&response.to_string(), 200)
            ),
        })
    }
}

/// `choices[0].message.content`, a string or (some servers) a list of text parts.
fn answer_text(response: &Value) -> Option<String> {
    let content = response.pointer("/choices/0/message/content")?;
    match content {
        Value::String(text) => Some(text.clone()),
        Value::Array(parts) => {
            let texts: Vec<&str> = parts
                .iter()
                .filter_map(|part| part.get("text").and_then(Value::as_str))
                .collect();
            (!texts.is_empty()).then(|| texts.join(""))
        }
        _ => None,
    }
}

impl VlmBackend for OpenAiBackend {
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
    fn reads_string_and_part_contents() {
        let plain = json!({"choices": [{"message": {"content": "Yes."}}]});
        assert_eq!(answer_text(&plain).as_deref(), Some("Yes."));
        let parts =
            json!({"choices": [{"message": {"content": [{"type": "text", "text": "No"}]}}]});
        assert_eq!(answer_text(&parts).as_deref(), Some("No"));
        assert_eq!(answer_text(&json!({"choices": []})), None);
    }
}
