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
from t2reward.client import open_request
from t2reward.v1 import reward_pb2 as pb
from t2reward.vector import EpisodeVector

REWARDS = ("env", "service", "paper", "vlm_score", "random")
SERVICE_REWARDS = ("service", "paper")
VQA_ERROR = LEVELS["paper-like"].vqa_error
"""Probability that one yes/no answer is wrong: the h0 of service runs, every answer
of VLM-score (the paper's 20 %)."""
FILTER_OPTIONS = {"service": {}, "paper": {"motion": "paper"}}
"""FilterSettings per service source; ``paper`` selects Algorithm 1's motion."""


class NoisedPlanVector(EpisodeVector):
    """Service rewards for a vector of actors on the rules planner's plan, with h0
    answered by a noisy VQA, one OpenEpisodes call and one StepBatch message per
    vector step for all actors.

    Per opening: the rules planner plans every opening actor's episode from its first
    frame's boxes (episodes opened together and closed at once), then each is opened
    on that plan with each initial answer flipped with probability ``vqa_error``, from
    actor ``rank``'s own generator. No image is sent: the plan is given whole, so the
    service needs only the image size."""

    def __init__(self, num_envs: int, address: str, *, seed: int, image_size: tuple[int, int],
                 vqa_error: float = VQA_ERROR, **options: Any):  # fmt: skip
        actor_seeds = [actor_seed(seed, rank) for rank in range(num_envs)]
        super().__init__(
            num_envs,
            address,
            vlm_backend="rules",
            # Actor r's n-th episode, as a single-env run of actor r would number it.
            seed=lambda rank, n: actor_seeds[rank] * 1_000_003 + n + 1,
            **options,
        )
        self._rngs = [np.random.default_rng(s) for s in actor_seeds]
        self._image_size = image_size
        self._vqa_error = vqa_error
        self.h0_flips = 0
        """Initial answers the noisy VQA got wrong, over all episodes."""

    def requests(self, indices, images, tasks, first_frames) -> list[pb.OpenEpisodeRequest]:
        probes = self.client.open_episodes(
            [
                open_request(None, task, frame, vlm_backend="rules", image_size=self._image_size)
                for task, frame in zip(tasks, first_frames)
            ],
            timeout=self._open_timeout,
        )
        requests = []
        for i, task, frame, probe in zip(indices, tasks, first_frames, probes):
            probe.close()
            rules_h0 = np.array([s.initially_satisfied for s in probe.plan.subgoals], dtype=bool)
            noised = wrong_answers(rules_h0, self._vqa_error, self._rngs[i])
            self.h0_flips += int(np.count_nonzero(noised != rules_h0))
            requests.append(
                open_request(
                    None,
                    task,
                    frame,
                    plan=plan_overrides(probe.plan, noised.tolist()),
                    vlm_backend="rules",
                    image_size=self._image_size,
                    labels=self.episode_labels(i),
                    seed=self.filter_seed(i),
                    **self._filter_options,
                )
            )
        return requests


def actor_seed(seed: int, rank: int) -> int:
    """The seed of actor ``rank``'s env, action space and noise in run ``seed``."""
    return seed * 100 + rank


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


def make_env(scene: str, reward: str, rank: int, seed: int) -> Callable[[], gymnasium.Env]:
    """The factory of actor ``rank``'s env for ``reward`` (pickled into SubprocVecEnv);
    service rewards wrap the vector of these (``service_vector``)."""
    if reward not in REWARDS:
        raise ValueError(f"unknown reward source {reward!r}; known: {REWARDS}")
    own_seed = actor_seed(seed, rank)

    def make() -> gymnasium.Env:
        import t2reward.envs  # noqa: F401  (registers the scenes in this process)

        env = gymnasium.make(scene, boxes="projected", render_mode=None)
        env.reset(seed=own_seed)
        env.action_space.seed(own_seed)
        if reward == "vlm_score":
            return VlmScoreReward(env, seed=own_seed)
        return env

    return make


def service_vector(venv, scene: str, reward: str, seed: int, address: str | None):
    """``venv`` with ``reward``'s service rewards: the actors' frames of each vector step
    in one StepBatch message."""
    from t2reward.vector import T2RewardVecEnv

    if address is None:
        raise ValueError(f"the {reward} reward needs a service address")
    camera = venv.get_attr("camera", indices=[0])[0]
    service = NoisedPlanVector(
        venv.num_envs,
        address,
        seed=seed,
        image_size=(camera.width, camera.height),
        labels={"bench": "training", "reward": reward, "scene": scene},
        **FILTER_OPTIONS[reward],
    )
    return T2RewardVecEnv(venv, service=service)
