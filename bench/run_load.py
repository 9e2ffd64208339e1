"""Service load, t2reward against the numpy peer, in one run on this machine.

Builds the release binaries, then for every E in --episodes and every repetition:
starts a fresh ``t2reward serve --vlm rules`` on loopback ports and runs
``t2reward-load`` against it as fast as rewards come back (and, for E = 1000, at a fixed
half of the 50,000 frames/s target, for the latency at that load); then starts a fresh
numpy peer (``python -m bench.peer.peer_server``) and runs the same load against it,
bounded by --peer-duration. With ``--batch B`` both are stepped as vectorised actors do
(``t2reward-load --batch B``: one StepBatch stream per B episodes, one message per
vector step, lock-step), so the ratio stays like for like. The t2reward server's own
frame latency (its ``t2reward_frame_seconds`` histogram, read through
``t2reward-load --metrics-addr``) is recorded beside the client's (``server_latency``).
A fresh server per run keeps the memory per episode
(VmRSS after the episodes have streamed, minus before opening, over E) from counting
what an earlier run left behind. The load average (``/proc/loadavg``) is recorded
before each run, since other work on the machine moves the numbers.

    .venv/bin/python -m bench.run_load                       # E = 100, 1000, 5000, twice each
    .venv/bin/python -m bench.run_load --episodes 100 --repeat 1 --skip-build
    .venv/bin/python -m bench.run_load --episodes 100 --repeat 1 --skip-build --batch 64

Prints a Markdown table (and writes it to --out) and keeps every report as JSON lines
in --json-out.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
from pathlib import Path

from .servers_under_test import REPO, PeerProcess, ServerProcess, start_peer, start_t2reward

RELEASE = REPO / "target" / "release"

# Frames per episode on the Rust server (a few seconds of streaming each) and on the
# peer, which is about two orders of magnitude slower.
SERVER_FRAMES = {100: 2000, 1000: 300, 5000: 100}
PEER_FRAMES = {100: 200, 1000: 30, 5000: 10}
HALF_TARGET_RATE = 25_000
HALF_TARGET_EPISODES = 1000


def load_average() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def machine() -> dict[str, str]:
    cpu = next(
        (line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
         if line.startswith("model name")),
        "unknown",
    )  # fmt: skip
    rustc = subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip()
    return {
        "nproc": str(os.cpu_count()),
        "cpu": cpu,
        "rustc": rustc,
        "date": datetime.date.today().isoformat(),
    }


def run_load(server: ServerProcess | PeerProcess, target: str, flags: list[str]) -> dict:
    command = [
        str(RELEASE / "t2reward-load"), "--addr", server.address, "--server-pid", str(server.pid),
        "--target", target, "--json", *flags,
    ]  # fmt: skip
    before = load_average()
    run = subprocess.run(command, capture_output=True, text=True, timeout=900)
    if not run.stdout.strip():
        raise SystemExit(f"{' '.join(command)} failed ({run.returncode}):\n{run.stderr}")
    report = json.loads(run.stdout)
    report["load_average_before"] = before
    report["load_average_after"] = load_average()
    report["command"] = " ".join(["t2reward-load", *command[1:]])
    if run.returncode != 0:
        print(f"warning: {target} run reported problems: {report['problems']}", file=sys.stderr)
    return report


def row(r: dict) -> str:
    s, lat, m = r["settings"], r["latency"], r.get("memory") or {}

    def kib(key: str) -> str:
        value = m.get(key)
        return f"{value / 1024:.1f}" if value is not None else "-"

    stall = r["sleep_lateness"]
    server = r.get("server_latency")
    server_side = f"{server['p50_us']:.0f} / {server['p99_us']:.0f}" if server else "-"
    return (
        f"| {r['target']} | {s['episodes']} | {s['rate']} | {s['window']} | {s.get('batch') or '-'} "
        f"| {s['frames_per_episode']} | {r['frames_sent']} | {r['frames_per_second']:,.0f} | {lat['p50_us']:.0f} "
        f"| {lat['p90_us']:.0f} | {lat['p99_us']:.0f} | {lat['p999_us']:.0f} | {server_side} "
        f"| {stall['p99_us']:.0f} / {stall['max_us']:.0f} "
        f"| {r['setup']['seconds']:.2f} | {r['setup']['per_call']['p50_us'] / 1000:.2f} "
        f"| {kib('per_episode_open_bytes')} | {kib('per_episode_bytes')} | {r['load_average_before']} |"
    )


def mean_throughput(reports: list[dict], target: str, episodes: int) -> float | None:
    """Mean frames/s of the max-rate runs of ``target`` with E = ``episodes``."""
    rates = [
        r["frames_per_second"]
        for r in reports
        if r["target"] == target
        and r["settings"]["episodes"] == episodes
        and r["settings"]["rate"] == "max"
        and r["settings"]["window"] == 1
    ]
    return sum(rates) / len(rates) if rates else None


HEADER = (
    "| server | E | rate | window | batch | frames/ep | frames | frames/s | p50 µs | p90 µs | p99 µs | p99.9 µs "
    "| server-side p50 / p99 µs | machine stall p99 / max µs | setup s | open p50 ms | KiB/ep open "
    "| KiB/ep streamed | load avg before |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, nargs="+", default=[100, 1000, 5000])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--connections", type=int, default=4)
    parser.add_argument("--window", type=int, default=1)
    parser.add_argument("--client-threads", type=int, default=1)
    parser.add_argument("--server-duration", default="60s")
    parser.add_argument("--peer-duration", default="30s")
    parser.add_argument(
        "--batch",
        type=int,
        default=0,
        metavar="B",
        help="step the episodes B at a time on StepBatch streams, as vectorised actors do, on both servers "
        "(t2reward-load --batch; lock-step, so --window stays 1); 0: one StreamFrames stream per episode",
    )
    parser.add_argument("--skip-build", action="store_true")
    parser.add_argument("--no-peer", action="store_true", help="measure the t2reward server only")
    parser.add_argument(
        "--motion",
        choices=["paper", "switching", "server"],
        default="paper",
        help="the filter model of every episode (the numpy peer runs only the paper's)",
    )
    parser.add_argument("--out", type=Path, default=REPO / "target" / "load-results.md")
    parser.add_argument("--json-out", type=Path, default=REPO / "target" / "load-results.jsonl")
    args = parser.parse_args()
    if args.batch < 0:
        parser.error("--batch must be >= 0")
    if args.batch and args.window != 1:
        parser.error("--batch steps in lock-step: leave --window at 1")

    if not args.skip_build:
        subprocess.run(
            ["cargo", "build", "--release", "-p", "t2reward-server", "--bin", "t2reward",
             "-p", "t2reward-load", "--bin", "t2reward-load"],
            cwd=REPO, check=True,
        )  # fmt: skip
    logs = REPO / "target" / "load-logs"
    logs.mkdir(parents=True, exist_ok=True)
    common = ["--connections", str(args.connections), "--client-threads", str(args.client_threads)]
    common += ["--motion", args.motion]
    if args.batch:
        common += ["--batch", str(args.batch)]
    reports = []
    for episodes in args.episodes:
        for rep in range(args.repeat):
            runs = [("max", [])]
            if episodes == HALF_TARGET_EPISODES and args.batch:
                # Vector steps in lock-step: half the target rate, spread over the actors.
                runs.append(("half", ["--rate", str(HALF_TARGET_RATE)]))
            elif episodes == HALF_TARGET_EPISODES:
                # Half the target rate, and the most with four rewards in flight per
                # episode; both with a window of 4 so that lock-step does not throttle.
                runs.append(("half", ["--rate", str(HALF_TARGET_RATE), "--window", "4"]))
                runs.append(("window4", ["--window", "4"]))
            for name, extra in runs:
                server = start_t2reward(RELEASE / "t2reward", logs / f"t2reward-{episodes}-{name}-{rep}.log")
                try:
                    window = [] if "--window" in extra else ["--window", str(args.window)]
                    flags = ["--episodes", str(episodes), "--frames-per-episode",
                             str(SERVER_FRAMES.get(episodes, 200)), "--duration", args.server_duration,
                             "--metrics-addr", server.metrics_addr, *common, *window, *extra]  # fmt: skip
                    reports.append(run_load(server, "t2reward", flags))
                finally:
                    server.stop()
                print(row(reports[-1]), flush=True)
            if args.no_peer:
                continue
            peer = start_peer(logs / f"peer-{episodes}-{rep}.log")
            try:
                flags = ["--episodes", str(episodes), "--frames-per-episode", str(PEER_FRAMES.get(episodes, 20)),
                         "--duration", args.peer_duration, "--window", str(args.window), *common]  # fmt: skip
                reports.append(run_load(peer, "numpy peer", flags))
            finally:
                peer.stop()
            print(row(reports[-1]), flush=True)

    info = machine()
    lines = [
        f"Machine: nproc {info['nproc']}, {info['cpu']}, {info['rustc']}; date {info['date']}.",
        "",
        HEADER,
        *(row(r) for r in reports),
        "",
        "Throughput ratio (t2reward / numpy peer, max rate, window 1, "
        + (f"batches of {args.batch}, " if args.batch else "")
        + "same E, mean over repetitions):",
    ]
    for episodes in args.episodes:
        ours = mean_throughput(reports, "t2reward", episodes)
        theirs = mean_throughput(reports, "numpy peer", episodes)
        if ours and theirs:
            lines.append(f"- E = {episodes}: {ours / theirs:.0f}x")
    text = "\n".join(lines) + "\n"
    print("\n" + text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    with args.json_out.open("w") as out:
        for r in reports:
            out.write(json.dumps(r) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
