"""``python -m bench.training``: the grid of (scene, reward source, seed) runs.

    .venv/bin/python -m bench.training                           # the whole grid
    .venv/bin/python -m bench.training --scenes MakeLine-v0 --rewards env,service
    .venv/bin/python -m bench.training --quick                   # the CI smoke

Every finished run is kept as one JSON file under ``--out`` (default
``bench/training/results/runs``); a run already there is not run again, so an
interrupted grid resumes where it stopped. One JSON object per finished run (kept
ones included) goes to stdout; a progress bar over the grid's steps to stderr. At
the end ``--out`` gets ``results.json`` (every run kept there) and
``results.md`` (the table), and the curves go to ``--img-dir`` as
``training-<scene>.png``. Service runs start ``t2reward serve --vlm rules`` from
``--binary``, else T2REWARD_BIN, else the newer of target/release and target/debug.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from t2reward.envs import SCENES  # noqa: E402
from tools.server_process import ServerProcess, find_binary  # noqa: E402

from .report import write_report  # noqa: E402
from .run import RunResult, train  # noqa: E402
from .sources import REWARDS, SERVICE_REWARDS  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
IMG_DIR = HERE.parents[1] / "docs" / "img"
BUDGETS = {
    "PlaceSameColor-v0": 40_000,
    "StackTower-v0": 40_000,
    "MakeLine-v0": 40_000,
    "CleanupDesk-v0": 20_000,
}
"""Environment steps per run: what PPO on the scene's own reward learns within."""
SEEDS = 3
QUICK_SCENE = "StackTower-v0"
QUICK_STEPS = 4_096
QUICK_REWARDS = ("service", "random")


def run_path(out: Path, scene: str, reward: str, seed: int, steps: int) -> Path:
    return out / "runs" / f"{scene}.{reward}.seed{seed}.steps{steps}.json"


def load_run(path: Path) -> RunResult | None:
    try:
        return RunResult.from_dict(json.loads(path.read_text()))
    except (OSError, ValueError, TypeError, KeyError):
        return None


def save_run(path: Path, result: RunResult) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".partial")
    partial.write_text(json.dumps(result.as_dict(), indent=1) + "\n")
    partial.replace(path)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m bench.training", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    parser.add_argument("--rewards", default=",".join(REWARDS), help=f"comma-separated, of {','.join(REWARDS)}")
    parser.add_argument("--seeds", type=int, default=SEEDS, help="seeds 0..N-1 per cell")
    parser.add_argument("--steps", type=int, default=None, help="budget per run (default: the scene's)")
    quick = f"{QUICK_SCENE}, one seed, {QUICK_STEPS} steps, service against random"
    parser.add_argument("--quick", action="store_true", help=quick)
    out = f"runs and results (default {RESULTS}; --quick: a temporary directory)"
    parser.add_argument("--out", type=Path, default=None, help=out)
    parser.add_argument("--img-dir", type=Path, default=None, help=f"curve PNGs (default {IMG_DIR}; --quick: --out)")
    parser.add_argument("--binary", type=Path, default=None, help="the t2reward server binary")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    args.rewards = [r.strip() for r in args.rewards.split(",") if r.strip()]
    unknown = sorted(set(args.rewards) - set(REWARDS))
    if unknown:
        parser.error(f"unknown reward sources {unknown}; known: {','.join(REWARDS)}")
    if args.quick:
        args.scenes, args.seeds = [QUICK_SCENE], 1
        args.steps = args.steps or QUICK_STEPS
        if "--rewards" not in " ".join(argv or sys.argv[1:]):
            args.rewards = list(QUICK_REWARDS)
        if args.out is None:
            args.out = Path(tempfile.mkdtemp(prefix="t2reward-training-"))
    args.out = args.out or RESULTS
    args.img_dir = args.img_dir or (args.out if args.quick else IMG_DIR)
    if args.seeds < 1:
        parser.error("--seeds must be at least 1")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    grid = [
        (scene, reward, seed, args.steps or BUDGETS[scene])
        for scene in args.scenes
        for reward in args.rewards
        for seed in range(args.seeds)
    ]
    kept = {cell: load_run(run_path(args.out, *cell)) for cell in grid}
    todo = [cell for cell in grid if kept[cell] is None]
    for cell in grid:
        if kept[cell] is not None:
            print(json.dumps(kept[cell].summary()), flush=True)

    server = None
    if any(reward in SERVICE_REWARDS for _, reward, _, _ in todo):
        binary = args.binary or find_binary()
        if binary is None:
            print("no t2reward binary: pass --binary, set T2REWARD_BIN or build it", file=sys.stderr)
            return 2
        server = ServerProcess(binary).__enter__()
    bar = progress_bar(sum(cell[3] for cell in todo), args.no_progress)
    failed = []
    try:
        for cell in todo:
            scene, reward, seed, steps = cell
            bar.set_description(f"{scene} {reward} seed {seed}")
            address = server.address if server is not None and reward in SERVICE_REWARDS else None
            try:
                result = train(scene, reward, seed, steps, address, on_steps=bar.update)
            except Exception as error:  # one failed cell must not lose the grid
                failed.append((cell, error))
                print(f"{scene} {reward} seed {seed}: failed: {error!r}", file=sys.stderr)
                continue
            save_run(run_path(args.out, *cell), result)
            kept[cell] = result
            print(json.dumps(result.summary()), flush=True)
    finally:
        bar.close()
        if server is not None:
            server.__exit__(None, None, None)
    # Over every run kept in --out, so a grid run scene by scene reports all of it.
    results = [r for path in sorted((args.out / "runs").glob("*.json")) if (r := load_run(path)) is not None]
    if results:
        write_report(results, args.out, args.img_dir)
    return 1 if failed else 0


def progress_bar(total: int, disabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="step", file=sys.stderr, disable=disabled, smoothing=0.05)
