//! Errors of the backends and of the setup, each with a stable [`ErrorKind`] that the
//! server maps to a gRPC code.

use std::time::Duration;

use crate::stage::Stage;

/// How the caller should treat an error. Stable: the server maps each kind to one
/// status code (`Unavailable` → UNAVAILABLE, `DeadlineExceeded` → DEADLINE_EXCEEDED,
/// `Internal` → INTERNAL, `InvalidArgument` → INVALID_ARGUMENT, `FailedPrecondition`
/// → FAILED_PRECONDITION).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// The VLM could not be reached, kept failing with 429/5xx, or its circuit breaker
    /// is open.
    Unavailable,
    /// A request, or the setup's deadline, ran out.
    DeadlineExceeded,
    /// The VLM answered, but not usably (unparseable, programs that never compile).
    Internal,
    /// The request itself is wrong (plan overrides, image, task text for `rules`).
    InvalidArgument,
    /// The server cannot answer this as configured (a replay cassette lacks the query).
    FailedPrecondition,
}

impl ErrorKind {
    /// Stable lowercase name.
    pub const fn as_str(self) -> &'static str {
        match self {
            ErrorKind::Unavailable => "unavailable",
            ErrorKind::DeadlineExceeded => "deadline_exceeded",
            ErrorKind::Internal => "internal",
            ErrorKind::InvalidArgument => "invalid_argument",
            ErrorKind::FailedPrecondition => "failed_precondition",
        }
    }
}

/// One backend query failed.
#[derive(Debug, thiserror::Error)]
pub enum VlmError {
    /// No connection, or the connection broke, after the retries.
    #[error("{backend} at {url} is unreachable after {attempts} attempt(s): {message}")]
    Unreachable {
        backend: &'static str,
        url: String,
        attempts: u32,
        message: String,
    },
    /// The per-request timeout ran out on the last attempt.
    #[error("{backend} did not answer within {timeout:?} ({attempts} attempt(s))")]
    Timeout {
        backend: &'static str,
        timeout: Duration,
        attempts: u32,
    },
    /// An HTTP error status (429 and 5xx only after the retries). A 4xx is a refusal
    /// of the request ([`Refusal`]): the server's VLM settings, not the model, are at
    /// fault, and the message says which setting to check.
    #[error(
        "{backend} answered HTTP {status} after {attempts} attempt(s){hint}: {body}",
        hint = Refusal::hint_for(*.status, .body)
    )]
    Status {
        backend: &'static str,
        status: u16,
        attempts: u32,
        body: String,
    },
    /// The answer stopped at the token limit, also when asked again with twice the
    /// room: a truncated answer is never parsed.
    #[error(
        "{backend} cut its answer at the token limit ({max_tokens} tokens, asked again \
         with {retried_with}); raise vlm.max_tokens"
    )]
    Truncated {
        backend: &'static str,
        max_tokens: u32,
        retried_with: u32,
    },
    /// The image is larger than the backend accepts; nothing was sent.
    #[error(
        "the image is {base64_bytes} bytes in base64, over the {max} the {backend} backend \
         accepts; send a smaller image (fewer pixels, or JPEG)"
    )]
    ImageTooLarge {
        backend: &'static str,
        base64_bytes: usize,
        max: usize,
    },
    /// A 2xx answer without the expected JSON shape.
    #[error("{backend} sent a malformed response: {message}")]
    Malformed {
        backend: &'static str,
        message: String,
    },
    /// The replay cassette holds no answer for this query.
    #[error(
        "replay cassette {cassette} has no answer for stage {stage} (fingerprint {fingerprint}); \
         record it with a real backend and --vlm-record"
    )]
    ReplayMiss {
        cassette: String,
        stage: Stage,
        fingerprint: String,
    },
    /// Reading or writing the cassette failed.
    #[error("cassette {path}: {message}")]
    Cassette { path: String, message: String },
    /// The backend's circuit breaker is open: recent requests kept failing, so this one
    /// was not sent.
    #[error("{}", circuit_open_message(backend, *failures, *retry_in))]
    CircuitOpen {
        backend: &'static str,
        /// Consecutive failed requests behind the breaker.
        failures: u32,
        /// Time left in the cool-down; `None` while the trial request is in flight.
        retry_in: Option<Duration>,
    },
}

fn circuit_open_message(backend: &str, failures: u32, retry_in: Option<Duration>) -> String {
    let next = match retry_in {
        Some(wait) => format!(
            "the next request goes through in {:.1}s",
            wait.as_secs_f64()
        ),
        None => "a trial request is checking whether it recovered".to_owned(),
    };
    format!(
        "{backend} is failing: its circuit breaker is open after {failures} consecutive failed request(s), so no request was sent; {next}"
    )
}

/// Why a VLM refused a request outright (an HTTP 4xx other than 429): a wrong key, a
/// wrong model or URL, a prompt over the model's context. Retrying cannot help, and it
/// says nothing of the model's answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    Unauthenticated,
    ModelNotFound,
    ContextTooLong,
    Rejected,
}

impl Refusal {
    /// The refusal an HTTP status and its body mean, if any.
    pub fn of(status: u16, body: &str) -> Option<Self> {
        let lower = body.to_ascii_lowercase();
        let context = [
            "context length",
            "context window",
            "maximum context",
            "too long",
            "max_model_len",
            "too many tokens",
            "prompt is too long",
        ];
        match status {
            401 | 403 => Some(Self::Unauthenticated),
            404 => Some(Self::ModelNotFound),
            413 => Some(Self::ContextTooLong),
            400..=499 if status != 429 && context.iter().any(|c| lower.contains(c)) => {
                Some(Self::ContextTooLong)
            }
            400..=499 if status != 429 => Some(Self::Rejected),
            _ => None,
        }
    }

    /// The error kind a client sees.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Unauthenticated => "vlm_unauthenticated",
            Self::ModelNotFound => "vlm_model_not_found",
            Self::ContextTooLong => "vlm_context_too_long",
            Self::Rejected => "vlm_request_rejected",
        }
    }

    /// What to check, for the message.
    pub const fn hint(self) -> &'static str {
        match self {
            Self::Unauthenticated => "the VLM refused the API key: check T2REWARD_VLM_API_KEY",
            Self::ModelNotFound => {
                "the VLM knows no such model or path: check vlm.model, and that vlm.base_url \
                 ends where /chat/completions (or /messages) begins, e.g. with /v1"
            }
            Self::ContextTooLong => {
                "the prompt and the answer's token limit do not fit the model's context: \
                 serve the model with a longer context, or lower vlm.max_tokens"
            }
            Self::Rejected => "the VLM rejected the request as malformed for it",
        }
    }

    fn hint_for(status: u16, body: &str) -> String {
        Self::of(status, body).map_or_else(String::new, |r| format!(" ({})", r.hint()))
    }
}

impl VlmError {
    /// Why the VLM refused the request, if it did.
    pub fn refusal(&self) -> Option<Refusal> {
        match self {
            VlmError::Status { status, body, .. } => Refusal::of(*status, body),
            _ => None,
        }
    }

    /// The kind the server maps to a status code.
    pub fn kind(&self) -> ErrorKind {
        match self {
            VlmError::Unreachable { .. } => ErrorKind::Unavailable,
            VlmError::Timeout { .. } => ErrorKind::DeadlineExceeded,
            VlmError::Status { status, .. } if *status == 429 || *status >= 500 => {
                ErrorKind::Unavailable
            }
            // The server's VLM settings are wrong for this backend.
            VlmError::Status { status, .. } if (400..500).contains(status) => {
                ErrorKind::FailedPrecondition
            }
            VlmError::Status { .. }
            | VlmError::Malformed { .. }
            | VlmError::Truncated { .. }
            | VlmError::Cassette { .. } => ErrorKind::Internal,
            VlmError::ReplayMiss { .. } => ErrorKind::FailedPrecondition,
            VlmError::ImageTooLarge { .. } => ErrorKind::InvalidArgument,
            VlmError::CircuitOpen { .. } => ErrorKind::Unavailable,
        }
    }

    /// Whether this failure says the backend is down or overloaded (no connection, no
    /// answer in time, 429 or 5xx): what the circuit breaker counts.
    pub fn is_outage(&self) -> bool {
        match self {
            VlmError::Unreachable { .. } | VlmError::Timeout { .. } => true,
            VlmError::Status { status, .. } => *status == 429 || *status >= 500,
            VlmError::Malformed { .. }
            | VlmError::Truncated { .. }
            | VlmError::ImageTooLarge { .. }
            | VlmError::ReplayMiss { .. }
            | VlmError::Cassette { .. }
            | VlmError::CircuitOpen { .. } => false,
        }
    }

    /// A bounded metric label for this failure.
    pub fn outcome(&self) -> &'static str {
        match self {
            VlmError::Unreachable { .. } => "unreachable",
            VlmError::Timeout { .. } => "timeout",
            VlmError::Status { .. } => "http_status",
            VlmError::Malformed { .. } => "malformed",
            VlmError::Truncated { .. } => "truncated",
            VlmError::ImageTooLarge { .. } => "image_too_large",
            VlmError::ReplayMiss { .. } => "replay_miss",
            VlmError::Cassette { .. } => "cassette",
            VlmError::CircuitOpen { .. } => "circuit_open",
        }
    }
}

/// The episode setup (or a re-check) failed; every variant names its stage.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// A VLM query failed.
    #[error("stage {stage}: {source}")]
    Backend {
        stage: Stage,
        #[source]
        source: VlmError,
    },
    /// The setup's deadline ran out while this stage was running.
    #[error("stage {stage}: the setup deadline ran out")]
    DeadlineExceeded { stage: Stage },
    /// The VLM's answer could not be read, even after asking again.
    #[error(
        "stage {stage}: unreadable answer after {attempts} attempt(s) ({reason}); answer began: {quote:?}"
    )]
    Unparseable {
        stage: Stage,
        attempts: u32,
        reason: String,
        /// The first 200 characters of the last answer.
        quote: String,
    },
    /// The VLM's affordance program still did not compile after the repair prompts.
    #[error(
        "stage affordances: subgoal {subgoal} ({function}) still fails to compile after {attempts} attempt(s): {message}"
    )]
    AffordanceRejected {
        subgoal: usize,
        function: &'static str,
        attempts: u32,
        message: String,
    },
    /// A subgoal named no known object.
    #[error("stage {stage}: subgoal {text:?} names none of the objects [{labels}]")]
    UnknownObjects {
        stage: Stage,
        text: String,
        labels: String,
    },
    /// The client's plan overrides, image or task are invalid.
    #[error("stage {stage}: {message}")]
    InvalidRequest { stage: Stage, message: String },
    /// A stage answered for other subgoals than it was asked about: a defect of the
    /// planner, not of the request.
    #[error("stage {stage}: {message}")]
    Inconsistent { stage: Stage, message: String },
    /// A prompt template failed to render (a broken override in the prompt directory).
    #[error("stage {stage}: prompt template {template}: {message}")]
    Prompt {
        stage: Stage,
        template: &'static str,
        message: String,
    },
}

impl SetupError {
    /// The kind of error a client sees when it is more specific than [`Self::kind`]:
    /// a refusal by the VLM, or an answer cut at the token limit.
    pub fn specific_kind(&self) -> Option<&'static str> {
        match self {
            SetupError::Backend { source, .. } => match source {
                VlmError::Truncated { .. } => Some("vlm_answer_truncated"),
                VlmError::ImageTooLarge { .. } => Some("image_too_large_for_vlm"),
                other => other.refusal().map(Refusal::as_str),
            },
            _ => None,
        }
    }

    /// The kind the server maps to a status code.
    pub fn kind(&self) -> ErrorKind {
        match self {
            SetupError::Backend { source, .. } => source.kind(),
            SetupError::DeadlineExceeded { .. } => ErrorKind::DeadlineExceeded,
            SetupError::Unparseable { .. }
            | SetupError::AffordanceRejected { .. }
            | SetupError::UnknownObjects { .. }
            | SetupError::Inconsistent { .. }
            | SetupError::Prompt { .. } => ErrorKind::Internal,
            SetupError::InvalidRequest { .. } => ErrorKind::InvalidArgument,
        }
    }

    /// The stage that failed.
    pub fn stage(&self) -> Stage {
        match self {
            SetupError::Backend { stage, .. }
            | SetupError::DeadlineExceeded { stage }
            | SetupError::Unparseable { stage, .. }
            | SetupError::UnknownObjects { stage, .. }
            | SetupError::InvalidRequest { stage, .. }
            | SetupError::Inconsistent { stage, .. }
            | SetupError::Prompt { stage, .. } => *stage,
            SetupError::AffordanceRejected { .. } => Stage::Affordances,
        }
    }

    pub(crate) fn invalid(stage: Stage, message: impl Into<String>) -> Self {
        SetupError::InvalidRequest {
            stage,
            message: message.into(),
        }
    }
}

/// The first `max` characters of `text`, cut on a character boundary.
pub(crate) fn quote(text: &str, max: usize) -> String {
    match text.char_indices().nth(max) {
        Some((end, _)) => text[..end].to_owned(),
        None => text.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_kinds() {
        let status = |status| VlmError::Status {
            backend: "openai",
            status,
            attempts: 1,
            body: String::new(),
        };
        assert_eq!(status(429).kind(), ErrorKind::Unavailable);
        assert_eq!(status(503).kind(), ErrorKind::Unavailable);
        assert_eq!(status(400).kind(), ErrorKind::FailedPrecondition);
        assert_eq!(status(401).refusal(), Some(Refusal::Unauthenticated));
        assert_eq!(status(404).refusal(), Some(Refusal::ModelNotFound));
        assert_eq!(status(429).refusal(), None);
        assert_eq!(status(500).refusal(), None);
        assert!(!status(401).is_outage() && !status(404).is_outage());
        let overflow = VlmError::Status {
            backend: "openai",
            status: 400,
            attempts: 1,
            body: "This model's maximum context length is 4096 tokens".into(),
        };
        assert_eq!(overflow.refusal(), Some(Refusal::ContextTooLong));
        assert!(
            overflow.to_string().contains("lower vlm.max_tokens"),
            "{overflow}"
        );
        assert_eq!(status(422).refusal(), Some(Refusal::Rejected));
    }

    #[test]
    fn quote_respects_char_boundaries() {
        assert_eq!(quote("héllo", 2), "hé");
        assert_eq!(quote("abc", 200), "abc");
    }
}
