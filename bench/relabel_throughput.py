"""Throughput of ``t2reward relabel``, frames per second per core::

    .venv/bin/python -m bench.relabel_throughput                     # 200 episodes x 500 frames
    .venv/bin/python -m bench.relabel_throughput --episodes 20 --frames 100 --binary target/debug/t2reward

Writes a JSON Lines file of E episodes of the load benchmark's tabletop (N = 4 cubes
lowered into their bowls and lifted out again, the whole plan given, K = 100, objects
named by label_index), then relabels it with ``--jobs 1`` and ``--jobs 2`` for each
filter model and prints a Markdown table: frames per second in all and per job, and
the process's CPU seconds (user + system of the child, from ``resource``), so that a
shared machine's other work shows as wall time above CPU time.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
COLOURS = ["red", "green", "blue", "yellow"]
CYCLE = 80


def inside(bowl: str) -> str:
    return (
        f'def satisfied(boxes):\n    c = boxes["{bowl}"]\n    return shrink(c, 0.2 * c.width, 0.2 * c.height)\n\n'
        "def unsatisfied(boxes):\n    return workspace() - satisfied(boxes)\n"
    )


def frame_detections(step: int) -> list[dict]:
    """Cube i goes down into bowl i and up again, staggered, over a cycle of 80 steps."""
    out = []
    for i, _ in enumerate(COLOURS):
        x = 80.0 + 150.0 * i
        phase = ((step + 20 * i) % CYCLE) / CYCLE
        depth = min(1.0, max(0.0, 2.0 - abs(4.0 * phase - 2.0) * 1.0 - 0.5))
        y = 120.0 + depth * 240.0
        out.append({"label_index": i, "box": [x - 15, y - 15, x + 15, y + 15]})
    for i, _ in enumerate(COLOURS):
        x = 80.0 + 150.0 * i
        out.append({"label_index": len(COLOURS) + i, "box": [x - 50, 330.0, x + 50, 410.0]})
    return out


def episode(i: int, frames: int, motion: str) -> dict:
    objects = [f"{c} cube" for c in COLOURS] + [f"{c} bowl" for c in COLOURS]
    first = frame_detections(0)
    return {
        "id": f"e{i}",
        "task": "Place the cubes into the matching colored bowls",
        "image_size": {"width": 640, "height": 480},
        "plan": {
            "objects": objects,
            "subgoals": [
                {"text": f"The {c} cube is inside the {c} bowl.", "target": f"{c} cube", "references": [f"{c} bowl"]}
                for c in COLOURS
            ],
            "initial_status": [False] * len(COLOURS),
            "affordances": [inside(f"{c} bowl") for c in COLOURS],
        },
        "initial_detections": [dict(d, label=objects[d.pop("label_index")]) for d in first],
        "filter": {"particles": 100, "motion": motion},
        "frames": [{"index": j, "decision": True, "detections": frame_detections(j)} for j in range(1, frames + 1)],
    }


def run(binary: Path, source: Path, jobs: int) -> tuple[float, float]:
    """Wall seconds and the child's CPU seconds of one relabel run."""
    with tempfile.TemporaryDirectory() as out_dir:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        subprocess.run(
            [str(binary), "relabel", "--input", str(source), "--output", f"{out_dir}/out.jsonl", "--jobs", str(jobs)],
            check=True,
            capture_output=True,
        )
        wall = time.perf_counter() - started
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--binary", type=Path, default=REPO / "target" / "release" / "t2reward")
    parser.add_argument("--motions", default="paper,switching")
    args = parser.parse_args(argv)
    rows = [
        "| motion | jobs | frames | wall s | frames/s | frames/s per job | CPU s | frames per CPU s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as data_dir:
        for motion in args.motions.split(","):
            source = Path(data_dir) / f"{motion}.jsonl"
            with source.open("w") as f:
                for i in range(args.episodes):
                    f.write(json.dumps(episode(i, args.frames, motion)) + "\n")
            total = args.episodes * args.frames
            for jobs in (1, 2):
                wall, cpu = run(args.binary, source, jobs)
                rows.append(
                    f"| {motion} | {jobs} | {total:,} | {wall:.2f} | {total / wall:,.0f} | "
                    f"{total / wall / jobs:,.0f} | {cpu:.2f} | {total / cpu:,.0f} |"
                )
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
