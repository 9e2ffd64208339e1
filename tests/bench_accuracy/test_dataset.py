"""The stored dataset: complete, small, and what the generator makes."""

from __future__ import annotations

import numpy as np
import pytest

from bench.accuracy.dataset import (
    DATA_DIR,
    SPLITS,
    TIMINGS,
    load,
    load_scene,
    path_for,
    save,
    scenes_for,
    split_dir,
)
from t2reward.envs import SCENES

RUNS = [(split, timing) for split in SPLITS for timing in TIMINGS]


@pytest.mark.parametrize("scene", list(SCENES))
@pytest.mark.parametrize(("split", "timing"), RUNS)
def test_each_scene_has_its_expert_random_and_do_undo_trajectories(scene, split, timing):
    dataset = load_scene(scene, split_dir(split, timing))
    assert dataset.scene == scene and dataset.image_size == (640, 480)
    assert dataset.generator["seed"] == SPLITS[split]
    assert dataset.frames_per_step == 4 + TIMINGS[timing]
    g = dataset.generator
    expected = [g["expert"], g["trajectories"] - g["expert"], 1]
    assert [len(dataset.by_policy(p)) for p in ("expert", "random", "do_undo")] == expected
    assert g["expert"] >= 10 and g["trajectories"] - g["expert"] >= 10
    n = len(dataset.subgoals)
    for t in dataset.trajectories:
        assert len(t.frames) == len(t.truth) > 0
        assert len(t.frames) % dataset.frames_per_step == 0
        assert len(t.actions) == len(t.frames) // dataset.frames_per_step
        assert all(len(row) == n for row in t.truth) and len(t.initial_truth) == n
        assert {d[0] for d in t.initial} == set(dataset.labels)
        assert all(x1 < x2 and y1 < y2 for f in t.frames for _, x1, y1, x2, y2 in f)
    # The expert finishes the task; its trajectories change the truth.
    for t in dataset.by_policy("expert"):
        assert all(t.truth[-1]) and t.truth[-1] != t.initial_truth


def test_the_files_stay_small():
    total = sum(path_for(scene, split_dir(*run)).stat().st_size for scene in SCENES for run in RUNS)
    assert total < 1 << 20, f"{total} bytes"


def test_the_splits_share_no_layout():
    for scene in SCENES:
        seeds = [
            {t.seed for t in load_scene(scene, split_dir(split, "rest")).trajectories}
            for split in ("tuning", "held-out")
        ]
        assert not seeds[0] & seeds[1], scene
        images = [
            {t.image_sha256 for t in load_scene(scene, split_dir(split, "rest")).trajectories}
            for split in ("tuning", "held-out")
        ]
        assert not images[0] & images[1], scene


def test_save_load_round_trips_byte_for_byte(tmp_path):
    source = path_for("MakeLine-v0")
    copy = tmp_path / "copy.json.gz"
    save(load(source), copy)
    assert copy.read_bytes() == source.read_bytes()
    assert load(copy).trajectories[3].truth == load(source).trajectories[3].truth


@pytest.mark.parametrize("scene", list(SCENES))
@pytest.mark.parametrize(("split", "timing"), RUNS)
def test_the_dataset_was_recorded_from_the_current_scenes(scene, split, timing):
    from bench.accuracy.generate import scene_fingerprint

    recorded = load_scene(scene, split_dir(split, timing)).generator.get("scene_sha256")
    assert recorded == scene_fingerprint(scene), (
        f"the {scene} scene (python/t2reward/envs) changed since its dataset was recorded: regenerate it "
        f"with `python -m bench.accuracy.generate --scenes {scene}` and rerun `python -m bench.accuracy`"
    )


def test_the_generator_reproduces_a_stored_trajectory():
    pytest.importorskip("pybullet")
    from bench.accuracy.generate import make_env, record_index

    stored = load_scene("PlaceSameColor-v0")
    g = stored.generator
    env = make_env("PlaceSameColor-v0")
    try:
        again = record_index(env, stored.scene, g["seed"], 0, g["trajectories"], g["expert"], g["random_rate"])
    finally:
        env.close()
    first = stored.trajectories[0]
    assert again.image_sha256 == first.image_sha256
    assert again.actions == first.actions
    assert again.truth == first.truth
    assert np.array_equal(
        np.array([[b[1:] for b in f] for f in again.frames]), np.array([[b[1:] for b in f] for f in first.frames])
    )


def test_data_dir_holds_only_the_splits_and_their_scenes():
    assert sorted(p.name for p in DATA_DIR.iterdir()) == sorted(SPLITS)
    for split, timing in RUNS:
        expected = sorted(f"{s}.json.gz" for s in scenes_for(split))
        assert sorted(p.name for p in split_dir(split, timing).iterdir()) == expected
