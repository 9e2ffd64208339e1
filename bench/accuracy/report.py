"""Markdown tables and the chart of the accuracy results."""

from __future__ import annotations

from pathlib import Path

from .methods import METHOD_NAMES, METHODS
from .scoring import ERROR_DESCRIPTIONS, ERROR_KINDS

SCENE_NAMES = {
    "PlaceSameColor-v0": "Place-same-color",
    "StackTower-v0": "Stack-tower",
    "MakeLine-v0": "Make-line",
    "CleanupDesk-v0": "Cleanup-desk",
    "FrankaKitchen-v0": "Kitchen",
}
PAPER = {
    # Tables 1-2 of the paper, Qwen2-VL-72B: reward accuracy (%) and query times (as
    # printed: totals over the 50 trajectories of a task).
    "t2vlm": {
        "PlaceSameColor-v0": (94.60, 200),
        "StackTower-v0": (82.68, 200),
        "MakeLine-v0": (91.03, 100),
        "CleanupDesk-v0": (93.03, 150),
    },
    "vlm_score": {
        "PlaceSameColor-v0": (68.83, 872),
        "StackTower-v0": (68.12, 1620),
        "MakeLine-v0": (63.63, 860),
        "CleanupDesk-v0": (83.33, 1236),
    },
}


def _pct(x: float) -> str:
    return f"{100.0 * x:.1f}"


def accuracy_table(summary: dict, level: str, scenes: list[str]) -> str:
    """Methods as rows, per scene the VLM queries per episode and the reward accuracy
    with its 95 % interval; the paper's Qwen2-VL-72B rows below."""
    header = "| Method | " + " | ".join(f"{SCENE_NAMES[s]} queries/ep | acc. (%)" for s in scenes) + " |"
    rule = "|---|" + "---:|---:|" * len(scenes)
    rows = [header, rule]
    for method in METHODS:
        cells = []
        for scene in scenes:
            entry = summary["scenes"][scene][level]["methods"][method]
            acc = f"{_pct(entry['accuracy'])} ({_pct(entry['low'])}–{_pct(entry['high'])})"
            if method == "t2vlm":
                acc = f"**{acc}**"
            cells += [f"{entry['queries']:.0f}", acc]
        rows.append(f"| {METHOD_NAMES[method]} | " + " | ".join(cells) + " |")
    for method, name in (("t2vlm", "Paper: T²-VLM (Qwen2-VL-72B)"), ("vlm_score", "Paper: VLM-score (Qwen2-VL-72B)")):
        if not any(scene in PAPER[method] for scene in scenes):
            continue
        cells = []
        for scene in scenes:
            if scene not in PAPER[method]:
                cells += ["–", "–"]  # not a task of the paper (the kitchen)
                continue
            acc, queries = PAPER[method][scene]
            cells += [f"{queries}/50", f"{acc:.1f}"]
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def breakdown_table(summary: dict, level: str, scene: str, method: str = "t2vlm") -> str:
    """Per subgoal: accuracy of each method and why ``method``'s wrong frames are wrong
    (shares of all that subgoal's frames)."""
    entry = summary["scenes"][scene][level]
    frames = entry["frames"]
    header = (
        "| Subgoal | "
        + " | ".join(f"{m} acc." for m in METHODS)
        + " | "
        + " | ".join(f"{method} wrong: {k}" for k in ERROR_KINDS)
        + " |"
    )
    rows = [header, "|---|" + "---:|" * (len(METHODS) + len(ERROR_KINDS))]
    for i, text in enumerate(entry["subgoals"]):
        cells = [_pct(entry["per_subgoal"][m][i]) for m in METHODS]
        cells += [_pct(entry["breakdown"][method][k][i] / frames) for k in ERROR_KINDS]
        rows.append(f"| {text} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def error_legend() -> str:
    return "\n".join(f"- `{k}`: {ERROR_DESCRIPTIONS[k]}" for k in ERROR_KINDS)


def farming_table(summary: dict, levels: list[str], scenes: list[str]) -> str:
    rows = [
        "| Scene | noise | steps | truth: completions / undos | total reward `abs` | total reward `signed` |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for scene in scenes:
        for level in levels:
            farm = summary["scenes"][scene][level].get("farming")
            if not farm:
                continue
            rows.append(
                f"| {SCENE_NAMES[scene]} | {level} | {farm['abs']['decisions']} | "
                f"{farm['abs']['completions']} / {farm['abs']['undos']} | "
                f"{farm['abs']['total_reward']:.3f} | {farm['signed']['total_reward']:.3f} |"
            )
    return "\n".join(rows)


def chart(summary: dict, levels: list[str], scenes: list[str], path: Path) -> None:
    """Grouped bars: reward accuracy per scene and method, one panel per noise level,
    the paper's Qwen2-VL-72B values as markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {
        "t2vlm": "#2e8b57",
        "t2vlm_paper": "#98df8a",
        "pf_random": "#e6b800",
        "pf_truth": "#1f77b4",
        "vlm_score": "#d62728",
        "geometry": "#7f7f7f",
    }
    fig, axes = plt.subplots(1, len(levels), figsize=(5.2 * len(levels), 4.2), sharey=True, squeeze=False)
    width = 0.8 / len(METHODS)
    for ax, level in zip(axes[0], levels):
        for j, method in enumerate(METHODS):
            values = [100.0 * summary["scenes"][s][level]["methods"][method]["accuracy"] for s in scenes]
            xs = [i - 0.4 + width * (j + 0.5) for i in range(len(scenes))]
            ax.bar(xs, values, width, color=colours[method], label=METHOD_NAMES[method])
        for method, marker, colour, name in (
            ("t2vlm", "_", "black", "paper T²-VLM (Qwen2-VL-72B)"),
            ("vlm_score", "x", "#8b0000", "paper VLM-score (Qwen2-VL-72B)"),
        ):
            ax.scatter(
                range(len(scenes)),
                [PAPER[method][s][0] if s in PAPER[method] else float("nan") for s in scenes],
                marker=marker,
                s=300 if marker == "_" else 40,
                color=colour,
                linewidths=2,
                zorder=3,
                label=name,
            )
        ax.set_title(f"{level}\n{summary['levels'][level]['description']}", fontsize=9)
        ax.set_xticks(range(len(scenes)))
        ax.set_xticklabels([SCENE_NAMES[s] for s in scenes], fontsize=8)
        ax.set_ylim(40, 101)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("reward accuracy (%)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def diagnostics_table(summary: dict, levels: list[str], scenes: list[str]) -> str:
    """What limits accuracy: how often the rules planner's h0 is the truth, how often
    targets are seen, how often the relation agrees with the truth where they are, and
    how many frames the filter takes to follow a change."""
    rows = [
        "| Scene | noise | rules h0 = truth (%) | targets observed (%) | relation = truth where observed (%) "
        "| frames to follow a change (1 = on the frame of the change): T²-VLM / GT init / geometry (mean, median) "
        "| frames to correct a wrong h0: T²-VLM / random init (mean, median) |",
        "|---|---|---:|---:|---:|---|---|",
    ]

    def lag(entry: dict, method: str, key: str = "follow_frames") -> str:
        c = entry["methods"][method][key]
        return "–" if c["mean"] is None else f"{c['mean']:.1f}, {c['median']:.0f}"

    for scene in scenes:
        for level in levels:
            e = summary["scenes"][scene][level]
            rows.append(
                f"| {SCENE_NAMES[scene]} | {level} | {_pct(e['rules_h0_agreement'])} | {_pct(e['observed'])} | "
                f"{_pct(e['geometry_raw_agreement'])} | "
                f"{lag(e, 't2vlm')} / {lag(e, 'pf_truth')} / {lag(e, 'geometry')} | "
                f"{lag(e, 't2vlm', 'h0_correction_frames')} / {lag(e, 'pf_random', 'h0_correction_frames')} |"
            )
    return "\n".join(rows)


def policy_table(summary: dict, levels: list[str], scenes: list[str]) -> str:
    """Accuracy on the expert and on the random halves of the dataset: expert
    trajectories are short and change the truth often, random ones are long and
    mostly still."""
    header = "| Scene | noise | " + " | ".join(f"{m}: expert / random" for m in METHODS) + " |"
    rows = [header, "|---|---|" + "---:|" * len(METHODS)]
    for scene in scenes:
        for level in levels:
            methods = summary["scenes"][scene][level]["methods"]
            cells = [
                f"{_pct(methods[m]['by_policy'].get('expert', float('nan')))} / "
                f"{_pct(methods[m]['by_policy'].get('random', float('nan')))}"
                for m in METHODS
            ]
            rows.append(f"| {SCENE_NAMES[scene]} | {level} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


DECISION_METHODS = ("t2vlm", "t2vlm_paper", "vlm_score", "geometry")


def decision_table(summary: dict, levels: list[str], scenes: list[str]) -> str:
    """What the agent is paid on: per method, accuracy over all frames and at the
    decision frames, the share of rewards whose sign matches the truth's change, the
    frames to follow a change, and how far a random policy's summed rewards are from
    the truth's net progress."""
    header = (
        "| Scene | noise | method | frames acc. (%) | decision acc. (%) | reward sign right (%) "
        "| follow a change: median, mean, within 2 (%) | random policy: sum of rewards − truth (mean, mean abs) |"
    )
    rows = [header, "|---|---|---|---:|---:|---:|---|---|"]
    for scene in scenes:
        for level in levels:
            methods = summary["scenes"][scene][level]["methods"]
            for method in DECISION_METHODS:
                m = methods[method]
                follow = m["follow_frames"]
                follow_text = (
                    "–"
                    if follow["mean"] is None
                    else f"{follow['median']:.0f}, {follow['mean']:.2f}, {_pct(follow['within_2'])}"
                )
                bias = m["random_reward_sum_error"]
                name = f"**{METHOD_NAMES[method]}**" if method == "t2vlm" else METHOD_NAMES[method]
                rows.append(
                    f"| {SCENE_NAMES.get(scene, scene)} | {level} | {name} | {_pct(m['accuracy'])} | "
                    f"{_pct(m['decision_accuracy'])} | {_pct(m['sign_agreement'])} | {follow_text} | "
                    f"{bias['mean']:+.3f}, {bias['mean_abs']:.3f} |"
                )
    return "\n".join(rows)
