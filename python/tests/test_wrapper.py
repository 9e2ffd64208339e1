"""T2RewardWrapper's protocol with the service, against an in-process RewardService
(the rewards it returns are placeholders: the detections count of the decision frame)."""

import io

import gymnasium
import numpy as np
import pytest
from PIL import Image
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from t2reward.gym import T2RewardWrapper
from t2reward.trace import EpisodeTrace

from .recording_service import RecordingRewardService, start

SMALL = (160, 120)


@pytest.fixture
def service():
    return RecordingRewardService()


@pytest.fixture
def address(service):
    server, address = start(service)
    yield address
    server.stop(grace=None)


def wrapped(address, env_id="StackTower-v0", **options):
    env = gymnasium.make(
        env_id, render_size=SMALL, motion_frames=options.pop("motion_frames", 3), settle_frames=options.pop("settle", 1)
    )
    return T2RewardWrapper(env, address, **options)


def boxes(frame):
    return [(d.label, d.box.x1, d.box.y1, d.box.x2, d.box.y2) for d in frame.detections]


def test_reset_opens_an_episode_from_the_rendered_frame_and_the_task(address, service):
    env = wrapped(address, labels={"actor": "0"}, particles=64)
    assert service.calls == []  # connects lazily
    _, info = env.reset(seed=0)
    request = service.open_requests[0]
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(request.image))), env.render())
    assert request.task == "Stack the blocks in the order red, yellow, gray, green"
    sent = [(d.label, d.box.x1, d.box.y1, d.box.x2, d.box.y2) for d in request.initial_detections]
    assert sent == [tuple(d) for d in info["detections"][0]]
    assert request.filter.particles == 64 and dict(request.labels) == {"actor": "0"}
    assert info["episode_id"] == env.episode.id
    env.close()


def test_each_step_streams_its_frames_and_takes_the_service_reward(address, service):
    env = wrapped(address)
    env.reset(seed=0)
    episode_id = env.episode.id
    _, reward, _, _, info = env.step(env.unwrapped.expert_action())
    frames = service.frames[episode_id]
    assert [f.index for f in frames] == [1, 2, 3, 4]
    assert [f.decision for f in frames] == [False, False, False, True]
    assert [boxes(f) for f in frames] == [[tuple(d) for d in frame] for frame in info["detections"]]
    assert info["env_reward"] == 1.0
    assert reward == float(len(info["detections"][-1]))  # the service's, not the env's
    assert info["frame_index"] == 4
    env.step(env.unwrapped.expert_action())
    assert [f.index for f in service.frames[episode_id]][-1] == 8
    env.close()
    assert service.closed == [episode_id]


def test_the_episode_closes_when_the_env_episode_ends(address, service):
    env = wrapped(address, record_trace=True)
    env.reset(seed=1)
    first = env.episode.id
    # The server keeps no trace unless asked: one row per frame of a whole episode
    # (10 steps of 4 frames, and the opening frame).
    assert service.open_requests[0].filter.trace_length == 10 * 4 + 1
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(env.unwrapped.expert_action())
        steps += 1
        if terminated or truncated:
            break
    assert terminated and service.closed == [first] and env.episode is None
    assert info["episode_summary"].frames == 4 * steps
    trace = EpisodeTrace.from_json(env.trace.to_json())
    assert [f.index for f in trace.frames] == [0] + [4 * (k + 1) for k in range(steps)]
    assert trace.frames[-1].subgoals_gt == [True, True, True]
    assert all(f.reward is not None for f in trace.frames[1:])
    env.reset(seed=2)
    assert env.episode.id != first
    env.close()
    assert service.closed[-1] != first


def test_a_step_before_reset_is_refused(address):
    env = wrapped(address)
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(0)
    env.close()


def test_no_address_is_an_error(monkeypatch):
    monkeypatch.delenv("T2REWARD_ADDRESS", raising=False)
    with pytest.raises(ValueError, match="T2REWARD_ADDRESS"):
        T2RewardWrapper(gymnasium.make("StackTower-v0", render_size=SMALL))


def run_vec_env(vec_env, steps) -> int:
    """Random actions for ``steps`` steps; returns how many episodes ended (a random
    action can complete a task, and the vector env then resets that actor). Scenes and
    actions are seeded, so a run is the same every time."""
    vec_env.seed(7)
    vec_env.action_space.seed(7)
    vec_env.reset()
    ended = 0
    for _ in range(steps):
        actions = np.array([vec_env.action_space.sample() for _ in range(vec_env.num_envs)])
        _, rewards, dones, infos = vec_env.step(actions)
        assert all("env_reward" in info and "h_hat" in info for info in infos)
        ended += int(dones.sum())
    vec_env.close()
    return ended


def assert_one_episode_per_actor_run(service, actors, steps, ended):
    # Every actor opened an episode, plus one per episode that ended; close() closed
    # them all; each step sent 2 frames (1 of motion, 1 at rest) to its actor's episode.
    assert len(service.open_requests) == actors + ended
    assert service.frames == {}
    assert len(service.closed_frames) == actors + ended
    assert sum(service.closed_frames.values()) == 2 * steps * actors


def test_works_inside_dummy_vec_env(address, service):
    ended = run_vec_env(DummyVecEnv([lambda: wrapped(address, motion_frames=1)] * 2), steps=3)
    assert_one_episode_per_actor_run(service, actors=2, steps=3, ended=ended)


def test_works_inside_subproc_vec_env(address, service):
    factories = [lambda: wrapped(address, motion_frames=1) for _ in range(2)]
    ended = run_vec_env(SubprocVecEnv(factories, start_method="forkserver"), steps=3)
    # Each actor opened its own episode from its own process and closed it.
    assert_one_episode_per_actor_run(service, actors=2, steps=3, ended=ended)
