"""Reward accuracy (the paper's: the share of subgoal-frames whose thresholded h_hat
equals the ground truth) and where the wrong subgoal-frames come from."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from .methods import TrajectoryResult

ERROR_KINDS = ("hidden", "geometry", "after_change", "initial", "other")
ERROR_DESCRIPTIONS = {
    "hidden": "target not detected in the frame",
    "geometry": "target seen, but the affordance relation (d1 < d0) disagrees with the truth in that frame",
    "after_change": "relation right, truth changed within the last step (the filter still catching up)",
    "initial": "relation right, truth unchanged since the start, estimate never right yet (wrong h0 not yet corrected)",
    "other": "relation right, no recent change, estimate wrong",
}


@dataclass
class Accuracy:
    value: float
    low: float
    high: float
    """A 95 % bootstrap interval over trajectories."""


def accuracy(results: list[TrajectoryResult], method: str, resamples: int = 1000, seed: int = 0) -> Accuracy:
    """Pooled over every subgoal-frame of ``results``; the interval resamples whole
    trajectories (frames of one trajectory are not independent)."""
    right = np.array([float((r.estimates[method] == r.truth).sum()) for r in results])
    total = np.array([float(r.truth.size) for r in results])
    value = right.sum() / total.sum()
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(results), size=(resamples, len(results)))
    samples = right[picks].sum(axis=1) / total[picks].sum(axis=1)
    low, high = np.quantile(samples, [0.025, 0.975])
    return Accuracy(float(value), float(low), float(high))


def per_subgoal_accuracy(results: list[TrajectoryResult], method: str) -> np.ndarray:
    right = sum((r.estimates[method] == r.truth).sum(axis=0) for r in results)
    total = sum(r.truth.shape[0] for r in results)
    return right / total


def classify_errors(result: TrajectoryResult, method: str, window: int) -> np.ndarray:
    """One kind per subgoal-frame (index into ERROR_KINDS), -1 where the estimate is right.
    ``window`` is how many frames after a change of the truth count as catching up."""
    truth, estimate = result.truth, result.estimates[method]
    frames, subgoals = truth.shape
    kinds = np.full(truth.shape, -1)
    initial = np.array(result.initial_status.get(method, result.rules_h0), dtype=bool)
    for i in range(subgoals):
        last_change = None
        ever_right = False
        previous = truth[0, i]
        for t in range(frames):
            if truth[t, i] != previous:
                last_change = t
                previous = truth[t, i]
            right = estimate[t, i] == truth[t, i]
            if right:
                ever_right = True
                continue
            if not result.observed[t, i]:
                kind = "hidden"
            elif result.geometry_raw[t, i] != truth[t, i]:
                kind = "geometry"
            elif last_change is not None and t - last_change < window:
                kind = "after_change"
            elif last_change is None and not ever_right and initial[i] != truth[0, i]:
                kind = "initial"
            else:
                kind = "other"
            kinds[t, i] = ERROR_KINDS.index(kind)
    return kinds


def error_breakdown(results: list[TrajectoryResult], method: str, window: int) -> dict[str, list[int]]:
    """Per subgoal, how many subgoal-frames went wrong in each way."""
    subgoals = results[0].truth.shape[1]
    counts = {kind: [0] * subgoals for kind in ERROR_KINDS}
    for result in results:
        kinds = classify_errors(result, method, window)
        for i in range(subgoals):
            for kind, n in Counter(kinds[:, i][kinds[:, i] >= 0].tolist()).items():
                counts[ERROR_KINDS[kind]][i] += n
    return counts


def catch_up_frames(results: list[TrajectoryResult], method: str) -> list[int]:
    """For every change of a subgoal's truth, how many frames the thresholded estimate
    took to agree (0: it agreed on the frame of the change). Changes undone before the
    estimate caught up, or never caught up by the end, are left out."""
    lags = []
    for result in results:
        truth, estimate = result.truth, result.estimates[method]
        for i in range(truth.shape[1]):
            changes = [t for t in range(1, truth.shape[0]) if truth[t, i] != truth[t - 1, i]]
            for j, start in enumerate(changes):
                end = changes[j + 1] if j + 1 < len(changes) else truth.shape[0]
                agreed = np.flatnonzero(estimate[start:end, i] == truth[start, i])
                if agreed.size:
                    lags.append(int(agreed[0]))
    return lags


def h0_correction_frames(results: list[TrajectoryResult], method: str) -> list[int]:
    """For every subgoal whose h0 under ``method`` was wrong, how many frames the
    thresholded estimate took to agree with the truth (left out when the truth changed
    first, or it never agreed)."""
    frames = []
    for result in results:
        start = np.array(result.initial_status[method], dtype=bool)
        truth0 = np.array(result.initial_status["pf_truth"], dtype=bool)
        for i in np.flatnonzero(start != truth0):
            column = result.truth[:, i]
            changed = np.flatnonzero(column != truth0[i])
            end = int(changed[0]) if changed.size else len(column)
            agreed = np.flatnonzero(result.estimates[method][:end, i] == truth0[i])
            if agreed.size:
                frames.append(int(agreed[0]))
    return frames


def decision_accuracy(results: list[TrajectoryResult], method: str) -> float:
    """The share of subgoal-decisions whose thresholded estimate at the decision frame
    equals the truth: what the reward of that step is computed from."""
    right = sum(int((r.estimates[method][r.decisions] == r.truth[r.decisions]).sum()) for r in results)
    total = sum(int(r.truth[r.decisions].size) for r in results)
    return right / total if total else float("nan")


def true_changes(result: TrajectoryResult) -> np.ndarray:
    """Per decision, the truth's net progress since the previous decision (the initial
    truth before the first), with equal subgoal weights: what a ``signed`` reward
    should pay."""
    at_decisions = result.truth[result.decisions].astype(float)
    before = np.vstack([result.initial_truth.astype(float)[None, :], at_decisions[:-1]])
    return (at_decisions - before).mean(axis=1)


def sign_agreement(results: list[TrajectoryResult], method: str) -> float:
    """The share of decisions whose reward moves the way the truth did: up, down, or
    (within half a subgoal's weight) not at all."""
    right = total = 0
    for r in results:
        truth = true_changes(r)
        reward = r.rewards[method]
        tolerance = 0.5 / r.truth.shape[1]
        predicted = np.where(reward > tolerance, 1, np.where(reward < -tolerance, -1, 0))
        right += int((predicted == np.sign(truth)).sum())
        total += len(truth)
    return right / total if total else float("nan")


def reward_sum_error(results: list[TrajectoryResult], method: str, policy: str = "random") -> dict[str, float]:
    """Over ``policy``'s trajectories: the sum of a trajectory's rewards minus the
    truth's net progress over its decisions (mean, and mean of the absolute value)."""
    errors = [float(r.rewards[method].sum() - true_changes(r).sum()) for r in results if r.policy == policy]
    if not errors:
        return {"mean": float("nan"), "mean_abs": float("nan")}
    return {"mean": float(np.mean(errors)), "mean_abs": float(np.mean(np.abs(errors)))}


def follow_frames(results: list[TrajectoryResult], method: str) -> list[int]:
    """``catch_up_frames`` counted from 1: the estimate agreeing on the frame of the
    change itself is 1 frame to follow it."""
    return [lag + 1 for lag in catch_up_frames(results, method)]
