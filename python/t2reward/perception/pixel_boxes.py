"""``PixelBoxes``: a gymnasium wrapper whose boxes come from the env's pixels.

``T2RewardWrapper`` scores an episode from ``info["detections"]``, which the scenes
fill from their own segmentation. To measure what the rewards are worth when the boxes
come from perception instead (a tracker, SAM 2), ``PixelBoxes`` sits between the env
and the reward wrapper and replaces those boxes with a ``BoxSource``'s, computed from
``env.render()``::

    env = T2RewardWrapper(
        PixelBoxes(gymnasium.make("t2reward:PlaceSameColor-v0", motion_frames=1, settle_frames=0), CsrtTracker()),
        address,
        vlm_backend="rules",
    )

On ``reset`` the source is seeded with the rendered first frame and the env's boxes of
it (``source.start(rgb, info["detections"][0])``): the boxes an episode is opened with
are the env's, as a detector or a person would give them. After each ``step`` the env
is rendered once and ``info["detections"]`` becomes ``[source.update(rgb)]``, one
frame per step. The env's own frames stay in ``info["env_detections"]``, to compare
with.

The env must render RGB arrays (``render_mode="rgb_array"``; the tabletop scenes and
the kitchen scene default to it) and report its first frame's boxes in the reset
info. ``render()`` shows the env as it stands after the step, so the source sees one
frame per step whatever the env renders inside it: a tabletop scene carries an object
across the table within one step, and a tracker that only sees the frames before and
after loses it (docs/perception.md). Make the scenes with ``motion_frames=1,
settle_frames=0``: their other frames would be rendered for nothing.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from .box_source import BoxSource


class PixelBoxes(gymnasium.Wrapper):
    """Replaces ``info["detections"]`` with ``source``'s boxes of ``env.render()``,
    one frame per step; the env's own frames move to ``info["env_detections"]``."""

    def __init__(self, env: gymnasium.Env, source: BoxSource):
        super().__init__(env)
        if env.render_mode != "rgb_array":
            raise ValueError(
                f"PixelBoxes reads env.render() as an RGB array: make the env with render_mode='rgb_array', "
                f"not {env.render_mode!r}"
            )
        self.source = source

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        frames = info.get("detections") or [[]]
        boxes = self.source.start(self._frame(), frames[0])
        return obs, dict(info, detections=[boxes], env_detections=info.get("detections", []))

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        boxes = self.source.update(self._frame())
        return obs, reward, terminated, truncated, dict(info, detections=[boxes], env_detections=info.get("detections"))

    def _frame(self) -> np.ndarray:
        rgb: Any = self.env.render()
        if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] not in (3, 4):
            shape = getattr(rgb, "shape", type(rgb).__name__)
            raise ValueError(f"env.render() must return an HxWx3 RGB array, not {shape}")
        return rgb
