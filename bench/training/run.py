"""One run: PPO on one scene and reward source for a step budget (or the random
policy for as many steps), logging every finished episode's goal completion."""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .sources import SERVICE_REWARDS, make_env, service_vector

ACTORS = 4
N_STEPS = 128
"""Steps per actor between PPO updates (512 per update with 4 actors)."""
FINAL_SHARE = 0.1
"""The final goal completion is the mean over the episodes that end in the last
tenth of the budget: where the curve ends."""


@dataclass
class RunResult:
    scene: str
    reward: str
    seed: int
    steps: int
    final_goal_completion: float
    steps_per_second: float
    curve: list[tuple[int, float, int]] = field(default_factory=list)
    """Per bin of the budget: its last step, the mean goal completion of the
    episodes that ended in it, and how many did."""
    seconds: float = 0.0

    def summary(self) -> dict:
        """The line printed per finished run."""
        keys = ("scene", "reward", "seed", "steps", "final_goal_completion", "steps_per_second")
        return {k: getattr(self, k) for k in keys}

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> RunResult:
        data = dict(data)
        data["curve"] = [tuple(e) for e in data.get("curve", [])]
        return cls(**data)


CURVE_BINS = 40


def binned_curve(episodes: list[tuple[int, float]], steps: int, bins: int = CURVE_BINS) -> list[tuple[int, float, int]]:
    """The episodes' goal completion averaged per bin of ``steps``; empty bins left out."""
    edges = np.linspace(0, steps, bins + 1)
    curve = []
    for lo, hi in zip(edges, edges[1:]):
        inside = [g for t, g in episodes if lo < t <= hi]
        if inside:
            curve.append((int(hi), float(np.mean(inside)), len(inside)))
    return curve


def final_goal_completion(episodes: list[tuple[int, float]], steps: int) -> float:
    start = steps * (1.0 - FINAL_SHARE)
    last = [g for t, g in episodes if t > start] or [g for _, g in episodes[-10:]]
    return float(np.mean(last)) if last else float("nan")


def episode_logger(episodes: list[tuple[int, float]]):
    """An SB3 callback appending (timesteps, goal completion) per finished episode."""
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeLog(BaseCallback):
        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done:
                    episodes.append((int(self.num_timesteps), float(info["goal_completion"])))
            return True

    return EpisodeLog()


def vec_env(scene: str, reward: str, seed: int, address: str | None):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    factories = [make_env(scene, reward, rank, seed) for rank in range(ACTORS)]
    venv = SubprocVecEnv(factories, start_method="forkserver")
    if reward in SERVICE_REWARDS:
        return service_vector(venv, scene, reward, seed, address)
    return venv


def train(scene: str, reward: str, seed: int, steps: int, address: str | None, on_steps=None) -> RunResult:
    """PPO on ``reward`` (or the random policy) for ``steps`` environment steps.
    ``on_steps(n)`` is told of progress, n steps at a time."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    episodes: list[tuple[int, float]] = []
    env = vec_env(scene, reward, seed, address)
    started = time.monotonic()
    try:
        if reward == "random":
            done = run_random(env, steps, seed, episodes, on_steps)
        else:
            from stable_baselines3 import PPO
            from stable_baselines3.common.callbacks import CallbackList
            from stable_baselines3.common.logger import Logger

            model = PPO(
                "MlpPolicy",
                env,
                n_steps=N_STEPS,
                batch_size=128,
                ent_coef=0.01,
                seed=seed,
                device="cpu",
                verbose=0,
            )
            # Without a logger of its own, SB3 makes a log directory in /tmp on every learn().
            model.set_logger(Logger(folder=None, output_formats=[]))
            callbacks = [episode_logger(episodes)]
            if on_steps is not None:
                callbacks.append(progress_callback(on_steps))
            model.learn(total_timesteps=steps, callback=CallbackList(callbacks))
            done = model.num_timesteps
    finally:
        env.close()
    seconds = time.monotonic() - started
    return RunResult(
        scene=scene,
        reward=reward,
        seed=seed,
        steps=steps,
        final_goal_completion=final_goal_completion(episodes, steps),
        steps_per_second=done / seconds,
        curve=binned_curve(episodes, steps),
        seconds=seconds,
    )


def run_random(env, steps: int, seed: int, episodes: list[tuple[int, float]], on_steps=None) -> int:
    """Uniformly random actions on every actor for ``steps`` steps in all; returns
    the steps taken."""
    rng = np.random.default_rng(seed)
    space = env.action_space
    env.reset()
    done_steps = 0
    while done_steps < steps:
        if hasattr(space, "nvec"):
            actions = np.stack([rng.integers(0, space.nvec) for _ in range(env.num_envs)])
        else:
            actions = rng.integers(0, space.n, size=env.num_envs)
        _, _, dones, infos = env.step(actions)
        done_steps += env.num_envs
        for info, finished in zip(infos, dones):
            if finished:
                episodes.append((done_steps, float(info["goal_completion"])))
        if on_steps is not None:
            on_steps(env.num_envs)
    return done_steps


def progress_callback(on_steps):
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            on_steps(self.training_env.num_envs)
            return True

    return Progress()
