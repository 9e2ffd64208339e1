"""Records the accuracy dataset from the pybullet scenes, deterministically.

    python -m bench.accuracy.generate                  # every split and timing into data/
    python -m bench.accuracy.generate --splits held-out --timings no-rest
    python -m bench.accuracy.generate --scenes MakeLine-v0 --out /tmp/data

Per scene: ``--expert`` trajectories of the scripted expert with random actions mixed
in, then random-policy trajectories up to ``--trajectories``, each until the task is
done or the scene's step limit, and one do/undo trajectory. The same arguments give
byte-identical files.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import sys
import time
from pathlib import Path

from t2reward.envs import SCENES
from t2reward.envs.tabletop_env import TabletopEnv

from .dataset import DATA_DIR, SPLITS, TIMINGS, SceneDataset, Trajectory, path_for, save, split_dir
from .frame_ground_truth import FrameGroundTruth, with_frame_ground_truth
from .policies import DoUndoPolicy, ExpertPolicy, RandomPolicy

DEFAULT_TRAJECTORIES = 50
DEFAULT_EXPERT = 25
DEFAULT_RANDOM_RATE = 0.25
DO_UNDO_STEPS = 12


def scene_fingerprint(scene: str) -> str:
    """SHA-256 over the source files ``scene`` is made of (its own module and every
    shared one, not the other scenes'): a dataset recorded from other scene code no
    longer matches what the generator makes."""
    import t2reward.envs

    others = {SCENES[s][0].split(":")[0].rsplit(".", 1)[1] + ".py" for s in SCENES if s != scene}
    digest = hashlib.sha256()
    for path in sorted(Path(t2reward.envs.__file__).parent.glob("*.py")):
        if path.name not in others:
            digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def scene_class(scene: str) -> type[TabletopEnv]:
    module, name = SCENES[scene][0].split(":")
    return getattr(importlib.import_module(module), name)


def trajectory_seed(base: int, scene: str, index: int) -> int:
    return base * 10_000 + list(SCENES).index(scene) * 1_000 + index


def record(env: FrameGroundTruth, policy, seed: int, steps: int, trajectory_id: int, kind: str) -> Trajectory:
    """Runs ``policy`` from ``env.reset(seed=seed)`` for at most ``steps`` steps,
    stopping when the task is done."""
    _, info = env.reset(seed=seed)
    image = env.render()
    initial, initial_truth = info["detections"][0], info["subgoals_gt"]
    frames, truth, actions = [], [], []
    for _ in range(steps):
        _, _, terminated, _, info = env.step(policy())
        if len(env.frame_status) != len(info["detections"]) or env.frame_status[-1] != info["subgoals_gt"]:
            raise AssertionError("per-frame ground truth disagrees with the env's own")
        frames.extend(info["detections"])
        truth.extend(env.frame_status)
        actions.append(info["action"] if info["succeeded"] else f"{info['action']} (failed)")
        if terminated:
            break
    return Trajectory(
        id=trajectory_id,
        policy=kind,
        seed=seed,
        image_sha256=hashlib.sha256(image.tobytes()).hexdigest(),
        initial=[tuple(d) for d in initial],
        initial_truth=list(initial_truth),
        frames=[[tuple(d) for d in frame] for frame in frames],
        truth=truth,
        actions=actions,
    )


def make_env(scene: str, settle_frames: int = TIMINGS["rest"]) -> FrameGroundTruth:
    """The scene at 640 x 480 with per-frame ground truth, without gymnasium's step
    limit (``record`` applies it)."""
    return with_frame_ground_truth(scene_class(scene))(settle_frames=settle_frames)


def record_index(
    env: FrameGroundTruth, scene: str, seed: int, index: int, trajectories: int, expert: int, random_rate: float
) -> Trajectory:
    """Trajectory ``index`` of the scene's dataset: expert ones first, then random
    ones, then (at ``index == trajectories``) the do/undo one."""
    s = trajectory_seed(seed, scene, index)
    if index == trajectories:
        return record(env, DoUndoPolicy(scene), s, DO_UNDO_STEPS, index, "do_undo")
    step_limit = SCENES[scene][1]
    if index < expert:
        return record(env, ExpertPolicy(env, s, random_rate), s, step_limit, index, "expert")
    return record(env, RandomPolicy(env, s), s, step_limit, index, "random")


def generate_scene(
    scene: str, seed: int, trajectories: int, expert: int, random_rate: float, settle_frames: int = TIMINGS["rest"]
) -> SceneDataset:
    env = make_env(scene, settle_frames)
    try:
        recorded = [
            record_index(env, scene, seed, i, trajectories, expert, random_rate) for i in range(trajectories + 1)
        ]
        return SceneDataset(
            scene=scene,
            task=env.task,
            labels=env.labels,
            subgoals=[{"text": g.text, "target": g.target, "references": list(g.references)} for g in env.subgoals],
            frames_per_step=env.frames_per_step,
            generator={
                "command": "python -m bench.accuracy.generate",
                "seed": seed,
                "trajectories": trajectories,
                "expert": expert,
                "random_rate": random_rate,
                "do_undo_steps": DO_UNDO_STEPS,
                "step_limit": SCENES[scene][1],
                "settle_frames": settle_frames,
                "scene_sha256": scene_fingerprint(scene),
            },
            trajectories=recorded,
        )
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.accuracy.generate", description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    parser.add_argument("--splits", nargs="+", default=list(SPLITS), choices=list(SPLITS))
    parser.add_argument("--timings", nargs="+", default=list(TIMINGS), choices=list(TIMINGS))
    parser.add_argument("--trajectories", type=int, default=DEFAULT_TRAJECTORIES, help="expert + random, per scene")
    parser.add_argument("--expert", type=int, default=DEFAULT_EXPERT, help="how many of them follow the expert")
    parser.add_argument("--random-rate", type=float, default=DEFAULT_RANDOM_RATE, help="expert's random actions")
    parser.add_argument("--out", type=Path, default=DATA_DIR, help="the data root (<split>/<timing>/ below it)")
    args = parser.parse_args(argv)
    for split in args.splits:
        for timing in args.timings:
            for scene in args.scenes:
                started = time.monotonic()
                dataset = generate_scene(
                    scene, SPLITS[split], args.trajectories, args.expert, args.random_rate, TIMINGS[timing]
                )
                path = path_for(scene, split_dir(split, timing, args.out))
                save(dataset, path)
                frames = sum(len(t.frames) for t in dataset.trajectories)
                print(
                    f"{split}/{timing} {scene}: {len(dataset.trajectories)} trajectories, {frames} frames, "
                    f"{path.stat().st_size / 1024:.0f} KiB -> {path} ({time.monotonic() - started:.0f} s)",
                    file=sys.stderr,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
