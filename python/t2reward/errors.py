"""Python exceptions for the gRPC status codes the t2reward service returns.

Every failed call raises a ``T2RewardError`` subclass chosen by status code, carrying
the code, the server's message, its trailing metadata and the server's stable error
kind (``episode_closed``, ``invalid_frame``, ``vlm_unavailable``, ...), read from the
``t2reward-error`` metadata key, to branch on without parsing the message.

A failed entry of a batch call (OpenEpisodes, StepBatch) comes as an ``EntryError``
message instead of a status; ``from_entry_error`` makes it the same exception the
whole call would have raised, kind included."""

from __future__ import annotations

from typing import TYPE_CHECKING

import grpc

if TYPE_CHECKING:
    from .v1 import reward_pb2 as pb

ERROR_KIND_KEY = "t2reward-error"
"""The trailing-metadata key in which the server sends its error kind."""


class T2RewardError(Exception):
    """A call to the t2reward service failed."""

    code: grpc.StatusCode = grpc.StatusCode.UNKNOWN
    entry: int | None = None
    """For the error of one entry of a batch call: the entry's position in it."""

    def __init__(self, message: str, code: grpc.StatusCode | None = None, metadata: dict[str, str] | None = None):
        super().__init__(message)
        self.message = message
        if code is not None:
            self.code = code
        self.metadata = dict(metadata or {})

    @property
    def kind(self) -> str | None:
        """The server's stable name of the error (docs/api.md lists them), or None when
        the failure did not come from the t2reward service (no connection, a proxy, a
        client-side deadline)."""
        return self.metadata.get(ERROR_KIND_KEY)

    def __str__(self) -> str:
        return f"{self.code.name}: {self.message}"


class InvalidArgument(T2RewardError, ValueError):
    """The request was malformed: a bad box, an out-of-order frame index, a bad setting."""

    code = grpc.StatusCode.INVALID_ARGUMENT


class EpisodeNotFound(T2RewardError, KeyError):
    """The episode id is unknown, closed or expired."""

    code = grpc.StatusCode.NOT_FOUND

    def __str__(self) -> str:  # KeyError would quote the message
        return T2RewardError.__str__(self)


class ResourceExhausted(T2RewardError):
    """A limit was hit (open episodes, message size, rate); retry later or with less."""

    code = grpc.StatusCode.RESOURCE_EXHAUSTED


class Unavailable(T2RewardError, ConnectionError):
    """The server cannot be reached or is shutting down."""

    code = grpc.StatusCode.UNAVAILABLE


class DeadlineExceeded(T2RewardError, TimeoutError):
    """The call's deadline passed (for OpenEpisode the message names the setup stage)."""

    code = grpc.StatusCode.DEADLINE_EXCEEDED


class Unauthenticated(T2RewardError, PermissionError):
    """No valid bearer token was sent."""

    code = grpc.StatusCode.UNAUTHENTICATED


class PermissionDenied(T2RewardError, PermissionError):
    code = grpc.StatusCode.PERMISSION_DENIED


class FailedPrecondition(T2RewardError):
    """The episode is not in a state that allows the call."""

    code = grpc.StatusCode.FAILED_PRECONDITION


class Cancelled(T2RewardError):
    code = grpc.StatusCode.CANCELLED


class Unimplemented(T2RewardError, NotImplementedError):
    code = grpc.StatusCode.UNIMPLEMENTED


class InternalError(T2RewardError):
    """The server failed (INTERNAL, DATA_LOSS or UNKNOWN)."""

    code = grpc.StatusCode.INTERNAL


class StreamClosed(T2RewardError):
    """The frame stream has ended; no more frames can be sent or updates read."""

    code = grpc.StatusCode.CANCELLED


_BY_CODE: dict[grpc.StatusCode, type[T2RewardError]] = {
    cls.code: cls
    for cls in (
        InvalidArgument,
        EpisodeNotFound,
        ResourceExhausted,
        Unavailable,
        DeadlineExceeded,
        Unauthenticated,
        PermissionDenied,
        FailedPrecondition,
        Cancelled,
        Unimplemented,
        InternalError,
    )
}
_BY_CODE[grpc.StatusCode.DATA_LOSS] = InternalError
_BY_CODE[grpc.StatusCode.UNKNOWN] = InternalError

_CODE_BY_NUMBER: dict[int, grpc.StatusCode] = {code.value[0]: code for code in grpc.StatusCode}


def error_class(code: grpc.StatusCode) -> type[T2RewardError]:
    """The exception class raised for a status code."""
    return _BY_CODE.get(code, T2RewardError)


def from_rpc_error(error: grpc.RpcError) -> T2RewardError:
    """The ``T2RewardError`` for a failed call (``grpc.RpcError`` that is a ``grpc.Call``)."""
    code = error.code() if hasattr(error, "code") else grpc.StatusCode.UNKNOWN
    message = (error.details() if hasattr(error, "details") else None) or str(error)
    trailing = error.trailing_metadata() if hasattr(error, "trailing_metadata") else None
    metadata = {k: v if isinstance(v, str) else v.hex() for k, v in (trailing or ())}
    return error_class(code)(message, code=code, metadata=metadata)


def from_entry_error(error: pb.EntryError, entry: int | None = None) -> T2RewardError:
    """The ``T2RewardError`` for one failed entry of a batch call: the class its code
    maps to, its message, and its kind as ``kind`` (in ``metadata``, as a failed call
    carries it), so ``except EpisodeNotFound`` and ``error.kind == "episode_closed"``
    work alike for whole calls and single entries. ``entry`` is the entry's position
    in its batch, kept as the error's ``entry``."""
    code = _CODE_BY_NUMBER.get(error.code, grpc.StatusCode.UNKNOWN)
    metadata = {ERROR_KIND_KEY: error.kind} if error.kind else {}
    exception = error_class(code)(error.message, code=code, metadata=metadata)
    exception.entry = entry
    return exception
