"""Records the accuracy dataset from the pybullet scenes and the MuJoCo kitchen,
deterministically.

    python -m bench.accuracy.generate                  # every split, timing and scene into data/
    python -m bench.accuracy.generate --splits held-out --timings no-rest
    python -m bench.accuracy.generate --scenes MakeLine-v0 --out /tmp/data
    python -m bench.accuracy.generate --splits held-out --scenes FrankaKitchen-v0 --trajectories 20 --expert 10

Per tabletop scene: ``--expert`` trajectories of the scripted expert with random
actions mixed in, then random-policy trajectories up to ``--trajectories``, each until
the task is done or the scene's step limit, and one do/undo trajectory. The kitchen
(held-out split only) is recorded by ``t2reward.envs.kitchen.record``: ``--expert``
scripted trajectories (its four default tasks in a random order, each object resting
for the timing's rest frames after its motion), random arm motion up to
``--trajectories``, and one do/undo trajectory; one frame per step, each a decision.
The same arguments give byte-identical files (the kitchen's on one machine: its boxes
come from the GL rasteriser).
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

from .dataset import (
    ALL_SCENES,
    DATA_DIR,
    KITCHEN,
    SPLITS,
    TIMINGS,
    SceneDataset,
    Trajectory,
    check_split,
    from_document,
    path_for,
    save,
    scenes_for,
    split_dir,
)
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


def kitchen_fingerprint() -> str:
    """The kitchen recorder's own fingerprint (its package's sources, mujoco's and
    gymnasium-robotics' versions)."""
    from t2reward.envs.kitchen.record import scene_fingerprint as fingerprint

    return fingerprint()


def generate_kitchen(seed: int, trajectories: int, expert: int, settle_frames: int = TIMINGS["rest"]) -> SceneDataset:
    """The kitchen's dataset through its own recorder: ``expert`` scripted and
    ``trajectories - expert`` random trajectories and the do/undo one, each scripted
    object resting ``settle_frames`` steps after its motion."""
    from t2reward.envs.kitchen import record

    document = record.generate(
        trajectories=trajectories,
        expert=expert,
        seed=seed,
        rest_steps=settle_frames,
        command="python -m bench.accuracy.generate",
    )
    document["generator"]["settle_frames"] = settle_frames
    return from_document(document)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.accuracy.generate", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenes",
        nargs="+",
        default=None,
        choices=list(ALL_SCENES),
        help=f"default: every scene of the split ({KITCHEN} in held-out only)",
    )
    parser.add_argument("--splits", nargs="+", default=list(SPLITS), choices=list(SPLITS))
    parser.add_argument("--timings", nargs="+", default=list(TIMINGS), choices=list(TIMINGS))
    parser.add_argument("--trajectories", type=int, default=DEFAULT_TRAJECTORIES, help="expert + random, per scene")
    parser.add_argument("--expert", type=int, default=DEFAULT_EXPERT, help="how many of them follow the expert")
    parser.add_argument("--random-rate", type=float, default=DEFAULT_RANDOM_RATE, help="expert's random actions")
    parser.add_argument("--out", type=Path, default=DATA_DIR, help="the data root (<split>/<timing>/ below it)")
    args = parser.parse_args(argv)
    split_scenes = {split: list(scenes_for(split)) if args.scenes is None else args.scenes for split in args.splits}
    for split, scenes in split_scenes.items():
        for scene in scenes:
            try:
                check_split(scene, split)  # the kitchen: held-out only
            except ValueError as error:
                parser.error(str(error))
    for split in args.splits:
        for timing in args.timings:
            for scene in split_scenes[split]:
                started = time.monotonic()
                if scene == KITCHEN:
                    dataset = generate_kitchen(SPLITS[split], args.trajectories, args.expert, TIMINGS[timing])
                else:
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
