"""``python -m bench.training --quick``: one scene, one seed, a few thousand steps,
PPO on the service's rewards against the random policy. The agent trained on the
service's rewards must end above the random policy's goal completion; what each run
prints follows the command's contract. No timing is asserted."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import bench_repo

KEYS = {"scene", "reward", "seed", "steps", "final_goal_completion", "steps_per_second"}


def test_quick_training_beats_the_random_policy_and_keeps_its_runs(tmp_path):
    binary = bench_repo.built_binary("t2reward", "T2REWARD_BIN")
    command = [sys.executable, "-m", "bench.training", "--quick", "--out", str(tmp_path), "--binary", str(binary)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    run = subprocess.run(
        [*command, "--no-progress"], cwd=bench_repo.REPO, env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr[-4000:]
    lines = [json.loads(line) for line in run.stdout.splitlines()]
    assert all(set(line) == KEYS for line in lines), lines
    by_reward = {line["reward"]: line for line in lines}
    assert sorted(by_reward) == ["random", "service"]
    assert {line["scene"] for line in lines} == {"StackTower-v0"} and {line["seed"] for line in lines} == {0}
    service, floor = by_reward["service"], by_reward["random"]
    assert service["steps"] == floor["steps"] >= 2_000
    assert service["final_goal_completion"] > floor["final_goal_completion"], lines

    # Both runs are kept with their curves, and a second call runs nothing again.
    results = json.loads((tmp_path / "results.json").read_text())
    assert {r["reward"] for r in results["runs"]} == {"service", "random"}
    assert all(r["curve"] for r in results["runs"])
    assert (tmp_path / "training-StackTower-v0.png").stat().st_size > 0
    again = subprocess.run(
        [*command, "--no-progress"], cwd=bench_repo.REPO, env=env, capture_output=True, text=True, timeout=120
    )
    assert again.returncode == 0, again.stderr[-4000:]
    assert [json.loads(line) for line in again.stdout.splitlines()] == lines
