"""``KitchenScene``: gymnasium-robotics' FrankaKitchen-v1 (MuJoCo) in this project's
env protocol.

The wrapped env is FrankaKitchen-v1 as gymnasium-robotics ships it: a Franka arm
driven by joint velocities, a kitchen with a microwave, a kettle, an oven with four
burners and their knobs, a light switch, a slide cabinet and a hinge cabinet. This
class adds what ``t2reward.gym.T2RewardWrapper`` and the benchmarks read:

- ``task``: the instruction built from the episode's tasks, ``subgoals``: one per
  task (``t2reward.envs.kitchen.tasks``);
- ``render()``: an RGB image from a fixed camera (``mujoco.Renderer``, off-screen
  through EGL);
- ``info["detections"]``: per step one frame of ``(label, x1, y1, x2, y2)`` boxes,
  taken from a MuJoCo segmentation render of the same camera, one box per labelled
  body (``tasks.LABELS``);
- ``info["subgoals_gt"]``: per subgoal FrankaKitchen's own completion check (its
  ``compute_reward``: the task's joints within 0.3 of their goal), on the current
  state. The inner env is made with ``remove_task_when_completed=False`` so that the
  check runs every step and a task that is undone reads as not done again; the
  episode terminates when every task holds at once.

MuJoCo reads ``MUJOCO_GL`` when it is imported: this module sets it to ``egl``
(unless already set) before importing it.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Mapping, Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any, cast  # noqa: E402

import gymnasium  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from ..bounding_boxes import MIN_VISIBLE_PIXELS, Detection  # noqa: E402
from .tasks import DEFAULT_TASKS, LABELS, TASKS, check_tasks, task_text  # noqa: E402

GEOM_TYPE = int(mujoco.mjtObj.mjOBJ_GEOM)
"""The object type of a geom in a segmentation render, as a plain int: numpy compares
an array with MuJoCo's enum object element by element in Python."""

DEFAULT_RENDER_SIZE = (320, 240)
"""(width, height) of the images and of the segmentation the boxes come from."""


@dataclass(frozen=True)
class CameraPose:
    """A MuJoCo free camera: looks at ``lookat`` from ``distance`` metres, turned
    ``azimuth`` degrees about the vertical and tilted ``elevation`` degrees."""

    lookat: tuple[float, float, float] = (-0.25, 0.75, 2.0)
    distance: float = 2.9
    azimuth: float = 70.0
    elevation: float = -40.0


DEFAULT_CAMERA = CameraPose()
"""FrankaKitchen's own azimuth (70 degrees: from behind the arm and to its left), from
further back and higher up: every labelled object is in view at the start, and the
open hinge cabinet door does not cover the left burners' knobs (from straight behind,
at 90 degrees, it does)."""


class EGLUnavailable(RuntimeError):
    """MuJoCo could not open an off-screen OpenGL context."""


def _kitchen_module():
    """gymnasium-robotics' kitchen module, its envs registered; a clear error when
    the package is missing."""
    try:
        import gymnasium_robotics
        from gymnasium_robotics.envs.franka_kitchen import kitchen_env
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise ImportError(
            "the kitchen scene needs gymnasium-robotics: pip install 't2reward[kitchen]' "
            "(or scripts/python-env, which installs it)"
        ) from error
    gymnasium.register_envs(gymnasium_robotics)
    return kitchen_env


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer``; ``EGLUnavailable`` with what to do when the GL backend
    cannot start."""
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as error:
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        raise EGLUnavailable(
            f"MuJoCo could not render off-screen with MUJOCO_GL={backend}: {error}. The kitchen scene "
            "renders on the CPU through EGL: set MUJOCO_GL=egl before mujoco is first imported, and "
            "install Mesa's EGL (Debian: apt-get install libegl1 libgl1-mesa-dri)."
        ) from error


def subtree_bodies(model: mujoco.MjModel, root: int, stop: set[int]) -> list[int]:
    """``root`` and its descendants, not descending into the bodies in ``stop``."""
    children: dict[int, list[int]] = {}
    for body in range(1, model.nbody):
        children.setdefault(int(model.body_parentid[body]), []).append(body)
    found, todo = [], [root]
    while todo:
        body = todo.pop()
        found.append(body)
        todo.extend(c for c in children.get(body, ()) if c not in stop)
    return found


def label_lookup(model: mujoco.MjModel, labels: Sequence[str]) -> np.ndarray:
    """Per geom id the index of its label in ``labels`` (``tasks.LABELS``), -1 for a
    geom no label covers."""
    for label in labels:
        for part in LABELS[label]:
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, part.body) < 0:
                raise ValueError(f"the model has no body {part.body!r} for label {label!r}")
    whole = {
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, part.body)
        for label in labels
        for part in LABELS[label]
        if part.whole
    }
    lookup = np.full(model.ngeom, -1, dtype=np.int32)
    for index, label in enumerate(labels):
        for part in LABELS[label]:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, part.body)
            if part.whole:
                bodies = subtree_bodies(model, body, whole - {body})
                geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies]
            else:
                geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
                if part.near is not None:
                    near = np.asarray(part.near)
                    geoms = [g for g in geoms if np.linalg.norm(model.geom_pos[g][:2] - near) <= part.radius]
                if part.front is not None:
                    geoms = [g for g in geoms if model.geom_pos[g][2] > part.front]
            if not geoms:
                raise ValueError(f"label {label!r} covers no geom")
            lookup[geoms] = index
    return lookup


def boxes_from_segmentation(
    segmentation: np.ndarray, lookup: np.ndarray, labels: Sequence[str], min_pixels: int = MIN_VISIBLE_PIXELS
) -> list[Detection]:
    """One box per label with at least ``min_pixels`` visible pixels in a
    ``mujoco.Renderer`` segmentation (HxWx2: object id, object type), in the order of
    ``labels``; x2 and y2 are exclusive. ``lookup`` maps geom ids to label indices
    (``label_lookup``)."""
    ids, types = segmentation[..., 0].ravel(), segmentation[..., 1].ravel()
    width = segmentation.shape[1]
    pixels = np.flatnonzero((types == GEOM_TYPE) & (ids >= 0))
    label_of = lookup[ids[pixels]]
    labelled = label_of >= 0
    pixels, label_of = pixels[labelled], label_of[labelled]
    if pixels.size == 0:
        return []
    # Group the labelled pixels by label, then take each group's extent at once.
    order = np.argsort(label_of, kind="stable")
    pixels, label_of = pixels[order], label_of[order]
    starts = np.flatnonzero(np.r_[True, label_of[1:] != label_of[:-1]])
    counts = np.diff(np.r_[starts, label_of.size])
    rows, cols = pixels // width, pixels % width
    x1, x2 = np.minimum.reduceat(cols, starts), np.maximum.reduceat(cols, starts)
    y1, y2 = np.minimum.reduceat(rows, starts), np.maximum.reduceat(rows, starts)
    found = {
        int(label_of[s]): (int(x1[i]), int(y1[i]), int(x2[i]) + 1, int(y2[i]) + 1)
        for i, s in enumerate(starts)
        if counts[i] >= min_pixels
    }
    return [(label, *found[index]) for index, label in enumerate(labels) if index in found]


class KitchenScene(gymnasium.Env[dict, np.ndarray]):
    """FrankaKitchen-v1 with the tabletop scenes' protocol (see the module doc).

    ``tasks``: FrankaKitchen task keys (``tasks.TASK_NAMES``), one subgoal each, in
    order. The action is FrankaKitchen's (9 joint velocities in [-1, 1]); the
    observation is its goal dict. Each step renders one frame (``frames_per_step`` =
    1): ``info["detections"]`` holds that frame. The reward is the env's own change
    of progress: subgoals newly holding minus subgoals undone.

    ``drive(task, fraction)`` sets a task's joints part of the way from their
    starting values to FrankaKitchen's goal (0 start, 1 goal) before the next step:
    the scripted trajectories open doors and carry the kettle this way, while the
    arm does what the action says.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 12}

    def __init__(
        self,
        tasks: Sequence[str] = DEFAULT_TASKS,
        render_mode: str | None = "rgb_array",
        render_size: tuple[int, int] = DEFAULT_RENDER_SIZE,
        camera: CameraPose = DEFAULT_CAMERA,
        robot_noise_ratio: float = 0.01,
        object_noise_ratio: float = 0.0005,
        shadows: bool = False,
        min_pixels: int = MIN_VISIBLE_PIXELS,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, not {render_mode!r}")
        self.tasks = check_tasks(tasks)
        self.task = task_text(self.tasks)
        self.subgoals = tuple(TASKS[t].subgoal for t in self.tasks)
        self.render_mode = render_mode
        self.frames_per_step = 1
        self.min_pixels = int(min_pixels)
        kitchen_env = _kitchen_module()
        self._goal_indices = {t: np.asarray(kitchen_env.OBS_ELEMENT_INDICES[t]) for t in self.tasks}
        self._goals = {t: np.asarray(kitchen_env.OBS_ELEMENT_GOALS[t], dtype=float) for t in self.tasks}
        # FrankaKitchen's KitchenEnv (gymnasium-robotics ships no type information).
        self.kitchen: Any = cast(
            Any,
            gymnasium.make(
                "FrankaKitchen-v1",
                tasks_to_complete=list(self.tasks),
                terminate_on_tasks_completed=False,
                remove_task_when_completed=False,
                robot_noise_ratio=robot_noise_ratio,
                object_noise_ratio=object_noise_ratio,
                disable_env_checker=True,
            ).unwrapped,
        )
        self.model: mujoco.MjModel = self.kitchen.model
        self.data: mujoco.MjData = self.kitchen.data
        self.action_space = self.kitchen.action_space
        self.observation_space = self.kitchen.observation_space
        # The model asks for 8x multisampling and 4096-pixel shadow maps: seconds per
        # frame on a CPU renderer. Segmentation uses neither.
        self.model.vis.quality.offsamples = 0
        width, height = (int(v) for v in render_size)
        self.render_size = (width, height)
        renderer = make_renderer(self.model, width, height)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(shadows)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self._renderer: mujoco.Renderer | None = renderer
        self.camera = camera
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.lookat[:] = camera.lookat
        self._camera.distance = camera.distance
        self._camera.azimuth = camera.azimuth
        self._camera.elevation = camera.elevation
        self.labels: list[str] = list(LABELS)
        self._lookup = label_lookup(self.model, self.labels)
        self._dofs = {t: self._dof_indices(self._goal_indices[t]) for t in self.tasks}
        self._start_qpos: np.ndarray | None = None
        self._status: list[bool] = [False] * len(self.tasks)
        self._rgb: np.ndarray | None = None
        self._driven: list[str] = []

    # --- state ------------------------------------------------------------------

    def _dof_indices(self, qpos_indices: np.ndarray) -> np.ndarray:
        """The velocity indices of the joints that own these qpos entries."""
        free, ball = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
        dofs: list[int] = []
        for joint in range(self.model.njnt):
            kind = int(self.model.jnt_type[joint])
            nq, nv = {free: (7, 6), ball: (4, 3)}.get(kind, (1, 1))
            start = int(self.model.jnt_qposadr[joint])
            if any(start <= q < start + nq for q in qpos_indices):
                first = int(self.model.jnt_dofadr[joint])
                dofs.extend(range(first, first + nv))
        return np.asarray(dofs, dtype=int)

    @property
    def status(self) -> list[bool]:
        """Per subgoal whether FrankaKitchen's check holds now (the last
        ``info["subgoals_gt"]``)."""
        return list(self._status)

    def task_state(self, task: str) -> np.ndarray:
        """The task's joint values, as FrankaKitchen's ``achieved_goal`` reads them."""
        return self.data.qpos[self._goal_indices[task]].copy()

    def _check(self, achieved: Mapping[str, np.ndarray]) -> list[bool]:
        """FrankaKitchen's completion check on ``achieved`` (its ``compute_reward``,
        which lists the tasks within its threshold in ``step_task_completions``)."""
        self.kitchen.compute_reward(dict(achieved), self.kitchen.goal, {})
        done = set(self.kitchen.step_task_completions)
        return [t in done for t in self.tasks]

    def drive(self, task: str, fraction: float) -> None:
        """Puts ``task``'s joints ``fraction`` of the way from where the episode
        started to FrankaKitchen's goal, at rest; the kettle is carried along an arc
        over the hob (its orientation interpolated), a door or knob turned on its
        joint. Takes effect from the next step (which then simulates from there)."""
        if task not in self._goal_indices:
            raise ValueError(f"{task!r} is not a task of this episode: {list(self.tasks)}")
        if self._start_qpos is None:
            raise gymnasium.error.ResetNeeded("call reset() before drive()")
        f = float(np.clip(fraction, 0.0, 1.0))
        indices = self._goal_indices[task]
        start, goal = self._start_qpos[indices], self._goals[task]
        value = start + f * (goal - start)
        if task == "kettle":
            value[2] += KETTLE_LIFT * np.sin(np.pi * f)
            value[3:] /= np.linalg.norm(value[3:])
        self.data.qpos[indices] = value
        self.data.qvel[self._dofs[task]] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._rgb = None
        self._driven.append(f"{task} {f:.2f}")

    # --- gymnasium API ----------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        obs, kitchen_info = self.kitchen.reset(seed=seed)
        obs = _copy_observation(obs)
        self._start_qpos = self.data.qpos.copy()
        self._driven = []
        self._status = self._check(obs["achieved_goal"])
        self._rgb = None
        info = dict(kitchen_info, detections=[self._detect()], subgoals_gt=list(self._status))
        return obs, info

    def step(self, action: Any):
        if self._start_qpos is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        obs, kitchen_reward, _, truncated, kitchen_info = self.kitchen.step(np.asarray(action, dtype=np.float64))
        obs = _copy_observation(obs)
        self._rgb = None
        done = set(kitchen_info["step_task_completions"])
        before, self._status = self._status, [t in done for t in self.tasks]
        description = "arm" if not self._driven else "arm; drive " + ", ".join(self._driven)
        self._driven = []
        info = dict(
            kitchen_info,
            detections=[self._detect()],
            subgoals_gt=list(self._status),
            action=description,
            succeeded=True,
            goal_completion=sum(self._status) / len(self._status),
            kitchen_reward=kitchen_reward,
        )
        reward = float(sum(self._status) - sum(before))
        return obs, reward, all(self._status), truncated, info

    def _open_renderer(self) -> mujoco.Renderer:
        if self._renderer is None:
            raise gymnasium.error.ClosedEnvironmentError("the kitchen scene is closed")
        return self._renderer

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._rgb is None:
            renderer = self._open_renderer()
            renderer.update_scene(self.data, camera=self._camera)
            self._rgb = renderer.render().copy()
        return self._rgb.copy()

    def segmentation(self) -> np.ndarray:
        """The current segmentation render: HxWx2 int32 (object id, object type)."""
        renderer = self._open_renderer()
        renderer.enable_segmentation_rendering()
        try:
            renderer.update_scene(self.data, camera=self._camera)
            return renderer.render().copy()
        finally:
            renderer.disable_segmentation_rendering()

    def _detect(self) -> list[Detection]:
        return boxes_from_segmentation(self.segmentation(), self._lookup, self.labels, self.min_pixels)

    def close(self) -> None:
        renderer, self._renderer = getattr(self, "_renderer", None), None
        if renderer is not None:
            renderer.close()
        kitchen = getattr(self, "kitchen", None)
        if kitchen is not None:
            kitchen.close()


def _copy_observation(obs: dict) -> dict:
    """FrankaKitchen's goal dict with arrays of its own: the inner env hands out the
    same ``desired_goal`` arrays every step (gymnasium's checker warns of it)."""
    return {
        "observation": np.array(obs["observation"]),
        "achieved_goal": {k: np.array(v) for k, v in obs["achieved_goal"].items()},
        "desired_goal": {k: np.array(v) for k, v in obs["desired_goal"].items()},
    }


KETTLE_LIFT = 0.06
"""Metres the scripted kettle rises at the middle of its carry, over the hob's rims."""
