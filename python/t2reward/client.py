"""The gRPC client of the t2reward service."""

from __future__ import annotations

import contextlib
import enum
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, overload

import grpc
import numpy as np

from . import convert, replicas
from .batch_stream import DEFAULT_REPLY_TIMEOUT, BatchStream
from .convert import DetectionLike
from .errors import EpisodeNotFound, T2RewardError, Unavailable, from_entry_error, from_rpc_error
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


class _Replica:
    """One server address: its channel and stub."""

    def __init__(self, address: str, channel: grpc.Channel):
        self.address = address
        self.channel = channel
        self.stub = reward_pb2_grpc.RewardServiceStub(channel)


class Client:
    """Connects to a t2reward server, or to several replicas of it.

    ``address`` is ``host:port``, or a sequence of them: the replicas of one service.
    ``token`` is sent as ``authorization: Bearer <token>`` on every call. TLS is used
    when ``root_certificates`` (PEM bytes or a path) is given or ``tls=True`` (system
    roots); ``tls_server_name`` overrides the name checked against the server's
    certificate. ``timeout`` is the default deadline of unary calls in seconds (None:
    no deadline), and ``setup_timeout`` that of OpenEpisode and Recheck, which wait for
    the VLM; every method also takes its own ``timeout``.

    Several addresses: an episode lives in the memory of the replica that opened it,
    so the client keeps each episode on one replica. ``t2reward.replicas.rank`` orders
    the addresses for ``key`` by rendezvous hashing; ``addresses`` is that order and
    ``address`` its first, the preferred replica. The default key is
    ``<hostname>/<pid>``: one process keeps to one replica, the processes of a machine
    spread; give an actor's id to keep it on its replica across restarts. OpenEpisode
    and OpenEpisodes go to the preferred replica and on to the next only while one
    cannot be reached or refuses new episodes (UNAVAILABLE with no kind, or
    ``draining``: ``replicas.try_next_replica``), all tries within the call's one
    timeout. Every call naming an episode goes to the replica that opened it, or to
    ``address=`` when given, and is never retried elsewhere, where the episode is not.
    The client forgets an id once it is closed or answers NOT_FOUND; an id it does not
    know goes to the preferred replica. There is one channel per address.
    """

    def __init__(
        self,
        address: str | Sequence[str],
        *,
        key: str | None = None,
        token: str | None = None,
        root_certificates: bytes | str | Path | None = None,
        tls: bool = False,
        tls_server_name: str | None = None,
        timeout: float | None = DEFAULT_TIMEOUT,
        setup_timeout: float | None = DEFAULT_SETUP_TIMEOUT,
        options: Sequence[tuple[str, Any]] = (),
    ):
        given = [address] if isinstance(address, str) else list(address)
        if not given or not all(isinstance(a, str) and a for a in given):
            raise ValueError(f"address must be host:port or a non-empty sequence of them, not {address!r}")
        self.key = replicas.default_key() if key is None else key
        self.addresses: tuple[str, ...] = tuple(replicas.rank(self.key, given))
        """Every replica's address, in the order ``key`` prefers them."""
        self.address = self.addresses[0]
        """The preferred replica's address (with one address: that address)."""
        self.timeout = timeout
        self.setup_timeout = setup_timeout
        self._metadata: tuple[tuple[str, str], ...] = (("authorization", f"Bearer {token}"),) if token else ()
        channel_options = list(options)
        if tls_server_name:
            channel_options.append(("grpc.ssl_target_name_override", tls_server_name))
        credentials = None
        if root_certificates is not None or tls:
            pem = root_certificates
            if isinstance(pem, (str, Path)):
                pem = Path(pem).read_bytes()
            credentials = grpc.ssl_channel_credentials(root_certificates=pem)
        self._replicas: dict[str, _Replica] = {}
        for replica_address in self.addresses:
            if credentials is not None:
                channel = grpc.secure_channel(replica_address, credentials, options=channel_options)
            else:
                channel = grpc.insecure_channel(replica_address, options=channel_options)
            self._replicas[replica_address] = _Replica(replica_address, channel)
        self._homes: dict[str, str] = {}
        """The replica that opened each episode this client holds open."""
        self._last_opened = self.address
        self._homes_lock = threading.Lock()
        self._closed = False

    # --- plumbing -------------------------------------------------------------------

    def _deadline(self, timeout: Timeout, method: str = "") -> float | None:
        if timeout is not CLIENT_TIMEOUT:
            return timeout
        return self.setup_timeout if method in SETUP_METHODS else self.timeout

    def _replica(self, address: str) -> _Replica:
        try:
            return self._replicas[address]
        except KeyError:
            raise ValueError(f"{address!r} is not one of this client's addresses {list(self.addresses)}") from None

    def _call(self, address: str, method: str, request: Any, deadline: float | None) -> Any:
        try:
            return getattr(self._replica(address).stub, method)(request, timeout=deadline, metadata=self._metadata)
        except grpc.RpcError as error:
            raise from_rpc_error(error) from None

    def _open(self, method: str, request: Any, timeout: Timeout) -> tuple[str, Any]:
        """Calls ``method`` on the preferred replica, then on the next while they are
        unreachable or refuse new episodes; returns the replica that answered and its
        answer, or raises the last replica's error."""
        deadline = self._deadline(timeout, method)
        ends = None if deadline is None else time.monotonic() + deadline
        for position, address in enumerate(self.addresses):
            remaining = None if ends is None else max(0.0, ends - time.monotonic())
            try:
                response = self._call(address, method, request, remaining)
            except T2RewardError as error:
                if position + 1 < len(self.addresses) and replicas.try_next_replica(error):
                    continue
                raise
            with self._homes_lock:
                self._last_opened = address
            return address, response
        raise AssertionError("the last replica's failure is raised in the loop")

    def _opened(self, episode_id: str, address: str) -> None:
        with self._homes_lock:
            self._homes[episode_id] = address

    def _home(self, episode_id: str) -> str:
        """The replica that opened ``episode_id``; the preferred one for an id this
        client does not hold."""
        with self._homes_lock:
            return self._homes.get(episode_id, self.address)

    def _episode_call(self, method: str, request: Any, timeout: Timeout, address: str | None) -> Any:
        """A unary call naming ``request.episode_id``, on ``address`` or the episode's
        replica, and nowhere else."""
        episode_id = request.episode_id
        home = self._home(episode_id) if address is None else address
        try:
            return self._call(home, method, request, self._deadline(timeout, method))
        except EpisodeNotFound:
            # Unknown, closed or expired where it was opened: gone for good, so the
            # client stops keeping its replica.
            self._forget(episode_id, home)
            raise

    def _forget(self, episode_id: str, address: str) -> None:
        with self._homes_lock:
            if self._homes.get(episode_id) == address:
                del self._homes[episode_id]

    def wait_for_ready(self, timeout: float = 10.0) -> None:
        """Blocks until a channel is connected (with several addresses: any one of
        them); ``Unavailable`` after ``timeout``."""
        ready = threading.Event()
        futures = [grpc.channel_ready_future(replica.channel) for replica in self._replicas.values()]
        try:
            for future in futures:
                future.add_done_callback(lambda _: ready.set())
            if not ready.wait(timeout):
                where = self.address if len(self.addresses) == 1 else f"any of {', '.join(self.addresses)}"
                raise Unavailable(f"no connection to {where} within {timeout} s")
        finally:
            for future in futures:
                future.cancel()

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
        Algorithm 1.

        With several addresses the episode opens on the preferred replica, or the next
        one when it is unreachable or draining, and stays there."""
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
        address, response = self._open("OpenEpisode", request, timeout)
        return self._episode(response, address)

    def _episode(self, response: pb.OpenEpisodeResponse, address: str) -> Episode:
        self._opened(response.episode_id, address)
        return Episode(self, response, address=address)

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
        many entries) raises either way.

        With several addresses all the episodes open on one replica, as one call: the
        preferred one, or the next when it is unreachable or draining (the whole call
        moves on; a failed entry is not retried elsewhere). ``step_batch()`` opened
        after this call steps them together."""
        messages = [r if isinstance(r, pb.OpenEpisodeRequest) else open_request(**r) for r in requests]
        if not messages:
            return []
        address, response = self._open("OpenEpisodes", pb.OpenEpisodesRequest(episodes=messages), timeout)
        if len(response.results) != len(messages):
            raise T2RewardError(f"OpenEpisodes answered {len(response.results)} of {len(messages)} entries")
        results: list[Episode | T2RewardError] = [
            self._episode(result.episode, address)
            if result.HasField("episode")
            else from_entry_error(result.error, entry=i)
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

    # The calls naming an episode go to the replica that opened it, or to ``address``
    # when given (an Episode passes its own, which it keeps after the client forgets
    # the id at close).

    def push_frames(
        self,
        episode_id: str,
        frames: Iterable[pb.Frame],
        *,
        timeout: Timeout = CLIENT_TIMEOUT,
        address: str | None = None,
    ) -> pb.PushFramesResponse:
        request = pb.PushFramesRequest(episode_id=episode_id, frames=list(frames))
        return self._episode_call("PushFrames", request, timeout, address)

    def get_episode(
        self,
        episode_id: str,
        *,
        include_trace: bool = False,
        timeout: Timeout = CLIENT_TIMEOUT,
        address: str | None = None,
    ) -> pb.GetEpisodeResponse:
        request = pb.GetEpisodeRequest(episode_id=episode_id, include_trace=include_trace)
        return self._episode_call("GetEpisode", request, timeout, address)

    def recheck(
        self,
        episode_id: str,
        image: np.ndarray | bytes,
        detections: Iterable[DetectionLike] = (),
        *,
        timeout: Timeout = CLIENT_TIMEOUT,
        address: str | None = None,
    ) -> pb.RecheckResponse:
        request = pb.RecheckRequest(
            episode_id=episode_id,
            image=convert.encode_image(image),
            detections=[convert.to_detection(d) for d in detections],
        )
        return self._episode_call("Recheck", request, timeout, address)

    def close_episode(
        self, episode_id: str, *, timeout: Timeout = CLIENT_TIMEOUT, address: str | None = None
    ) -> pb.EpisodeSummary:
        home = self._home(episode_id) if address is None else address
        request = pb.CloseEpisodeRequest(episode_id=episode_id)
        summary = self._episode_call("CloseEpisode", request, timeout, home).summary
        self._forget(episode_id, home)
        return summary

    def stream_frames(
        self, episode_id: str, take_index, *, timeout: float | None = None, address: str | None = None
    ) -> FrameStream:
        """A StreamFrames call for ``episode_id``, on the replica that opened it or
        ``address`` (``Episode.stream()`` is the usual way)."""
        stub = self._replica(self._home(episode_id) if address is None else address).stub

        def open_call(requests):
            return stub.StreamFrames(requests, timeout=timeout, metadata=self._metadata)

        return FrameStream(open_call, episode_id, take_index)

    def step_batch(
        self,
        *,
        timeout: float | None = None,
        reply_timeout: float | None = DEFAULT_REPLY_TIMEOUT,
        address: str | None = None,
    ) -> BatchStream:
        """A StepBatch call: one stream for stepping many episodes, one message per
        step (see ``BatchStream``). ``timeout`` bounds the whole stream (None: no
        deadline), ``reply_timeout`` each step's wait for its reply.

        With several addresses the stream goes to ``address``, else to the replica
        that opened the latest OpenEpisodes or OpenEpisode of this client (the
        preferred one before any), and an entry for an episode on another replica
        fails with NOT_FOUND: episodes stepped together should be opened together,
        with one ``open_episodes``, or stepped on one stream per ``Episode.address``
        (as ``t2reward.vector`` does)."""
        if address is None:
            with self._homes_lock:
                address = self._last_opened
        stub = self._replica(address).stub

        def open_call(requests):
            return stub.StepBatch(requests, timeout=timeout, metadata=self._metadata)

        return BatchStream(open_call, reply_timeout=reply_timeout)

    def close(self) -> None:
        """Closes the channels; streams still open are cancelled."""
        if not self._closed:
            self._closed = True
            for replica in self._replicas.values():
                replica.channel.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class Episode:
    """An open episode: its id and plan, and the calls that name it, all made to
    ``address``, the replica that opened it.

    Frame indices start at 1 (the opening image is frame 0) and are handed out by
    the episode, so ``push`` and ``stream()`` can be mixed."""

    def __init__(self, client: Client, response: pb.OpenEpisodeResponse, *, address: str | None = None):
        self.client = client
        self.response = response
        self.address = client.address if address is None else address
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
            self._stream = self.client.stream_frames(self.id, self._take_index, timeout=timeout, address=self.address)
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
        return self.client.push_frames(self.id, messages, timeout=timeout, address=self.address)

    def get(self, *, include_trace: bool = False, timeout: Timeout = CLIENT_TIMEOUT) -> pb.GetEpisodeResponse:
        return self.client.get_episode(self.id, include_trace=include_trace, timeout=timeout, address=self.address)

    def close(self, *, timeout: Timeout = CLIENT_TIMEOUT) -> pb.EpisodeSummary:
        """Ends the stream (if any) and closes the episode; returns its summary.
        Closing again returns the same summary without a call."""
        if self._summary is None:
            if self._stream is not None:
                stream, self._stream = self._stream, None
                # The episode is closed next either way.
                with contextlib.suppress(T2RewardError):
                    stream.close()
            self._summary = self.client.close_episode(self.id, timeout=timeout, address=self.address)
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
