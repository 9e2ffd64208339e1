"""The gymnasium environment all tabletop scenes share.

A step executes one primitive skill (pick and place, pull, ...) as a short kinematic
motion: every frame of it is rendered and the boxes of the visible objects recorded.
Then the scene rests for a few frames (the gripper lets go and withdraws), so a
tracker sees each outcome for a while before the next decision; a scene at rest
renders the same image, so those frames reuse the last render.
The reward is the env's own: subgoals newly completed minus subgoals undone.

With ``boxes="projected"`` no frame is rendered during a step: the boxes come from
each object's geometry projected through the camera (``projected_boxes``), and an
image is rendered only when ``render()`` asks for one (the set-up image, a
re-check, a plot). ``boxes="mask"`` (the default) renders every moving frame and
takes the boxes from its segmentation mask, as the recorded datasets were made."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np

from .bounding_boxes import Detection
from .camera import DEFAULT_SIZE, Camera
from .motion import carry_path
from .subgoal import Subgoal
from .tabletop_scene import RenderedFrame, TabletopScene

DEFAULT_MOTION_FRAMES = 4
DEFAULT_SETTLE_FRAMES = 12
BOX_SOURCES = ("mask", "projected")
"""A particle filter with the paper's settings (alpha 0.7, beta 0.04) needs about 8
frames of evidence to move h_hat past 0.5 and 15 to pass 0.9; 4 + 12 frames per
step let each outcome register before the next decision."""


@dataclass
class Primitive:
    """What one action does: a description, whether the skill could be carried out
    and one pose update per rendered frame (empty when nothing moves)."""

    description: str
    succeeded: bool
    frames: list[Callable[[], None]] = field(default_factory=list)


class TabletopEnv(gymnasium.Env[np.ndarray, Any]):
    """Base of the pybullet tabletop scenes.

    Subclasses set ``task``, ``action_space``, ``observation_space`` and implement
    ``_build`` (create the objects once), ``_layout`` (place them for a new
    episode), ``_subgoal_status``, ``_primitive``, ``_observe`` and ``expert_action``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    task: str = ""
    subgoals: tuple[Subgoal, ...] = ()

    def __init__(
        self,
        render_mode: str | None = "rgb_array",
        render_size: tuple[int, int] = DEFAULT_SIZE,
        motion_frames: int = DEFAULT_MOTION_FRAMES,
        settle_frames: int = DEFAULT_SETTLE_FRAMES,
        boxes: str = "mask",
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, not {render_mode!r}")
        if boxes not in BOX_SOURCES:
            raise ValueError(f"boxes must be one of {BOX_SOURCES}, not {boxes!r}")
        if motion_frames < 1 or settle_frames < 0:
            raise ValueError("motion_frames must be >= 1 and settle_frames >= 0")
        self.render_mode = render_mode
        self.motion_frames = int(motion_frames)
        self.settle_frames = int(settle_frames)
        self.boxes = boxes
        self.camera = Camera(width=int(render_size[0]), height=int(render_size[1]))
        self._scene = TabletopScene(self.camera)
        self._build(self._scene)
        self._last_frame: RenderedFrame | None = None
        """The last rendered frame; None after the scene moved without rendering."""
        self._last_detections: list[Detection] | None = None
        self._status: list[bool] = [False] * len(self.subgoals)

    # --- the subclass interface -------------------------------------------------

    def _build(self, scene: TabletopScene) -> None:
        raise NotImplementedError

    def _layout(self, rng: np.random.Generator) -> None:
        raise NotImplementedError

    def _subgoal_status(self) -> list[bool]:
        raise NotImplementedError

    def _primitive(self, action: Any) -> Primitive:
        raise NotImplementedError

    def _observe(self) -> np.ndarray:
        raise NotImplementedError

    def expert_action(self) -> Any:
        """The scripted expert's action in the current state."""
        raise NotImplementedError

    # --- gymnasium API ----------------------------------------------------------

    @property
    def labels(self) -> list[str]:
        """Labels of the objects the scene reports in detections."""
        return self._scene.labels

    def object_positions(self) -> dict[str, np.ndarray]:
        """World positions (m) of the labelled objects, by label."""
        return self._scene.labelled_positions()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._layout(self.np_random)
        self._last_frame = None
        self._last_detections = self._detect()
        self._status = [bool(v) for v in self._subgoal_status()]
        info = {"detections": [self._last_detections], "subgoals_gt": list(self._status)}
        return self._observe(), info

    def step(self, action: Any):
        if self._last_detections is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        if isinstance(self.action_space, gymnasium.spaces.MultiDiscrete):
            action = np.asarray(action, dtype=self.action_space.dtype)
        if not self.action_space.contains(action):
            raise ValueError(f"{action!r} is not in {self.action_space}")
        primitive = self._primitive(action)
        detections = self._run(primitive)
        before = self._status
        self._status = [bool(v) for v in self._subgoal_status()]
        reward = float(sum(self._status) - sum(before))
        terminated = all(self._status)
        info = {
            "detections": detections,
            "subgoals_gt": list(self._status),
            "action": primitive.description,
            "succeeded": primitive.succeeded,
            "goal_completion": sum(self._status) / len(self._status),
        }
        return self._observe(), reward, terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._last_frame is None:
            self._last_frame = self._scene.render()
        return self._last_frame.rgb.copy()

    def _detect(self) -> list[Detection]:
        """The boxes of the scene as it stands: rendered (mask) or projected."""
        if self.boxes == "projected":
            self._last_frame = None
            return self._scene.projected_boxes()
        self._last_frame = self._scene.render()
        return self._last_frame.detections

    def close(self) -> None:
        self._scene.close()

    # --- helpers for subclasses ---------------------------------------------------

    @property
    def frames_per_step(self) -> int:
        """Frames every step reports: the motion, then the scene at rest."""
        return self.motion_frames + self.settle_frames

    def _run(self, primitive: Primitive) -> list[list[Detection]]:
        """Renders the primitive's motion frames, then repeats the resting frame; a
        skill that moves nothing repeats the unchanged frame throughout."""
        assert len(primitive.frames) in (0, self.motion_frames), primitive.description
        assert self._last_detections is not None
        frames = []
        for update in primitive.frames:
            update()
            self._last_detections = self._detect()
            frames.append(self._last_detections)
        while len(frames) < self.frames_per_step:
            frames.append(list(self._last_detections))
        return frames

    def _lift_frames(self, body: int, height: float) -> list[Callable[[], None]]:
        """Frames lifting ``body`` straight up to ``height`` (into the gripper)."""
        here = self._scene.position(body)
        return self._carry_frames(body, np.array([here[0], here[1], height]), height)

    def _carry_frames(self, body: int, end: np.ndarray, clearance: float) -> list[Callable[[], None]]:
        """Frames moving ``body`` to ``end`` over the others (see ``carry_path``)."""
        path = carry_path(self._scene.position(body), end, self.motion_frames, clearance)
        return [functools.partial(self._scene.set_position, body, pos) for pos in path]
