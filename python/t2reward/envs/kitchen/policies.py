"""Scripted and random behaviour for the kitchen's recorded trajectories.

A policy is called once per step, before ``env.step``, and returns the arm's action;
a scripted one first moves the task's object itself through ``KitchenScene.drive``
(its joints set part of the way to FrankaKitchen's goal), as the tabletop scenes'
primitives move their objects kinematically: nobody has to solve the kitchen with the
arm to get trajectories where tasks complete.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .scene import KitchenScene

DEFAULT_MOTION_STEPS = 6
"""Steps a scripted task's object takes from start to goal (1/12 s each)."""
DEFAULT_REST_STEPS = 10
"""Steps the object then stays put before the next task: the filter needs about 8
frames of evidence to move h_hat past 0.5."""


class ScriptedPolicy:
    """Completes ``tasks`` one after the other: each task's object driven from its
    start to its goal over ``motion_steps`` steps, then left at rest for
    ``rest_steps``; with ``undo``, each is then driven back and rested again. The arm
    holds still (``arm_noise=0``) or takes random joint velocities scaled by
    ``arm_noise``. ``len(policy)`` is the number of steps it takes."""

    def __init__(
        self,
        env: KitchenScene,
        tasks: Sequence[str],
        seed: int = 0,
        motion_steps: int = DEFAULT_MOTION_STEPS,
        rest_steps: int = DEFAULT_REST_STEPS,
        arm_noise: float = 0.0,
        undo: bool = False,
        lead_steps: int = 2,
    ):
        unknown = [t for t in tasks if t not in env.tasks]
        if unknown:
            raise ValueError(f"{unknown} are not tasks of this env: {list(env.tasks)}")
        if motion_steps < 1 or rest_steps < 0 or lead_steps < 0:
            raise ValueError("motion_steps must be >= 1, rest_steps and lead_steps >= 0")
        self.env = env
        self.arm_noise = float(arm_noise)
        self._rng = np.random.default_rng(seed)
        self._action_shape: tuple[int, ...] = tuple(env.action_space.shape or ())
        ramp = [(i + 1) / motion_steps for i in range(motion_steps)]
        schedule: list[tuple[str, float] | None] = [None] * lead_steps
        for task in tasks:
            schedule += [(task, f) for f in ramp] + [None] * rest_steps
            if undo:
                schedule += [(task, 1.0 - f) for f in ramp] + [None] * rest_steps
        self.schedule = schedule
        self._step = 0

    def __len__(self) -> int:
        return len(self.schedule)

    def __call__(self) -> np.ndarray:
        if self._step < len(self.schedule):
            move = self.schedule[self._step]
            if move is not None:
                self.env.drive(*move)
        self._step += 1
        return self._arm()

    def _arm(self) -> np.ndarray:
        if self.arm_noise == 0.0:
            return np.zeros(self._action_shape)
        return self.arm_noise * self._rng.uniform(-1.0, 1.0, size=self._action_shape)


class RandomPolicy:
    """Uniformly random joint velocities for the arm, scaled by ``scale``; no object is
    driven (the arm may still push one)."""

    def __init__(self, env: KitchenScene, seed: int = 0, scale: float = 1.0):
        self._rng = np.random.default_rng(seed)
        self._shape: tuple[int, ...] = tuple(env.action_space.shape or ())
        self.scale = float(scale)

    def __call__(self) -> np.ndarray:
        return self.scale * self._rng.uniform(-1.0, 1.0, size=self._shape)
