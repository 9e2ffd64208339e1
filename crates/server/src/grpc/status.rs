//! The one table that maps each [`ServiceError`] to a gRPC status code and a stable,
//! machine-readable kind. The kind travels in the `t2reward-error` metadata key so
//! clients can branch without parsing text.

use t2reward_vlm::error::ErrorKind as SetupErrorKind;
use tonic::{Code, Status};

use crate::core::error::{EndReason, ServiceError};

/// Metadata key carrying [`kind`].
pub const ERROR_KIND_KEY: &str = "t2reward-error";

/// The gRPC code for `error`.
pub fn code(error: &ServiceError) -> Code {
    match error {
        ServiceError::EpisodeNotFound { .. } | ServiceError::EpisodeEnded { .. } => Code::NotFound,
        ServiceError::TooManyEpisodes { .. } | ServiceError::MessageTooLarge(_) => {
            Code::ResourceExhausted
        }
        ServiceError::Undecodable(_) => Code::InvalidArgument,
        ServiceError::InvalidArgument { .. } | ServiceError::InvalidFrame { .. } => {
            Code::InvalidArgument
        }
        ServiceError::Setup(error) => match error.kind() {
            SetupErrorKind::Unavailable => Code::Unavailable,
            SetupErrorKind::DeadlineExceeded => Code::DeadlineExceeded,
            SetupErrorKind::Internal => Code::Internal,
            SetupErrorKind::InvalidArgument => Code::InvalidArgument,
            SetupErrorKind::FailedPrecondition => Code::FailedPrecondition,
        },
        ServiceError::Aborted(_) => Code::Aborted,
        ServiceError::Draining => Code::Unavailable,
        ServiceError::Internal(_) => Code::Internal,
    }
}

/// A stable, machine-readable name of `error`.
pub fn kind(error: &ServiceError) -> &'static str {
    match error {
        ServiceError::EpisodeNotFound { .. } => "episode_not_found",
        ServiceError::EpisodeEnded {
            reason: EndReason::Closed,
            ..
        } => "episode_closed",
        ServiceError::EpisodeEnded {
            reason: EndReason::Expired,
            ..
        } => "episode_expired",
        ServiceError::TooManyEpisodes { .. } => "too_many_episodes",
        ServiceError::Undecodable(_) => "undecodable_message",
        ServiceError::MessageTooLarge(_) => "message_too_large",
        ServiceError::InvalidArgument { .. } => "invalid_argument",
        ServiceError::InvalidFrame { .. } => "invalid_frame",
        ServiceError::Setup(error) => error.specific_kind().unwrap_or(match error.kind() {
            SetupErrorKind::Unavailable => "vlm_unavailable",
            SetupErrorKind::DeadlineExceeded => "setup_deadline_exceeded",
            SetupErrorKind::Internal => "vlm_answer_unusable",
            SetupErrorKind::InvalidArgument => "invalid_plan",
            SetupErrorKind::FailedPrecondition => "vlm_not_prepared",
        }),
        ServiceError::Aborted(_) => "aborted",
        ServiceError::Draining => "draining",
        ServiceError::Internal(_) => "internal",
    }
}

/// What a request-decoding status of tonic's codec means for the client: INTERNAL for
/// bytes that are not the message and OUT_OF_RANGE for a message over the size limit,
/// which gRPC's conventions spell INVALID_ARGUMENT and RESOURCE_EXHAUSTED (INTERNAL is
/// the server's own fault, and fires its alerts). `None`: not a decoding failure.
pub fn request_decoding_error(status: &Status) -> Option<ServiceError> {
    let message = status.message();
    match status.code() {
        Code::Internal if message.starts_with("failed to decode Protobuf message") => {
            Some(ServiceError::Undecodable(message.to_owned()))
        }
        Code::OutOfRange if message.starts_with("Error, decoded message length too large") => {
            Some(ServiceError::MessageTooLarge(message.to_owned()))
        }
        Code::ResourceExhausted if message.starts_with("Error decompressing: size limit") => {
            Some(ServiceError::MessageTooLarge(message.to_owned()))
        }
        _ => None,
    }
}

/// What one read of a client stream gives a handler: the next request, `Ok(None)` once
/// the client has ended the stream or gone away (nothing to answer), or the error a
/// message that could not be decoded ends the stream with.
pub fn stream_message<T>(message: Option<Result<T, Status>>) -> Result<Option<T>, ServiceError> {
    match message {
        None => Ok(None),
        Some(Ok(request)) => Ok(Some(request)),
        Some(Err(status)) => match request_decoding_error(&status) {
            Some(error) => Err(error),
            None => {
                tracing::debug!(%status, "stream ended by the client");
                Ok(None)
            }
        },
    }
}

impl From<ServiceError> for Status {
    fn from(error: ServiceError) -> Self {
        let mut status = Status::new(code(&error), error.to_string());
        if let Ok(value) = kind(&error).parse() {
            status.metadata_mut().insert(ERROR_KIND_KEY, value);
        }
        status
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::error::FieldPath;

    #[test]
    fn every_error_maps_to_its_code_with_its_kind_in_metadata() {
        let cases = [
            (
                ServiceError::EpisodeNotFound { id: "ab".into() },
                Code::NotFound,
                "episode_not_found",
            ),
            (
                ServiceError::EpisodeEnded {
                    id: "ab".into(),
                    reason: EndReason::Expired,
                    ago_seconds: 3.0,
                },
                Code::NotFound,
                "episode_expired",
            ),
            (
                ServiceError::TooManyEpisodes { max: 2 },
                Code::ResourceExhausted,
                "too_many_episodes",
            ),
            (
                ServiceError::invalid("task", "must not be empty"),
                Code::InvalidArgument,
                "invalid_argument",
            ),
            (
                ServiceError::InvalidFrame {
                    index: 4,
                    field: FieldPath::new("x"),
                    message: "NaN".into(),
                },
                Code::InvalidArgument,
                "invalid_frame",
            ),
            (
                ServiceError::Undecodable("x".into()),
                Code::InvalidArgument,
                "undecodable_message",
            ),
            (
                ServiceError::MessageTooLarge("x".into()),
                Code::ResourceExhausted,
                "message_too_large",
            ),
            (ServiceError::Draining, Code::Unavailable, "draining"),
            (
                ServiceError::Internal("x".into()),
                Code::Internal,
                "internal",
            ),
        ];
        for (error, code, kind) in cases {
            let message = error.to_string();
            let status = Status::from(error);
            assert_eq!(status.code(), code, "{message}");
            assert_eq!(status.message(), message);
            assert_eq!(
                status
                    .metadata()
                    .get(ERROR_KIND_KEY)
                    .and_then(|v| v.to_str().ok()),
                Some(kind)
            );
        }
    }
}
