"""The recorded trajectories: detections of every frame and the ground truth of every
subgoal in it, one gzipped JSON file per scene.

A file holds the scene's task, object labels, subgoals (docs/demo-tasks.md) and
trajectories. A detection is stored as ``[label index, x1, y1, x2, y2]`` (pixels,
integers from the renderer's segmentation mask); a ground-truth row as a string of
``0``/``1``, one character per subgoal. Frame ``i`` of a trajectory belongs to step
``i // frames_per_step``; the last frame of each step is a decision frame.

The scenes: the four pybullet tabletop scenes (``t2reward.envs.SCENES``) in both splits,
and the MuJoCo kitchen (``KITCHEN``, ``t2reward.envs.kitchen``) in ``held-out`` only: it
is never used to choose defaults (``scenes_for``, ``check_split``).
"""

from __future__ import annotations

import gzip
import json
from dataclasses import dataclass, field
from pathlib import Path

from t2reward.envs import SCENES

DATA_DIR = Path(__file__).resolve().parent / "data"
IMAGE_SIZE = (640, 480)

SPLITS = {"tuning": 2025, "held-out": 7919}
"""Each split's generator seed. Trajectory seeds (and with them the layouts) of the two
never overlap. Defaults are chosen on ``tuning`` alone; ``held-out`` is only reported."""
TIMINGS = {"rest": 12, "no-rest": 0}
"""Each timing's resting frames after a step's 4 motion frames: ``rest`` shows every
outcome for 12 frames before the decision, ``no-rest`` decides on the frame the motion
ends. The kitchen has one frame per step, each a decision (as ``KitchenRewardWrapper``
pays every step); there the timing is how many steps a scripted task's object rests
after its motion before the next task starts: ``rest`` 12, ``no-rest`` none."""

KITCHEN = "FrankaKitchen-v0"
"""The MuJoCo kitchen (docs/kitchen.md), recorded by ``t2reward.envs.kitchen.record``."""
TABLETOP_SCENES = tuple(SCENES)
HELD_OUT_ONLY = (KITCHEN,)
"""Scenes that are only reported: no file of theirs exists in ``tuning``, and nothing
that chooses defaults (``tune.py``) may read them."""
SPLIT_SCENES = {"tuning": TABLETOP_SCENES, "held-out": TABLETOP_SCENES + HELD_OUT_ONLY}
ALL_SCENES = SPLIT_SCENES["held-out"]


def scenes_for(split: str) -> tuple[str, ...]:
    """The scenes of ``split``: the kitchen is in ``held-out`` only."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}")
    return SPLIT_SCENES[split]


def check_split(scene: str, split: str) -> None:
    """Raises unless ``scene`` belongs to ``split`` (the kitchen to ``held-out`` only)."""
    if scene not in scenes_for(split):
        only = " (a held-out scene: it is never used to choose defaults)" if scene in HELD_OUT_ONLY else ""
        raise ValueError(f"{scene} is not a scene of the {split} split{only}")


Box = tuple[str, float, float, float, float]
"""(label, x1, y1, x2, y2) in pixels."""


@dataclass
class Trajectory:
    """One recorded episode of a scene."""

    id: int
    policy: str
    """``expert`` (scripted expert with random actions mixed in), ``random`` or
    ``do_undo`` (completes and undoes one subgoal, over and over)."""
    seed: int
    image_sha256: str
    """SHA-256 of the first RGB image (the rules planner needs no pixels)."""
    initial: list[Box]
    initial_truth: list[bool]
    frames: list[list[Box]]
    truth: list[list[bool]]
    """Per frame, per subgoal."""
    actions: list[str] = field(default_factory=list)
    """What each step did, as the env describes it."""


@dataclass
class SceneDataset:
    """Every trajectory of one scene."""

    scene: str
    task: str
    labels: list[str]
    subgoals: list[dict]
    """``text``, ``target``, ``references`` as the scene states them."""
    frames_per_step: int
    generator: dict
    """How the file was made (seeds, policy mix), so it can be made again."""
    trajectories: list[Trajectory]
    image_size: tuple[int, int] = IMAGE_SIZE

    def by_policy(self, policy: str) -> list[Trajectory]:
        return [t for t in self.trajectories if t.policy == policy]

    def decisions(self, trajectory: Trajectory) -> list[bool]:
        """Whether each frame of ``trajectory`` ends a step."""
        n = self.frames_per_step
        return [(i + 1) % n == 0 for i in range(len(trajectory.frames))]

    @property
    def change_window(self) -> int:
        """Frames after a change of the truth in which a wrong estimate counts as
        catching up (``scoring.classify_errors``): one step of the tabletop scenes
        (motion and rest); for the kitchen, whose step is one frame, one scripted
        task's motion and rest."""
        if self.frames_per_step > 1:
            return self.frames_per_step
        g = self.generator
        return max(1, int(g.get("motion_steps", 6)) + int(g.get("rest_steps", TIMINGS["rest"])))


def split_dir(split: str = "tuning", timing: str = "rest", root: Path = DATA_DIR) -> Path:
    """Where one split and timing of every scene is kept."""
    if split not in SPLITS or timing not in TIMINGS:
        raise ValueError(f"unknown split {split!r} or timing {timing!r}")
    return root / split / timing


def split_of(directory: Path) -> str | None:
    """The split a ``split_dir`` directory belongs to (its parent's name), if any."""
    name = Path(directory).parent.name
    return name if name in SPLITS else None


def path_for(scene: str, directory: Path | None = None) -> Path:
    return (directory or split_dir()) / f"{scene}.json.gz"


def _pack_boxes(boxes: list[Box], index: dict[str, int]) -> list[list[int]]:
    return [[index[label], *(int(round(v)) for v in box)] for label, *box in boxes]


def _unpack_boxes(rows: list[list[int]], labels: list[str]) -> list[Box]:
    return [(labels[row[0]], float(row[1]), float(row[2]), float(row[3]), float(row[4])) for row in rows]


def _pack_truth(row: list[bool]) -> str:
    return "".join("1" if v else "0" for v in row)


def _unpack_truth(row: str) -> list[bool]:
    return [c == "1" for c in row]


def save(dataset: SceneDataset, path: Path) -> None:
    """Writes ``dataset``; the bytes depend only on its content (gzip without a time
    stamp), so regenerating an unchanged dataset changes no file."""
    index = {label: i for i, label in enumerate(dataset.labels)}
    document = {
        "scene": dataset.scene,
        "task": dataset.task,
        "image_size": list(dataset.image_size),
        "labels": dataset.labels,
        "subgoals": dataset.subgoals,
        "frames_per_step": dataset.frames_per_step,
        "generator": dataset.generator,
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
            for t in dataset.trajectories
        ],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.dumps(document, separators=(",", ":")).encode()
    with path.open("wb") as raw, gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0, compresslevel=9) as out:
        out.write(data)


def load(path: Path) -> SceneDataset:
    with gzip.open(path, "rt") as src:
        return from_document(json.load(src))


def from_document(document: dict) -> SceneDataset:
    """The dataset of a parsed file (what ``save`` writes, and the kitchen recorder's
    ``dataset_document``)."""
    labels = document["labels"]
    return SceneDataset(
        scene=document["scene"],
        task=document["task"],
        image_size=tuple(document["image_size"]),
        labels=labels,
        subgoals=document["subgoals"],
        frames_per_step=document["frames_per_step"],
        generator=document["generator"],
        trajectories=[
            Trajectory(
                id=t["id"],
                policy=t["policy"],
                seed=t["seed"],
                image_sha256=t["image_sha256"],
                initial=_unpack_boxes(t["initial"], labels),
                initial_truth=_unpack_truth(t["initial_truth"]),
                actions=t["actions"],
                frames=[_unpack_boxes(f, labels) for f in t["frames"]],
                truth=[_unpack_truth(r) for r in t["truth"]],
            )
            for t in document["trajectories"]
        ],
    )


def load_scene(scene: str, directory: Path | None = None) -> SceneDataset:
    """``scene``'s file in ``directory`` (default: tuning, rest). A held-out-only scene
    is refused from a ``tuning`` directory, whatever is there."""
    directory = directory or split_dir()
    split = split_of(directory)
    if split is not None:
        check_split(scene, split)
    elif scene in HELD_OUT_ONLY and "tuning" in Path(directory).parts:
        raise ValueError(f"{scene} is a held-out scene: not read from {directory}")
    path = path_for(scene, directory)
    if not path.is_file():
        raise FileNotFoundError(f"no dataset at {path}: make it with `python -m bench.accuracy.generate`")
    return load(path)
