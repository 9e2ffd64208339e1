"""The gRPC client of the t2reward service."""

from __future__ import annotations

import contextlib
import enum
import threading
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, overload

import grpc
import numpy as np

from . import convert
from .batch_stream import DEFAULT_REPLY_TIMEOUT, BatchStream
from .convert import DetectionLike
from .errors import T2RewardError, Unavailable, from_entry_error, from_rpc_error
from .frame_stream import FrameStream
from .v1 import reward_pb2 as pb
from .v1 import reward_pb2_grpc

DEFAULT_TIMEOUT = 60.0
"""Seconds a unary call other than OpenEpisode and Recheck may take unless told
otherwise."""

DEFAULT_SETUP_TIMEOUT = 300.0
"""Seconds OpenEpisode and Recheck may take unless told otherwise: they run VLM
queries, which a local server answering one request at a time can take minutes for.
It matches the server's own bound on a setup (``episodes.setup_timeout``)."""


class _ClientDefault(enum.Enum):
    TIMEOUT = "the client's timeout"


CLIENT_TIMEOUT = _ClientDefault.TIMEOUT
"""A call's ``timeout`` when not given: the ``Client``'s default deadline."""

Timeout = float | None | _ClientDefault
"""Seconds, None for no deadline, or CLIENT_TIMEOUT."""

SETUP_METHODS = frozenset({"OpenEpisode", "OpenEpisodes", "Recheck"})
"""The calls that wait for the VLM, held to ``Client.setup_timeout``."""

OpenRequestLike = pb.OpenEpisodeRequest | Mapping[str, Any]
"""An OpenEpisodeRequest, or a mapping of ``open_request``'s arguments."""


def open_request(
    image: np.ndarray | bytes | None,
    task: str,
    detections: Iterable[DetectionLike] | None = None,
    *,
    plan: pb.PlanOverrides | Mapping[str, Any] | None = None,
    labels: Mapping[str, str] | None = None,
    vlm_backend: str = "",
    image_size: tuple[int, int] | None = None,
    **filter_options: Any,
) -> pb.OpenEpisodeRequest:
    """The OpenEpisodeRequest ``Client.open_episode`` sends for these arguments (see
    there); ``Client.open_episodes`` takes a list of them."""
    request = pb.OpenEpisodeRequest(
        task=task,
        initial_detections=[convert.to_detection(d) for d in detections or ()],
        filter=convert.filter_settings(**filter_options),
        labels=dict(labels or {}),
        vlm_backend=vlm_backend,
    )
    if image is not None:
        request.image = convert.encode_image(image)
    if image_size is not None:
        request.image_size.width, request.image_size.height = (int(v) for v in image_size)
    if plan is not None:
        request.plan.CopyFrom(convert.plan_overrides(plan))
    return request


class Client:
    """Connects to a t2reward server.

    ``address`` is ``host:port``. ``token`` is sent as ``authorization: Bearer
    <token>`` on every call. TLS is used when ``root_certificates`` (PEM bytes or a
    path) is given or ``tls=True`` (system roots); ``tls_server_name`` overrides the
    name checked against the server's certificate. ``timeout`` is the default
    deadline of unary calls in seconds (None: no deadline), and ``setup_timeout``
    that of OpenEpisode and Recheck, which wait for the VLM; every method also takes
    its own ``timeout``.
    """

    def __init__(
        self,
        address: str,
        *,
        token: str | None = None,
        root_certificates: bytes | str | Path | None = None,
        tls: bool = False,
        tls_server_name: str | None = None,
        timeout: float | None = DEFAULT_TIMEOUT,
        setup_timeout: float | None = DEFAULT_SETUP_TIMEOUT,
        options: Sequence[tuple[str, Any]] = (),
    ):
        self.address = address
        self.timeout = timeout
        self.setup_timeout = setup_timeout
        self._metadata: tuple[tuple[str, str], ...] = (("authorization", f"Bearer {token}"),) if token else ()
        channel_options = list(options)
        if tls_server_name:
            channel_options.append(("grpc.ssl_target_name_override", tls_server_name))
        if root_certificates is not None or tls:
            pem = root_certificates
            if isinstance(pem, (str, Path)):
                pem = Path(pem).read_bytes()
            credentials = grpc.ssl_channel_credentials(root_certificates=pem)
            self._channel = grpc.secure_channel(address, credentials, options=channel_options)
        else:
            self._channel = grpc.insecure_channel(address, options=channel_options)
        self._stub = reward_pb2_grpc.RewardServiceStub(self._channel)
        self._closed = False

    # --- plumbing -------------------------------------------------------------------

    def _deadline(self, timeout: Timeout, method: str = "") -> float | None:
        if timeout is not CLIENT_TIMEOUT:
            return timeout
        return self.setup_timeout if method in SETUP_METHODS else self.timeout

    def _unary(self, method: str, request: Any, timeout: Timeout) -> Any:
        try:
            deadline = self._deadline(timeout, method)
            return getattr(self._stub, method)(request, timeout=deadline, metadata=self._metadata)
        except grpc.RpcError as error:
            raise from_rpc_error(error) from None

    def wait_for_ready(self, timeout: float = 10.0) -> None:
        """Blocks until the channel is connected; ``Unavailable`` after ``timeout``."""
        try:
            grpc.channel_ready_future(self._channel).result(timeout=timeout)
        except grpc.FutureTimeoutError:
            raise Unavailable(f"no connection to {self.address} within {timeout} s") from None

    # --- the API --------------------------------------------------------------------

    def open_episode(
        self,
        image: np.ndarray | bytes | None,
        task: str,
        detections: Iterable[DetectionLike] | None = None,
        *,
        plan: pb.PlanOverrides | Mapping[str, Any] | None = None,
        labels: Mapping[str, str] | None = None,
        vlm_backend: str = "",
        image_size: tuple[int, int] | None = None,
        timeout: Timeout = CLIENT_TIMEOUT,
        **filter_options: Any,
    ) -> Episode:
        """Opens an episode: runs the server's setup on the first image and task.

        ``image`` is an HxWx3 uint8 array (sent as PNG) or PNG/JPEG bytes; it may be
        None only with a full ``plan`` override and ``image_size=(width, height)``.
        ``detections`` are the first frame's boxes; with the default switching filter
        the VLM's h0 is settled on them, and the first reward counts from the settled
        estimate. Keyword options named like FilterSettings fields (``particles``,
        ``alpha``, ``beta``, ``seed``, ``decision_interval``, ``reward_mode``
        ("signed"/"abs"), ``motion`` ("switching"/"paper"), ``likelihood``,
        ``switch_rate``, ``subgoal_weights``, ``completion_threshold``, ``epsilon``,
        ``trace_length``, ...) set the filter; ``motion="paper"`` is the paper's
        Algorithm 1."""
        request = open_request(
            image,
            task,
            detections,
            plan=plan,
            labels=labels,
            vlm_backend=vlm_backend,
            image_size=image_size,
            **filter_options,
        )
        response = self._unary("OpenEpisode", request, timeout)
        return Episode(self, response)

    @overload
    def open_episodes(
        self,
        requests: Iterable[OpenRequestLike],
        *,
        timeout: Timeout = ...,
        return_exceptions: Literal[False] = ...,
    ) -> list[Episode]: ...

    @overload
    def open_episodes(
        self,
        requests: Iterable[OpenRequestLike],
        *,
        timeout: Timeout = ...,
        return_exceptions: Literal[True],
    ) -> list[Episode | T2RewardError]: ...

    def open_episodes(
        self,
        requests: Iterable[OpenRequestLike],
        *,
        timeout: Timeout = CLIENT_TIMEOUT,
        return_exceptions: bool = False,
    ) -> list[Episode] | list[Episode | T2RewardError]:
        """Opens several episodes in one OpenEpisodes call, their setups running
        concurrently on the server under one deadline (the setup timeout).

        ``requests`` are OpenEpisodeRequests or mappings of ``open_request``'s
        arguments (``{"image": ..., "task": ..., "detections": ..., "seed": 3}``).
        Returns the episodes in request order. An entry that fails becomes the
        exception ``open_episode`` would have raised for it (``InvalidArgument``,
        ``ResourceExhausted``, ... with the server's ``kind``; its ``entry`` is the
        position in ``requests``): by default the episodes that did open are closed
        and the first failed entry's exception is raised; with
        ``return_exceptions=True`` it takes the entry's place in the list instead and
        the other episodes stay open. A failure of the call itself (no connection, too
        many entries) raises either way."""
        messages = [r if isinstance(r, pb.OpenEpisodeRequest) else open_request(**r) for r in requests]
        if not messages:
            return []
        response = self._unary("OpenEpisodes", pb.OpenEpisodesRequest(episodes=messages), timeout)
        if len(response.results) != len(messages):
            raise T2RewardError(f"OpenEpisodes answered {len(response.results)} of {len(messages)} entries")
        results: list[Episode | T2RewardError] = [
            Episode(self, result.episode) if result.HasField("episode") else from_entry_error(result.error, entry=i)
            for i, result in enumerate(response.results)
        ]
        if return_exceptions:
            return results
        errors = [r for r in results if isinstance(r, T2RewardError)]
        if errors:
            for result in results:
                if isinstance(result, Episode):
                    with contextlib.suppress(T2RewardError):
                        result.close()
            raise errors[0]
        return [r for r in results if isinstance(r, Episode)]

    def push_frames(
        self, episode_id: str, frames: Iterable[pb.Frame], *, timeout: Timeout = CLIENT_TIMEOUT
    ) -> pb.PushFramesResponse:
        request = pb.PushFramesRequest(episode_id=episode_id, frames=list(frames))
        return self._unary("PushFrames", request, timeout)

    def get_episode(
        self, episode_id: str, *, include_trace: bool = False, timeout: Timeout = CLIENT_TIMEOUT
    ) -> pb.GetEpisodeResponse:
        request = pb.GetEpisodeRequest(episode_id=episode_id, include_trace=include_trace)
        return self._unary("GetEpisode", request, timeout)

    def recheck(
        self,
        episode_id: str,
        image: np.ndarray | bytes,
        detections: Iterable[DetectionLike] = (),
        *,
        timeout: Timeout = CLIENT_TIMEOUT,
    ) -> pb.RecheckResponse:
        request = pb.RecheckRequest(
            episode_id=episode_id,
            image=convert.encode_image(image),
            detections=[convert.to_detection(d) for d in detections],
        )
        return self._unary("Recheck", request, timeout)

    def close_episode(self, episode_id: str, *, timeout: Timeout = CLIENT_TIMEOUT) -> pb.EpisodeSummary:
        return self._unary("CloseEpisode", pb.CloseEpisodeRequest(episode_id=episode_id), timeout).summary

    def stream_frames(self, episode_id: str, take_index, *, timeout: float | None = None) -> FrameStream:
        """A StreamFrames call for ``episode_id`` (``Episode.stream()`` is the usual way)."""

        def open_call(requests):
            return self._stub.StreamFrames(requests, timeout=timeout, metadata=self._metadata)

        return FrameStream(open_call, episode_id, take_index)

    def step_batch(
        self, *, timeout: float | None = None, reply_timeout: float | None = DEFAULT_REPLY_TIMEOUT
    ) -> BatchStream:
        """A StepBatch call: one stream for stepping many episodes, one message per
        step (see ``BatchStream``). ``timeout`` bounds the whole stream (None: no
        deadline), ``reply_timeout`` each step's wait for its reply."""

        def open_call(requests):
            return self._stub.StepBatch(requests, timeout=timeout, metadata=self._metadata)

        return BatchStream(open_call, reply_timeout=reply_timeout)

    def close(self) -> None:
        """Closes the channel; streams still open are cancelled."""
        if not self._closed:
            self._closed = True
            self._channel.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class Episode:
    """An open episode: its id and plan, and the calls that name it.

    Frame indices start at 1 (the opening image is frame 0) and are handed out by
    the episode, so ``push`` and ``stream()`` can be mixed."""

    def __init__(self, client: Client, response: pb.OpenEpisodeResponse):
        self.client = client
        self.response = response
        self._next_index = 1
        self._index_lock = threading.Lock()
        self._stream: FrameStream | None = None
        self._summary: pb.EpisodeSummary | None = None
        self._label_indices: dict[str, int] | None = None

    @property
    def id(self) -> str:
        return self.response.episode_id

    episode_id = id

    @property
    def plan(self) -> pb.Plan:
        return self.response.plan

    @property
    def subgoals(self) -> list[str]:
        """The plan's subgoal sentences, in the order of every per-subgoal array."""
        return [s.text for s in self.response.plan.subgoals]

    @property
    def label_indices(self) -> dict[str, int]:
        """Each object label's index in the plan's ``objects`` (the plan at open), the
        ``label_index`` a frame may name it by."""
        if self._label_indices is None:
            self._label_indices = convert.label_indices(self.response.plan.objects)
        return self._label_indices

    @property
    def closed(self) -> bool:
        return self._summary is not None

    def _take_index(self) -> int:
        with self._index_lock:
            index = self._next_index
            self._next_index += 1
            return index

    def make_frames(
        self,
        frames: Iterable[Iterable[DetectionLike]],
        *,
        decision_last: bool = True,
        by_label_index: bool = False,
    ) -> list[pb.Frame]:
        """Frame messages for ``frames`` (each a list of detections) with the
        episode's next indices, the last one a decision frame unless
        ``decision_last`` is False. With ``by_label_index`` the plan's objects are
        named by their ``label_index`` (other labels by name)."""
        frames = list(frames)
        names = self.label_indices if by_label_index else None
        return [
            convert.to_frame(self._take_index(), detections, decision_last and i == len(frames) - 1, names)
            for i, detections in enumerate(frames)
        ]

    def stream(self, *, timeout: float | None = None) -> FrameStream:
        """The episode's frame stream, opened on first use (and again after one
        ended with an error)."""
        if self._stream is None or self._stream.failure is not None:
            self._stream = self.client.stream_frames(self.id, self._take_index, timeout=timeout)
        return self._stream

    def push(
        self,
        frames: Iterable[Iterable[DetectionLike]],
        *,
        decision_last: bool = True,
        timeout: Timeout = CLIENT_TIMEOUT,
    ) -> pb.PushFramesResponse:
        """Sends frames (each a list of detections) in one unary call; the last one
        is a decision frame unless ``decision_last`` is False."""
        messages = self.make_frames(frames, decision_last=decision_last)
        return self.client.push_frames(self.id, messages, timeout=timeout)

    def get(self, *, include_trace: bool = False, timeout: Timeout = CLIENT_TIMEOUT) -> pb.GetEpisodeResponse:
        return self.client.get_episode(self.id, include_trace=include_trace, timeout=timeout)

    def close(self, *, timeout: Timeout = CLIENT_TIMEOUT) -> pb.EpisodeSummary:
        """Ends the stream (if any) and closes the episode; returns its summary.
        Closing again returns the same summary without a call."""
        if self._summary is None:
            if self._stream is not None:
                stream, self._stream = self._stream, None
                # The episode is closed next either way.
                with contextlib.suppress(T2RewardError):
                    stream.close()
            self._summary = self.client.close_episode(self.id, timeout=timeout)
        return self._summary

    def __enter__(self) -> Episode:
        return self

    def __exit__(self, exc_type: object, *_: object) -> None:
        if exc_type is None:
            self.close()
        else:
            # Do not mask the error in flight.
            with contextlib.suppress(T2RewardError):
                self.close()
