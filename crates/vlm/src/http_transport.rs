//! The HTTP side shared by the `openai` and `anthropic` backends: per-request timeout,
//! retries with jittered exponential backoff (honouring `Retry-After`) on 429, 5xx,
//! timeouts and connection errors, a concurrency limit, and a circuit breaker per
//! backend.

use std::time::Duration;

use rand::RngExt as _;
use reqwest::header::{HeaderMap, RETRY_AFTER};
use tokio::sync::Semaphore;

use crate::circuit_breaker::{BreakerConfig, CircuitBreaker};
use crate::error::VlmError;
use crate::redact::{Secrets, display_url};

/// How often and how patiently to retry.
#[derive(Debug, Clone, Copy)]
pub struct RetryPolicy {
    /// Retries after the first attempt.
    pub retries: u32,
    /// Backoff before the first retry; doubles each time, jittered.
    pub base_delay: Duration,
    /// Upper bound of one backoff, `Retry-After` included.
    pub max_delay: Duration,
}

impl RetryPolicy {
    /// The wait before retry number `retry` (0-based): "equal jitter", half fixed and
    /// half random, so that many clients retrying together spread out.
    fn backoff(&self, retry: u32, retry_after: Option<Duration>) -> Duration {
        if let Some(wait) = retry_after {
            return wait.min(self.max_delay);
        }
        let exp = self
            .base_delay
            .saturating_mul(2u32.saturating_pow(retry.min(16)))
            .min(self.max_delay);
        let half = exp / 2;
        half + half.mul_f64(rand::rng().random_range(0.0..=1.0))
    }
}

/// A JSON-over-HTTP client with the retry, concurrency and circuit-breaker policy.
#[derive(Debug)]
pub(crate) struct HttpTransport {
    backend: &'static str,
    client: reqwest::Client,
    timeout: Duration,
    retry: RetryPolicy,
    permits: Semaphore,
    breaker: CircuitBreaker,
}

impl HttpTransport {
    pub(crate) fn new(
        backend: &'static str,
        timeout: Duration,
        retry: RetryPolicy,
        concurrency: usize,
        breaker: BreakerConfig,
    ) -> Result<Self, reqwest::Error> {
        let client = reqwest::Client::builder()
            .connect_timeout(timeout.min(Duration::from_secs(10)))
            .user_agent(concat!("t2reward/", env!("CARGO_PKG_VERSION")))
            .build()?;
        Ok(Self {
            backend,
            client,
            timeout,
            retry,
            permits: Semaphore::new(concurrency.max(1)),
            breaker: CircuitBreaker::new(backend, breaker),
        })
    }

    /// POSTs `body` to `url` and returns the parsed JSON of a 2xx answer; fails at once
    /// while the circuit breaker is open.
    pub(crate) async fn post_json(
        &self,
        url: &str,
        headers: &HeaderMap,
        body: &serde_json::Value,
    ) -> Result<serde_json::Value, VlmError> {
        let admission = self.breaker.admit()?;
        // The half-open breaker's trial decides alone: one attempt, no retries.
        let retries = if admission.is_trial() {
            0
        } else {
            self.retry.retries
        };
        let result = self.post_with_retries(url, headers, body, retries).await;
        admission.record(&result);
        result
    }

    async fn post_with_retries(
        &self,
        url: &str,
        headers: &HeaderMap,
        body: &serde_json::Value,
        retries: u32,
    ) -> Result<serde_json::Value, VlmError> {
        let mut attempt = 0u32;
        loop {
            attempt += 1;
            let outcome = self.attempt(url, headers, body).await;
            let retry_after = match outcome {
                Attempt::Done(result) => return result,
                Attempt::Retryable { error, retry_after } => {
                    // Other requests opened the breaker meanwhile: stop adding load.
                    if attempt > retries || self.breaker.is_tripped() {
                        return Err(error(attempt));
                    }
                    tracing::debug!(
                        backend = self.backend,
                        attempt,
                        error = %error(attempt),
                        "retrying VLM request"
                    );
                    retry_after
                }
            };
            tokio::time::sleep(self.retry.backoff(attempt - 1, retry_after)).await;
        }
    }

    async fn attempt(&self, url: &str, headers: &HeaderMap, body: &serde_json::Value) -> Attempt {
        // The permit covers one attempt only, so backoff sleeps do not hold a slot.
        let Ok(_permit) = self.permits.acquire().await else {
            return Attempt::Done(Err(VlmError::Unreachable {
                backend: self.backend,
                url: display_url(url),
                attempts: 0,
                message: "backend closed".into(),
            }));
        };
        let backend = self.backend;
        let timeout = self.timeout;
        let sent = self
            .client
            .post(url)
            .headers(headers.clone())
            .timeout(timeout)
            .json(body)
            .send()
            .await;
        // Upstream text is relayed to clients only redacted (and cut short).
        let secrets = Secrets::of(url, headers);
        let response = match sent {
            Ok(response) => response,
            Err(err) => return self.transport_failure(url, &secrets, err),
        };
        let status = response.status();
        let retry_after = parse_retry_after(response.headers());
        let text = match read_capped(response).await {
            Ok(Some(text)) => text,
            Ok(None) => {
                return Attempt::Done(Err(VlmError::Malformed {
                    backend,
                    message: format!(
                        "the answer is longer than {MAX_ANSWER_BYTES} bytes; not read further"
                    ),
                }));
            }
            Err(err) => return self.transport_failure(url, &secrets, err),
        };
        // Before anything reads it: the answer's text ends up quoted in errors.
        let text = secrets.redact(&text);
        if status.is_success() {
            return Attempt::Done(
                serde_json::from_str(&text).map_err(|err| VlmError::Malformed {
                    backend,
                    message: format!("not JSON ({err}): {}", crate::error::quote(&text, 200)),
                }),
            );
        }
        let code = status.as_u16();
        let body = crate::error::quote(&text, 200);
        if code == 429 || status.is_server_error() {
            Attempt::Retryable {
                error: Box::new(move |attempts| VlmError::Status {
                    backend,
                    status: code,
                    attempts,
                    body: body.clone(),
                }),
                retry_after,
            }
        } else {
            Attempt::Done(Err(VlmError::Status {
                backend,
                status: code,
                attempts: 1,
                body,
            }))
        }
    }

    fn transport_failure(&self, url: &str, secrets: &Secrets, err: reqwest::Error) -> Attempt {
        let backend = self.backend;
        let timeout = self.timeout;
        let url = display_url(url);
        if err.is_timeout() {
            Attempt::Retryable {
                error: Box::new(move |attempts| VlmError::Timeout {
                    backend,
                    timeout,
                    attempts,
                }),
                retry_after: None,
            }
        } else {
            // Connection refused or reset, DNS, a body cut short: worth another try.
            let message = secrets.redact(&error_chain(&err.without_url()));
            Attempt::Retryable {
                error: Box::new(move |attempts| VlmError::Unreachable {
                    backend,
                    url: url.clone(),
                    attempts,
                    message: message.clone(),
                }),
                retry_after: None,
            }
        }
    }
}

/// The longest answer read from a VLM. A chat completion is kilobytes; a longer body is
/// a fault upstream, and reading it whole would take the server's memory with it.
pub const MAX_ANSWER_BYTES: usize = 8 * 1024 * 1024;

/// The response body as text, or `None` once it is longer than [`MAX_ANSWER_BYTES`]
/// (by its declared length, or by what has arrived).
async fn read_capped(mut response: reqwest::Response) -> Result<Option<String>, reqwest::Error> {
    if response
        .content_length()
        .is_some_and(|declared| declared > MAX_ANSWER_BYTES as u64)
    {
        return Ok(None);
    }
    let mut bytes = Vec::new();
    while let Some(chunk) = response.chunk().await? {
        if bytes.len() + chunk.len() > MAX_ANSWER_BYTES {
            return Ok(None);
        }
        bytes.extend_from_slice(&chunk);
    }
    Ok(Some(String::from_utf8_lossy(&bytes).into_owned()))
}

/// One attempt's result: final, or worth retrying (with the error to report if the
/// retries run out, given the attempt count).
enum Attempt {
    Done(Result<serde_json::Value, VlmError>),
    Retryable {
        error: Box<dyn Fn(u32) -> VlmError + Send>,
        retry_after: Option<Duration>,
    },
}

/// `Retry-After` in seconds (the HTTP-date form is rare from model servers and falls
/// back to the backoff).
fn parse_retry_after(headers: &HeaderMap) -> Option<Duration> {
    let value = headers.get(RETRY_AFTER)?.to_str().ok()?.trim();
    let seconds: f64 = value.parse().ok()?;
    (seconds.is_finite() && seconds >= 0.0).then(|| Duration::from_secs_f64(seconds))
}

fn error_chain(err: &dyn std::error::Error) -> String {
    let mut message = err.to_string();
    let mut source = err.source();
    while let Some(cause) = source {
        message.push_str(": ");
        message.push_str(&cause.to_string());
        source = cause.source();
    }
    message
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_grows_and_is_capped() {
        let policy = RetryPolicy {
            retries: 5,
            base_delay: Duration::from_millis(100),
            max_delay: Duration::from_millis(350),
        };
        for _ in 0..50 {
            let first = policy.backoff(0, None);
            assert!(first >= Duration::from_millis(50) && first <= Duration::from_millis(100));
            let third = policy.backoff(2, None);
            assert!(third >= Duration::from_millis(175) && third <= Duration::from_millis(350));
        }
        assert_eq!(
            policy.backoff(0, Some(Duration::from_secs(60))),
            Duration::from_millis(350)
        );
        assert_eq!(
            policy.backoff(3, Some(Duration::from_millis(20))),
            Duration::from_millis(20)
        );
    }

    #[test]
    fn retry_after_seconds() {
        let mut headers = HeaderMap::new();
        assert_eq!(parse_retry_after(&headers), None);
        headers.insert(RETRY_AFTER, "2".parse().unwrap());
        assert_eq!(parse_retry_after(&headers), Some(Duration::from_secs(2)));
        headers.insert(
            RETRY_AFTER,
            "Wed, 21 Oct 2015 07:28:00 GMT".parse().unwrap(),
        );
        assert_eq!(parse_retry_after(&headers), None);
    }
}
