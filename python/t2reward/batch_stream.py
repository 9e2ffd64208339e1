"""One bidirectional StepBatch call per actor: each message carries frames of many
episodes (every sub-env of a vector env), each reply their results in order.

``BatchStream.step`` sends one message and waits for its reply, so a vector env's
step is one round trip whatever the number of sub-envs. Entries fail on their own:
a failed entry's ``StepResult.error`` is the exception the whole call would have
raised (``EpisodeNotFound``, ``InvalidArgument``, ... with the server's ``kind``),
and the stream goes on. Only a failure of the stream itself (the server stopping,
a message it cannot read, a reply that does not come in time) raises from ``step``
and ends the stream."""

from __future__ import annotations

import enum
import queue
import threading
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from .bidi_call import END, BidiCall
from .errors import DeadlineExceeded, InternalError, StreamClosed, T2RewardError, from_entry_error
from .v1 import reward_pb2 as pb

DEFAULT_REPLY_TIMEOUT = 30.0
"""Seconds ``BatchStream.step`` waits for its reply unless told otherwise."""

EpisodeFrameLike = pb.EpisodeFrame | tuple[str, pb.Frame]
"""An entry of a batch: an ``EpisodeFrame`` or an ``(episode_id, frame)`` pair."""


class _Default(enum.Enum):
    REPLY_TIMEOUT = "the stream's reply timeout"


STREAM_TIMEOUT = _Default.REPLY_TIMEOUT
"""``step``'s ``timeout`` when not given: the stream's ``reply_timeout``."""


@dataclass(frozen=True)
class StepResult:
    """The outcome of one entry of a batch: the RewardUpdate of a decision frame
    (None for other frames), or the entry's error, with its episode as it was."""

    episode_id: str
    update: pb.RewardUpdate | None = None
    error: T2RewardError | None = None

    @property
    def ok(self) -> bool:
        return self.error is None

    def unwrap(self) -> pb.RewardUpdate | None:
        """The update; raises the entry's error if it failed."""
        if self.error is not None:
            raise self.error
        return self.update

    @classmethod
    def from_message(cls, result: pb.StepResult, entry: int | None = None) -> StepResult:
        return cls(
            episode_id=result.episode_id,
            update=result.update if result.HasField("update") else None,
            error=from_entry_error(result.error, entry=entry) if result.HasField("error") else None,
        )


def to_episode_frame(entry: EpisodeFrameLike) -> pb.EpisodeFrame:
    if isinstance(entry, pb.EpisodeFrame):
        return entry
    episode_id, frame = entry
    return pb.EpisodeFrame(episode_id=episode_id, frame=frame)


class BatchStream(BidiCall):
    """Batches out, results in, over one StepBatch call (made by
    ``Client.step_batch()``).

    ``step`` is a request/response exchange: one message, then its reply, at most
    ``reply_timeout`` seconds later. A reply that does not come in time cancels the
    stream (a late reply could not be told from the next one) and raises
    ``DeadlineExceeded``; a stream the server ended raises its error. Either way the
    stream is over (``failure`` says why): open a new one, the episodes are as the
    last answered message left them. ``messages_sent`` and ``replies_received`` count
    what went over the wire. One ``step`` runs at a time; calls from several threads
    take turns.
    """

    def __init__(
        self,
        open_call: Callable[[Iterator[pb.StepBatchRequest]], Any],
        *,
        reply_timeout: float | None = DEFAULT_REPLY_TIMEOUT,
    ):
        self.reply_timeout = reply_timeout
        self.messages_sent = 0
        """Messages gRPC took for the wire."""
        self.replies_received = 0
        self._step_lock = threading.Lock()
        super().__init__(open_call, thread_name="t2reward-batch-stream")

    def _to_request(self, item: pb.StepBatchRequest) -> pb.StepBatchRequest:
        self.messages_sent += 1
        return item

    def _on_reply(self, reply: pb.StepBatchResponse) -> None:
        self.replies_received += 1

    @property
    def closed(self) -> bool:
        """No more steps can be sent: closed, cancelled or failed."""
        return self._half_closed or self._failure is not None

    def step(
        self, entries: Iterable[EpisodeFrameLike], *, timeout: float | None | _Default = STREAM_TIMEOUT
    ) -> list[StepResult]:
        """Sends ``entries`` as one StepBatchRequest and returns its results, one per
        entry in order. An empty batch sends nothing and returns []."""
        frames = [to_episode_frame(e) for e in entries]
        wait = self.reply_timeout if timeout is STREAM_TIMEOUT else timeout
        with self._step_lock:
            if self._failure is not None:
                raise self._raise_failure(self._failure)
            if self._half_closed:
                raise StreamClosed("the batch stream is closed")
            if not frames:
                return []
            self._requests.put(pb.StepBatchRequest(frames=frames))
            try:
                item = self._replies.get(timeout=wait)
            except queue.Empty:
                failure = self._raise_failure(
                    DeadlineExceeded(f"no StepBatch reply within {wait} s; the stream is cancelled")
                )
                self.cancel()
                raise failure from None
            if item is END:
                raise self._raise_failure(StreamClosed("the server ended the batch stream"))
            if isinstance(item, T2RewardError):
                raise self._raise_failure(item)
            if len(item.results) != len(frames):
                failure = self._raise_failure(
                    InternalError(f"a StepBatch reply has {len(item.results)} results for {len(frames)} entries")
                )
                self.cancel()
                raise failure
            return [StepResult.from_message(result, entry=i) for i, result in enumerate(item.results)]

    def close(self, timeout: float | None = 10.0) -> None:
        """Ends the stream: half-closes it and waits (at most ``timeout`` seconds,
        then cancels) for the server to end it. An error that ended the stream and
        was not raised yet is raised here."""
        self._finish(timeout)
        self._raise_unraised_failure()
