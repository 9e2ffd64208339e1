"""The reward sources a run trains on, each a picklable env factory per actor.

- ``env``: the scene's own reward (subgoals newly complete minus subgoals undone);
- ``service``: the t2reward service with its default filter, on the plan the
  ``rules`` planner makes from the first frame, h0 noised as in bench/accuracy
  (each answer wrong with the VQA error of the ``paper-like`` level);
- ``paper``: the same with the filter's ``paper`` motion (Algorithm 1 as written);
- ``vlm_score``: an oracle answers every subgoal at every decision, each answer
  wrong with the same error; the reward is the change in the count answered yes;
- ``random``: no learning; the floor.

Every scene computes its boxes by projection (``boxes="projected"``) and renders
no image: the rules planner needs none, and the env and service runs then differ
only in where the reward comes from.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

from bench.accuracy.methods import plan_overrides
from bench.accuracy.noise import LEVELS, wrong_answers
from t2reward.client import Episode
from t2reward.gym import T2RewardWrapper

REWARDS = ("env", "service", "paper", "vlm_score", "random")
SERVICE_REWARDS = ("service", "paper")
VQA_ERROR = LEVELS["paper-like"].vqa_error
"""Probability that one yes/no answer is wrong: the h0 of service runs, every answer
of VLM-score (the paper's 20 %)."""
FILTER_OPTIONS = {"service": {}, "paper": {"motion": "paper"}}
"""FilterSettings per service source; ``paper`` selects Algorithm 1's motion."""


class NoisedPlanService(T2RewardWrapper):
    """Service rewards on the rules planner's plan with h0 answered by a noisy VQA.

    Per episode: the rules planner plans from the first frame's boxes (an episode
    opened and closed at once), then the episode is opened on that plan with each
    initial answer flipped with probability ``vqa_error``. No image is sent: the
    plan is given whole, so the service needs only the image size."""

    def __init__(self, env: gymnasium.Env, address: str, *, seed: int, vqa_error: float = VQA_ERROR, **options: Any):
        super().__init__(env, address, vlm_backend="rules", **options)
        self._rng = np.random.default_rng(seed)
        self._episode_seed = seed * 1_000_003
        self.h0_flips = 0
        """Initial answers the noisy VQA got wrong, over all episodes."""
        self._vqa_error = vqa_error

    def _open_episode(self, task: str, initial: list) -> Episode:
        camera = self.env.unwrapped.camera
        size = (camera.width, camera.height)
        probe = self.client.open_episode(
            None, task, initial, vlm_backend="rules", image_size=size, labels=self._labels, timeout=self._open_timeout
        )
        probe.close()
        plan = probe.plan
        rules_h0 = np.array([s.initially_satisfied for s in plan.subgoals], dtype=bool)
        noised = wrong_answers(rules_h0, self._vqa_error, self._rng)
        self.h0_flips += int(np.count_nonzero(noised != rules_h0))
        self._episode_seed += 1
        options = dict(self._filter_options, seed=self._episode_seed)
        return self.client.open_episode(
            None,
            task,
            initial,
            plan=plan_overrides(plan, noised.tolist()),
            vlm_backend="rules",
            image_size=size,
            labels=self._labels,
            timeout=self._open_timeout,
            **options,
        )


class VlmScoreReward(gymnasium.Wrapper):
    """The paper's VLM-score baseline: at every decision (every step) each subgoal is
    answered by an oracle that is wrong with probability ``error``; the reward is
    the number answered yes now minus at the decision before. The env's own reward
    stays in ``info["env_reward"]``."""

    def __init__(self, env: gymnasium.Env, *, seed: int, error: float = VQA_ERROR):
        super().__init__(env)
        self._rng = np.random.default_rng(seed)
        self._error = error
        self._answered = 0

    def _answer(self, truth: list[bool]) -> int:
        return int(np.count_nonzero(wrong_answers(np.array(truth, dtype=bool), self._error, self._rng)))

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._answered = self._answer(info["subgoals_gt"])
        return obs, info

    def step(self, action):
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        answered = self._answer(info["subgoals_gt"])
        reward, self._answered = float(answered - self._answered), answered
        return obs, reward, terminated, truncated, dict(info, env_reward=env_reward)


def make_env(scene: str, reward: str, rank: int, seed: int, address: str | None) -> Callable[[], gymnasium.Env]:
    """The factory of actor ``rank``'s env for ``reward`` (pickled into SubprocVecEnv)."""
    if reward not in REWARDS:
        raise ValueError(f"unknown reward source {reward!r}; known: {REWARDS}")
    if reward in SERVICE_REWARDS and address is None:
        raise ValueError(f"the {reward} reward needs a service address")
    actor_seed = seed * 100 + rank

    def make() -> gymnasium.Env:
        import t2reward.envs  # noqa: F401  (registers the scenes in this process)

        env = gymnasium.make(scene, boxes="projected", render_mode=None)
        env.reset(seed=actor_seed)
        env.action_space.seed(actor_seed)
        if reward in SERVICE_REWARDS:
            labels = {"bench": "training", "reward": reward, "actor": str(rank)}
            return NoisedPlanService(env, address, seed=actor_seed, labels=labels, **FILTER_OPTIONS[reward])
        if reward == "vlm_score":
            return VlmScoreReward(env, seed=actor_seed)
        return env

    return make
