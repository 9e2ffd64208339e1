//! Every error the service can answer with, in domain terms. The message says what was
//! wrong; `grpc::status` maps each to a status code and a stable kind.

use std::fmt;

use t2reward_filter::{ConfigField, FilterConfigError};
use t2reward_vlm::error::SetupError;

/// The most characters of a client's value that a message repeats: enough to recognise
/// it, never enough to make the reply outgrow the status header.
pub const ECHO_CHARS: usize = 64;

/// `text` quoted for a message, cut to [`ECHO_CHARS`] characters (and its length said)
/// when longer.
pub fn echo(text: &str) -> String {
    match text.char_indices().nth(ECHO_CHARS) {
        Some((end, _)) => format!("{:?}... ({} bytes)", &text[..end], text.len()),
        None => format!("{text:?}"),
    }
}

/// Where in a request a bad value sits, as the API spells it: `detections[3].box.x1`,
/// `labels["env"]`, `filter.alpha`. Built segment by segment, so every message spells
/// paths the same way.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct FieldPath(String);

impl FieldPath {
    /// A top-level field of the request.
    pub fn new(name: &str) -> Self {
        Self(name.to_owned())
    }

    /// The empty path, the start of a path relative to some field (see [`Self::join`]).
    pub fn here() -> Self {
        Self::default()
    }

    /// A field of this message.
    #[must_use]
    pub fn field(mut self, name: &str) -> Self {
        if !self.0.is_empty() {
            self.0.push('.');
        }
        self.0.push_str(name);
        self
    }

    /// An entry of this list.
    #[must_use]
    pub fn index(mut self, index: usize) -> Self {
        use fmt::Write as _;
        let _ = write!(self.0, "[{index}]");
        self
    }

    /// An entry of this map.
    #[must_use]
    pub fn key(mut self, key: &str) -> Self {
        use fmt::Write as _;
        let _ = write!(self.0, "[{}]", echo(key));
        self
    }

    /// `relative` (built from [`Self::here`]) below this path.
    #[must_use]
    pub fn join(mut self, relative: &FieldPath) -> Self {
        if !relative.0.is_empty() && !relative.0.starts_with('[') && !self.0.is_empty() {
            self.0.push('.');
        }
        self.0.push_str(&relative.0);
        self
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// A value that failed a check, with where it sits relative to what was checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    pub path: FieldPath,
    pub message: String,
}

impl FieldError {
    pub fn new(path: FieldPath, message: impl Into<String>) -> Self {
        Self {
            path,
            message: message.into(),
        }
    }

    /// The same error, its path placed below `parent`.
    #[must_use]
    pub fn within(self, parent: FieldPath) -> Self {
        Self {
            path: parent.join(&self.path),
            message: self.message,
        }
    }
}

impl From<FieldError> for ServiceError {
    fn from(error: FieldError) -> Self {
        Self::InvalidArgument {
            field: error.path,
            message: error.message,
        }
    }
}

/// Why an episode id no longer answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// The client closed it.
    Closed,
    /// Nobody called for longer than the idle timeout.
    Expired,
}

impl EndReason {
    /// The label value used in metrics and messages.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Closed => "closed",
            Self::Expired => "expired",
        }
    }
}

/// Why a checked frame could not be applied; the episode is unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    #[error("frame {index}: index: must be greater than the previous frame's index {last}")]
    IndexNotIncreasing { index: u64, last: u64 },
    #[error("internal error: {0}")]
    Internal(String),
}

impl From<FrameError> for ServiceError {
    fn from(error: FrameError) -> Self {
        match error {
            FrameError::IndexNotIncreasing { index, last } => Self::InvalidFrame {
                index,
                field: FieldPath::new("index"),
                message: format!("must be greater than the previous frame's index {last}"),
            },
            FrameError::Internal(message) => Self::Internal(message),
        }
    }
}

/// A filter setting out of range, as INVALID_ARGUMENT naming `filter.<field>` (or
/// `plan.subgoals` for the plan's length).
pub fn filter_setting_error(error: &FilterConfigError) -> ServiceError {
    let field = match error.field {
        ConfigField::Subgoals => FieldPath::new("plan").field("subgoals"),
        other => FieldPath::new("filter").field(other.name()),
    };
    ServiceError::InvalidArgument {
        field,
        message: format!("expected {}, got {}", error.expected, error.actual),
    }
}

/// An error answered to a client.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error("episode {id} not found")]
    EpisodeNotFound { id: String },
    #[error("episode {id} not found: it was {} {ago_seconds:.0}s ago", reason.as_str())]
    EpisodeEnded {
        id: String,
        reason: EndReason,
        ago_seconds: f64,
    },
    #[error("too many open episodes: the limit is {max}; close finished episodes first")]
    TooManyEpisodes { max: usize },
    /// A request message that could not be decoded.
    #[error("the message could not be decoded: {0}")]
    Undecodable(String),
    /// A request message over the size the server accepts.
    #[error("the message is too large: {0}")]
    MessageTooLarge(String),
    #[error("{field}: {message}")]
    InvalidArgument { field: FieldPath, message: String },
    #[error("frame {index}: {field}: {message}")]
    InvalidFrame {
        index: u64,
        field: FieldPath,
        message: String,
    },
    #[error("{0}")]
    Setup(SetupError),
    #[error("aborted: {0}")]
    Aborted(String),
    #[error("the server is shutting down; retry on another replica")]
    Draining,
    #[error("internal error: {0}")]
    Internal(String),
}

impl ServiceError {
    /// Shorthand for an [`ServiceError::InvalidArgument`] at a top-level field.
    pub fn invalid(field: &str, message: impl Into<String>) -> Self {
        Self::InvalidArgument {
            field: FieldPath::new(field),
            message: message.into(),
        }
    }

    /// A field of frame `index` that failed its check.
    pub fn invalid_frame(index: u64, error: FieldError) -> Self {
        Self::InvalidFrame {
            index,
            field: error.path,
            message: error.message,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_spell_fields_indices_and_keys() {
        let relative = FieldPath::here().field("box").field("x1");
        assert_eq!(relative.as_str(), "box.x1");
        let path = FieldPath::new("detections").index(3).join(&relative);
        assert_eq!(path.to_string(), "detections[3].box.x1");
        assert_eq!(
            FieldPath::new("labels").key("env").to_string(),
            "labels[\"env\"]"
        );
        assert_eq!(
            FieldPath::new("plan").join(&FieldPath::here()).to_string(),
            "plan"
        );
        let error = FieldError::new(FieldPath::here().field("score"), "bad")
            .within(FieldPath::new("initial_detections").index(0));
        assert_eq!(error.path.as_str(), "initial_detections[0].score");
    }

    #[test]
    fn messages_say_what_was_wrong() {
        let expired = ServiceError::EpisodeEnded {
            id: "0f".into(),
            reason: EndReason::Expired,
            ago_seconds: 12.4,
        };
        assert_eq!(
            expired.to_string(),
            "episode 0f not found: it was expired 12s ago"
        );
        let frame = ServiceError::InvalidFrame {
            index: 7,
            field: FieldPath::new("detections")
                .index(0)
                .field("box")
                .field("x1"),
            message: "must be finite, got NaN".into(),
        };
        assert_eq!(
            frame.to_string(),
            "frame 7: detections[0].box.x1: must be finite, got NaN"
        );
        let late = ServiceError::from(FrameError::IndexNotIncreasing { index: 3, last: 5 });
        assert_eq!(
            late.to_string(),
            "frame 3: index: must be greater than the previous frame's index 5"
        );
        assert_eq!(
            late.to_string(),
            FrameError::IndexNotIncreasing { index: 3, last: 5 }.to_string()
        );
    }
}
