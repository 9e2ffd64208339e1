"""Records kitchen trajectories in the file format of ``bench/accuracy`` (its
``dataset.py``): per trajectory the first frame's boxes and truth, then the boxes and
FrankaKitchen's ground truth of every frame, so the kitchen can be scored by the
accuracy harness as a scene it was not tuned on.

    python -m t2reward.envs.kitchen.record --out /tmp/kitchen.json.gz
    python -m t2reward.envs.kitchen.record --trajectories 20 --expert 10 --seed 7919 --out data/FrankaKitchen.json.gz

Trajectories ``0 .. expert-1`` are scripted (every task, in a random order, the arm
moving randomly at ``--arm-noise``; each task's object at rest for ``--rest-steps``
after its motion), the rest up to ``--trajectories`` random arm motion, and one more
does and undoes a task twice. One frame per step, each a decision frame. The same
arguments give byte-identical files on one machine (MuJoCo is deterministic; the boxes
come from the GL renderer's rasterisation). ``python -m bench.accuracy.generate``
records the harness's kitchen files through this module, ``--rest-steps`` set by its
timing.
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .policies import DEFAULT_MOTION_STEPS, DEFAULT_REST_STEPS, RandomPolicy, ScriptedPolicy
from .scene import DEFAULT_RENDER_SIZE, KitchenScene
from .tasks import DEFAULT_TASKS, TASK_NAMES

SCENE = "FrankaKitchen-v0"
DEFAULT_TRAJECTORIES = 10
DEFAULT_EXPERT = 5
DEFAULT_SEED = 7919
"""The accuracy harness's held-out seed: the kitchen is for reporting, not tuning."""
DEFAULT_ARM_NOISE = 0.3
RANDOM_STEPS = 60
DO_UNDO_REPEATS = 2

Box = tuple[str, float, float, float, float]


@dataclass
class KitchenTrajectory:
    """One recorded episode; the fields of ``bench.accuracy.dataset.Trajectory``."""

    id: int
    policy: str
    seed: int
    image_sha256: str
    initial: list[Box]
    initial_truth: list[bool]
    frames: list[list[Box]]
    truth: list[list[bool]]
    actions: list[str] = field(default_factory=list)


def record(
    env: KitchenScene,
    policy: Callable[[], np.ndarray],
    seed: int,
    steps: int,
    trajectory_id: int = 0,
    kind: str = "expert",
) -> KitchenTrajectory:
    """Runs ``policy`` for ``steps`` steps from ``env.reset(seed=seed)`` (stopping
    early when every task holds and the policy is not scripted to go on)."""
    _, info = env.reset(seed=seed)
    image = env.render()
    assert image is not None, "recording needs render_mode='rgb_array'"
    initial, initial_truth = info["detections"][0], info["subgoals_gt"]
    frames: list[list[Box]] = []
    truth: list[list[bool]] = []
    actions: list[str] = []
    scripted = isinstance(policy, ScriptedPolicy)
    for _ in range(steps):
        _, _, terminated, _, info = env.step(policy())
        frames.extend([tuple(d) for d in frame] for frame in info["detections"])
        truth.extend([list(info["subgoals_gt"])] * len(info["detections"]))
        actions.append(info["action"])
        if terminated and not scripted:
            break
    return KitchenTrajectory(
        id=trajectory_id,
        policy=kind,
        seed=seed,
        image_sha256=hashlib.sha256(image.tobytes()).hexdigest(),
        initial=[tuple(d) for d in initial],
        initial_truth=list(initial_truth),
        frames=frames,
        truth=truth,
        actions=actions,
    )


def scene_fingerprint() -> str:
    """SHA-256 over this package's sources and the simulator's versions: a file
    recorded from other scene code no longer matches what the recorder makes."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    for package in ("mujoco", "gymnasium-robotics"):
        digest.update(f"{package}=={metadata.version(package)}\0".encode())
    return digest.hexdigest()


def record_index(
    env: KitchenScene,
    index: int,
    seed: int,
    trajectories: int,
    expert: int,
    arm_noise: float,
    rest_steps: int = DEFAULT_REST_STEPS,
) -> KitchenTrajectory:
    """Trajectory ``index`` of a dataset: scripted ones first, then random ones, then
    (at ``index == trajectories``) the do/undo one; a scripted task's object rests
    ``rest_steps`` after each motion."""
    s = seed * 10_000 + index
    rng = np.random.default_rng(s)
    if index == trajectories:
        task = env.tasks[int(rng.integers(len(env.tasks)))]
        policy = ScriptedPolicy(
            env, [task] * DO_UNDO_REPEATS, seed=s, arm_noise=arm_noise, undo=True, rest_steps=rest_steps
        )
        return record(env, policy, s, len(policy), index, "do_undo")
    if index < expert:
        order = [env.tasks[i] for i in rng.permutation(len(env.tasks))]
        noise = arm_noise if index % 2 else 0.0  # every other one with the arm at rest
        policy = ScriptedPolicy(env, order, seed=s, arm_noise=noise, rest_steps=rest_steps)
        return record(env, policy, s, len(policy), index, "expert")
    return record(env, RandomPolicy(env, seed=s), s, RANDOM_STEPS, index, "random")


def _pack_boxes(boxes: Sequence[Box], index: dict[str, int]) -> list[list[int]]:
    return [[index[label], *(int(round(v)) for v in box)] for label, *box in boxes]


def _pack_truth(row: Sequence[bool]) -> str:
    return "".join("1" if v else "0" for v in row)


def dataset_document(env: KitchenScene, trajectories: Sequence[KitchenTrajectory], generator: dict) -> dict[str, Any]:
    """The JSON document ``bench.accuracy.dataset.save`` writes for a scene."""
    index = {label: i for i, label in enumerate(env.labels)}
    return {
        "scene": SCENE,
        "task": env.task,
        "image_size": list(env.render_size),
        "labels": list(env.labels),
        "subgoals": [{"text": g.text, "target": g.target, "references": list(g.references)} for g in env.subgoals],
        "frames_per_step": env.frames_per_step,
        "generator": generator,
        "trajectories": [
            {
                "id": t.id,
                "policy": t.policy,
                "seed": t.seed,
                "image_sha256": t.image_sha256,
                "initial": _pack_boxes(t.initial, index),
                "initial_truth": _pack_truth(t.initial_truth),
                "actions": t.actions,
                "frames": [_pack_boxes(f, index) for f in t.frames],
                "truth": [_pack_truth(r) for r in t.truth],
            }
            for t in trajectories
        ],
    }


def save(document: dict[str, Any], path: Path) -> None:
    """Writes ``document`` as ``bench.accuracy.dataset.save`` does: compact JSON,
    gzip without a time stamp."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.dumps(document, separators=(",", ":")).encode()
    with path.open("wb") as raw, gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0, compresslevel=9) as out:
        out.write(data)


def generate(
    tasks: Sequence[str] = DEFAULT_TASKS,
    trajectories: int = DEFAULT_TRAJECTORIES,
    expert: int = DEFAULT_EXPERT,
    seed: int = DEFAULT_SEED,
    arm_noise: float = DEFAULT_ARM_NOISE,
    render_size: tuple[int, int] = DEFAULT_RENDER_SIZE,
    rest_steps: int = DEFAULT_REST_STEPS,
    command: str = "python -m t2reward.envs.kitchen.record",
) -> dict[str, Any]:
    """A whole dataset document: ``trajectories`` scripted and random ones and the
    do/undo one."""
    env = KitchenScene(tasks=tasks, render_size=render_size)
    try:
        recorded = [
            record_index(env, i, seed, trajectories, expert, arm_noise, rest_steps) for i in range(trajectories + 1)
        ]
        generator = {
            "command": command,
            "seed": seed,
            "trajectories": trajectories,
            "expert": expert,
            "arm_noise": arm_noise,
            "random_steps": RANDOM_STEPS,
            "do_undo_repeats": DO_UNDO_REPEATS,
            "motion_steps": DEFAULT_MOTION_STEPS,
            "rest_steps": rest_steps,
            "tasks": list(env.tasks),
            "scene_sha256": scene_fingerprint(),
        }
        return dataset_document(env, recorded, generator)
    finally:
        env.close()


def _size(text: str) -> tuple[int, int]:
    width, height = text.lower().split("x")
    return int(width), int(height)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m t2reward.envs.kitchen.record", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="the .json.gz file to write")
    parser.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS), choices=list(TASK_NAMES))
    parser.add_argument("--trajectories", type=int, default=DEFAULT_TRAJECTORIES, help="scripted + random")
    parser.add_argument("--expert", type=int, default=DEFAULT_EXPERT, help="how many of them are scripted")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--arm-noise", type=float, default=DEFAULT_ARM_NOISE, help="scripted arm's random velocities")
    parser.add_argument("--size", type=_size, default=DEFAULT_RENDER_SIZE, help="WIDTHxHEIGHT, default 320x240")
    parser.add_argument(
        "--rest-steps", type=int, default=DEFAULT_REST_STEPS, help="steps a scripted task's object rests after moving"
    )
    args = parser.parse_args(argv)
    started = time.monotonic()
    document = generate(
        args.tasks, args.trajectories, args.expert, args.seed, args.arm_noise, args.size, args.rest_steps
    )
    save(document, args.out)
    frames = sum(len(t["frames"]) for t in document["trajectories"])
    print(
        f"{SCENE}: {len(document['trajectories'])} trajectories, {frames} frames, "
        f"{args.out.stat().st_size / 1024:.0f} KiB -> {args.out} ({time.monotonic() - started:.0f} s)",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
