"""The compared methods, run on one trajectory.

Every filter method runs in the real server, opened with plan overrides: the plan the
``rules`` planner makes from the trajectory's first frame (objects, subgoals,
affordance programs) with only the initial status h0 replaced. The kitchen has no
planner: its plan is ``kitchen_plan`` given whole (objects, subgoals, affordance
programs, h0 the reset's ground truth, as ``KitchenRewardWrapper`` opens it), and h0 is
replaced as for the others. The methods differ only in h0 and share the filter seed:

- ``t2vlm``: T²-VLM with the service's default filter, h0 = the rules planner's answer
  (the kitchen plan's) with each bit flipped with the VQA error rate (a VLM's yes/no
  answers);
- ``t2vlm_paper``: the same h0 and episode with the paper's filter (``motion=paper``:
  Algorithm 1 exactly);
- ``pf_random``: default filter + random h0;
- ``pf_truth``: default filter + the ground truth of the first frame.

The baselines without the filter:

- ``vlm_score``: a yes/no oracle asked every frame for every subgoal, each answer
  wrong with the VQA error rate (the paper's VLM-score);
- ``geometry``: the affordance relation evaluated per frame by the server (each
  subgoal's ``last_evidence``: satisfied when observed and d1 < d0); a frame whose
  target is not observed keeps the previous answer, starting from the rules h0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import t2reward
from t2reward import convert
from t2reward.v1 import reward_pb2 as pb

from .dataset import KITCHEN, Box, SceneDataset, Trajectory
from .noise import NoiseLevel, perturb_frames, perturb_initial, rng_for, wrong_answers

METHODS = ("t2vlm", "t2vlm_paper", "pf_random", "pf_truth", "vlm_score", "geometry")
METHOD_NAMES = {
    "t2vlm": "T²-VLM (filter + VQA init)",
    "t2vlm_paper": "T²-VLM, paper's filter",
    "pf_random": "Filter + random init",
    "pf_truth": "Filter + ground-truth init",
    "vlm_score": "VLM-score (no filter)",
    "geometry": "Geometry only (no filter)",
}
FILTER_METHODS = ("t2vlm", "t2vlm_paper", "pf_random", "pf_truth")
METHOD_FILTER = {"t2vlm_paper": {"motion": "paper"}}
"""Filter settings a method sends beyond the run's own."""


def setup_queries(method: str, subgoals: int, frames: int) -> int:
    """VLM queries one episode costs with a real VLM. The setup asks once for the
    objects and once for the subgoals, then per subgoal one yes/no VQA (h0) and two
    affordance functions (f1, then f0). The ``rules`` planner makes none of them; this
    is what the same plan would cost from a VLM. Methods that need no h0 from the VLM
    skip the N VQA queries; VLM-score asks N questions every frame and nothing else."""
    if method == "vlm_score":
        return subgoals * frames
    base = 2 + 2 * subgoals
    return base + subgoals if method in ("t2vlm", "t2vlm_paper") else base


@dataclass
class TrajectoryResult:
    """Per method, the thresholded estimate of every subgoal in every frame, plus
    what the analysis of errors needs."""

    scene: str
    trajectory: int
    policy: str
    truth: np.ndarray
    """frames x subgoals, bool."""
    estimates: dict[str, np.ndarray]
    """method -> frames x subgoals, bool."""
    h_hat: dict[str, np.ndarray]
    """filter method -> frames x subgoals, float."""
    observed: np.ndarray
    """frames x subgoals: the target was detected and its program had a value."""
    geometry_raw: np.ndarray
    """frames x subgoals: d1 < d0 in that frame (meaningful where observed)."""
    initial_status: dict[str, list[bool]]
    rules_h0: list[bool]
    queries: dict[str, int]
    subgoals: list[str] = field(default_factory=list)
    decisions: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """frames: whether the frame is a decision."""
    start: dict[str, np.ndarray] = field(default_factory=dict)
    """method -> the estimate the first decision's reward is measured from (the
    settled h_hat of a filter method; the initial answers of the others)."""
    rewards: dict[str, np.ndarray] = field(default_factory=dict)
    """method -> the reward of every decision, in ``signed`` mode (the server's for
    filter methods; the change in the count of satisfied answers for the others)."""
    initial_truth: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


def plan_overrides(plan: pb.Plan, initial_status: list[bool]) -> pb.PlanOverrides:
    return pb.PlanOverrides(
        objects=list(plan.objects),
        subgoals=[pb.SubgoalSpec(text=s.text, target=s.target, references=list(s.references)) for s in plan.subgoals],
        initial_status=[bool(v) for v in initial_status],
        affordances=[s.affordance for s in plan.subgoals],
    )


def frame_messages(frames: list[list[Box]], decisions: list[bool], first_index: int = 1) -> list[pb.Frame]:
    return [
        convert.to_frame(first_index + i, detections, decision)
        for i, (detections, decision) in enumerate(zip(frames, decisions))
    ]


def rules_plan(client: t2reward.Client, dataset: SceneDataset, initial: list[Box]) -> pb.Plan:
    """The plan the server's rules planner makes from the first frame's boxes."""
    episode = client.open_episode(
        None, dataset.task, initial, vlm_backend="rules", image_size=dataset.image_size, labels={"bench": "accuracy"}
    )
    episode.close()
    return episode.plan


def kitchen_tasks(dataset: SceneDataset) -> list[str]:
    """The FrankaKitchen tasks of a kitchen dataset, in the order of its subgoals."""
    from t2reward.envs.kitchen import TASKS

    by_text = {task.subgoal.text: name for name, task in TASKS.items()}
    return [by_text[s["text"]] for s in dataset.subgoals]


def kitchen_plan(dataset: SceneDataset, initial_status: list[bool]) -> pb.Plan:
    """The kitchen's whole plan (``t2reward.envs.kitchen.kitchen_plan``) as the server
    would report it, h0 = ``initial_status``: nothing for a planner to do."""
    from t2reward.envs.kitchen import kitchen_plan as whole_plan

    plan = whole_plan(kitchen_tasks(dataset), initial_status=initial_status)
    return pb.Plan(
        objects=plan["objects"],
        subgoals=[
            pb.Subgoal(
                text=s["text"],
                target=s["target"],
                references=s["references"],
                initially_satisfied=h0,
                affordance=program,
            )
            for s, h0, program in zip(plan["subgoals"], plan["initial_status"], plan["affordances"])
        ],
    )


def scene_plan(client: t2reward.Client, dataset: SceneDataset, trajectory: Trajectory, initial: list[Box]) -> pb.Plan:
    """The plan the methods re-open with their own h0: the rules planner's from the
    (noisy) first frame, or for the kitchen its own, h0 the reset's ground truth."""
    if dataset.scene == KITCHEN:
        return kitchen_plan(dataset, list(trajectory.initial_truth))
    return rules_plan(client, dataset, initial)


def check_plan(plan: pb.Plan, dataset: SceneDataset) -> None:
    """The planner's subgoals must be the scene's, in its order, so that ground-truth
    columns line up with h_hat columns. References are not compared: for "The drawer
    is open." the scene lists the drawer itself, the planner none (it reads the
    drawer's initial box)."""
    planned = [(s.text, s.target) for s in plan.subgoals]
    expected = [(s["text"], s["target"]) for s in dataset.subgoals]
    if planned != expected:
        raise AssertionError(f"{dataset.scene}: rules planner planned {planned}, the scene has {expected}")


def noisy_trajectory(dataset: SceneDataset, trajectory: Trajectory, level: NoiseLevel) -> tuple[list, list]:
    """The first frame's boxes and the frames as ``level`` perturbs them."""
    size = dataset.image_size
    initial = perturb_initial(trajectory.initial, level, rng_for(level, dataset.scene, trajectory.id, "initial"), size)
    frames = perturb_frames(trajectory.frames, level, rng_for(level, dataset.scene, trajectory.id, "frames"), size)
    return initial, frames


def open_planned(
    client: t2reward.Client,
    dataset: SceneDataset,
    initial: list[Box],
    plan: pb.Plan,
    initial_status: list[bool],
    method: str,
    **options,
) -> t2reward.Episode:
    """An episode on ``plan`` with only h0 replaced."""
    return client.open_episode(
        None,
        dataset.task,
        initial,
        plan=plan_overrides(plan, initial_status),
        vlm_backend="rules",
        image_size=dataset.image_size,
        labels={"bench": "accuracy", "method": method},
        **options,
    )


def run_trajectory(
    client: t2reward.Client,
    dataset: SceneDataset,
    trajectory: Trajectory,
    level: NoiseLevel,
    filter_options: dict | None = None,
) -> TrajectoryResult:
    initial, frames = noisy_trajectory(dataset, trajectory, level)
    decisions = dataset.decisions(trajectory)
    truth = np.array(trajectory.truth, dtype=bool)
    n_frames, n_subgoals = truth.shape

    plan = scene_plan(client, dataset, trajectory, initial)
    check_plan(plan, dataset)
    rules_h0 = [s.initially_satisfied for s in plan.subgoals]
    vqa = rng_for(level, dataset.scene, trajectory.id, "vqa")
    initial_status = {
        "t2vlm": wrong_answers(np.array(rules_h0), level.vqa_error, vqa).tolist(),
        "pf_random": (rng_for(level, dataset.scene, trajectory.id, "random-init").random(n_subgoals) < 0.5).tolist(),
        "pf_truth": list(trajectory.initial_truth),
    }
    initial_status["t2vlm_paper"] = initial_status["t2vlm"]
    options = {"seed": 1_000_003 * (trajectory.id + 1), "trace_length": n_frames, **(filter_options or {})}
    messages = frame_messages(frames, decisions)
    is_decision = np.array(decisions, dtype=bool)

    h_hat: dict[str, np.ndarray] = {}
    start: dict[str, np.ndarray] = {}
    rewards: dict[str, np.ndarray] = {}
    observed = np.zeros((n_frames, n_subgoals), dtype=bool)
    geometry_raw = np.zeros((n_frames, n_subgoals), dtype=bool)
    for method in FILTER_METHODS:
        h0 = initial_status[method]
        method_options = {**options, **METHOD_FILTER.get(method, {})}
        episode = open_planned(client, dataset, initial, plan, h0, method, **method_options)
        with episode:
            start[method] = np.array(list(episode.get().h_hat))
            updates = []
            if method == "t2vlm":
                # Frame by frame, reading what the affordances measured in each.
                rows = []
                for t, message in enumerate(messages):
                    reply = client.push_frames(episode.id, [message])
                    rows.append(list(reply.h_hat))
                    updates += reply.updates
                    for i, evidence in enumerate(episode.get().last_evidence):
                        observed[t, i] = evidence.observed
                        geometry_raw[t, i] = evidence.observed and evidence.d1 < evidence.d0
                h_hat[method] = np.array(rows)
            else:
                for begin in range(0, len(messages), 1000):
                    updates += client.push_frames(episode.id, messages[begin : begin + 1000]).updates
                trace = episode.get(include_trace=True).trace
                h_hat[method] = np.array([list(row.h_hat) for row in trace])
            rewards[method] = np.array([u.reward for u in updates])
        if h_hat[method].shape != truth.shape:
            raise AssertionError(f"{method}: h_hat {h_hat[method].shape} for truth {truth.shape}")
        if len(rewards[method]) != int(is_decision.sum()):
            raise AssertionError(f"{method}: {len(rewards[method])} rewards for {int(is_decision.sum())} decisions")

    threshold = (filter_options or {}).get("completion_threshold", 0.5)
    estimates = {m: h_hat[m] > threshold for m in FILTER_METHODS}
    score_rng = rng_for(level, dataset.scene, trajectory.id, "score")
    estimates["vlm_score"] = wrong_answers(truth, level.vqa_error, score_rng)
    start["vlm_score"] = wrong_answers(np.array(trajectory.initial_truth, dtype=bool), level.vqa_error, score_rng)
    geometry = np.zeros_like(truth)
    previous = np.array(rules_h0, dtype=bool)
    for t in range(n_frames):
        previous = np.where(observed[t], geometry_raw[t], previous)
        geometry[t] = previous
    estimates["geometry"] = geometry
    start["geometry"] = np.array(rules_h0, dtype=bool)
    for method in ("vlm_score", "geometry"):
        rewards[method] = count_rewards(start[method], estimates[method][is_decision])

    return TrajectoryResult(
        scene=dataset.scene,
        trajectory=trajectory.id,
        policy=trajectory.policy,
        truth=truth,
        estimates=estimates,
        h_hat=h_hat,
        observed=observed,
        geometry_raw=geometry_raw,
        initial_status=initial_status,
        rules_h0=rules_h0,
        queries={m: setup_queries(m, n_subgoals, n_frames) for m in METHODS},
        subgoals=[s.text for s in plan.subgoals],
        decisions=is_decision,
        start=start,
        rewards=rewards,
        initial_truth=np.array(trajectory.initial_truth, dtype=bool),
    )


def count_rewards(start: np.ndarray, answers: np.ndarray) -> np.ndarray:
    """The ``signed`` reward of a method that answers yes/no per subgoal: the change of
    the share of satisfied answers since the previous decision (``start`` before the
    first)."""
    shares = np.concatenate([[np.mean(start)], answers.mean(axis=1)])
    return np.diff(shares)


@dataclass
class FarmingResult:
    """Total reward of one do/undo trajectory under one reward mode."""

    scene: str
    level: str
    mode: str
    total_reward: float
    decisions: int
    completions: int
    """Subgoal completions in the ground truth (false -> true)."""
    undos: int


def run_do_undo(
    client: t2reward.Client, dataset: SceneDataset, trajectory: Trajectory, level: NoiseLevel, mode: str
) -> FarmingResult:
    """Streams the do/undo trajectory into a filter started from the ground truth,
    a decision at the end of every step, and sums the rewards in ``mode``."""
    initial, frames = noisy_trajectory(dataset, trajectory, level)
    plan = scene_plan(client, dataset, trajectory, initial)
    check_plan(plan, dataset)
    episode = open_planned(
        client, dataset, initial, plan, trajectory.initial_truth, f"do-undo-{mode}", seed=7, reward_mode=mode
    )
    with episode:
        client.push_frames(episode.id, frame_messages(frames, dataset.decisions(trajectory)))
        counters = episode.get().counters
    truth = np.array([trajectory.initial_truth, *trajectory.truth], dtype=bool)
    changes = truth[1:].astype(int) - truth[:-1].astype(int)
    return FarmingResult(
        scene=dataset.scene,
        level=level.name,
        mode=mode,
        total_reward=counters.total_reward,
        decisions=counters.decisions,
        completions=int((changes > 0).sum()),
        undos=int((changes < 0).sum()),
    )
