"""``python -m t2reward.rllib``: Ray RLlib PPO on a tabletop scene with rewards from a
running t2reward service, printing the mean episode return of every training
iteration::

    python -m t2reward.rllib --address 127.0.0.1:50051 --env PlaceSameColor-v0 --env-runners 2 --iterations 10

Each of ``--env-runners`` env runners (Ray actors, one process each) steps
``--envs-per-runner`` scenes as one gymnasium vector env wrapped in
``t2reward.vector.T2RewardVectorEnv``: the runner opens its own connection to the
service and sends one StepBatch message per vector step for all its scenes. PPO runs
on RLlib's new API stack (RLModule, Learner, EnvRunner); its learner stays in the
driver. Torch is held to one thread per process: the machines this runs on share a
few cores between the server, the simulators and the learner.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium  # noqa: E402

from . import envs  # noqa: E402
from .gym import ADDRESS_VARIABLE  # noqa: E402
from .train import size_argument  # noqa: E402

ENV_NAME = "t2reward-vector"
"""The name under which ``register`` puts ``make_vector_env`` in Ray's env registry."""

WORKER_ENV_VARS = {"OMP_NUM_THREADS": "1"}
"""Environment of every Ray worker process (``ray.init(runtime_env=...)``): torch reads
it when it loads, before any code of this module runs there."""

SERVICE_RETURN = "service_episode_return_mean"
"""Result key (under ``env_runners``): the mean of the finished episodes' total reward
as the service summed it (EpisodeSummary.total_reward), over the same window as
RLlib's ``episode_return_mean``."""

GOAL_COMPLETION = "goal_completion_mean"
"""Result key (under ``env_runners``): the mean share of subgoals complete at the end of
the finished episodes, by the scene's ground truth."""


def make_vector_env(config: dict[str, Any]) -> gymnasium.vector.VectorEnv:
    """The env of one env runner: ``config["num_envs"]`` scenes ``config["env"]`` in a
    ``SyncVectorEnv``, their rewards from the service at ``config["address"]``
    (``T2RewardVectorEnv``; a list of addresses is the replicas of one service).
    Optional keys: ``render_size`` (width, height), ``motion_frames``,
    ``settle_frames`` and ``max_episode_steps`` of the scenes, and ``vlm_backend``
    (default ``"rules"``). Called by RLlib in the runner's process, so the connection
    is that process's own."""
    import torch

    from .vector import T2RewardVectorEnv

    # The runner's RLModule computes its actions in this process: one thread, even when
    # Ray was started without WORKER_ENV_VARS (RLlib sets no thread count).
    torch.set_num_threads(1)
    scene_options: dict[str, Any] = {"render_size": tuple(config.get("render_size", (320, 240)))}
    for key in ("motion_frames", "settle_frames", "max_episode_steps"):
        if config.get(key) is not None:
            scene_options[key] = config[key]
    env_id = config.get("env", "PlaceSameColor-v0")

    def make_scene() -> gymnasium.Env:
        return gymnasium.make(env_id, **scene_options)

    scenes = gymnasium.vector.SyncVectorEnv([make_scene] * int(config.get("num_envs", 1)))
    return T2RewardVectorEnv(
        scenes,
        config.get("address"),
        vlm_backend=config.get("vlm_backend", "rules"),
        labels={"trainer": "rllib", "pid": str(os.getpid())},
    )


def register() -> None:
    """Puts ``make_vector_env`` into Ray's env registry as ``ENV_NAME``; the registry
    travels to the env runners with the algorithm's config."""
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_vector_env)


def log_episode_end(*, episode: Any, env_runner: Any, metrics_logger: Any, **_: Any) -> None:
    """RLlib's ``on_episode_end`` callback: logs the service's own total of the
    episode's rewards (``SERVICE_RETURN``) and its goal completion
    (``GOAL_COMPLETION``), windowed as RLlib windows ``episode_return_mean``."""
    info = episode.get_infos(-1)
    runners = env_runner.config.num_env_runners or 1
    window = max(1, math.ceil(env_runner.config.metrics_num_episodes_for_smoothing / runners))
    summary = info.get("episode_summary")
    if summary is not None:
        metrics_logger.log_value(SERVICE_RETURN, float(summary.total_reward), window=window)
    if "goal_completion" in info:
        metrics_logger.log_value(GOAL_COMPLETION, float(info["goal_completion"]), window=window)


def ppo_config(
    address: str | Sequence[str],
    env_id: str = "PlaceSameColor-v0",
    *,
    env_runners: int = 2,
    envs_per_runner: int = 1,
    train_batch_size: int = 256,
    minibatch_size: int = 64,
    epochs: int = 4,
    seed: int | None = 0,
    render_size: tuple[int, int] = (320, 240),
    scene_options: dict[str, Any] | None = None,
    vlm_backend: str = "rules",
) -> Any:
    """A ``PPOConfig`` on RLlib's new API stack: ``env_runners`` remote env runners of
    ``envs_per_runner`` scenes each (``make_vector_env``, registered here), the learner
    in the driver's process, ``train_batch_size`` env steps per iteration.
    ``scene_options`` may set ``motion_frames``, ``settle_frames`` and
    ``max_episode_steps``."""
    from ray.rllib.algorithms.ppo import PPOConfig

    register()
    env_config = {
        "env": env_id,
        "address": address if isinstance(address, str) else list(address),
        "render_size": list(render_size),
        "vlm_backend": vlm_backend,
        **(scene_options or {}),
    }
    return (
        PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .environment(ENV_NAME, env_config=env_config)
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=envs_per_runner,
            # RLlib hands the sub-env count to the creator, which builds the whole
            # vector: one connection and one StepBatch stream per runner.
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length="auto",
        )
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=train_batch_size, minibatch_size=minibatch_size, num_epochs=epochs)
        .callbacks(on_episode_end=log_episode_end)
        .debugging(seed=seed)
    )


def train(config: Any, iterations: int, report: Callable[[int, dict[str, Any]], None] | None = None) -> list[dict]:
    """Builds the algorithm of ``config`` on the running Ray, trains ``iterations``
    iterations and returns their results; ``report(iteration, result)`` is called after
    each one (from 1). The algorithm is stopped (its env runners' episodes closed on the
    service) before returning."""
    import torch

    # The learner (num_learners=0) updates the policy in this process.
    torch.set_num_threads(1)
    algorithm = config.build_algo()
    results = []
    try:
        for iteration in range(1, iterations + 1):
            result = algorithm.train()
            results.append(result)
            if report is not None:
                report(iteration, result)
    finally:
        algorithm.stop()
    return results


def summary_line(iteration: int, result: dict[str, Any]) -> str:
    """One line about an iteration's result: episodes finished and env steps sampled in
    it, and the windowed means of episode return (RLlib's and the service's) and goal
    completion; ``nan`` before the first episode finished."""
    runners = result.get("env_runners", {})
    nan = float("nan")
    return (
        f"iteration {iteration}: {int(runners.get('num_episodes', 0))} episodes, "
        f"{int(runners.get('num_env_steps_sampled', 0))} steps, "
        f"mean return {runners.get('episode_return_mean', nan):.3f} "
        f"(service {runners.get(SERVICE_RETURN, nan):.3f}), "
        f"goal completion {runners.get(GOAL_COMPLETION, nan):.2f}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m t2reward.rllib", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--address",
        default=None,
        help=f"the service, host:port, or its replicas' comma-separated (default ${ADDRESS_VARIABLE})",
    )
    parser.add_argument("--env", default="PlaceSameColor-v0", choices=sorted(envs.SCENES))
    parser.add_argument("--iterations", type=int, default=10, help="training iterations")
    parser.add_argument("--env-runners", type=int, default=2, help="env runner processes")
    parser.add_argument("--envs-per-runner", type=int, default=1, help="scenes per env runner")
    parser.add_argument("--train-batch", type=int, default=256, help="env steps per iteration")
    parser.add_argument("--minibatch", type=int, default=64)
    parser.add_argument("--epochs", type=int, default=4, help="passes over each batch")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--render-size", type=size_argument, default=(320, 240), help="camera image, WIDTHxHEIGHT")
    parser.add_argument("--vlm", default="rules", help="the service's VLM backend for planning")
    parser.add_argument(
        "--num-cpus", type=int, default=2, help="CPUs Ray may schedule; each env runner takes one (default 2)"
    )
    args = parser.parse_args(argv)

    given = args.address or os.environ.get(ADDRESS_VARIABLE) or ""
    addresses = [a.strip() for a in given.split(",") if a.strip()]
    if not addresses:
        parser.error(f"no service address: pass --address or set {ADDRESS_VARIABLE}")
    # Several replicas: each runner's client keeps its episodes on the replica its own
    # key (hostname and pid) prefers, so the runners spread over them.
    address: str | list[str] = addresses[0] if len(addresses) == 1 else addresses
    if args.env_runners > args.num_cpus:
        parser.error(f"{args.env_runners} env runners need --num-cpus {args.env_runners} or more")

    import ray

    config = ppo_config(
        address,
        args.env,
        env_runners=args.env_runners,
        envs_per_runner=args.envs_per_runner,
        train_batch_size=args.train_batch,
        minibatch_size=args.minibatch,
        epochs=args.epochs,
        seed=args.seed,
        render_size=args.render_size,
        vlm_backend=args.vlm,
    )
    ray.init(num_cpus=args.num_cpus, include_dashboard=False, runtime_env={"env_vars": WORKER_ENV_VARS})
    try:
        train(config, args.iterations, lambda i, result: print(summary_line(i, result), flush=True))
    finally:
        ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
