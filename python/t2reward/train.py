"""``python -m t2reward.train``: stable-baselines3 training on a tabletop scene with
rewards from a running t2reward service (or the scene's own rewards, for
comparison), logging the goal-completion ratio as the paper does (Section 4.1)::

    python -m t2reward.train --env PlaceSameColor-v0 --algo ppo --steps 20000 --address 127.0.0.1:50051

Each of ``--actors`` environments runs in its own process with its own episode on
the service. Torch is held to one thread per process: the machines this runs on
share a few cores between the server, the simulators and the learner.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections import deque
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium  # noqa: E402

from . import envs  # noqa: E402
from .gym import ADDRESS_VARIABLE, T2RewardWrapper  # noqa: E402

ALGORITHMS = ("ppo", "a2c")
"""On-policy SB3 algorithms that take the scenes' MultiDiscrete actions."""


def make_env(env_id: str, rank: int, seed: int, address: str | None, render_size: tuple[int, int]):
    """A picklable factory for one actor's env: the scene, wrapped for service rewards
    unless ``address`` is None."""

    def make() -> gymnasium.Env:
        env = gymnasium.make(f"t2reward:{env_id}", render_size=render_size)
        env.reset(seed=seed + rank)
        if address is None:
            return env
        return T2RewardWrapper(env, address, vlm_backend="rules", labels={"actor": str(rank)}, seed=seed + rank)

    return make


def goal_completion_callback(window: int = 50):
    """A callback that logs ``rollout/goal_completion``: the mean, over the last
    ``window`` finished episodes, of the share of subgoals complete at their end."""
    from stable_baselines3.common.callbacks import BaseCallback

    class GoalCompletion(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.ratios: deque[float] = deque(maxlen=window)
            self.episodes = 0

        def _on_step(self) -> bool:
            infos: list[dict[str, Any]] = self.locals["infos"]
            dones = self.locals["dones"]
            for info, done in zip(infos, dones):
                if done and "goal_completion" in info:
                    self.ratios.append(float(info["goal_completion"]))
                    self.episodes += 1
            if self.ratios:
                self.logger.record("rollout/goal_completion", sum(self.ratios) / len(self.ratios))
                self.logger.record("rollout/episodes", self.episodes)
            return True

    return GoalCompletion()


def train(
    env_id: str,
    algo: str,
    steps: int,
    address: str | None,
    actors: int,
    seed: int,
    render_size: tuple[int, int],
    out: Path | None,
    progress_bar: bool = True,
):
    """Trains and returns ``(model, callback)``."""
    import torch
    from stable_baselines3 import A2C, PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    torch.set_num_threads(1)
    factories = [make_env(env_id, rank, seed, address, render_size) for rank in range(actors)]
    vec_env = SubprocVecEnv(factories, start_method="forkserver") if actors > 1 else DummyVecEnv(factories)
    try:
        n_steps = max(8, min(128, steps // actors))
        model: PPO | A2C
        if algo == "ppo":
            model = PPO(
                "MlpPolicy", vec_env, n_steps=n_steps, batch_size=min(64, n_steps * actors), seed=seed, device="cpu"
            )
        else:
            model = A2C("MlpPolicy", vec_env, n_steps=min(n_steps, 16), seed=seed, device="cpu")
        # Without a logger of its own, SB3 makes a log directory in /tmp on every learn().
        model.set_logger(Logger(folder=None, output_formats=[]))
        callback = goal_completion_callback()
        model.learn(total_timesteps=steps, callback=callback, progress_bar=progress_bar)
        if out is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            model.save(out)
        return model, callback
    finally:
        vec_env.close()


def size_argument(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` as an argparse type: ``(width, height)``."""
    width, _, height = text.lower().partition("x")
    try:
        return int(width), int(height)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m t2reward.train", description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="PlaceSameColor-v0", choices=sorted(envs.SCENES))
    parser.add_argument("--algo", default="ppo", choices=ALGORITHMS)
    parser.add_argument("--steps", type=int, default=20_000, help="environment steps in all")
    parser.add_argument("--address", default=None, help=f"the service, host:port (default ${ADDRESS_VARIABLE})")
    parser.add_argument("--env-rewards", action="store_true", help="train on the scene's own rewards instead")
    parser.add_argument("--actors", type=int, default=4, help="environment processes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--render-size", type=size_argument, default=(320, 240), help="camera image, WIDTHxHEIGHT")
    parser.add_argument("--out", type=Path, default=None, help="save the trained model here")
    parser.add_argument("--no-progress-bar", action="store_true")
    args = parser.parse_args(argv)

    address = None
    if not args.env_rewards:
        address = args.address or os.environ.get(ADDRESS_VARIABLE)
        if not address:
            parser.error(f"no service address: pass --address, set {ADDRESS_VARIABLE}, or use --env-rewards")
    _, callback = train(
        args.env,
        args.algo,
        args.steps,
        address,
        args.actors,
        args.seed,
        args.render_size,
        args.out,
        progress_bar=not args.no_progress_bar,
    )
    ratios = list(callback.ratios)
    mean = sum(ratios) / len(ratios) if ratios else float("nan")
    source = "scene" if address is None else "service"
    print(
        f"{args.env} {args.algo} {args.steps} steps ({source} rewards): "
        f"goal completion {mean:.2f} over the last {len(ratios)} episodes"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
