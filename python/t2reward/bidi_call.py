"""What the two bidirectional calls share (StreamFrames, one per episode; StepBatch,
one per actor): requests go into a queue that gRPC drains on its own thread, a reader
thread queues the replies, and closing, cancelling and the error that ended the call
work the same way for both."""

from __future__ import annotations

import abc
import queue
import threading
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import grpc

from .errors import T2RewardError, from_rpc_error

_Call = TypeVar("_Call", bound="BidiCall")

END = object()
"""Queued after the last request (half-close) and after the last reply."""


class BidiCall(abc.ABC):
    """One bidirectional call and its reader thread. Subclasses queue requests with
    ``_requests.put``, read ``_replies`` (replies, then the ``T2RewardError`` that ended
    the call if one did, then ``END``) and may turn a queued item into its message in
    ``_to_request``."""

    def __init__(self, open_call: Callable[[Iterator[Any]], Any], *, thread_name: str):
        self._requests: queue.SimpleQueue = queue.SimpleQueue()
        self._replies: queue.SimpleQueue = queue.SimpleQueue()
        self._failure: T2RewardError | None = None
        self._failure_raised = False
        self._cancelled = False
        self._half_closed = False
        self._state_lock = threading.Lock()
        self._call = open_call(self._request_iterator())
        self._reader = threading.Thread(target=self._read, name=thread_name, daemon=True)
        self._reader.start()

    # --- gRPC side ------------------------------------------------------------------

    def _to_request(self, item: Any) -> Any:
        """The message for a queued item, made as gRPC takes it for the wire."""
        return item

    def _on_reply(self, reply: Any) -> None:
        """Called on the reader thread for each reply as it arrives."""
        return None

    def _request_iterator(self) -> Iterator[Any]:
        while True:
            item = self._requests.get()
            if item is END:
                return
            yield self._to_request(item)

    def _read(self) -> None:
        try:
            for reply in self._call:
                self._on_reply(reply)
                self._replies.put(reply)
        except grpc.RpcError as error:
            self._replies.put(self._record_failure(from_rpc_error(error)))
        finally:
            self._replies.put(END)

    # --- actor side -----------------------------------------------------------------

    @property
    def failure(self) -> T2RewardError | None:
        """The error that ended the call, if one did."""
        return self._failure

    def _record_failure(self, error: T2RewardError) -> T2RewardError:
        """Keeps the first error that ended the call and returns it."""
        with self._state_lock:
            if self._failure is None:
                self._failure = error
            return self._failure

    def _raise_failure(self, error: T2RewardError) -> T2RewardError:
        """The call's error, to raise now: the first one recorded, else ``error``."""
        failure = self._record_failure(error)
        self._failure_raised = True
        return failure

    def _half_close(self) -> None:
        with self._state_lock:
            if not self._half_closed:
                self._half_closed = True
                # Also wakes gRPC's request thread, which may wait for a message.
                self._requests.put(END)

    def _finish(self, timeout: float | None) -> None:
        """Half-closes and waits (at most ``timeout`` seconds, then cancels) for the
        server to end the call."""
        self._half_close()
        self._reader.join(timeout)
        if self._reader.is_alive():
            self.cancel()
            self._reader.join(timeout)

    def _raise_unraised_failure(self) -> None:
        """Raises the error that ended the call unless it was raised already or the
        call was cancelled from this side."""
        if self._failure is not None and not self._failure_raised and not self._cancelled:
            self._failure_raised = True
            raise self._failure

    def cancel(self) -> None:
        """Abandons the call at once (replies in flight are lost)."""
        self._cancelled = True
        self._call.cancel()
        self._half_close()

    @abc.abstractmethod
    def close(self, timeout: float | None = 10.0) -> Any:
        """Ends the call: half-closes it and waits for the server to end it."""

    def __enter__(self: _Call) -> _Call:
        return self

    def __exit__(self, exc_type: object, *_: object) -> None:
        if exc_type is None:
            self.close()
        else:
            # Do not mask the error in flight.
            self.cancel()
