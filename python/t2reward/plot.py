"""Draws an episode's h_hat per subgoal over frames, with the ground truth and the
rewards at decision frames, as a PNG.

    python -m t2reward.plot TRACE.json -o out.png
    python -m t2reward.plot --address 127.0.0.1:50051 --episode ID -o out.png

TRACE.json is the format of ``t2reward.trace`` (what ``T2RewardWrapper`` records
with ``record_trace=True``); ``--episode`` reads the trace the server keeps instead
(only for episodes opened with ``trace_length`` above 0).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from .trace import EpisodeTrace

COMPLETION_THRESHOLD = 0.5


def plot_trace(trace: EpisodeTrace, output: str | Path, threshold: float = COMPLETION_THRESHOLD) -> None:
    """Writes the figure of ``trace`` to ``output`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    if not trace.frames:
        raise ValueError("the trace has no frames")
    n = len(trace.subgoals)
    figure, axes = plt.subplots(
        n + 1, 1, sharex=True, figsize=(9, 1.6 * n + 2.2), gridspec_kw={"height_ratios": [2] * n + [1.5]}, squeeze=False
    )
    axes = axes[:, 0]
    index = [f.index for f in trace.frames]
    for i, (axis, text) in enumerate(zip(axes, trace.subgoals)):
        axis.plot(index, [f.h_hat[i] for f in trace.frames], color="tab:blue", lw=1.5, label="h_hat")
        column = trace.gt_column(i)
        truth = [(f.index, f.subgoals_gt[column]) for f in trace.frames if column is not None and f.subgoals_gt]
        if truth:
            axis.step(
                [t for t, _ in truth],
                [1.0 if g else 0.0 for _, g in truth],
                where="post",
                color="tab:green",
                lw=1.2,
                ls="--",
                label="ground truth",
            )
        axis.axhline(threshold, color="gray", lw=0.6, ls=":")
        axis.set_ylim(-0.05, 1.05)
        axis.set_ylabel("h_hat")
        axis.set_title("\n".join(textwrap.wrap(text, 90)), fontsize=9, loc="left")
        if i == 0:
            axis.legend(loc="upper left", fontsize=8)
    rewards = [(f.index, f.reward) for f in trace.frames if f.reward is not None]
    reward_axis = axes[-1]
    if rewards:
        marker, stems, base = reward_axis.stem([t for t, _ in rewards], [r for _, r in rewards])
        marker.set_color("tab:red")
        stems.set_color("tab:red")
        base.set_color("gray")
    reward_axis.axhline(0.0, color="gray", lw=0.6)
    reward_axis.set_ylabel("reward")
    reward_axis.set_xlabel("frame")
    reward_axis.xaxis.set_major_locator(MaxNLocator(integer=True))
    figure.suptitle("\n".join(textwrap.wrap(trace.task or "episode", 100)), fontsize=10)
    figure.tight_layout()
    figure.savefig(output, format="png", dpi=100)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m t2reward.plot", description=__doc__.splitlines()[0])
    parser.add_argument("trace", nargs="?", type=Path, help="trace JSON file")
    parser.add_argument("-o", "--output", type=Path, required=True, help="PNG to write")
    parser.add_argument("--address", help="server address, to read the trace of --episode")
    parser.add_argument("--episode", help="id of an open episode on --address")
    parser.add_argument("--token", help="bearer token for --address")
    parser.add_argument("--threshold", type=float, default=COMPLETION_THRESHOLD, help="completion threshold line")
    args = parser.parse_args(argv)
    if (args.trace is None) == (args.episode is None):
        parser.error("give either a trace file or --episode (with --address)")
    try:
        if args.trace is not None:
            trace = EpisodeTrace.load(args.trace)
        else:
            if not args.address:
                parser.error("--episode needs --address")
            from .client import Client

            with Client(args.address, token=args.token) as client:
                state = client.get_episode(args.episode, include_trace=True)
            if state.trace_off:
                raise ValueError(f"episode {args.episode} keeps no trace: open it with trace_length above 0")
            trace = EpisodeTrace.from_get_episode(state)
        plot_trace(trace, args.output, args.threshold)
    except (OSError, ValueError, KeyError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
