"""Chooses filter settings offline, on the tuning split only: the per-frame evidence
(d0, d1 per subgoal, as the server's affordances measure it) is read once per
trajectory and noise level through the real server, then replayed through the real
filter (`crates/filter/examples/replay.rs`) for every candidate setting. Only the
tuning split's scenes can be read: never the held-out kitchen (``dataset.HELD_OUT_ONLY``).

    python -m bench.accuracy.tune --grid switch_rate=0.03,0.05 evidence_scale=0.005,0.01
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import t2reward
from tools.server_process import REPO, ServerProcess, find_binary

from .dataset import TIMINGS, SceneDataset, Trajectory, check_split, load_scene, scenes_for, split_dir
from .methods import count_rewards, frame_messages, noisy_trajectory, open_planned, rules_plan
from .noise import LEVELS, NoiseLevel, rng_for, wrong_answers
from .scoring import decision_accuracy, follow_frames, sign_agreement

CACHE = Path(tempfile.gettempdir()) / "t2reward-tune"
SPLIT = "tuning"
"""The only split defaults are chosen on."""
TUNING_SCENES = scenes_for(SPLIT)


def read_evidence(client: t2reward.Client, dataset: SceneDataset, trajectory: Trajectory, level: NoiseLevel) -> dict:
    """One trajectory's evidence at one level, and what scoring needs."""
    initial, frames = noisy_trajectory(dataset, trajectory, level)
    plan = rules_plan(client, dataset, initial)
    rules_h0 = [s.initially_satisfied for s in plan.subgoals]
    h0 = wrong_answers(np.array(rules_h0), level.vqa_error, rng_for(level, dataset.scene, trajectory.id, "vqa"))
    decisions = dataset.decisions(trajectory)

    def evidence(reply) -> list:
        return [[e.d0, e.d1] if e.observed else None for e in reply.last_evidence]

    episode = open_planned(client, dataset, initial, plan, h0.tolist(), "tune", motion="paper")
    with episode:
        start = evidence(episode.get())
        rows = []
        for message in frame_messages(frames, decisions):
            client.push_frames(episode.id, [message])
            rows.append(evidence(episode.get()))
    return {
        "h0": [bool(v) for v in h0],
        "initial": start,
        "frames": rows,
        "decisions": decisions,
        "seed": 1_000_003 * (trajectory.id + 1),
        "truth": [[bool(v) for v in row] for row in trajectory.truth],
        "initial_truth": [bool(v) for v in trajectory.initial_truth],
        "policy": trajectory.policy,
        "rules_h0": rules_h0,
    }


def evidence_file(client, scene: str, timing: str, level: str, jobs: int) -> Path:
    check_split(scene, SPLIT)
    path = CACHE / f"{SPLIT}-{timing}-{scene}-{level}.json"
    if not path.is_file():
        dataset = load_scene(scene, split_dir(SPLIT, timing))
        trajectories = dataset.by_policy("expert") + dataset.by_policy("random")
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            episodes = list(pool.map(lambda t: read_evidence(client, dataset, t, LEVELS[level]), trajectories))
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"episodes": episodes}))
    return path


def replay(binary: Path, evidence: Path, settings: list[str]) -> list[dict]:
    out = subprocess.run([str(binary), str(evidence), *settings], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)["episodes"]


def geometry(episode: dict) -> np.ndarray:
    previous = np.array(episode["rules_h0"], dtype=bool)
    rows = []
    for frame in episode["frames"]:
        previous = np.array([p if e is None else e[1] < e[0] for e, p in zip(frame, previous)])
        rows.append(previous)
    return np.array(rows)


def score(episodes: list[dict], estimates: list[np.ndarray], rewards: list[np.ndarray] | None) -> dict:
    """The harness's own scores (``scoring.py``) of one candidate over recorded episodes;
    without ``rewards``, the estimates' counted rewards (as for geometry only)."""
    results = []
    for i, (episode, est) in enumerate(zip(episodes, estimates)):
        decisions = np.array(episode["decisions"], dtype=bool)
        reward = count_rewards(np.array(episode["rules_h0"]), est[decisions]) if rewards is None else rewards[i]
        results.append(
            SimpleNamespace(
                truth=np.array(episode["truth"], dtype=bool),
                decisions=decisions,
                initial_truth=np.array(episode["initial_truth"], dtype=bool),
                policy=episode["policy"],
                estimates={"candidate": est},
                rewards={"candidate": reward},
            )
        )
    follow = follow_frames(results, "candidate")
    return {
        "frames": sum(int((r.estimates["candidate"] == r.truth).sum()) for r in results)
        / sum(r.truth.size for r in results),
        "decisions": decision_accuracy(results, "candidate"),
        "sign": sign_agreement(results, "candidate"),
        "follow_median": float(np.median(follow)) if follow else float("nan"),
        "follow_mean": float(np.mean(follow)) if follow else float("nan"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.accuracy.tune", description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=list(TUNING_SCENES), choices=list(TUNING_SCENES))
    parser.add_argument("--levels", nargs="+", default=list(LEVELS), choices=list(LEVELS))
    parser.add_argument("--timings", nargs="+", default=list(TIMINGS), choices=list(TIMINGS))
    parser.add_argument("--grid", nargs="*", default=[], metavar="NAME=V1,V2", help="settings to sweep")
    parser.add_argument("--jobs", type=int, default=4)
    parser.add_argument("--replay", type=Path, default=REPO / "target" / "release" / "examples" / "replay")
    args = parser.parse_args(argv)
    axes = [[f"{name}={v}" for v in values.split(",")] for name, _, values in (g.partition("=") for g in args.grid)]
    candidates = [["motion=paper"], []] + [list(c) for c in itertools.product(*axes) if c]
    binary = find_binary()
    with ServerProcess(binary) as server, t2reward.Client(server.address, timeout=60.0) as client:
        files = {
            (scene, timing, level): evidence_file(client, scene, timing, level, args.jobs)
            for scene in args.scenes
            for timing in args.timings
            for level in args.levels
        }
    episodes = {key: json.loads(path.read_text())["episodes"] for key, path in files.items()}
    print("| settings | " + " | ".join(f"{s[:5]} {t} {lv}" for s, t, lv in files) + " | mean |")
    rows = [("geometry", {k: score(e, [geometry(x) for x in e], None) for k, e in episodes.items()})]
    for settings in candidates:
        results = {}
        for key, path in files.items():
            replayed = replay(args.replay, path, settings)
            estimates = [np.array(r["h_hat"]) > 0.5 for r in replayed]
            results[key] = score(episodes[key], estimates, [np.array(r["rewards"]) for r in replayed])
        rows.append((" ".join(settings) or "default", results))
    for name, results in rows:
        cells = [
            f"{100 * r['frames']:.1f}/{100 * r['decisions']:.1f}/{100 * r['sign']:.1f}/{r['follow_median']:.0f}"
            for r in results.values()
        ]
        mean = np.mean([[r["frames"], r["decisions"], r["sign"]] for r in results.values()], axis=0)
        # The worst cell against per-frame geometry, on frames and on decisions.
        worst = [
            min(100 * (r[key] - rows[0][1][k][key]) for k, r in results.items()) for key in ("frames", "decisions")
        ]
        summary = " / ".join(f"{100 * m:.1f}" for m in mean) + f" (worst vs geometry {worst[0]:+.1f}, {worst[1]:+.1f})"
        print(f"| {name} | " + " | ".join(cells) + f" | {summary} |")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
