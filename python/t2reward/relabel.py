"""Minari datasets relabelled with T²-VLM rewards.

A Minari dataset (Farama's offline-RL format, ``pip install "t2reward[minari]"``)
recorded from an env that reports detections keeps them in its episode ``infos``; this
module gives those episodes the rewards the service would have given them online and
writes a new dataset with the same observations, actions, terminations, truncations
and infos, and the relabelled rewards::

    from t2reward.relabel import record_dataset, relabel_dataset

    record_dataset("t2reward/place-same-color-random-v0", "PlaceSameColor-v0", episodes=3)
    result = relabel_dataset("t2reward/place-same-color-random-v0", "t2reward/place-same-color-t2-v0")
    result.rewards  # one array per episode, one reward per step

or ``python -m t2reward.relabel --dataset ID --new-dataset ID``.

The infos each episode needs, one entry for the reset and one per step (Minari stores
infos that way), are ``INFO_KEYS``:

- ``detections``: JSON text, the frames of detections of that reset or step, each
  frame a list of ``[label, x1, y1, x2, y2]`` (``info["detections"]`` of the tabletop
  scenes, written by ``recorded_infos``); the reset's single frame is the episode's
  initial detections, the rules planner's input.
- ``task``: the task text (``env.unwrapped.task``); the reset's entry is read.
- ``image_size``: ``[width, height]`` of the camera the boxes are in.

``task`` and ``image_size`` may be left out of the infos when the caller gives them,
or when the dataset's env spec makes an env that has them (``env.unwrapped.task`` and
``camera``). ``DetectionCollector`` records them (a gymnasium wrapper, like Minari's
``DataCollector`` but without the jax that needs), and so does
``DetectionsStepDataCallback`` for a ``minari.DataCollector(env,
step_data_callback=DetectionsStepDataCallback, record_infos=True)``.

Two backends give the same rewards, bit for bit, for the same filter settings and
seeds: ``via="subcommand"`` runs ``t2reward relabel`` (docs/relabel.md: no server)
on a JSON Lines file, ``via="service"`` opens one episode per dataset episode on a server
and pushes its frames. Either way every env step is one decision, on its last frame,
as ``T2RewardWrapper`` sends them, and episode ``i`` (its id in the dataset) runs with
filter seed ``seed + i``, so a wrapper opened with that seed on the same frames
returns the same rewards.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from . import convert
from .client import Client
from .gym import ADDRESS_VARIABLE

try:
    import minari
    from minari.data_collector import EpisodeBuffer
    from minari.storage import get_dataset_path
except ImportError as error:  # pragma: no cover
    raise ImportError('t2reward.relabel needs Minari: pip install "t2reward[minari]"') from error

INFO_DETECTIONS = "detections"
INFO_TASK = "task"
INFO_IMAGE_SIZE = "image_size"
INFO_KEYS = (INFO_DETECTIONS, INFO_TASK, INFO_IMAGE_SIZE)
"""The infos relabelling reads, one entry for the reset and one per step."""

BINARY_VARIABLE = "T2REWARD_BIN"
REPO = Path(__file__).resolve().parents[2]
"""The source checkout, where ``target/`` holds a built binary (an editable install)."""

VIAS = ("subcommand", "service")
DEFAULT_PLANNER = "rules"
MAX_FRAMES_PER_PUSH = 1024
"""The server's default ``limits.max_frames_per_request``: one PushFrames call carries
at most this many frames (whole steps; a longer step goes alone)."""

Detection = tuple[Any, ...]
"""``(label, x1, y1, x2, y2)`` or ``(label, x1, y1, x2, y2, score)``."""
StepFrames = list[list[Detection]]
"""One env step: its frames, each a list of detections."""


class RelabelError(RuntimeError):
    """An episode could not be relabelled (or the ``t2reward relabel`` run failed);
    ``kind`` is the API's error kind when known (``invalid_frame``, ...)."""

    def __init__(self, message: str, kind: str | None = None, episode: int | None = None):
        super().__init__(message)
        self.kind = kind
        self.episode = episode


# --- recording ------------------------------------------------------------------------


def encode_frames(frames: Iterable[Iterable[Any]]) -> str:
    """The ``detections`` info entry of one reset or step: JSON text of its frames,
    each a list of ``[label, x1, y1, x2, y2]`` (``score`` appended when given)."""
    return json.dumps([[_detection_list(d) for d in frame] for frame in frames], separators=(",", ":"))


def decode_frames(text: str | bytes) -> StepFrames:
    """The frames of a ``detections`` info entry (as Minari reads it back: str or bytes)."""
    if isinstance(text, (bytes, bytearray, np.bytes_)):
        text = bytes(text).decode("utf-8")
    frames = json.loads(str(text))
    if not isinstance(frames, list):
        raise ValueError(f"a detections entry is a list of frames, not {type(frames).__name__}")
    return [[tuple(d) for d in frame] for frame in frames]


def _detection_list(detection: Any) -> list[Any]:
    if isinstance(detection, Mapping):
        values = [detection["label"], *(detection[k] for k in ("x1", "y1", "x2", "y2"))]
        if "score" in detection:
            values.append(detection["score"])
    else:
        values = list(detection)
        if len(values) not in (5, 6):
            raise ValueError(f"a detection is (label, x1, y1, x2, y2[, score]), not {detection!r}")
    label, *numbers = values
    # Python ints and floats, as JSON writes them exactly (numpy scalars it cannot write).
    return [str(label), *(n.item() if isinstance(n, np.generic) else n for n in numbers)]


def env_image_size(env: gymnasium.Env) -> tuple[int, int]:
    """(width, height) of the images ``env``'s boxes are in: its ``camera`` (the
    tabletop scenes), else one ``render()``."""
    camera = getattr(env.unwrapped, "camera", None)
    if camera is not None and hasattr(camera, "width") and hasattr(camera, "height"):
        return int(camera.width), int(camera.height)
    image: np.ndarray | list[np.ndarray] | None = env.render()
    if image is None:
        raise ValueError("the env has no camera and renders no image: give image_size=(width, height)")
    return convert.image_size(np.asarray(image))


def recorded_infos(
    env: gymnasium.Env,
    info: Mapping[str, Any],
    *,
    task: str | None = None,
    image_size: tuple[int, int] | None = None,
) -> dict[str, Any]:
    """The infos to record for one reset or step of ``env`` (``INFO_KEYS``), from the
    ``info`` it returned: its detections (``info["detections"]``), the task text
    (``task`` or ``env.unwrapped.task``) and the image size (``image_size`` or
    ``env_image_size``). The same keys at every entry, as Minari needs."""
    try:
        frames = info["detections"]
    except KeyError:
        raise KeyError('the env must report info["detections"], a list of frames of detections') from None
    task = task if task is not None else getattr(env.unwrapped, "task", None)
    if not task:
        raise ValueError("the env has no task text: give task= or set env.unwrapped.task")
    width, height = image_size if image_size is not None else env_image_size(env)
    return {
        INFO_DETECTIONS: encode_frames(frames),
        INFO_TASK: str(task),
        INFO_IMAGE_SIZE: np.array([width, height], dtype=np.int64),
    }


class DetectionsStepDataCallback(minari.StepDataCallback):
    """For ``minari.DataCollector(env, step_data_callback=DetectionsStepDataCallback,
    record_infos=True)`` (the collector needs ``minari[create]``, which brings jax):
    records ``recorded_infos`` in place of the env's own infos, whose keys differ
    between reset and step in the tabletop scenes."""

    def __init__(self) -> None:
        self._image_size: tuple[int, int] | None = None

    def __call__(
        self,
        env: gymnasium.Env,
        obs: Any,
        info: dict[str, Any],
        action: Any = None,
        rew: Any = None,
        terminated: bool | None = None,
        truncated: bool | None = None,
    ) -> dict[str, Any]:
        if self._image_size is None:
            self._image_size = env_image_size(env)
        return {
            "action": action,
            "observation": obs,
            "reward": rew,
            "terminated": terminated,
            "truncated": truncated,
            "info": recorded_infos(env, info, image_size=self._image_size),
        }


@dataclass
class _EpisodeRecord:
    seed: int | None
    options: dict[str, Any] | None
    observations: list[Any]
    infos: list[dict[str, Any]]
    actions: list[Any] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminations: list[bool] = field(default_factory=list)
    truncations: list[bool] = field(default_factory=list)


def _stack(items: list[Any]) -> Any:
    """Per-step values (dicts and tuples of leaves, as gymnasium spaces nest them) as
    Minari's buffers take them: the same nesting, a list per leaf."""
    first = items[0]
    if isinstance(first, Mapping):
        return {key: _stack([item[key] for item in items]) for key in first}
    if isinstance(first, tuple):
        return tuple(_stack([item[i] for item in items]) for i in range(len(first)))
    return list(items)


class DetectionCollector(gymnasium.Wrapper):
    """Records the episodes stepped through it, with the infos relabelling needs
    (``recorded_infos``) in place of the env's own, and makes a Minari dataset of them
    (``create_dataset``). Minari's ``DataCollector`` with
    ``DetectionsStepDataCallback`` records the same, but needs jax; this needs only
    ``minari[hdf5]``.

    Wrappers above it see the env's own infos, so ``T2RewardWrapper(collector)``
    computes online rewards from the very frames that are recorded. A reset ends an
    unfinished episode as truncated, as ``DataCollector`` does."""

    def __init__(self, env: gymnasium.Env, *, task: str | None = None, image_size: tuple[int, int] | None = None):
        super().__init__(env)
        self._task = task
        self._image_size = image_size
        self._episodes: list[_EpisodeRecord] = []
        self._current: _EpisodeRecord | None = None

    @property
    def episodes(self) -> int:
        """Episodes recorded so far (one in progress included)."""
        return len(self._episodes) + (self._current is not None and len(self._current.rewards) > 0)

    def _infos(self, info: Mapping[str, Any]) -> dict[str, Any]:
        if self._image_size is None:
            self._image_size = env_image_size(self.env)
        return recorded_infos(self.env, info, task=self._task, image_size=self._image_size)

    def _flush(self) -> None:
        current, self._current = self._current, None
        if current is not None and current.rewards:
            if not (current.terminations[-1] or current.truncations[-1]):
                current.truncations[-1] = True
            self._episodes.append(current)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._flush()
        obs, info = self.env.reset(seed=seed, options=options)
        self._current = _EpisodeRecord(seed, options, [obs], [self._infos(info)])
        return obs, info

    def step(self, action: Any):
        if self._current is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        current = self._current
        current.observations.append(obs)
        current.infos.append(self._infos(info))
        current.actions.append(action)
        current.rewards.append(float(reward))
        current.terminations.append(bool(terminated))
        current.truncations.append(bool(truncated))
        if terminated or truncated:
            self._flush()
        return obs, reward, terminated, truncated, info

    def create_dataset(self, dataset_id: str, **metadata: Any) -> minari.MinariDataset:
        """A new Minari dataset ``dataset_id`` (under MINARI_DATASETS_PATH) of the
        episodes recorded; ``metadata`` are ``minari.create_dataset_from_buffers``'s
        options (``description``, ``algorithm_name``, ``author``, ``data_format``, ...).
        The episodes stay recorded."""
        self._flush()
        if not self._episodes:
            raise ValueError("no finished episode to make a dataset of")
        buffers = [
            EpisodeBuffer(
                id=i,
                seed=episode.seed,
                options=episode.options,
                observations=_stack(episode.observations),
                actions=_stack(episode.actions),
                rewards=list(episode.rewards),
                terminations=list(episode.terminations),
                truncations=list(episode.truncations),
                infos=_stack(episode.infos),
            )
            for i, episode in enumerate(self._episodes)
        ]
        with _quiet_metadata_warnings():
            return minari.create_dataset_from_buffers(dataset_id, buffers, env=self.env, **metadata)


Policy = Callable[[gymnasium.Env], Any]
"""An action for the env stepped."""


def _random_action(env: gymnasium.Env) -> Any:
    return env.action_space.sample()


def _expert_action(env: gymnasium.Env) -> Any:
    return env.unwrapped.expert_action()  # type: ignore[attr-defined]


def record_dataset(
    dataset_id: str,
    env_id: str = "PlaceSameColor-v0",
    episodes: int = 3,
    *,
    policy: str | Policy = "random",
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    wrap: Callable[[gymnasium.Env], gymnasium.Env] | None = None,
    **metadata: Any,
) -> minari.MinariDataset:
    """Records ``episodes`` episodes of the scene ``env_id`` (``t2reward.envs``) into a
    new Minari dataset ``dataset_id``, with the infos relabelling reads.

    The env is made with ``boxes="projected"`` (no rendering during steps) unless
    ``env_kwargs`` say otherwise. Episode ``i`` resets with seed ``seed + i``;
    ``policy`` is ``"random"`` (the action space seeded with ``seed``), ``"expert"``
    (``expert_action()``) or a callable taking the env stepped. ``wrap`` puts wrappers
    above the recorder (``T2RewardWrapper``, for online rewards of the same frames);
    the env stepped is what it returns. ``metadata`` go to ``create_dataset``."""
    import t2reward.envs  # noqa: F401  (registers the scenes)

    kwargs = {"boxes": "projected", **(env_kwargs or {})}
    collector = DetectionCollector(gymnasium.make(env_id, **kwargs))
    env = wrap(collector) if wrap is not None else collector
    try:
        act: Policy
        if callable(policy):
            act = policy
        elif policy == "random":
            env.action_space.seed(seed)
            act = _random_action
        elif policy == "expert":
            act = _expert_action
        else:
            raise ValueError(f"policy must be 'random', 'expert' or a callable, not {policy!r}")
        for i in range(episodes):
            env.reset(seed=seed + i)
            while True:
                _, _, terminated, truncated, _ = env.step(act(env))
                if terminated or truncated:
                    break
        metadata.setdefault("algorithm_name", policy if isinstance(policy, str) else getattr(policy, "__name__", None))
        metadata.setdefault("description", f"{env_id}, {episodes} episodes, with detections in the infos ({__name__})")
        return collector.create_dataset(dataset_id, **metadata)
    finally:
        env.close()


@contextlib.contextmanager
def _quiet_metadata_warnings() -> Iterator[None]:
    """Minari warns of every metadata field left out (author, permalink, ...)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*is set to None", category=UserWarning)
        warnings.filterwarnings("ignore", message=r"env_spec is None", category=UserWarning)
        yield


# --- reading --------------------------------------------------------------------------


@dataclass
class EpisodeInput:
    """One recorded episode's input to relabelling."""

    id: int
    task: str
    image_size: tuple[int, int]
    initial_detections: list[Detection]
    steps: list[StepFrames]
    """Per env step, its frames; the last frame of each step is its decision."""


def _info_entries(infos: Mapping[str, Any], key: str, steps: int, episode: int) -> Any:
    values = infos.get(key) if infos else None
    if values is None:
        return None
    if len(values) != steps + 1:
        raise RelabelError(
            f"episode {episode}: infos[{key!r}] has {len(values)} entries, expected {steps + 1} "
            "(the reset's and one per step)",
            episode=episode,
        )
    return values


def _text(value: Any) -> str:
    return bytes(value).decode("utf-8") if isinstance(value, (bytes, np.bytes_)) else str(value)


def episode_inputs(
    dataset: minari.MinariDataset,
    *,
    task: str | None = None,
    image_size: tuple[int, int] | None = None,
) -> Iterator[EpisodeInput]:
    """The episodes of ``dataset`` as relabelling reads them from their infos
    (``INFO_KEYS``). ``task`` and ``image_size`` override the infos; without either,
    the env of the dataset's env spec is made once and asked."""
    fallback: dict[str, Any] = {}

    def from_env(what: str) -> Any:
        if not fallback:
            spec = dataset.env_spec
            if spec is None:
                raise RelabelError(f"the dataset records no {what} and no env spec: give {what}=")
            import t2reward.envs  # noqa: F401  (the scenes' ids)

            env = gymnasium.make(spec)
            try:
                fallback["task"] = getattr(env.unwrapped, "task", None)
                fallback["image_size"] = env_image_size(env)
            finally:
                env.close()
        if not fallback.get(what):
            raise RelabelError(f"neither the dataset nor its env gives the {what}: give {what}=")
        return fallback[what]

    for episode in dataset.iterate_episodes():
        steps = len(episode.rewards)
        infos = episode.infos or {}
        detections = _info_entries(infos, INFO_DETECTIONS, steps, episode.id)
        if detections is None:
            raise RelabelError(
                f"episode {episode.id} has no infos[{INFO_DETECTIONS!r}]: record it with DetectionCollector "
                "or DetectionsStepDataCallback",
                episode=episode.id,
            )
        frames = [decode_frames(entry) for entry in detections]
        if len(frames[0]) != 1:
            raise RelabelError(
                f"episode {episode.id}: the reset's detections hold {len(frames[0])} frames, expected 1",
                episode=episode.id,
            )
        episode_task = task
        if episode_task is None:
            texts = _info_entries(infos, INFO_TASK, steps, episode.id)
            episode_task = _text(texts[0]) if texts is not None else from_env("task")
        size = image_size
        if size is None:
            sizes = _info_entries(infos, INFO_IMAGE_SIZE, steps, episode.id)
            size = (int(sizes[0][0]), int(sizes[0][1])) if sizes is not None else from_env("image_size")
        yield EpisodeInput(int(episode.id), episode_task, size, frames[0][0], frames[1:])


# --- relabelling ----------------------------------------------------------------------


@dataclass
class EpisodeRewards:
    """One episode's relabelled rewards."""

    id: int
    seed: int
    """The filter seed it ran with."""
    subgoals: list[str]
    rewards: np.ndarray
    """One per env step (float64): the reward of the step's decision frame."""
    h_hat: np.ndarray
    """Per step, h_hat after its decision frame, in the order of ``subgoals``."""


def find_binary(binary: str | os.PathLike[str] | None = None) -> Path:
    """The ``t2reward`` binary: ``binary``, else $T2REWARD_BIN, else the newer of
    ``target/release/t2reward`` and ``target/debug/t2reward`` of the source checkout,
    else ``t2reward`` on PATH."""
    given = binary or os.environ.get(BINARY_VARIABLE)
    if given:
        path = Path(given)
        if not path.is_file():
            raise FileNotFoundError(f"no t2reward binary at {path}")
        return path
    built = [
        p for p in (REPO / "target" / "release" / "t2reward", REPO / "target" / "debug" / "t2reward") if p.is_file()
    ]
    if built:
        return max(built, key=lambda p: p.stat().st_mtime)
    on_path = shutil.which("t2reward")
    if on_path:
        return Path(on_path)
    raise FileNotFoundError(
        f"no t2reward binary: pass binary=, set {BINARY_VARIABLE}, or build it (cargo build -p t2reward-server)"
    )


def _filter_json(options: Mapping[str, Any]) -> dict[str, Any]:
    """FilterSettings options as ``t2reward relabel`` reads them: enums by lower-case
    name, unset options left out."""
    convert.filter_settings(**options)  # checks the names and values
    fields = convert.pb.FilterSettings.DESCRIPTOR.fields_by_name
    result: dict[str, Any] = {}
    for name, value in options.items():
        if value is None:
            continue
        enum = fields[name].enum_type
        if enum is not None:
            number = convert.enum_value(name, value)
            if number == 0:
                continue
            prefix = enum.values[0].name.rsplit("_", 1)[0] + "_"
            result[name] = enum.values_by_number[number].name.removeprefix(prefix).lower()
        elif name == "subgoal_weights":
            result[name] = [float(w) for w in value]
        elif name == "trace_length":
            continue  # relabelling keeps h_hat per frame anyway
        else:
            result[name] = value.item() if isinstance(value, np.generic) else value
    return result


def _plan_json(plan: Any) -> dict[str, Any]:
    message = convert.plan_overrides(plan)
    result: dict[str, Any] = {}
    if message.objects:
        result["objects"] = list(message.objects)
    if message.subgoals:
        result["subgoals"] = [
            {"text": s.text, "target": s.target, "references": list(s.references)} for s in message.subgoals
        ]
    if message.initial_status:
        result["initial_status"] = list(message.initial_status)
    if message.affordances:
        result["affordances"] = list(message.affordances)
    return result


def _detection_json(detection: Detection) -> dict[str, Any]:
    label, *numbers = _detection_list(detection)
    entry: dict[str, Any] = {"label": label, "box": numbers[:4]}
    if len(numbers) == 5:
        entry["score"] = numbers[4]
    return entry


def _decision_indices(steps: Sequence[StepFrames], episode: int) -> list[int]:
    """Each step's decision frame index (frames count from 1)."""
    indices, index = [], 0
    for t, frames in enumerate(steps):
        if not frames:
            raise RelabelError(f"episode {episode}, step {t}: a step needs at least one frame", episode=episode)
        index += len(frames)
        indices.append(index)
    return indices


def _episode_line(
    episode: EpisodeInput, seed: int, planner: str, plan: Any, filter_options: Mapping[str, Any]
) -> dict[str, Any]:
    frames = []
    index = 0
    for step in episode.steps:
        for i, detections in enumerate(step):
            index += 1
            frames.append(
                {
                    "index": index,
                    "decision": i == len(step) - 1,
                    "detections": [_detection_json(d) for d in detections],
                }
            )
    line: dict[str, Any] = {
        "id": str(episode.id),
        "task": episode.task,
        "image_size": {"width": episode.image_size[0], "height": episode.image_size[1]},
        "planner": planner,
        "initial_detections": [_detection_json(d) for d in episode.initial_detections],
        "filter": {**_filter_json(filter_options), "seed": int(seed)},
        "frames": frames,
    }
    if plan is not None:
        line["plan"] = _plan_json(plan)
    return line


def relabel_via_subcommand(
    episodes: Sequence[EpisodeInput],
    seeds: Sequence[int],
    *,
    binary: str | os.PathLike[str] | None = None,
    planner: str = DEFAULT_PLANNER,
    plan: Any = None,
    jobs: int | None = None,
    config: str | os.PathLike[str] | None = None,
    workdir: str | os.PathLike[str] | None = None,
    **filter_options: Any,
) -> list[EpisodeRewards]:
    """Relabels ``episodes`` with ``t2reward relabel`` (``find_binary``), episode ``k``
    with filter seed ``seeds[k]``; the JSON Lines files live in a temporary directory
    (under ``workdir``) removed afterwards."""
    if len(seeds) != len(episodes):
        raise ValueError(f"{len(seeds)} seeds for {len(episodes)} episodes")
    program = find_binary(binary)
    with tempfile.TemporaryDirectory(prefix="t2reward-relabel-", dir=workdir) as directory:
        input_path = Path(directory) / "episodes.jsonl"
        output_path = Path(directory) / "rewards.jsonl"
        with input_path.open("w", encoding="utf-8") as out:
            for episode, seed in zip(episodes, seeds, strict=True):
                out.write(json.dumps(_episode_line(episode, seed, planner, plan, filter_options)))
                out.write("\n")
        command = [str(program), "relabel", "--input", str(input_path), "--output", str(output_path)]
        if jobs is not None:
            command += ["--jobs", str(int(jobs))]
        if config is not None:
            command += ["--config", str(config)]
        run = subprocess.run(command, stdin=subprocess.DEVNULL, capture_output=True, text=True)
        lines = [json.loads(text) for text in output_path.read_text().splitlines()] if output_path.exists() else []
    for line in lines:
        if "error" in line:
            error = line["error"]
            episode_id = episodes[line["line"] - 1].id
            raise RelabelError(
                f"episode {episode_id}: {error['kind']}: {error['message']}", kind=error["kind"], episode=episode_id
            )
    if run.returncode != 0:
        # With --on-error fail the failing line's error is in the summary, not the output.
        failed = re.search(r"^line (\d+): (.*) \((\w+)\)$", run.stderr, re.MULTILINE)
        if failed and 1 <= int(failed[1]) <= len(episodes):
            episode_id = episodes[int(failed[1]) - 1].id
            raise RelabelError(f"episode {episode_id}: {failed[3]}: {failed[2]}", kind=failed[3], episode=episode_id)
        raise RelabelError(f"t2reward relabel ({program}) exited with {run.returncode}: {run.stderr.strip()}")
    if len(lines) != len(episodes):
        raise RelabelError(f"t2reward relabel wrote {len(lines)} lines for {len(episodes)} episodes")
    results = []
    for episode, line in zip(episodes, lines, strict=True):
        relabelled = line["episode"]
        by_index = {frame["index"]: frame for frame in relabelled["frames"]}
        decisions = [by_index[i] for i in _decision_indices(episode.steps, episode.id)]
        if any("reward" not in frame for frame in decisions):
            raise RelabelError(f"episode {episode.id}: a decision frame has no reward", episode=episode.id)
        results.append(
            EpisodeRewards(
                id=episode.id,
                seed=int(relabelled["seed"]),
                subgoals=list(relabelled["subgoals"]),
                rewards=np.array([frame["reward"] for frame in decisions], dtype=np.float64),
                h_hat=np.array([frame["h_hat"] for frame in decisions], dtype=np.float64).reshape(
                    len(decisions), len(relabelled["subgoals"])
                ),
            )
        )
    return results


def relabel_via_service(
    episodes: Sequence[EpisodeInput],
    seeds: Sequence[int],
    address: str | Client,
    *,
    planner: str = DEFAULT_PLANNER,
    plan: Any = None,
    token: str | None = None,
    frames_per_push: int = MAX_FRAMES_PER_PUSH,
    **filter_options: Any,
) -> list[EpisodeRewards]:
    """Relabels ``episodes`` on the service at ``address`` (or through a ``Client``):
    one episode per dataset episode, opened with the image size and no image, its
    steps pushed in PushFrames calls of whole steps (at most ``frames_per_push``
    frames, unless one step has more), each step's last frame its decision."""
    if len(seeds) != len(episodes):
        raise ValueError(f"{len(seeds)} seeds for {len(episodes)} episodes")
    own = not isinstance(address, Client)
    client = Client(address, token=token) if isinstance(address, str) else address
    results = []
    try:
        for episode, seed in zip(episodes, seeds, strict=True):
            opened = client.open_episode(
                None,
                episode.task,
                episode.initial_detections,
                plan=plan,
                vlm_backend=planner,
                image_size=episode.image_size,
                **{**filter_options, "seed": int(seed)},
            )
            try:
                decisions = _decision_indices(episode.steps, episode.id)
                updates: dict[int, Any] = {}
                batch: list[Any] = []
                index = 0
                for step in episode.steps:
                    if batch and len(batch) + len(step) > frames_per_push:
                        updates.update((u.frame_index, u) for u in client.push_frames(opened.id, batch).updates)
                        batch = []
                    for i, detections in enumerate(step):
                        index += 1
                        batch.append(convert.to_frame(index, detections, i == len(step) - 1))
                if batch:
                    updates.update((u.frame_index, u) for u in client.push_frames(opened.id, batch).updates)
                missing = [i for i in decisions if i not in updates]
                if missing:
                    raise RelabelError(f"episode {episode.id}: no reward for frames {missing}", episode=episode.id)
                results.append(
                    EpisodeRewards(
                        id=episode.id,
                        seed=int(opened.response.filter.seed),
                        subgoals=opened.subgoals,
                        rewards=np.array([updates[i].reward for i in decisions], dtype=np.float64),
                        h_hat=np.array([list(updates[i].h_hat) for i in decisions], dtype=np.float64).reshape(
                            len(decisions), len(opened.subgoals)
                        ),
                    )
                )
            finally:
                opened.close()
    finally:
        if own:
            client.close()
    return results


def relabel_episodes(
    episodes: Sequence[EpisodeInput],
    *,
    via: str = "subcommand",
    seed: int = 0,
    address: str | Client | None = None,
    binary: str | os.PathLike[str] | None = None,
    **options: Any,
) -> list[EpisodeRewards]:
    """Relabels ``episodes``, episode ``e`` with filter seed ``seed + e.id``, through
    ``via`` (``relabel_via_subcommand`` or ``relabel_via_service``, which take the
    other ``options``: ``planner``, ``plan`` and FilterSettings fields)."""
    seeds = [seed + episode.id for episode in episodes]
    if via == "subcommand":
        return relabel_via_subcommand(episodes, seeds, binary=binary, **options)
    if via == "service":
        address = address or os.environ.get(ADDRESS_VARIABLE)
        if not address:
            raise ValueError(f"via='service' needs an address: pass address= or set {ADDRESS_VARIABLE}")
        return relabel_via_service(episodes, seeds, address, **options)
    raise ValueError(f"via must be one of {VIAS}, not {via!r}")


@dataclass
class RelabelResult:
    dataset: minari.MinariDataset
    """The new dataset."""
    episodes: list[EpisodeRewards]

    @property
    def rewards(self) -> list[np.ndarray]:
        """Per episode, its relabelled rewards (one per step)."""
        return [e.rewards for e in self.episodes]


def _storable(value: Any) -> Any:
    """An info read back from Minari as it can be written again (strings come back as
    object arrays of bytes)."""
    if isinstance(value, Mapping):
        return {key: _storable(v) for key, v in value.items()}
    if isinstance(value, np.ndarray) and value.dtype.kind in "OSU":
        return [_text(v) for v in value.tolist()]
    return value


def relabel_dataset(
    dataset: str | minari.MinariDataset,
    new_dataset_id: str,
    *,
    via: str = "subcommand",
    seed: int = 0,
    address: str | Client | None = None,
    binary: str | os.PathLike[str] | None = None,
    task: str | None = None,
    image_size: tuple[int, int] | None = None,
    description: str | None = None,
    **options: Any,
) -> RelabelResult:
    """Relabels the Minari dataset ``dataset`` (an id under MINARI_DATASETS_PATH, never
    downloaded, or a loaded dataset) into a new dataset ``new_dataset_id``: the same
    episodes, observations, actions, terminations, truncations and infos, and the
    T²-VLM rewards of ``relabel_episodes`` (see there for ``via``, ``seed`` and
    ``options``). Nothing is written unless every episode was relabelled.

    Image observations are decoded and stored again as the source stores them (JPEG
    re-encoded when it is JPEG-encoded)."""
    source = minari.load_dataset(dataset) if isinstance(dataset, str) else dataset
    if get_dataset_path(new_dataset_id).exists():
        raise FileExistsError(f"a Minari dataset {new_dataset_id} exists already")
    inputs = list(episode_inputs(source, task=task, image_size=image_size))
    relabelled = relabel_episodes(inputs, via=via, seed=seed, address=address, binary=binary, **options)

    metadata = source.storage.metadata
    ids = [e.id for e in inputs]
    seeds = {int(m["id"]): m.get("seed") for m in source.storage.get_episode_metadata(ids)}
    buffers = []
    for i, (episode, result) in enumerate(zip(source.iterate_episodes(ids), relabelled, strict=True)):
        if len(result.rewards) != len(episode.rewards):
            raise RelabelError(f"episode {episode.id}: {len(result.rewards)} rewards for {len(episode.rewards)} steps")
        buffers.append(
            EpisodeBuffer(
                id=i,
                seed=seeds.get(int(episode.id)),
                observations=episode.observations,
                actions=episode.actions,
                rewards=[float(r) for r in result.rewards],
                terminations=[bool(v) for v in episode.terminations],
                truncations=[bool(v) for v in episode.truncations],
                infos=_storable(episode.infos) if episode.infos else None,
            )
        )
    provenance = {
        "source_dataset": source.id,
        "via": via,
        "seed": int(seed),
        "planner": str(options.get("planner", DEFAULT_PLANNER)),
        "episode_seeds": [e.seed for e in relabelled],
    }
    copied = {key: metadata[key] for key in ("author", "author_email", "code_permalink") if key in metadata}
    with _quiet_metadata_warnings():
        new = minari.create_dataset_from_buffers(
            new_dataset_id,
            buffers,
            env=None,
            observation_space=source.observation_space,
            action_space=source.action_space,
            algorithm_name=metadata.get("algorithm_name"),
            description=description or f"{source.id} with T²-VLM rewards (t2reward relabel, via {via})",
            data_format=metadata.get("data_format"),
            jpeg_encoding=source.storage.jpeg_encoding,
            **copied,
        )
    extra: dict[str, Any] = {"t2reward_relabel": provenance}
    # Written after: given as env=, Minari would make the env to read its spaces; the
    # evaluation spec is copied as the source has it.
    if source.env_spec is not None:
        extra["env_spec"] = source.env_spec.to_json()
    if metadata.get("eval_env_spec") is not None:
        extra["eval_env_spec"] = metadata["eval_env_spec"]
    new.storage.update_metadata(extra)
    return RelabelResult(minari.load_dataset(new_dataset_id), relabelled)


# --- command line ---------------------------------------------------------------------


def _filter_option(text: str) -> tuple[str, Any]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name, json.loads(value)
    except json.JSONDecodeError:
        return name, value


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m t2reward.relabel",
        description="Relabel a Minari dataset with T²-VLM rewards into a new dataset (MINARI_DATASETS_PATH).",
    )
    parser.add_argument("--dataset", required=True, help="the source dataset's id (local, never downloaded)")
    parser.add_argument("--new-dataset", required=True, help="the new dataset's id")
    parser.add_argument("--via", choices=VIAS, default="subcommand")
    parser.add_argument("--address", help=f"the service, host:port (via service; default ${ADDRESS_VARIABLE})")
    parser.add_argument("--token", help="the service's bearer token (via service)")
    parser.add_argument("--bin", help=f"the t2reward binary (via subcommand; default ${BINARY_VARIABLE}, target/)")
    parser.add_argument("--seed", type=int, default=0, help="episode i runs with filter seed SEED + i (default 0)")
    parser.add_argument("--planner", default=DEFAULT_PLANNER, help="the planner (default: rules)")
    parser.add_argument("--plan", type=Path, help="a JSON file of plan overrides (objects, subgoals, ...)")
    parser.add_argument("--task", help="the task text, when the infos and the env spec give none")
    parser.add_argument(
        "--filter",
        type=_filter_option,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a FilterSettings field, e.g. reward_mode=signed or subgoal_weights=[1,1]; repeatable",
    )
    parser.add_argument("--jobs", type=int, help="episodes at once (via subcommand; default: the cores)")
    args = parser.parse_args(argv)

    options: dict[str, Any] = dict(args.filter)
    options["planner"] = args.planner
    if args.plan is not None:
        options["plan"] = json.loads(args.plan.read_text())
    if args.via == "subcommand":
        if args.jobs is not None:
            options["jobs"] = args.jobs
    elif args.token:
        options["token"] = args.token
    try:
        result = relabel_dataset(
            args.dataset,
            args.new_dataset,
            via=args.via,
            seed=args.seed,
            address=args.address,
            binary=args.bin,
            task=args.task,
            **options,
        )
    except (RelabelError, FileNotFoundError, FileExistsError, ValueError) as error:
        print(f"relabel: {error}", file=sys.stderr)
        return 1
    for episode in result.episodes:
        steps = len(episode.rewards)
        print(f"episode {episode.id}: seed {episode.seed}, {steps} steps, return {episode.rewards.sum():.6f}")
    print(f"wrote {result.dataset.id}: {result.dataset.total_episodes} episodes, {result.dataset.total_steps} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
