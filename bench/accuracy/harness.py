"""Runs every method over one split of the dataset through a real server, at each level.

Writes per split and timing the tables and a JSON summary, and optionally the chart.

    python -m bench.accuracy --splits tuning held-out   # everything (minutes)
    python -m bench.accuracy --scenes MakeLine-v0 --levels clean --trajectories 4
    python -m bench.accuracy --splits held-out --scenes FrankaKitchen-v0 --out /tmp/kitchen

The kitchen (``FrankaKitchen-v0``) is a scene of the held-out split only: by default it
runs with the four tabletop scenes there, and asking for it on ``tuning`` is an error.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import date
from pathlib import Path

import numpy as np

import t2reward
from tools.server_process import REPO, ServerProcess, find_binary

from .dataset import ALL_SCENES, DATA_DIR, SPLITS, TIMINGS, SceneDataset, Trajectory, load_scene, scenes_for, split_dir
from .methods import METHODS, TrajectoryResult, run_do_undo, run_trajectory
from .noise import LEVELS, NoiseLevel
from .report import (
    accuracy_table,
    breakdown_table,
    chart,
    decision_table,
    diagnostics_table,
    error_legend,
    farming_table,
    policy_table,
)
from .scoring import (
    accuracy,
    decision_accuracy,
    error_breakdown,
    follow_frames,
    h0_correction_frames,
    per_subgoal_accuracy,
    reward_sum_error,
    sign_agreement,
)

RESULTS_DIR = Path(__file__).resolve().parent / "results"
CHART = REPO / "docs" / "img" / "reward-accuracy.png"


def select(dataset: SceneDataset, count: int | None) -> list[Trajectory]:
    """The expert and random trajectories; with ``count``, that many, alternating
    expert and random ones (so a small run still mixes both)."""
    expert, rand = dataset.by_policy("expert"), dataset.by_policy("random")
    if count is None:
        return expert + rand
    picked = []
    for i in range(count):
        pool = expert if i % 2 == 0 else rand
        if pool:
            picked.append(pool.pop(0))
    return picked


def evaluate(
    client: t2reward.Client,
    dataset: SceneDataset,
    level: NoiseLevel,
    trajectories: list[Trajectory],
    jobs: int = 1,
    filter_options: dict | None = None,
) -> list[TrajectoryResult]:
    """Every trajectory through the server, ``jobs`` at a time (each is seeded on its
    own, so the results do not depend on ``jobs``)."""
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        return list(pool.map(lambda t: run_trajectory(client, dataset, t, level, filter_options), trajectories))


def filter_option(text: str) -> tuple[str, float | int | str]:
    """``beta=0.08`` -> ("beta", 0.08): a FilterSettings field sent with every episode;
    enum fields by name (``motion=paper``)."""
    name, _, value = text.partition("=")
    if not value:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, not {text!r}")
    if name in ("particles", "decision_interval", "trace_length"):
        return name, int(value)
    try:
        return name, float(value)
    except ValueError:
        return name, value


def summarise(dataset: SceneDataset, level: NoiseLevel, results: list[TrajectoryResult]) -> dict:
    window = dataset.change_window
    methods = {}
    for method in METHODS:
        acc = accuracy(results, method)
        methods[method] = {
            "accuracy": acc.value,
            "low": acc.low,
            "high": acc.high,
            "queries": float(np.mean([r.queries[method] for r in results])),
            "by_policy": {
                policy: accuracy([r for r in results if r.policy == policy], method).value
                for policy in sorted({r.policy for r in results})
            },
        }
        lags = follow_frames(results, method)
        methods[method]["follow_frames"] = {
            "changes": len(lags),
            "mean": float(np.mean(lags)) if lags else None,
            "median": float(np.median(lags)) if lags else None,
            "within_2": float(np.mean(np.array(lags) <= 2)) if lags else None,
        }
        methods[method]["decision_accuracy"] = decision_accuracy(results, method)
        methods[method]["sign_agreement"] = sign_agreement(results, method)
        methods[method]["random_reward_sum_error"] = reward_sum_error(results, method)
    for method in ("t2vlm", "t2vlm_paper", "pf_random"):
        fixes = h0_correction_frames(results, method)
        methods[method]["h0_correction_frames"] = {
            "wrong_h0": len(fixes),
            "mean": float(np.mean(fixes)) if fixes else None,
            "median": float(np.median(fixes)) if fixes else None,
        }
    frames = sum(r.truth.shape[0] for r in results)
    return {
        "trajectories": len(results),
        "frames": frames,
        "subgoals": results[0].subgoals,
        "methods": methods,
        "per_subgoal": {m: per_subgoal_accuracy(results, m).tolist() for m in METHODS},
        "breakdown": {m: error_breakdown(results, m, window) for m in ("t2vlm", "pf_truth")},
        "rules_h0_agreement": float(
            np.mean([np.array(r.rules_h0) == np.array(r.initial_status["pf_truth"]) for r in results])
        ),
        "observed": float(np.mean([r.observed.mean() for r in results])),
        "geometry_raw_agreement": float(
            sum(((r.geometry_raw == r.truth) & r.observed).sum() for r in results)
            / sum(r.observed.sum() for r in results)
        ),
    }


def markdown(summary: dict, levels: list[str], scenes: list[str]) -> str:
    options = summary.get("filter", {}).items()
    settings = ", ".join(f"{k} = {v:g}" if isinstance(v, float | int) else f"{k} = {v}" for k, v in options)
    settings = settings or "the server's defaults"
    parts = [
        f"Command: `{summary['command']}`  ",
        f"Date: {summary['date']}, server: `{summary['binary']}`, filter settings: {settings}, "
        f"data: {summary['split']} split, {summary['timing']} timing",
        "",
    ]
    for level in levels:
        parts += [
            f"### {level}: {summary['levels'][level]['description']}",
            "",
            accuracy_table(summary, level, scenes),
            "",
        ]
    parts += ["### At the decision step", "", decision_table(summary, levels, scenes), ""]
    parts += ["### By policy (reward accuracy, %)", "", policy_table(summary, levels, scenes), ""]
    parts += ["### What limits accuracy", "", diagnostics_table(summary, levels, scenes), ""]
    parts += ["### Do/undo: total reward a farming policy collects", "", farming_table(summary, levels, scenes), ""]
    parts += ["### Per subgoal, and why T²-VLM's wrong frames are wrong", "", error_legend(), ""]
    for level in levels:
        if level == "clean":
            continue
        for scene in scenes:
            parts += [f"{scene}, {level}:", "", breakdown_table(summary, level, scene), ""]
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.accuracy", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenes",
        nargs="+",
        default=None,
        choices=list(ALL_SCENES),
        help="default: every scene of each split (FrankaKitchen-v0 in held-out only)",
    )
    parser.add_argument("--levels", nargs="+", default=list(LEVELS), choices=list(LEVELS))
    parser.add_argument("--trajectories", type=int, default=None, help="per scene (default: all)")
    parser.add_argument("--data", type=Path, default=DATA_DIR, help="the data root (<split>/<timing>/ below it)")
    parser.add_argument("--splits", nargs="+", default=["tuning"], choices=list(SPLITS))
    parser.add_argument("--timings", nargs="+", default=list(TIMINGS), choices=list(TIMINGS))
    parser.add_argument("--out", type=Path, default=RESULTS_DIR, help="<split>/<timing>/results.{md,json} go here")
    parser.add_argument("--chart", type=Path, default=None, help="also draw the chart of the first run here")
    parser.add_argument(
        "--filter",
        type=filter_option,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a filter setting for every episode, e.g. beta=0.08 (default: the server's)",
    )
    parser.add_argument("--jobs", type=int, default=8, help="trajectories in flight at once")
    parser.add_argument("--binary", type=Path, default=None, help="t2reward binary (default: T2REWARD_BIN or target/)")
    args = parser.parse_args(argv)

    try:
        split_scenes = {split: selected_scenes(split, args.scenes) for split in args.splits}
    except ValueError as error:
        parser.error(str(error))
    binary = args.binary or find_binary()
    if binary is None or not binary.is_file():
        parser.error("no t2reward binary: cargo build --release -p t2reward-server, or set T2REWARD_BIN")
    command = "python -m bench.accuracy" + (" " + " ".join(argv if argv is not None else sys.argv[1:])).rstrip()
    started = time.monotonic()
    texts = []
    with ServerProcess(binary) as server, t2reward.Client(server.address, timeout=30.0) as client:
        for split in args.splits:
            for timing in args.timings:
                scenes = split_scenes[split]
                summary = run(client, args, command, binary, split, timing, started, scenes)
                out = args.out / split / timing
                out.mkdir(parents=True, exist_ok=True)
                (out / "results.json").write_text(json.dumps(summary, indent=1) + "\n")
                text = markdown(summary, args.levels, scenes)
                (out / "results.md").write_text(text + "\n")
                if args.chart is not None and not texts:
                    chart(summary, args.levels, scenes, args.chart)
                texts.append(f"## {split} split, {timing} timing\n\n{text}")
    print("\n\n".join(texts))
    return 0


def selected_scenes(split: str, requested: list[str] | None) -> list[str]:
    """The scenes to run on ``split``: every one of it, or those of ``requested`` that
    belong to it (the kitchen only to held-out). A split left without scenes, as the
    kitchen alone on ``tuning``, is an error: nothing chooses defaults on the kitchen."""
    allowed = scenes_for(split)
    if requested is None:
        return list(allowed)
    scenes = [s for s in requested if s in allowed]
    if not scenes:
        raise ValueError(f"none of {requested} is a scene of the {split} split (the kitchen is held-out only)")
    skipped = [s for s in requested if s not in allowed]
    if skipped:
        print(f"{split}: skipping {', '.join(skipped)} (held-out only)", file=sys.stderr)
    return scenes


def run(
    client: t2reward.Client,
    args: argparse.Namespace,
    command: str,
    binary: Path,
    split: str,
    timing: str,
    started: float,
    scenes: list[str] | None = None,
) -> dict:
    """Every scene and level of one split and timing."""
    summary: dict = {
        "command": command,
        "date": date.today().isoformat(),
        "binary": str(binary.relative_to(REPO) if binary.is_relative_to(REPO) else binary),
        "split": split,
        "timing": timing,
        "filter": dict(args.filter),
        "levels": {name: {**LEVELS[name].as_dict(), "description": LEVELS[name].describe()} for name in args.levels},
        "scenes": {},
    }
    for scene in selected_scenes(split, args.scenes) if scenes is None else scenes:
        dataset = load_scene(scene, split_dir(split, timing, args.data))
        trajectories = select(dataset, args.trajectories)
        do_undo = dataset.by_policy("do_undo")
        summary["scenes"][scene] = {}
        for name in args.levels:
            level = LEVELS[name]
            results = evaluate(client, dataset, level, trajectories, args.jobs, dict(args.filter))
            entry = summarise(dataset, level, results)
            if do_undo:
                entry["farming"] = {
                    mode: vars(run_do_undo(client, dataset, do_undo[0], level, mode)) for mode in ("abs", "signed")
                }
            summary["scenes"][scene][name] = entry
            accs = ", ".join(f"{m} {100 * entry['methods'][m]['accuracy']:.1f}" for m in METHODS)
            print(f"{split}/{timing} {scene} {name}: {accs} ({time.monotonic() - started:.0f} s)", file=sys.stderr)
    return summary


if __name__ == "__main__":
    sys.exit(main())
