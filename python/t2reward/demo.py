"""``python -m t2reward.demo``: one episode of a tabletop scene played by its
scripted expert, with the rewards coming from a running t2reward service.

Prints a line per decision step (the action, the service's reward, h_hat per
subgoal next to the scene's ground truth), then saves the episode's trace as JSON
and as a PNG plot::

    python -m t2reward.demo --address 127.0.0.1:50051 --env PlaceSameColor-v0 --out out/demo
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

import gymnasium

from . import envs
from .errors import T2RewardError
from .gym import ADDRESS_VARIABLE, T2RewardWrapper
from .plot import plot_trace


def _flags(h_hat: list[float], truth: list[bool] | None) -> str:
    cells = []
    for i, h in enumerate(h_hat):
        gt = "" if truth is None or i >= len(truth) else ("/done" if truth[i] else "/open")
        cells.append(f"{h:.2f}{gt}")
    return " ".join(cells)


def run(address: str, env_id: str, seed: int, out: Path, vlm_backend: str = "rules") -> int:
    env = gymnasium.make(env_id)
    scene: Any = env.unwrapped  # a TabletopEnv: its task and expert
    wrapped = T2RewardWrapper(env, address, vlm_backend=vlm_backend, record_trace=True, seed=seed)
    try:
        _, info = wrapped.reset(seed=seed)
        print(f"task: {scene.task}")
        print(
            f"episode {info['episode_id']}: {len(wrapped.subgoals)} subgoals planned by {vlm_backend or 'the server'}"
        )
        for i, text in enumerate(wrapped.subgoals):
            print(f"  [{i}] {text}")
        print(f"step  {'action':<50} {'reward':>7}  h_hat (service) / ground truth")
        total, step, done = 0.0, 0, False
        while not done:
            step += 1
            action = scene.expert_action()
            _, reward, terminated, truncated, info = wrapped.step(action)
            total += reward
            # The plan's subgoal order and the scene's may differ; the scene's truth is
            # listed in its own order of docs/demo-tasks.md.
            print(f"{step:>4}  {info['action']:<50} {reward:>+7.3f}  {_flags(info['h_hat'], info.get('subgoals_gt'))}")
            done = terminated or truncated
        summary = wrapped.last_summary
        print(
            f"done after {step} steps: total reward {total:+.3f}, "
            f"service says {'all subgoals complete' if summary is not None and summary.done else 'not complete'}, "
            f"scene says {info['goal_completion']:.0%} of subgoals complete"
        )
        if wrapped.trace is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            trace_path, png_path = out.with_suffix(".json"), out.with_suffix(".png")
            wrapped.trace.save(trace_path)
            plot_trace(wrapped.trace, png_path)
            print(f"trace: {trace_path}\nplot:  {png_path}")
        return 0
    finally:
        wrapped.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m t2reward.demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--address", default=None, help=f"the service, host:port (default ${ADDRESS_VARIABLE})")
    parser.add_argument("--env", default="PlaceSameColor-v0", choices=sorted(envs.SCENES), help="the scene")
    parser.add_argument("--seed", type=int, default=0, help="scene layout and filter seed")
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="trace and plot path, without suffix")
    parser.add_argument("--vlm-backend", default="rules", help='planner: "rules" (offline) or "" for the server\'s')
    args = parser.parse_args(argv)
    address = args.address or os.environ.get(ADDRESS_VARIABLE)
    if not address:
        parser.error(f"no service address: pass --address or set {ADDRESS_VARIABLE}")
    try:
        return run(address, args.env, args.seed, args.out, args.vlm_backend)
    except T2RewardError as error:
        print(f"t2reward.demo: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
