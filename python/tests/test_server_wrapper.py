"""Service rewards through T2RewardWrapper against the real server: the expert earns
about one reward per subgoal it completes, a random policy about nothing, and PPO
trains on 4 SubprocVecEnv actors."""

import gymnasium
import numpy as np
import pytest

from t2reward.envs import SCENES
from t2reward.gym import T2RewardWrapper

from .conftest import requires_server

pytestmark = requires_server

SMALL = (320, 240)


def wrapped(address, env_id, **options):
    env = gymnasium.make(env_id, render_size=SMALL)
    subgoals = len(env.unwrapped.subgoals)
    # Weights of 1 make the signed rewards of an episode add up to the number of
    # subgoals completed minus those undone, like the env's own reward.
    return T2RewardWrapper(
        env, address, vlm_backend="rules", reward_mode="signed", subgoal_weights=[1.0] * subgoals, **options
    )


def play(env, policy, seed):
    _, info = env.reset(seed=seed)
    rewards, env_rewards, infos = [], [], [info]
    while True:
        _, reward, terminated, truncated, info = env.step(policy())
        rewards.append(reward)
        env_rewards.append(info["env_reward"])
        infos.append(info)
        if terminated or truncated:
            return np.array(rewards), np.array(env_rewards), infos


@pytest.mark.parametrize("env_id", list(SCENES))
def test_the_expert_earns_about_one_reward_per_completed_subgoal(server_address, env_id):
    env = wrapped(server_address, env_id, seed=1)
    try:
        rewards, env_rewards, infos = play(env, env.unwrapped.expert_action, seed=0)
        assert all(infos[-1]["subgoals_gt"])
        # h_hat settles within about 0.1 of the truth (motion noise keeps it off 0
        # and 1), so each subgoal may leave up to 0.15 of its reward unearned.
        subgoals = len(env.unwrapped.subgoals)
        assert rewards.sum() == pytest.approx(env_rewards.sum(), abs=0.15 * subgoals)
        assert env.last_summary is not None and env.last_summary.done
        assert all(h > 0.5 for h in infos[-1]["h_hat"]), infos[-1]["h_hat"]
    finally:
        env.close()


@pytest.mark.parametrize("env_id", list(SCENES))
def test_a_random_policy_earns_about_nothing_when_it_achieves_nothing(server_address, env_id):
    env = wrapped(server_address, env_id, seed=2)
    env.action_space.seed(3)
    try:
        rewards, env_rewards, _ = play(env, env.action_space.sample, seed=4)
        # Steps after which and before which no subgoal changed carry almost no reward.
        quiet = [i for i in range(1, len(rewards)) if env_rewards[i] == 0 and env_rewards[i - 1] == 0]
        assert np.abs(rewards[quiet]).max(initial=0.0) < 0.3, (rewards, env_rewards)
        assert rewards.sum() == pytest.approx(env_rewards.sum(), abs=1.0)
    finally:
        env.close()


def test_ppo_trains_on_four_subprocess_actors(server_address):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import SubprocVecEnv

    torch.set_num_threads(1)

    class SeesServiceRewards(BaseCallback):
        def __init__(self):
            super().__init__()
            self.steps_with_h_hat = 0

        def _on_step(self) -> bool:
            self.steps_with_h_hat += sum("h_hat" in info and "env_reward" in info for info in self.locals["infos"])
            return True

    def factory(rank):
        def make():
            env = gymnasium.make("t2reward:PlaceSameColor-v0", render_size=(160, 120), motion_frames=2)
            return T2RewardWrapper(env, server_address, vlm_backend="rules", labels={"actor": str(rank)}, seed=rank)

        return make

    vec_env = SubprocVecEnv([factory(rank) for rank in range(4)], start_method="forkserver")
    try:
        model = PPO("MlpPolicy", vec_env, n_steps=32, batch_size=64, n_epochs=2, seed=0, device="cpu")
        model.set_logger(Logger(folder=None, output_formats=[]))  # no log directory in /tmp
        callback = SeesServiceRewards()
        model.learn(total_timesteps=256, callback=callback)
        assert model.num_timesteps >= 256
        assert callback.steps_with_h_hat == model.num_timesteps
    finally:
        vec_env.close()
