"""``T2RewardWrapper``: a gymnasium wrapper whose rewards come from the t2reward
service instead of the env.

The env must render RGB frames and report, per step, the detections of every frame
it rendered in ``info["detections"]`` (a list of frames, each a list of
``(label, x1, y1, x2, y2)``), and its task text as ``env.unwrapped.task``; the
tabletop scenes of ``t2reward.envs`` do.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, cast

import gymnasium
import numpy as np

from .client import CLIENT_TIMEOUT, Client, Episode, Timeout
from .errors import T2RewardError
from .frame_stream import FrameStream
from .trace import EpisodeTrace, TraceFrame
from .v1 import reward_pb2 as pb

ADDRESS_VARIABLE = "T2REWARD_ADDRESS"

MAX_TRACE_LENGTH = 10_000
"""The most trace rows the server keeps for an episode."""


def trace_length_for(env: gymnasium.Env) -> int:
    """Trace rows enough for every frame of one episode of ``env``: its step limit
    (``spec.max_episode_steps``) times its frames per step (``frames_per_step`` of the
    tabletop scenes) and the opening frame, capped at the server's 10000; 10000 when
    either is unknown."""
    steps = env.spec.max_episode_steps if env.spec is not None else None
    per_step = getattr(env.unwrapped, "frames_per_step", None)
    if not isinstance(steps, int) or not isinstance(per_step, int):
        return MAX_TRACE_LENGTH
    return max(1, min(MAX_TRACE_LENGTH, steps * per_step + 1))


class T2RewardWrapper(gymnasium.Wrapper):
    """Replaces each step's reward with the service's.

    On ``reset`` an episode is opened from ``env.render()``, the task text and the
    first frame's detections; each ``step`` streams the step's frames (the last one
    flagged as the decision frame) and waits for that frame's RewardUpdate. The
    env's own reward stays in ``info["env_reward"]``; ``info["h_hat"]`` holds the
    service's completion estimate per subgoal in the order of ``self.subgoals`` (the
    plan's). The episode is closed on termination or truncation, and on ``close()``.

    The connection is made on the first ``reset``, so a wrapped env can be built in
    a subprocess (SB3's SubprocVecEnv) from a pickled factory. ``address`` defaults
    to the environment variable T2REWARD_ADDRESS. Other keyword options are
    FilterSettings fields, passed to ``Client.open_episode``.

    ``record_trace=True`` keeps the episode's h_hat per frame in ``self.trace``: the
    server's trace, which it keeps only when asked (FilterSettings.trace_length, off
    by default), so unless ``trace_length`` is given the wrapper asks for one row per
    frame the episode can have (``trace_length_for``).

    For a vector of envs, ``t2reward.vector`` steps every sub-env's episode with one
    message per vector step instead of one stream per sub-env.
    """

    def __init__(
        self,
        env: gymnasium.Env,
        address: str | None = None,
        *,
        token: str | None = None,
        root_certificates: bytes | str | Path | None = None,
        tls: bool = False,
        task: str | None = None,
        vlm_backend: str = "",
        labels: dict[str, str] | None = None,
        open_timeout: Timeout = CLIENT_TIMEOUT,
        reward_timeout: float | None = 30.0,
        record_trace: bool = False,
        **filter_options: Any,
    ):
        super().__init__(env)
        address = address or os.environ.get(ADDRESS_VARIABLE)
        if not address:
            raise ValueError(f"no service address: pass address= or set {ADDRESS_VARIABLE}")
        self.address = address
        self._client_options: dict[str, Any] = {"token": token, "root_certificates": root_certificates, "tls": tls}
        self._task = task
        self._vlm_backend = vlm_backend
        self._labels = dict(labels or {})
        self._open_timeout = open_timeout
        self._reward_timeout = reward_timeout
        self._filter_options = filter_options
        self._record_trace = record_trace
        if record_trace and filter_options.get("trace_length") is None:
            self._filter_options = dict(filter_options, trace_length=trace_length_for(env))
        self._client: Client | None = None
        self._episode: Episode | None = None
        self._stream: FrameStream | None = None
        self.subgoals: list[str] = []
        self.last_summary: pb.EpisodeSummary | None = None
        self.trace: EpisodeTrace | None = None

    @property
    def client(self) -> Client:
        """The connection, made on first use (in the process that uses it)."""
        if self._client is None:
            self._client = Client(self.address, **self._client_options)
        return self._client

    @property
    def episode(self) -> Episode | None:
        """The open episode, if any."""
        return self._episode

    def _task_text(self) -> str:
        if self._task is not None:
            return self._task
        task = getattr(self.env.unwrapped, "task", None)
        if not task:
            raise AttributeError("the env has no task text: give task= or set env.unwrapped.task")
        return task

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._finish_episode()
        obs, info = self.env.reset(seed=seed, options=options)
        frames = info.get("detections") or [[]]
        task = self._task_text()
        self._episode = self._open_episode(task, frames[0])
        self._stream = self._episode.stream()
        self.subgoals = self._episode.subgoals
        h0 = [1.0 if s.initially_satisfied else 0.0 for s in self._episode.plan.subgoals]
        info = dict(info, h_hat=h0, episode_id=self._episode.id, subgoals=list(self.subgoals))
        if self._record_trace:
            gt_subgoals = [s.text for s in getattr(self.env.unwrapped, "subgoals", ())] or None
            self.trace = EpisodeTrace(task=task, subgoals=list(self.subgoals), gt_subgoals=gt_subgoals)
            self.trace.frames.append(TraceFrame(0, h0, subgoals_gt=info.get("subgoals_gt")))
        return obs, info

    def _open_episode(self, task: str, initial: list) -> Episode:
        """Opens the service's episode on the env's current image; a subclass may
        open it otherwise (with plan overrides, say)."""
        return self.client.open_episode(
            cast(np.ndarray, self.env.render()),
            task,
            initial,
            labels=self._labels,
            vlm_backend=self._vlm_backend,
            timeout=self._open_timeout,
            **self._filter_options,
        )

    def step(self, action: Any):
        if self._stream is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        try:
            frames = info["detections"]
        except KeyError:
            raise KeyError('the env must report info["detections"], a list of frames of detections') from None
        decision = self._stream.send_step(frames)
        update = self._stream.update_for(decision, timeout=self._reward_timeout)
        info = dict(
            info,
            env_reward=env_reward,
            h_hat=list(update.h_hat),
            t2reward_done=update.done,
            frame_index=update.frame_index,
        )
        if self.trace is not None:
            self.trace.frames.append(
                TraceFrame(update.frame_index, list(update.h_hat), update.reward, info.get("subgoals_gt"))
            )
        if terminated or truncated:
            self._finish_episode()
            info["episode_summary"] = self.last_summary
        return obs, float(update.reward), terminated, truncated, info

    def _finish_episode(self) -> None:
        episode, self._episode, self._stream = self._episode, None, None
        if episode is not None:
            if self.trace is not None:
                self._fill_trace(episode)
            self.last_summary = episode.close()

    def _fill_trace(self, episode: Episode) -> None:
        """Replaces the decision-frame trace with the server's per-frame one, when the
        server keeps one (FilterSettings.trace_length), keeping the ground truth."""
        assert self.trace is not None
        rows = [row for row in episode.get(include_trace=True).trace if row.frame_index > 0]
        if not rows:
            return
        truth = {f.index: f.subgoals_gt for f in self.trace.frames}
        self.trace.frames[1:] = [
            TraceFrame(
                row.frame_index,
                list(row.h_hat),
                row.reward if row.HasField("reward") else None,
                truth.get(row.frame_index),
            )
            for row in rows
        ]

    def close(self) -> None:
        try:
            self._finish_episode()
        except T2RewardError:
            pass  # the server may be gone already; the env is closed regardless
        finally:
            if self._client is not None:
                self._client.close()
                self._client = None
            super().close()
