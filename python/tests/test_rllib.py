"""Ray RLlib PPO on env runners with the service's rewards (t2reward.rllib), against the
real server: each env runner opens its own connection, its episodes are opened and
closed on the service, and the returns RLlib reports are the service's."""

from __future__ import annotations

import math
import os
import secrets

import pytest
import ray
import ray.tune.trainable.trainable as ray_trainable

from t2reward import rllib

from .conftest import metrics, requires_server

pytestmark = requires_server

RUNNERS = 2
ENVS_PER_RUNNER = 2
STEP_LIMIT = 4
"""Short episodes, so that each small iteration finishes several."""
TRAIN_BATCH = 32
ITERATIONS = 2


def moved(before: dict[str, float], after: dict[str, float], prefix: str) -> float:
    """How much the samples whose name (with labels) starts with ``prefix`` grew."""
    return sum(v for k, v in after.items() if k.startswith(prefix)) - sum(
        v for k, v in before.items() if k.startswith(prefix)
    )


@pytest.fixture
def local_ray(tmp_path_factory, monkeypatch):
    """Ray on this machine with 2 CPUs, everything it writes under pytest's temporary
    directory; shut down after the test."""
    # Short: Ray puts unix sockets under it, whose paths are limited to 107 bytes.
    temp_dir = tmp_path_factory.mktemp("ray")
    # A local Ray makes a token for its own cluster and saves it in ~/.ray/auth_token
    # unless one is given; the algorithm makes an empty log directory in ~/ray_results.
    monkeypatch.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))
    monkeypatch.setattr(ray_trainable, "DEFAULT_STORAGE_PATH", str(temp_dir / "results"))
    # Ray's workers get the environment of runtime_env, not the driver's: torch's compile
    # cache directory (tools/pytest_plugin.py sets it; else one here) goes to them too.
    inductor = {"TORCHINDUCTOR_CACHE_DIR": os.environ.get("TORCHINDUCTOR_CACHE_DIR", str(temp_dir / "inductor"))}
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", inductor["TORCHINDUCTOR_CACHE_DIR"])
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        runtime_env={"env_vars": {**rllib.WORKER_ENV_VARS, **inductor}},
        _temp_dir=str(temp_dir),
        log_to_driver=False,
    )
    try:
        yield
    finally:
        ray.shutdown()


def test_ppo_on_env_runners_trains_on_the_service_rewards(server, local_ray):
    config = rllib.ppo_config(
        server.grpc_addr,
        "PlaceSameColor-v0",
        env_runners=RUNNERS,
        envs_per_runner=ENVS_PER_RUNNER,
        train_batch_size=TRAIN_BATCH,
        minibatch_size=16,
        epochs=1,
        seed=0,
        render_size=(160, 120),
        scene_options={"motion_frames": 1, "settle_frames": 1, "max_episode_steps": STEP_LIMIT},
    )
    before = metrics(server)
    lines: list[str] = []
    results = rllib.train(config, ITERATIONS, lambda i, result: lines.append(rllib.summary_line(i, result)))
    after = metrics(server)

    assert len(results) == len(lines) == ITERATIONS and lines[0].startswith("iteration 1: ")
    last = results[-1]["env_runners"]
    steps = last["num_env_steps_sampled_lifetime"]
    episodes = last["num_episodes_lifetime"]
    # At most STEP_LIMIT - 1 steps of each scene are in an episode still running.
    unfinished = RUNNERS * ENVS_PER_RUNNER * (STEP_LIMIT - 1)
    assert steps >= ITERATIONS * TRAIN_BATCH and episodes >= (steps - unfinished) / STEP_LIMIT, last
    # Returns arrived, and they are the service's: RLlib's sum of the step rewards equals
    # the totals of the service's episode summaries, over the same episodes.
    returns = [r["env_runners"]["episode_return_mean"] for r in results]
    assert all(math.isfinite(r) for r in returns), returns
    service = [r["env_runners"][rllib.SERVICE_RETURN] for r in results]
    assert service == pytest.approx(returns, rel=1e-5, abs=1e-6)
    assert 0.0 <= last[rllib.GOAL_COMPLETION] <= 1.0

    # Every step RLlib counted was one decision frame the service answered with a reward;
    # nothing else stepped an episode.
    assert moved(before, after, "t2reward_decisions_total") == steps
    # Each runner stepped its scenes' episodes on its own connection: one StepBatch stream
    # per runner (not per scene), ended when the algorithm stopped, and none from the driver.
    assert moved(before, after, 't2reward_rpc_duration_seconds_count{method="StepBatch",') == RUNNERS
    # Episodes were opened for every finished one (and the ones running at the end), and
    # stopping the algorithm closed them all.
    opened = moved(before, after, "t2reward_episodes_opened_total")
    assert episodes <= opened <= episodes + RUNNERS * ENVS_PER_RUNNER
    assert moved(before, after, 't2reward_episodes_closed_total{reason="closed"}') == opened
    assert after["t2reward_episodes_active"] == before.get("t2reward_episodes_active", 0.0)
