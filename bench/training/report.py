"""The results of the kept runs: a JSON file, a Markdown table and a curve per scene."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from .run import RunResult
from .sources import REWARDS

NAMES = {
    "env": "scene's reward",
    "service": "service (default filter)",
    "paper": "service (paper filter)",
    "vlm_score": "VLM-score",
    "random": "random policy",
}


def cells(results: list[RunResult]) -> dict[tuple[str, str, int], list[RunResult]]:
    """Runs by (scene, reward, steps), in the scenes' and reward sources' order."""
    grouped: dict[tuple[str, str, int], list[RunResult]] = defaultdict(list)
    for r in sorted(results, key=lambda r: (r.scene, REWARDS.index(r.reward), r.steps, r.seed)):
        grouped[(r.scene, r.reward, r.steps)].append(r)
    return dict(grouped)


def summary_rows(results: list[RunResult]) -> list[dict]:
    rows = []
    for (scene, reward, steps), runs in cells(results).items():
        final = np.array([r.final_goal_completion for r in runs])
        speed = np.array([r.steps_per_second for r in runs])
        rows.append(
            {
                "scene": scene,
                "reward": reward,
                "steps": steps,
                "seeds": [r.seed for r in runs],
                "final_goal_completion_mean": float(final.mean()),
                "final_goal_completion_std": float(final.std()),
                "steps_per_second_mean": float(speed.mean()),
            }
        )
    return rows


def markdown(rows: list[dict]) -> str:
    lines = [
        "| scene | reward | steps | seeds | final goal completion | of env's | steps/s | of env's |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    env = {(r["scene"], r["steps"]): r for r in rows if r["reward"] == "env"}
    for r in rows:
        base = env.get((r["scene"], r["steps"]))
        share = speed = ""
        if base is not None and r["reward"] != "env":
            if base["final_goal_completion_mean"] > 0:
                share = f"{r['final_goal_completion_mean'] / base['final_goal_completion_mean']:.0%}"
            speed = f"{r['steps_per_second_mean'] / base['steps_per_second_mean']:.0%}"
        lines.append(
            f"| {r['scene']} | {NAMES[r['reward']]} | {r['steps']} | {len(r['seeds'])} | "
            f"{r['final_goal_completion_mean']:.3f} ± {r['final_goal_completion_std']:.3f} | {share} | "
            f"{r['steps_per_second_mean']:.0f} | {speed} |"
        )
    return "\n".join(lines) + "\n"


def plot_scene(scene: str, grouped: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for (s, reward, _), runs in grouped.items():
        if s != scene:
            continue
        # Bins whose episodes every seed has.
        by_step = [dict((t, g) for t, g, _ in r.curve) for r in runs]
        common = sorted(set.intersection(*(set(b) for b in by_step)))
        if not common:
            continue
        values = np.array([[b[t] for t in common] for b in by_step])
        mean, std = values.mean(axis=0), values.std(axis=0)
        line = ax.plot(common, mean, label=f"{NAMES[reward]} ({len(runs)} seeds)")[0]
        ax.fill_between(common, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    ax.set_title(f"{scene}: PPO, goal completion per episode")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("goal completion (mean ± std over seeds)")
    ax.set_ylim(0.0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_report(results: list[RunResult], out: Path, img_dir: Path) -> None:
    rows = summary_rows(results)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(
        json.dumps({"summary": rows, "runs": [r.as_dict() for r in results]}, indent=1) + "\n"
    )
    (out / "results.md").write_text(markdown(rows))
    grouped = cells(results)
    for scene in sorted({r.scene for r in results}):
        plot_scene(scene, grouped, img_dir / f"training-{scene}.png")
