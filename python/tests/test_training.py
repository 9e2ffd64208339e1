"""The scenes train with stable-baselines3 PPO in SubprocVecEnv actors (env rewards;
training on service rewards is in test_server_wrapper)."""

import gymnasium
import pytest


@pytest.mark.parametrize("env_id", ["PlaceSameColor-v0", "CleanupDesk-v0"])
def test_ppo_runs_on_subprocess_actors(env_id):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecMonitor

    torch.set_num_threads(1)

    def make():
        # "t2reward:" imports the package in the actor's process, which registers the scenes.
        return gymnasium.make(f"t2reward:{env_id}", render_size=(64, 48), motion_frames=1, settle_frames=0)

    probe = make()
    subgoals = len(probe.unwrapped.subgoals)
    limit = probe.spec.max_episode_steps
    probe.close()
    vec_env = VecMonitor(SubprocVecEnv([make, make], start_method="forkserver"))
    try:
        model = PPO("MlpPolicy", vec_env, n_steps=32, batch_size=32, n_epochs=2, seed=0, device="cpu")
        model.set_logger(Logger(folder=None, output_formats=[]))  # no log directory in /tmp
        model.learn(total_timesteps=128)
        assert model.num_timesteps >= 128
        # Episodes ended (by success or the step limit) and were scored with the
        # env's reward, which cannot exceed the number of subgoals.
        episodes = list(model.ep_info_buffer)
        assert episodes and all(1 <= e["l"] <= limit and abs(e["r"]) <= subgoals for e in episodes)
    finally:
        vec_env.close()
