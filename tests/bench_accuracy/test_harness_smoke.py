"""The harness end to end against the real server, on two trajectories of one scene.

The ground-truth-initialised filter must track the truth on clean data; on the chosen
expert trajectory a filter that never moved from h0 would score far lower, so the
check fails when the filter (or the frames, or the columns) are broken."""

from __future__ import annotations

import numpy as np
import pytest

import t2reward
from bench.accuracy.dataset import load_scene, split_dir
from bench.accuracy.harness import evaluate, markdown, select, summarise
from bench.accuracy.methods import METHODS, run_do_undo
from bench.accuracy.noise import LEVELS
from bench.accuracy.scoring import decision_accuracy, follow_frames

SCENE = "StackTower-v0"


@pytest.fixture(scope="module")
def client(server_address):
    with t2reward.Client(server_address, timeout=30.0) as client:
        yield client


@pytest.fixture(scope="module")
def clean_results(client):
    dataset = load_scene(SCENE)
    trajectories = select(dataset, 2)
    assert [t.policy for t in trajectories] == ["expert", "random"]
    return dataset, evaluate(client, dataset, LEVELS["clean"], trajectories)


def test_every_method_reports_an_accuracy_in_0_1(clean_results):
    dataset, results = clean_results
    summary = summarise(dataset, LEVELS["clean"], results)
    for method in METHODS:
        entry = summary["methods"][method]
        assert 0.0 <= entry["low"] <= entry["accuracy"] <= entry["high"] <= 1.0, method
        assert entry["queries"] > 0
    # Three subgoals: objects + subgoals + 3 VQA + 6 affordance queries.
    assert summary["methods"]["t2vlm"]["queries"] == 11
    document = {
        "command": "test",
        "date": "today",
        "binary": "t2reward",
        "split": "tuning",
        "timing": "rest",
        "levels": {"clean": {"description": LEVELS["clean"].describe()}},
        "scenes": {SCENE: {"clean": summary}},
    }
    assert "| T²-VLM (filter + VQA init) |" in markdown(document, ["clean"], [SCENE])


def test_the_ground_truth_initialised_filter_tracks_clean_frames(clean_results):
    _, results = clean_results
    expert = results[0]
    standing_still = (expert.truth == np.array(expert.initial_status["pf_truth"])).mean()
    assert standing_still < 0.6, "the expert trajectory must change the truth for this check to mean anything"
    assert (expert.estimates["pf_truth"] == expert.truth).mean() > 0.85
    pooled = sum((r.estimates["pf_truth"] == r.truth).sum() for r in results) / sum(r.truth.size for r in results)
    assert pooled > 0.9
    # On clean data the relation evaluated per frame is the truth almost everywhere.
    assert all(r.observed.all() for r in results)
    assert (expert.estimates["geometry"] == expert.truth).mean() > 0.95


def test_signed_rewards_do_not_pay_for_undoing(client):
    dataset = load_scene(SCENE)
    (do_undo,) = dataset.by_policy("do_undo")
    absolute = run_do_undo(client, dataset, do_undo, LEVELS["clean"], "abs")
    signed = run_do_undo(client, dataset, do_undo, LEVELS["clean"], "signed")
    assert absolute.completions == absolute.undos == 6
    # Each of the 12 changes moves one of three equally weighted subgoals by about 1.
    assert absolute.total_reward > 0.5 * 12 / 3
    assert abs(signed.total_reward) < 0.5 / 3


@pytest.fixture(scope="module")
def tracker_like_results(client):
    """Two trajectories of each policy of a four-subgoal scene whose decisions fall
    where the motion ends, under time-correlated tracker errors (drift, lasting swaps,
    occlusion runs, lone false frames)."""
    dataset = load_scene("CleanupDesk-v0", split_dir("tuning", "no-rest"))
    trajectories = select(dataset, 4)
    return evaluate(client, dataset, LEVELS["tracker-like"], trajectories)


def test_the_default_filter_beats_per_frame_geometry_on_correlated_noise(tracker_like_results):
    results = tracker_like_results
    frames = {m: sum((r.estimates[m] == r.truth).sum() for r in results) for m in ("t2vlm", "geometry")}
    assert frames["t2vlm"] > frames["geometry"], frames
    assert decision_accuracy(results, "t2vlm") >= decision_accuracy(results, "geometry")


def test_the_papers_filter_follows_a_change_more_slowly_than_the_default(tracker_like_results):
    default = follow_frames(tracker_like_results, "t2vlm")
    paper = follow_frames(tracker_like_results, "t2vlm_paper")
    assert len(default) >= 8 and len(paper) >= 8
    assert np.median(default) == 1
    assert np.median(paper) > np.median(default)
    assert np.mean(paper) > np.mean(default)
