"""Service rewards for vector envs: one OpenEpisodes call to open every sub-env's
episode, and one StepBatch message per vector step carrying every sub-env's frames.

- ``T2RewardVecEnv`` wraps a stable-baselines3 ``VecEnv`` (``DummyVecEnv``,
  ``SubprocVecEnv``) of the raw scenes, not of ``T2RewardWrapper``s.
- ``T2RewardVectorEnv`` wraps a gymnasium ``VectorEnv`` (``SyncVectorEnv``,
  ``AsyncVectorEnv``) in any of its autoreset modes.

Both leave the envs' protocol as ``T2RewardWrapper`` has it: each sub-env renders RGB
frames, reports the detections of every frame of a step in ``info["detections"]`` (a
list of frames), and has a task text (``task`` attribute) unless ``task=`` is given.
The service side, shared by both, is ``EpisodeVector``.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from .batch_stream import BatchStream, StepResult
from .client import CLIENT_TIMEOUT, Client, Episode, Timeout, open_request
from .errors import InternalError, T2RewardError
from .gym import ADDRESS_VARIABLE
from .v1 import reward_pb2 as pb

ON_ERROR = ("raise", "info")
"""What a sub-env's failed entry does: raise its exception from the step (after the
whole step was handled), or only put it in that env's ``info["t2reward_error"]``."""

MAX_FRAMES_PER_MESSAGE = 1024
"""The server's default ``limits.max_frames_per_request``."""

FilterSeed = int | Sequence[int] | Callable[[int, int], int] | None
"""The filter seed of each episode: one for all, one per sub-env, or a function of
(sub-env index, episode number of that sub-env from 0); None lets the server draw it."""


@dataclass
class StepOutcome:
    """One sub-env's part of a vector step: its reward (0.0 when its entry failed)
    and what goes into its info."""

    reward: float
    info: dict[str, Any] = field(default_factory=dict)
    error: T2RewardError | None = None


def _first_frame(info: dict[str, Any] | None) -> list:
    frames = (info or {}).get("detections") or [[]]
    return list(frames[0])


def _frames_of(info: dict[str, Any]) -> list:
    try:
        return list(info["detections"])
    except KeyError:
        raise KeyError('the env must report info["detections"], a list of frames of detections') from None


class EpisodeVector:
    """The service side of a vector of ``num_envs`` sub-envs: one episode per sub-env
    (``episodes[i]``, None while it has none), one ``BatchStream`` for all, and the
    label indices of each episode's plan (frames name plan objects by
    ``label_index``). Connections are made on first use. ``address`` may list
    several replicas (``Client``, with ``key``): the episodes then open on the replica
    the key prefers, and a step sends one message to each replica holding episodes.

    ``open`` opens episodes with one OpenEpisodes call, ``step`` sends one StepBatch
    message (more only past ``max_frames_per_message`` frames), ``finish`` closes
    episodes. Errors of single entries are kept per sub-env in ``info
    ["t2reward_error"]``; with ``on_error="raise"`` ``raise_errors()`` raises the first
    one, which the wrappers call once a step is fully handled.
    """

    def __init__(
        self,
        num_envs: int,
        address: str | Sequence[str] | None = None,
        *,
        key: str | None = None,
        token: str | None = None,
        root_certificates: bytes | str | Path | None = None,
        tls: bool = False,
        vlm_backend: str = "",
        labels: dict[str, str] | None = None,
        open_timeout: Timeout = CLIENT_TIMEOUT,
        reward_timeout: float | None = 30.0,
        on_error: str = "raise",
        max_frames_per_message: int = MAX_FRAMES_PER_MESSAGE,
        seed: FilterSeed = None,
        **filter_options: Any,
    ):
        address = address or os.environ.get(ADDRESS_VARIABLE)
        if not address:
            raise ValueError(f"no service address: pass address= or set {ADDRESS_VARIABLE}")
        if on_error not in ON_ERROR:
            raise ValueError(f"on_error must be one of {ON_ERROR}, not {on_error!r}")
        if isinstance(seed, Sequence) and len(seed) != num_envs:
            raise ValueError(f"seed= gives {len(seed)} seeds for {num_envs} sub-envs")
        if max_frames_per_message < 1:
            raise ValueError("max_frames_per_message must be at least 1")
        self.num_envs = num_envs
        self.address = address
        self._client_options: dict[str, Any] = {
            "key": key,
            "token": token,
            "root_certificates": root_certificates,
            "tls": tls,
        }
        self._vlm_backend = vlm_backend
        self._labels = dict(labels or {})
        self._open_timeout = open_timeout
        self._reward_timeout = reward_timeout
        self.on_error = on_error
        self.max_frames_per_message = max_frames_per_message
        self._seed = seed
        self._filter_options = filter_options
        self._client: Client | None = None
        self._streams: dict[str, BatchStream] = {}
        self._latest_address: str | None = None
        self.episodes: list[Episode | None] = [None] * num_envs
        self.episodes_opened = [0] * num_envs
        """Per sub-env, the episodes opened for it so far."""
        self._h_hat: list[list[float]] = [[] for _ in range(num_envs)]
        self._errors: list[T2RewardError] = []
        self.messages_sent = 0
        """StepBatch messages sent, over every stream this vector used."""

    @property
    def client(self) -> Client:
        if self._client is None:
            self._client = Client(self.address, **self._client_options)
        return self._client

    @property
    def stream(self) -> BatchStream:
        """The StepBatch stream to the replica that opened the latest episodes (the
        only replica with one address), opened on first use and again after one
        failed."""
        return self.stream_to(self._latest_address or self.client.address)

    def stream_to(self, address: str) -> BatchStream:
        """The StepBatch stream to one replica. With several replicas the sub-envs'
        episodes may live on two at once: after a replica began draining, episodes
        reopened since are on the next one while the others carry on where they
        were, so each replica gets its own stream."""
        stream = self._streams.get(address)
        if stream is None or stream.closed:
            stream = self._streams[address] = self.client.step_batch(
                reply_timeout=self._reward_timeout, address=address
            )
        return stream

    def subgoals(self, env_index: int) -> list[str]:
        episode = self.episodes[env_index]
        return episode.subgoals if episode is not None else []

    def filter_seed(self, env_index: int) -> int | None:
        """The filter seed of the next episode of sub-env ``env_index``."""
        if self._seed is None:
            return None
        if callable(self._seed):
            return int(self._seed(env_index, self.episodes_opened[env_index]))
        if isinstance(self._seed, Sequence):
            return int(self._seed[env_index])
        return int(self._seed)

    def _fail(self, error: T2RewardError, info: dict[str, Any]) -> None:
        info["t2reward_error"] = error
        self._errors.append(error)

    def raise_errors(self) -> None:
        """With ``on_error="raise"``, raises the first entry error since the last
        call; forgets them either way."""
        errors, self._errors = self._errors, []
        if errors and self.on_error == "raise":
            raise errors[0]

    # --- episodes -------------------------------------------------------------------

    def open(
        self,
        indices: Sequence[int],
        images: Sequence[Any],
        tasks: Sequence[str],
        first_frames: Sequence[Iterable[Any]],
    ) -> list[dict[str, Any]]:
        """Opens one episode for each sub-env of ``indices`` (which must have none
        open) in one OpenEpisodes call, from its image, task and first frame's
        detections; returns what goes into each one's reset info, in order:
        ``h_hat`` (h0), ``episode_id`` and ``subgoals``."""
        indices = [int(i) for i in indices]
        if not indices:
            return []
        for i, task in zip(indices, tasks):
            if self.episodes[i] is not None:
                raise RuntimeError(f"sub-env {i} has an open episode; finish it first")
            if not task:
                raise AttributeError(f"sub-env {i} has no task text: give task= or set the env's task")
        requests = self.requests(indices, images, tasks, [list(d) for d in first_frames])
        results = self.client.open_episodes(requests, timeout=self._open_timeout, return_exceptions=True)
        infos = []
        for i, result in zip(indices, results):
            self.episodes_opened[i] += 1
            info: dict[str, Any] = {}
            if isinstance(result, Episode):
                self.episodes[i] = result
                self._latest_address = result.address
                h0 = [1.0 if s.initially_satisfied else 0.0 for s in result.plan.subgoals]
                self._h_hat[i] = h0
                info.update(h_hat=list(h0), episode_id=result.id, subgoals=list(result.subgoals))
            else:
                self._h_hat[i] = []
                self._fail(result, info)
            infos.append(info)
        return infos

    def requests(
        self,
        indices: Sequence[int],
        images: Sequence[Any],
        tasks: Sequence[str],
        first_frames: Sequence[list[Any]],
    ) -> list[pb.OpenEpisodeRequest]:
        """The OpenEpisodeRequest of each sub-env of ``indices``, in order; a subclass
        may open episodes otherwise (with plan overrides, say), as
        ``T2RewardWrapper._open_episode`` may."""
        return [
            open_request(
                np.asarray(image),
                task,
                detections,
                labels=self.episode_labels(i),
                vlm_backend=self._vlm_backend,
                seed=self.filter_seed(i),
                **self._filter_options,
            )
            for i, image, task, detections in zip(indices, images, tasks, first_frames)
        ]

    def episode_labels(self, env_index: int) -> dict[str, str]:
        """The free-form labels of sub-env ``env_index``'s episodes."""
        return {**self._labels, "env_index": str(env_index)}

    def finish(self, indices: Iterable[int], *, quiet: bool = False) -> list[dict[str, Any]]:
        """Closes the episodes of the sub-envs of ``indices``; returns what goes into
        each one's info: ``episode_summary`` (None when it had no episode or closing
        failed, then with ``t2reward_error``). ``quiet`` ignores errors of closing
        (an episode the server has already dropped)."""
        infos = []
        for i in indices:
            episode, self.episodes[int(i)] = self.episodes[int(i)], None
            info: dict[str, Any] = {"episode_summary": None}
            if episode is not None:
                try:
                    info["episode_summary"] = episode.close()
                except T2RewardError as error:
                    if not quiet:
                        self._fail(error, info)
            infos.append(info)
        return infos

    # --- steps ----------------------------------------------------------------------

    def step(self, frames: Sequence[Sequence[Iterable[Any]] | None]) -> list[StepOutcome | None]:
        """Sends the frames of one vector step, ``frames[i]`` being sub-env i's (None:
        it did not step), in one StepBatch message with each sub-env's last frame
        flagged as its decision; returns each sub-env's outcome (None where it did not
        step). For a sub-env without an episode (its opening failed) nothing is sent
        and its reward is 0."""
        if len(frames) != self.num_envs:
            raise ValueError(f"{len(frames)} lists of frames for {self.num_envs} sub-envs")
        entries: list[pb.EpisodeFrame] = []
        spans: dict[int, tuple[int, int]] = {}
        outcomes: list[StepOutcome | None] = [None] * self.num_envs
        for i, env_frames in enumerate(frames):
            if env_frames is None:
                continue
            if not env_frames:
                raise ValueError(f"sub-env {i} reported no frames for its step")
            episode = self.episodes[i]
            if episode is None:
                outcomes[i] = StepOutcome(0.0, {"h_hat": list(self._h_hat[i])})
                continue
            start = len(entries)
            for frame in episode.make_frames(env_frames, by_label_index=True):
                entries.append(pb.EpisodeFrame(episode_id=episode.id, frame=frame))
            spans[i] = (start, len(entries))
        # One message per replica holding episodes (one, unless a replica is draining),
        # split further only past max_frames_per_message.
        by_replica: dict[str, list[int]] = {}
        for i, (start, end) in spans.items():
            episode = self.episodes[i]
            assert episode is not None
            by_replica.setdefault(episode.address, []).extend(range(start, end))
        results: list[StepResult | None] = [None] * len(entries)
        for address, positions in by_replica.items():
            for first in range(0, len(positions), self.max_frames_per_message):
                chunk = positions[first : first + self.max_frames_per_message]
                answered = self.stream_to(address).step([entries[k] for k in chunk])
                self.messages_sent += 1
                for k, result in zip(chunk, answered):
                    results[k] = result
        for i, (start, end) in spans.items():
            episode = self.episodes[i]
            assert episode is not None
            info: dict[str, Any] = {"episode_id": episode.id}
            mine = [r for r in results[start:end] if r is not None]
            error = next((r.error for r in mine if r.error is not None), None)
            update = mine[-1].update
            if error is None and update is None:
                error = InternalError(f"no reward update for the decision frame of sub-env {i}")
            if update is not None:
                self._h_hat[i] = list(update.h_hat)
                info.update(h_hat=list(update.h_hat), t2reward_done=update.done, frame_index=int(update.frame_index))
            else:
                info.update(h_hat=list(self._h_hat[i]), frame_index=int(entries[end - 1].frame.index))
            if error is not None:
                self._fail(error, info)
            outcomes[i] = StepOutcome(float(update.reward) if update is not None else 0.0, info, error)
        return outcomes

    def close(self) -> None:
        """Closes every open episode and the stream and the connection; errors of
        a server already gone are ignored."""
        try:
            for i, episode in enumerate(self.episodes):
                self.episodes[i] = None
                if episode is not None:
                    with contextlib.suppress(T2RewardError):
                        episode.close()
            streams, self._streams = self._streams, {}
            for stream in streams.values():
                with contextlib.suppress(T2RewardError):
                    stream.close()
        finally:
            self._errors = []
            if self._client is not None:
                self._client.close()
                self._client = None


def _reset_info(venv: Any, index: int) -> dict[str, Any]:
    """Sub-env ``index``'s last reset info in an SB3 VecEnv: from the outermost layer
    whose ``reset_infos`` has its detections (VecEnvWrappers keep a list of their own,
    which only some fill)."""
    layer = venv
    fallback: dict[str, Any] = {}
    while layer is not None:
        infos = getattr(layer, "reset_infos", None)
        if infos is not None and index < len(infos):
            if "detections" in infos[index]:
                return infos[index]
            fallback = fallback or infos[index]
        layer = layer.__dict__.get("venv")
    return fallback


class T2RewardVecEnv(VecEnvWrapper):
    """Service rewards for a stable-baselines3 VecEnv of the raw scenes.

    ``reset()`` opens every sub-env's episode with one OpenEpisodes call (images by
    ``env_method("render")``, task texts by ``get_attr("task")`` unless ``task=``,
    first frames from ``reset_infos``); each step sends one StepBatch message with
    every sub-env's frames and takes the rewards from the updates. When a sub-env is
    done (SB3 resets it in the same step) its episode is closed, its info gets
    ``episode_summary``, and a new episode is opened from the reset sub-env's image
    and ``reset_infos``; ``reset_infos[i]`` (this wrapper's) then holds the new
    episode's ``episode_id``, ``subgoals`` and h0 as ``h_hat``. Step infos get
    ``env_reward``, ``h_hat``, ``t2reward_done``, ``frame_index`` and ``episode_id``,
    as ``T2RewardWrapper``'s.

    ``service`` is an ``EpisodeVector`` (a subclass that opens episodes its own way)
    to use instead of one built from the options.
    ``address`` (one, or several replicas) defaults to T2REWARD_ADDRESS; ``seed`` is the filter seed (see
    ``FilterSeed``: one per sub-env makes sub-env i's rewards those of
    ``T2RewardWrapper(..., seed=seed[i])``); other keyword options are FilterSettings
    fields. ``on_error`` is what a failed entry does (see ``ON_ERROR``).
    ``close()`` closes the episodes, the stream and the wrapped VecEnv.
    """

    def __init__(
        self,
        venv: VecEnv,
        address: str | Sequence[str] | None = None,
        *,
        task: str | None = None,
        service: EpisodeVector | None = None,
        **options: Any,
    ):
        super().__init__(venv)
        self.task = task
        if service is not None and (options or address is not None):
            raise ValueError("give either service= or the options to build one, not both")
        if service is not None and service.num_envs != venv.num_envs:
            raise ValueError(f"service= serves {service.num_envs} sub-envs, the VecEnv has {venv.num_envs}")
        self.service = service if service is not None else EpisodeVector(venv.num_envs, address, **options)

    def _open(self, indices: Sequence[int]) -> None:
        indices = [int(i) for i in indices]
        images = self.venv.env_method("render", indices=indices)
        tasks = [self.task] * len(indices) if self.task is not None else self.venv.get_attr("task", indices=indices)
        reset_infos = [_reset_info(self.venv, i) for i in indices]
        opened = self.service.open(indices, images, tasks, [_first_frame(info) for info in reset_infos])
        for i, reset_info, added in zip(indices, reset_infos, opened):
            self.reset_infos[i] = dict(reset_info, **added)

    def reset(self):
        self.service.finish(range(self.num_envs), quiet=True)
        obs = self.venv.reset()
        self._open(range(self.num_envs))
        self.service.raise_errors()
        return obs

    def step_wait(self):
        obs, env_rewards, dones, infos = self.venv.step_wait()
        outcomes = self.service.step([_frames_of(info) for info in infos])
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        new_infos = []
        for i, (info, outcome) in enumerate(zip(infos, outcomes)):
            assert outcome is not None
            rewards[i] = outcome.reward
            new_infos.append(dict(info, env_reward=float(env_rewards[i]), **outcome.info))
        done = [int(i) for i in np.flatnonzero(dones)]
        if done:
            for i, closed in zip(done, self.service.finish(done)):
                new_infos[i].update(closed)
            self._open(done)
        self.service.raise_errors()
        return obs, rewards, dones, new_infos

    @property
    def episodes(self) -> list[Episode | None]:
        """The open episode of each sub-env."""
        return self.service.episodes

    def close(self) -> None:
        try:
            self.service.close()
        finally:
            self.venv.close()


class T2RewardVectorEnv(gymnasium.vector.VectorWrapper):
    """Service rewards for a gymnasium VectorEnv (``SyncVectorEnv``,
    ``AsyncVectorEnv``) of the raw scenes, in its autoreset mode
    (``metadata["autoreset_mode"]``):

    - next-step (gymnasium's default): a sub-env done at step t has its episode closed
      (``episode_summary`` in its info at t); at t + 1 gymnasium resets it, ignoring
      its action, and its reward is 0, its info the reset info with the new episode's
      ``episode_id``, ``subgoals`` and h0 as ``h_hat``.
    - same-step: the done step's info, ``episode_summary`` included, is in
      ``info["final_info"]``; the new episode is opened in the same step.
    - disabled: the episode is closed when done; ``reset(options={"reset_mask":
      mask})`` opens the new ones.

    Every step sends one StepBatch message with the frames of the sub-envs that
    stepped. Images come from ``render()`` (of every sub-env: gymnasium calls all),
    task texts from ``get_attr("task")`` unless ``task=``. Options as for
    ``T2RewardVecEnv``.
    """

    def __init__(
        self,
        env: gymnasium.vector.VectorEnv,
        address: str | Sequence[str] | None = None,
        *,
        task: str | None = None,
        **options: Any,
    ):
        super().__init__(env)
        self.task = task
        self.autoreset_mode = gymnasium.vector.AutoresetMode(
            env.metadata.get("autoreset_mode", gymnasium.vector.AutoresetMode.NEXT_STEP)
        )
        self.service = EpisodeVector(env.num_envs, address, **options)
        self._resetting = np.zeros(env.num_envs, dtype=bool)
        """Sub-envs that gymnasium resets at the next step (next-step autoreset)."""

    def _open(self, indices: Sequence[int], infos: dict[str, Any]) -> dict[str, Any]:
        """Opens episodes for ``indices`` from their images and the reset infos in
        ``infos`` (vector infos), and adds each new episode's info there."""
        indices = [int(i) for i in indices]
        if not indices:
            return infos
        base: Any = self.env.unwrapped  # SyncVectorEnv, AsyncVectorEnv: get_attr
        images: Sequence[np.ndarray] | None = self.env.render()
        if images is None:
            raise ValueError("the sub-envs render nothing: make them with render_mode='rgb_array'")
        tasks = [self.task] * self.num_envs if self.task is not None else base.get_attr("task")
        detections = infos.get("detections")
        first = [_first_frame({"detections": detections[i]} if detections is not None else None) for i in indices]
        opened = self.service.open(indices, [images[i] for i in indices], [tasks[i] for i in indices], first)
        for i, added in zip(indices, opened):
            infos = self._add_info(infos, added, i)
        return infos

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        mask = (options or {}).get("reset_mask")
        indices = range(self.num_envs) if mask is None else [int(i) for i in np.flatnonzero(mask)]
        self.service.finish(indices, quiet=True)
        obs, infos = cast(Any, self.env).reset(seed=seed, options=options)
        self._resetting[list(indices)] = False
        infos = self._open(indices, infos)
        self.service.raise_errors()
        return obs, infos

    def step(self, actions):
        obs, env_rewards, terminated, truncated, infos = self.env.step(actions)
        n = self.num_envs
        same_step = self.autoreset_mode == gymnasium.vector.AutoresetMode.SAME_STEP
        resetting = self._resetting.copy() if self.autoreset_mode == gymnasium.vector.AutoresetMode.NEXT_STEP else None
        done = np.logical_or(terminated, truncated)
        final_infos = infos.get("final_info", {}) if same_step else {}

        def frames_of(i: int) -> list | None:
            if resetting is not None and resetting[i]:
                return None  # gymnasium reset this sub-env instead of stepping it
            source = final_infos if same_step and done[i] else infos
            detections = source.get("detections")
            if detections is None or not source.get("_detections", np.ones(n, dtype=bool))[i]:
                raise KeyError('the env must report info["detections"], a list of frames of detections')
            return list(detections[i])

        outcomes = self.service.step([frames_of(i) for i in range(n)])
        rewards = np.array(env_rewards, dtype=np.float64, copy=True)
        for i, outcome in enumerate(outcomes):
            if outcome is None:
                rewards[i] = 0.0
                continue
            rewards[i] = outcome.reward
            step_info = dict(outcome.info, env_reward=float(env_rewards[i]))
            if same_step and done[i]:
                final_infos = self._add_info(final_infos, step_info, i)
            else:
                infos = self._add_info(infos, step_info, i)
        finished = [int(i) for i in np.flatnonzero(done)]
        for i, closed in zip(finished, self.service.finish(finished)):
            if same_step:
                final_infos = self._add_info(final_infos, closed, i)
            else:
                infos = self._add_info(infos, closed, i)
        if same_step and finished:
            infos["final_info"] = final_infos
            infos = self._open(finished, infos)
        if resetting is not None:
            infos = self._open(np.flatnonzero(resetting).tolist(), infos)
            self._resetting = done.copy()
        self.service.raise_errors()
        return obs, rewards, terminated, truncated, infos

    @property
    def episodes(self) -> list[Episode | None]:
        """The open episode of each sub-env."""
        return self.service.episodes

    def close(self, **kwargs: Any) -> None:
        try:
            self.service.close()
        finally:
            self.env.close(**kwargs)
