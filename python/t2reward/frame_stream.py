"""One bidirectional StreamFrames call per episode.

Sending never waits for the network: frames go into a queue that gRPC drains on its
own thread, and a reader thread collects the RewardUpdates the server returns, so an
RL actor keeps stepping while rewards arrive."""

from __future__ import annotations

import queue
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .bidi_call import END, BidiCall
from .convert import DetectionLike, to_frame
from .errors import DeadlineExceeded, StreamClosed, T2RewardError
from .v1 import reward_pb2 as pb


class FrameStream(BidiCall):
    """Frames out, RewardUpdates in, for one episode.

    Made by ``Episode.stream()``. Frame indices come from the episode, so they keep
    increasing across streams and unary pushes. A frame the server rejects ends the
    stream with ``InvalidArgument``, raised by the next ``send``/``next_update``; the
    episode stays as it was before that frame and a new stream can go on with it.
    """

    def __init__(
        self,
        open_call: Callable[[Iterator[pb.StreamFramesRequest]], Any],
        episode_id: str,
        take_index: Callable[[], int],
    ):
        self._episode_id = episode_id
        self._take_index = take_index
        self._first = True
        self._ended = False
        super().__init__(open_call, thread_name=f"t2reward-stream-{episode_id[:8]}")

    def _to_request(self, frame: pb.Frame) -> pb.StreamFramesRequest:
        # The episode id is required in the first message only.
        request = pb.StreamFramesRequest(episode_id=self._episode_id if self._first else "", frame=frame)
        self._first = False
        return request

    def send(self, detections: Iterable[DetectionLike], decision: bool = False, index: int | None = None) -> int:
        """Queues one frame; returns its index. Never blocks on the server."""
        if self._failure is not None:
            raise self._raise_failure(self._failure)
        with self._state_lock:
            if self._half_closed:
                raise StreamClosed("the stream is closed")
            frame_index = self._take_index() if index is None else int(index)
            self._requests.put(to_frame(frame_index, detections, decision))
        return frame_index

    def send_step(self, frames: Iterable[Iterable[DetectionLike]]) -> int:
        """Queues the frames of one env step, the last flagged as the decision frame;
        returns the decision frame's index (the one its RewardUpdate will carry)."""
        frames = list(frames)
        if not frames:
            raise ValueError("a step needs at least one frame")
        for detections in frames[:-1]:
            self.send(detections)
        return self.send(frames[-1], decision=True)

    def next_update(self, timeout: float | None = None) -> pb.RewardUpdate:
        """The next RewardUpdate, waiting at most ``timeout`` seconds."""
        if self._ended:
            raise self._failure or StreamClosed("the stream has ended")
        try:
            item = self._replies.get(timeout=timeout)
        except queue.Empty:
            raise DeadlineExceeded(f"no reward update within {timeout} s") from None
        if item is END:
            self._ended = True
            raise StreamClosed("the server ended the stream")
        if isinstance(item, T2RewardError):
            self._ended = True
            # Consume the end marker that follows an error.
            self._replies.get()
            raise self._raise_failure(item)
        return item

    def update_for(self, frame_index: int, timeout: float | None = None) -> pb.RewardUpdate:
        """Waits for the update answering ``frame_index``; earlier updates (of
        decisions nobody waited for) are skipped."""
        while True:
            update = self.next_update(timeout)
            if update.frame_index >= frame_index:
                return update

    def __iter__(self) -> Iterator[pb.RewardUpdate]:
        """Updates until the stream ends (after ``close``, or an error, which raises)."""
        while True:
            try:
                yield self.next_update()
            except StreamClosed:
                return

    def close(self, timeout: float | None = 10.0) -> list[pb.RewardUpdate]:
        """Ends the stream: sends no more frames, waits for the server to answer the
        frames already sent and returns the updates nobody has read yet. An error
        that ended the stream and was not raised yet is raised here."""
        self._finish(timeout)
        rest = []
        while not self._ended:
            try:
                item = self._replies.get_nowait()
            except queue.Empty:
                break
            if item is END:
                self._ended = True
            elif not isinstance(item, T2RewardError):
                rest.append(item)
        self._raise_unraised_failure()
        return rest
