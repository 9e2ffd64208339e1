"""What one step of a tabletop scene costs, boxes projected (no image rendered)
against boxes from a rendered mask::

    .venv/bin/python -m bench.scene_step              # every scene, both box sources
    .venv/bin/python -m bench.scene_step --steps 500 --size 320x240

Random actions from a seeded generator; the clocks run over ``env.step`` only (the
resets in between are not counted). Prints a Markdown table: wall-clock mean and
95th percentile milliseconds per step, and the process's CPU time per step
(pybullet's DIRECT client runs in this process, so CPU time does not count the time
a shared machine's other work takes the core away).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import gymnasium
import numpy as np

from t2reward.envs import SCENES
from t2reward.envs.tabletop_env import BOX_SOURCES


def step_times(env_id: str, boxes: str, steps: int, size: tuple[int, int], seed: int) -> tuple[np.ndarray, float]:
    """Wall-clock milliseconds of every step, and the mean CPU milliseconds."""
    env = gymnasium.make(env_id, boxes=boxes, render_size=size).unwrapped
    env.action_space.seed(seed)
    times, cpu = [], 0.0
    try:
        env.reset(seed=seed)
        for _ in range(steps):
            action = env.action_space.sample()
            started, started_cpu = time.perf_counter(), time.process_time()
            _, _, terminated, _, _ = env.step(action)
            times.append(time.perf_counter() - started)
            cpu += time.process_time() - started_cpu
            if terminated:
                env.reset()
    finally:
        env.close()
    return np.array(times) * 1000.0, cpu * 1000.0 / steps


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.scene_step", description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    parser.add_argument("--boxes", nargs="+", default=list(BOX_SOURCES), choices=list(BOX_SOURCES))
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--size", default="640x480", help="camera image, WIDTHxHEIGHT")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    print(f"{args.steps} random steps per scene, {width} x {height}, pid {os.getpid()}", file=sys.stderr)
    print("| scene | boxes | wall ms per step, mean | p95 | CPU ms per step |")
    print("|---|---|---:|---:|---:|")
    for scene in args.scenes:
        for boxes in args.boxes:
            ms, cpu = step_times(scene, boxes, args.steps, (width, height), args.seed)
            print(f"| {scene} | {boxes} | {ms.mean():.2f} | {np.percentile(ms, 95):.2f} | {cpu:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
