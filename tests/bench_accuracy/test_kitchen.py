"""The MuJoCo kitchen in the accuracy harness: a held-out scene that nothing choosing
defaults can read, its recorded files, and one short trajectory of the committed
recorder fixture through the harness against the real server."""

from __future__ import annotations

import json
import shutil
import tempfile

import numpy as np
import pytest

import t2reward
from bench.accuracy import generate, harness, tune
from bench.accuracy.dataset import (
    HELD_OUT_ONLY,
    KITCHEN,
    SPLITS,
    TIMINGS,
    load,
    load_scene,
    path_for,
    scenes_for,
    split_dir,
)
from bench.accuracy.harness import evaluate, markdown, select, summarise
from bench.accuracy.methods import METHODS, kitchen_plan, kitchen_tasks
from bench.accuracy.noise import LEVELS
from bench.accuracy.scoring import decision_accuracy
from tools.server_process import REPO, find_binary

FIXTURE = REPO / "python" / "tests" / "fixtures" / "kitchen_microwave.json.gz"
"""The kitchen recorder's fixture: the microwave opened by the script (8 frames), then
4 frames of random arm motion; all seven FrankaKitchen tasks are subgoals."""


def needs_mujoco() -> None:
    """Skips without the simulator. The kitchen's scene module first: it sets
    ``MUJOCO_GL=egl`` before importing mujoco, which reads it once."""
    pytest.importorskip("t2reward.envs.kitchen.scene")
    pytest.importorskip("gymnasium_robotics")


# --- held out: nothing that chooses defaults can see it ------------------------------


def test_the_kitchen_is_a_scene_of_the_held_out_split_only():
    assert HELD_OUT_ONLY == (KITCHEN,)
    assert KITCHEN in scenes_for("held-out") and KITCHEN not in scenes_for("tuning")
    assert KITCHEN not in tune.TUNING_SCENES and tune.SPLIT == "tuning"
    for timing in TIMINGS:
        assert not path_for(KITCHEN, split_dir("tuning", timing)).exists()
        with pytest.raises(ValueError, match="held-out"):
            load_scene(KITCHEN, split_dir("tuning", timing))


def test_tuning_cannot_read_the_kitchen(tmp_path):
    # Even with a file planted where the tuning split would be.
    planted = split_dir("tuning", "rest", tmp_path)
    planted.mkdir(parents=True)
    shutil.copy(FIXTURE, path_for(KITCHEN, planted))
    with pytest.raises(ValueError, match="held-out"):
        load_scene(KITCHEN, planted)
    with pytest.raises(ValueError, match="held-out"):
        tune.evidence_file(None, KITCHEN, "rest", "clean", 1)
    with pytest.raises(SystemExit):
        tune.main(["--scenes", KITCHEN])


def test_the_harness_and_the_generator_refuse_the_kitchen_on_tuning(capsys):
    with pytest.raises(ValueError, match="held-out only"):
        harness.selected_scenes("tuning", [KITCHEN])
    assert harness.selected_scenes("tuning", None) == list(scenes_for("tuning"))
    assert harness.selected_scenes("held-out", None)[-1] == KITCHEN
    assert harness.selected_scenes("tuning", [KITCHEN, "MakeLine-v0"]) == ["MakeLine-v0"]
    for main in (harness.main, generate.main):
        with pytest.raises(SystemExit) as exit_:
            main(["--splits", "tuning", "--scenes", KITCHEN])
        assert exit_.value.code == 2
    assert "held-out" in capsys.readouterr().err


# --- the recorded files ----------------------------------------------------------------


@pytest.mark.parametrize("timing", list(TIMINGS))
def test_the_kitchen_files_have_one_decision_per_frame_and_the_timings_rest(timing):
    dataset = load_scene(KITCHEN, split_dir("held-out", timing))
    g = dataset.generator
    assert dataset.scene == KITCHEN and dataset.image_size == (320, 240) and dataset.frames_per_step == 1
    assert g["seed"] == SPLITS["held-out"] and g["rest_steps"] == g["settle_frames"] == TIMINGS[timing]
    assert [len(dataset.by_policy(p)) for p in ("expert", "random", "do_undo")] == [
        g["expert"],
        g["trajectories"] - g["expert"],
        1,
    ]
    assert g["expert"] >= 10 and g["trajectories"] - g["expert"] >= 10
    tasks = kitchen_tasks(dataset)
    assert tasks == g["tasks"]
    for t in dataset.trajectories:
        assert len(t.frames) == len(t.truth) == len(t.actions) > 0
        assert all(dataset.decisions(t))
        assert not any(t.initial_truth)
    scripted_steps = 2 + len(tasks) * (g["motion_steps"] + TIMINGS[timing])
    for t in dataset.by_policy("expert"):
        assert len(t.frames) == scripted_steps and all(t.truth[-1])
    assert dataset.change_window == g["motion_steps"] + TIMINGS[timing]


def test_the_kitchen_files_stay_small():
    total = sum(path_for(KITCHEN, split_dir("held-out", t)).stat().st_size for t in TIMINGS)
    assert total < 64 << 10, f"{total} bytes"


def test_the_kitchen_files_were_recorded_from_the_current_scene():
    needs_mujoco()
    fingerprint = generate.kitchen_fingerprint()
    for timing in TIMINGS:
        recorded = load_scene(KITCHEN, split_dir("held-out", timing)).generator["scene_sha256"]
        assert recorded == fingerprint, (
            "python/t2reward/envs/kitchen (or mujoco / gymnasium-robotics) changed since the kitchen was recorded: "
            "regenerate it with `python -m bench.accuracy.generate --splits held-out --scenes FrankaKitchen-v0 "
            "--trajectories 20 --expert 10` and rerun `python -m bench.accuracy --splits held-out`"
        )


def test_the_kitchen_recorder_reproduces_a_stored_trajectory():
    """A no-rest scripted trajectory (26 steps) recorded again: the same truth and
    actions, boxes to a pixel (the GL rasteriser may round an edge differently)."""
    needs_mujoco()
    from t2reward.envs.kitchen.record import record_index
    from t2reward.envs.kitchen.scene import KitchenScene

    stored = load_scene(KITCHEN, split_dir("held-out", "no-rest"))
    g = stored.generator
    env = KitchenScene(tasks=g["tasks"], render_size=stored.image_size)
    try:
        again = record_index(env, 1, g["seed"], g["trajectories"], g["expert"], g["arm_noise"], g["rest_steps"])
    finally:
        env.close()
    first = stored.trajectories[1]
    assert again.seed == first.seed and again.actions == first.actions and again.truth == first.truth
    for old, new in zip([first.initial, *first.frames], [again.initial, *again.frames], strict=True):
        assert [d[0] for d in old] == [d[0] for d in new]
        assert np.abs(np.array([d[1:] for d in old]) - np.array([d[1:] for d in new])).max() <= 1


def test_the_kitchen_plan_is_given_whole_with_the_methods_h0():
    dataset = load(FIXTURE)
    plan = kitchen_plan(dataset, [True, False, False, False, False, False, True])
    assert [s.text for s in plan.subgoals] == [s["text"] for s in dataset.subgoals]
    assert [s.initially_satisfied for s in plan.subgoals] == [True] + [False] * 5 + [True]
    assert all("def satisfied(boxes)" in s.affordance for s in plan.subgoals)
    assert set(plan.objects) <= set(dataset.labels)


# --- through the harness, against the real server --------------------------------------


@pytest.fixture(scope="module")
def fixture_results(server_address):
    dataset = load(FIXTURE)
    with t2reward.Client(server_address, timeout=30.0) as client:
        results = {
            name: evaluate(client, dataset, LEVELS[name], select(dataset, None), jobs=2)
            for name in ("clean", "paper-like")
        }
    return dataset, results


def test_a_kitchen_trajectory_goes_through_every_method(fixture_results):
    dataset, results = fixture_results
    expert, rand = results["clean"]
    assert (expert.policy, rand.policy) == ("expert", "random")
    assert expert.truth.shape == (8, 7) and expert.decisions.all()
    microwave = 0
    assert expert.truth[:, microwave].tolist() == [False] * 3 + [True] * 5
    # Clean: every subgoal observed, the microwave followed within two frames of opening.
    assert expert.observed.all()
    for method in ("t2vlm", "pf_truth", "geometry"):
        assert expert.estimates[method][5:, microwave].all(), method
        assert (expert.estimates[method] == expert.truth).mean() > 0.9, method
    assert expert.rules_h0 == list(expert.initial_truth) == [False] * 7
    # One reward per frame: every frame is a decision.
    assert all(len(expert.rewards[m]) == 8 for m in METHODS)
    assert decision_accuracy(results["clean"], "t2vlm") == pytest.approx(
        sum((r.estimates["t2vlm"] == r.truth).sum() for r in results["clean"])
        / sum(r.truth.size for r in results["clean"])
    )


def test_the_default_filter_is_reported_for_the_kitchen(fixture_results):
    dataset, results = fixture_results
    summary = {
        "command": "test",
        "date": "today",
        "binary": "t2reward",
        "split": "held-out",
        "timing": "rest",
        "filter": {},
        "levels": {name: {"description": LEVELS[name].describe()} for name in results},
        "scenes": {KITCHEN: {name: summarise(dataset, LEVELS[name], r) for name, r in results.items()}},
    }
    for entry in summary["scenes"][KITCHEN].values():
        for method in METHODS:
            m = entry["methods"][method]
            assert 0.0 <= m["low"] <= m["accuracy"] <= m["high"] <= 1.0, method
        assert 0.0 <= entry["methods"]["t2vlm"]["decision_accuracy"] <= 1.0
    assert summary["scenes"][KITCHEN]["clean"]["methods"]["t2vlm"]["accuracy"] > 0.95
    text = markdown(summary, list(results), [KITCHEN])
    assert "filter settings: the server's defaults" in text
    assert "| Method | Kitchen queries/ep | acc. (%) |" in text
    assert "| T²-VLM (filter + VQA init) |" in text and "Paper:" not in text
    assert "| Kitchen | paper-like | **T²-VLM (filter + VQA init)** |" in text


def test_the_harness_command_runs_the_kitchen_on_held_out(tmp_path, monkeypatch):
    binary = find_binary()
    if binary is None:
        pytest.skip("no t2reward binary")
    data = tmp_path / "data"
    path = path_for(KITCHEN, split_dir("held-out", "rest", data))
    path.parent.mkdir(parents=True)
    shutil.copy(FIXTURE, path)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # the server's log
    argv = ["--splits", "held-out", "--timings", "rest", "--scenes", KITCHEN, "--levels", "clean"]
    argv += ["--data", str(data), "--out", str(tmp_path / "out"), "--jobs", "2", "--binary", str(binary)]
    assert harness.main(argv) == 0
    out = tmp_path / "out" / "held-out" / "rest"
    summary = json.loads((out / "results.json").read_text())
    assert summary["filter"] == {} and list(summary["scenes"]) == [KITCHEN]
    clean = summary["scenes"][KITCHEN]["clean"]
    assert clean["trajectories"] == 2 and clean["frames"] == 12
    assert np.isfinite(clean["methods"]["t2vlm"]["accuracy"])
    assert "filter settings: the server's defaults" in (out / "results.md").read_text()
