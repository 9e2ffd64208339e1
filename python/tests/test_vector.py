"""Vector envs on the service: OpenEpisodes and StepBatch from the client, and the
SB3 and gymnasium vector wrappers, against the real server (and, for the stream's
deadline, the in-process recording service)."""

from __future__ import annotations

import functools

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import t2reward
from t2reward.batch_stream import BatchStream
from t2reward.convert import to_frame
from t2reward.gym import T2RewardWrapper
from t2reward.v1 import reward_pb2 as pb
from t2reward.vector import T2RewardVecEnv, T2RewardVectorEnv

from .conftest import metrics, requires_server
from .recording_service import RecordingRewardService, start

SMALL = (160, 120)
FRAMES_PER_STEP = 4
"""2 frames of motion and 2 at rest."""
STEP_LIMIT = 3
"""Short episodes, so that a few steps cross auto-resets."""

make_scene = functools.partial(
    gymnasium.make,
    "t2reward:PlaceSameColor-v0",
    render_size=SMALL,
    motion_frames=2,
    settle_frames=2,
    max_episode_steps=STEP_LIMIT,
)
"""A picklable factory of a small, short scene ("t2reward:" registers the scenes in a
subprocess)."""

SERVICE = {"vlm_backend": "rules"}


def calls(samples: dict[str, float], method: str) -> float:
    prefix = f't2reward_rpc_duration_seconds_count{{method="{method}",'
    return sum(v for k, v in samples.items() if k.startswith(prefix))


def random_actions(space, num_envs: int, steps: int, seed: int = 3) -> list[np.ndarray]:
    space.seed(seed)
    return [np.array([space.sample() for _ in range(num_envs)]) for _ in range(steps)]


# --- the client: OpenEpisodes and BatchStream ----------------------------------------


@pytest.fixture
def client(server_address):
    with t2reward.Client(server_address, timeout=30.0) as client:
        yield client


@pytest.fixture
def scene():
    env = make_scene()
    _, info = env.reset(seed=0)
    yield env, info
    env.close()


def request_for(env, info, **options):
    first = info["detections"][0]
    return {"image": env.render(), "task": env.unwrapped.task, "detections": first, **SERVICE, **options}


@requires_server
def test_open_episodes_opens_each_entry_or_fails_it_alone(server, client, scene):
    env, info = scene
    good = request_for(env, info, seed=4)
    bad = dict(good, task="Juggle the bowls")  # outside the rules planner's language
    opened = client.open_episodes([good, bad, good], return_exceptions=True)
    assert isinstance(opened[0], t2reward.Episode) and isinstance(opened[2], t2reward.Episode)
    assert opened[0].id != opened[2].id and opened[0].response.filter.seed == 4
    assert isinstance(opened[1], t2reward.InvalidArgument)
    assert opened[1].kind == "invalid_plan" and opened[1].entry == 1
    for episode in (opened[0], opened[2]):
        assert client.get_episode(episode.id).plan.objects == episode.plan.objects
        episode.close()
    # By default the first failure is raised, and the episodes that did open are closed.
    before = metrics(server)
    with pytest.raises(t2reward.InvalidArgument) as caught:
        client.open_episodes([good, bad])
    assert caught.value.entry == 1 and caught.value.kind == "invalid_plan"
    after = metrics(server)
    assert after["t2reward_episodes_active"] == before["t2reward_episodes_active"]
    # One call for all entries, never one each.
    assert calls(after, "OpenEpisodes") - calls(before, "OpenEpisodes") == 1
    assert calls(after, "OpenEpisode") == calls(before, "OpenEpisode")


@requires_server
def test_a_batch_answers_every_entry_in_order_and_failures_stay_their_own(client, scene):
    env, info = scene
    first, second, closed = client.open_episodes([request_for(env, info)] * 3)
    closed.close()
    frame = info["detections"][0]
    with client.step_batch() as stream:
        bad_box = [("red cube", 50, 10, 40, 20)]  # x1 > x2
        entries = [
            (first.id, to_frame(1, frame)),
            ("0" * 32, to_frame(1, frame, decision=True)),
            (second.id, to_frame(1, bad_box, decision=True)),
            (closed.id, to_frame(1, frame, decision=True)),
            (first.id, to_frame(2, frame, decision=True)),  # the same episode, in order
            (second.id, to_frame(2, frame, decision=True)),
        ]
        results = stream.step(entries)
        assert [r.episode_id for r in results] == [e[0] for e in entries]
        assert results[0].ok and results[0].update is None  # not a decision
        assert results[4].update.frame_index == 2 and results[4].update.decision == 1
        assert isinstance(results[1].error, t2reward.EpisodeNotFound) and results[1].error.kind == "episode_not_found"
        assert isinstance(results[2].error, t2reward.InvalidArgument) and results[2].error.kind == "invalid_frame"
        assert isinstance(results[3].error, t2reward.EpisodeNotFound) and results[3].error.kind == "episode_closed"
        assert results[3].error.entry == 3
        with pytest.raises(t2reward.EpisodeNotFound):
            results[1].unwrap()
        # The bad frame left its episode as it was: the next one applies.
        assert results[5].ok and results[5].update.frame_index == 2
        # The stream goes on after failed entries.
        (again,) = stream.step([(first.id, to_frame(3, frame, decision=True))])
        assert again.update.decision == 2 and stream.failure is None
        assert stream.messages_sent == stream.replies_received == 2
    assert client.get_episode(first.id).counters.frames == 3
    assert client.get_episode(second.id).counters.frames == 1
    first.close()
    second.close()


@requires_server
def test_a_stream_level_failure_raises_and_ends_the_stream(client, scene):
    env, info = scene
    (episode,) = client.open_episodes([request_for(env, info)])
    stream = client.step_batch()
    too_many = [(episode.id, to_frame(i + 1, [])) for i in range(1025)]
    with pytest.raises(t2reward.InvalidArgument):
        stream.step(too_many)
    assert isinstance(stream.failure, t2reward.InvalidArgument) and stream.closed
    with pytest.raises(t2reward.InvalidArgument):
        stream.step([(episode.id, to_frame(1, [], decision=True))])
    stream.close()
    episode.close()


def test_a_late_reply_is_deadline_exceeded_and_cancels_the_stream():
    service = RecordingRewardService()
    server, address = start(service)
    try:
        with t2reward.Client(address) as client:
            stream = client.step_batch(reply_timeout=0.2)
            service.stream_gate.clear()
            with pytest.raises(t2reward.DeadlineExceeded):
                stream.step([("0" * 32, pb.Frame(index=1, decision=True))])
            service.stream_gate.set()
            assert stream.closed and isinstance(stream.failure, t2reward.DeadlineExceeded)
            with pytest.raises(t2reward.DeadlineExceeded):
                stream.step([("0" * 32, pb.Frame(index=2, decision=True))])
            stream.close()  # already raised: does not raise again
            # A new stream works.
            with client.step_batch() as fresh:
                (result,) = fresh.step([("0" * 32, pb.Frame(index=3, decision=True))])
                assert isinstance(result.error, t2reward.EpisodeNotFound) and result.error.kind == "episode_not_found"
    finally:
        server.stop(grace=None)


# --- the wrappers --------------------------------------------------------------------


def replay_single(address, k, actions, env_seed, filter_seed, next_step_autoreset):
    """Sub-env ``k`` of a vector run played alone through T2RewardWrapper: per vector
    step its reward and h_hat (a next-step autoreset step is a reset: reward 0, h0)."""
    env = T2RewardWrapper(make_scene(), address, seed=filter_seed, **SERVICE)
    try:
        env.reset(seed=env_seed + k)
        out, resetting = [], False
        for action in actions:
            if resetting:
                _, info = env.reset()
                out.append((0.0, info["h_hat"]))
                resetting = False
                continue
            _, reward, terminated, truncated, info = env.step(action[k])
            out.append((reward, info["h_hat"]))
            if terminated or truncated:
                if next_step_autoreset:
                    resetting = True
                else:
                    env.reset()
        return out
    finally:
        env.close()


def run_sb3(address, num_envs, actions, env_seed, filter_seeds):
    vec = T2RewardVecEnv(DummyVecEnv([make_scene] * num_envs), address, seed=filter_seeds, **SERVICE)
    try:
        vec.seed(env_seed)
        vec.reset()
        out, dones = [], 0
        for action in actions:
            _, rewards, done, infos = vec.step(action)
            out.append([(float(rewards[i]), infos[i]["h_hat"]) for i in range(num_envs)])
            dones += int(done.sum())
        return out, dones
    finally:
        vec.close()


def run_gymnasium(address, num_envs, actions, env_seed, filter_seeds, mode):
    vec = T2RewardVectorEnv(
        SyncVectorEnv([make_scene] * num_envs, autoreset_mode=mode), address, seed=filter_seeds, **SERVICE
    )
    try:
        vec.reset(seed=env_seed)
        out, dones = [], 0
        for action in actions:
            _, rewards, terminated, truncated, infos = vec.step(action)
            done = terminated | truncated
            row = []
            for i in range(num_envs):
                source = infos["final_info"] if mode == AutoresetMode.SAME_STEP and done[i] else infos
                row.append((float(rewards[i]), source["h_hat"][i]))
            out.append(row)
            dones += int(done.sum())
        return out, dones
    finally:
        vec.close()


@requires_server
@pytest.mark.parametrize("path", ["sb3", "gymnasium-next-step", "gymnasium-same-step"])
def test_rewards_equal_the_single_env_wrappers_for_the_same_seeds_and_actions(server_address, path):
    num_envs, env_seed, filter_seeds = 3, 10, [5, 6, 7]
    space = make_scene().action_space
    actions = random_actions(space, num_envs, steps=7)
    if path == "sb3":
        vector, dones = run_sb3(server_address, num_envs, actions, env_seed, filter_seeds)
        # SB3 holds rewards as float32.
        cast = np.float32
    else:
        mode = AutoresetMode.NEXT_STEP if path == "gymnasium-next-step" else AutoresetMode.SAME_STEP
        vector, dones = run_gymnasium(server_address, num_envs, actions, env_seed, filter_seeds, mode)
        cast = np.float64
    assert dones >= num_envs  # every sub-env went through an auto-reset
    next_step = path == "gymnasium-next-step"
    for k in range(num_envs):
        single = replay_single(server_address, k, actions, env_seed, filter_seeds[k], next_step)
        assert [cast(r) for r, _ in single] == [cast(row[k][0]) for row in vector], k
        assert [h for _, h in single] == [row[k][1] for row in vector], k
        assert any(r != 0.0 for r, _ in single)


@requires_server
def test_one_batch_message_per_vector_step_with_frames_by_label_index(server, monkeypatch):
    sent: list[list[pb.EpisodeFrame]] = []
    step = BatchStream.step

    def recording_step(self, entries, **kwargs):
        sent.append(list(entries))
        return step(self, sent[-1], **kwargs)

    monkeypatch.setattr(BatchStream, "step", recording_step)
    num_envs, steps = 2, 4
    before = metrics(server)
    vec = T2RewardVecEnv(DummyVecEnv([make_scene] * num_envs), server.grpc_addr, **SERVICE)
    vec.seed(0)
    vec.reset()
    objects = {e.id: list(e.plan.objects) for e in vec.episodes}
    resets, done_steps = 0, 0
    for action in random_actions(vec.action_space, num_envs, steps):
        _, _, dones, _ = vec.step(action)
        resets += int(dones.sum())
        done_steps += int(dones.any())
    stream = vec.service.stream
    assert stream.messages_sent == stream.replies_received == steps == vec.service.messages_sent
    vec.close()
    after = metrics(server)

    # One message per step, each with every sub-env's frames, the last of each flagged.
    assert len(sent) == steps
    for message in sent:
        assert len(message) == num_envs * FRAMES_PER_STEP
        by_episode: dict[str, list[pb.Frame]] = {}
        for entry in message:
            by_episode.setdefault(entry.episode_id, []).append(entry.frame)
        assert len(by_episode) == num_envs
        for frames in by_episode.values():
            assert [f.decision for f in frames] == [False] * (FRAMES_PER_STEP - 1) + [True]
            assert [f.index for f in frames] == list(range(frames[0].index, frames[0].index + FRAMES_PER_STEP))
    # Plan objects go by index, other labels by name.
    by_index = 0
    for entry in sent[0]:
        plan = objects[entry.episode_id]
        for detection in entry.frame.detections:
            if detection.HasField("label_index"):
                assert not detection.label and detection.label_index < len(plan)
                by_index += 1
            else:
                assert detection.label not in plan
    assert by_index >= num_envs * FRAMES_PER_STEP * 2

    methods = ("StepBatch", "OpenEpisodes", "OpenEpisode", "StreamFrames")
    delta = {m: calls(after, m) - calls(before, m) for m in methods}
    assert delta == {"StepBatch": 1, "OpenEpisodes": 1 + done_steps, "OpenEpisode": 0, "StreamFrames": 0}
    assert calls(after, "CloseEpisode") - calls(before, "CloseEpisode") == resets + num_envs
    batch_frames = 't2reward_frame_seconds_count{path="batch"}'
    assert after[batch_frames] - before.get(batch_frames, 0) == steps * num_envs * FRAMES_PER_STEP
    assert after["t2reward_episodes_active"] == before.get("t2reward_episodes_active", 0)


@requires_server
def test_an_auto_reset_closes_the_episode_and_opens_a_new_one(client, server_address):
    vec = T2RewardVecEnv(DummyVecEnv([make_scene] * 2), server_address, **SERVICE)
    try:
        vec.seed(1)
        vec.reset()
        first = [e.id for e in vec.episodes]
        assert [info["episode_id"] for info in vec.reset_infos] == first
        steps = [0, 0]
        ended = None
        for action in random_actions(vec.action_space, 2, STEP_LIMIT):
            _, _, dones, infos = vec.step(action)
            for i in range(2):
                steps[i] += 1
                assert infos[i]["episode_id"] == first[i] and infos[i]["frame_index"] == FRAMES_PER_STEP * steps[i]
                assert "env_reward" in infos[i] and len(infos[i]["h_hat"]) == len(vec.episodes[i].subgoals)
            if dones.any():
                ended = int(np.flatnonzero(dones)[0])
                break
        assert ended is not None
        summary = infos[ended]["episode_summary"]
        assert isinstance(summary, pb.EpisodeSummary)
        assert summary.frames == FRAMES_PER_STEP * steps[ended] and summary.decisions == steps[ended]
        with pytest.raises(t2reward.EpisodeNotFound):
            client.get_episode(first[ended])
        new = vec.episodes[ended].id
        assert new != first[ended] and vec.reset_infos[ended]["episode_id"] == new
        assert vec.reset_infos[ended]["subgoals"] == vec.episodes[ended].subgoals
        assert "detections" in vec.reset_infos[ended]
        _, _, _, infos = vec.step(random_actions(vec.action_space, 2, 1)[0])
        # Frame indices start again in the new episode.
        assert infos[ended]["episode_id"] == new and infos[ended]["frame_index"] == FRAMES_PER_STEP
        assert "episode_summary" not in infos[ended]
    finally:
        vec.close()


@requires_server
@pytest.mark.parametrize("on_error", ["info", "raise"])
def test_a_failed_entry_surfaces_as_its_exception_and_spares_the_other_sub_envs(client, server_address, on_error):
    vec = T2RewardVecEnv(DummyVecEnv([make_scene] * 2), server_address, on_error=on_error, **SERVICE)
    try:
        vec.reset()
        kept, lost = (e.id for e in vec.episodes)
        client.close_episode(lost)  # behind the wrapper's back
        action = random_actions(vec.action_space, 2, 1)[0]
        if on_error == "info":
            _, rewards, _, infos = vec.step(action)
            error = infos[1]["t2reward_error"]
            assert rewards[1] == 0.0 and "t2reward_error" not in infos[0]
            assert infos[0]["frame_index"] == FRAMES_PER_STEP and infos[0]["episode_id"] == kept
        else:
            with pytest.raises(t2reward.EpisodeNotFound) as caught:
                vec.step(action)
            error = caught.value
        assert isinstance(error, t2reward.EpisodeNotFound) and error.kind == "episode_closed"
        # The other sub-env's frames were applied, and the stream lives on.
        assert client.get_episode(kept).counters.frames == FRAMES_PER_STEP
        assert vec.service.stream.failure is None
        if on_error == "info":
            _, _, _, infos = vec.step(action)
            assert infos[0]["frame_index"] == 2 * FRAMES_PER_STEP
            assert client.get_episode(kept).counters.decisions == 2
    finally:
        vec.close()


@requires_server
def test_ppo_trains_through_the_sb3_wrapper_on_eight_subprocess_sub_envs(server_address):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    torch.set_num_threads(1)

    class Watch(BaseCallback):
        def __init__(self):
            super().__init__()
            self.steps = 0
            self.service_rewards: list[float] = []
            self.env_rewards: list[float] = []

        def _on_step(self) -> bool:
            self.steps += 1
            infos = self.locals["infos"]
            assert all("h_hat" in info and "env_reward" in info for info in infos)
            self.service_rewards.extend(float(r) for r in self.locals["rewards"])
            self.env_rewards.extend(info["env_reward"] for info in infos)
            return True

    num_envs = 8
    vec = T2RewardVecEnv(
        SubprocVecEnv([make_scene] * num_envs, start_method="forkserver"), server_address, seed=0, **SERVICE
    )
    try:
        model = PPO("MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=2, seed=0, device="cpu")
        model.set_logger(Logger(folder=None, output_formats=[]))  # no log directory in /tmp
        watch = Watch()
        model.learn(total_timesteps=256, callback=watch)
        assert model.num_timesteps >= 256
        assert vec.service.messages_sent == watch.steps == model.num_timesteps // num_envs
        # The learner saw the service's rewards, not the scenes' whole-number ones.
        assert watch.service_rewards != watch.env_rewards
        assert any(r != round(r) for r in watch.service_rewards)
    finally:
        vec.close()


@requires_server
def test_the_gymnasium_wrapper_resets_on_the_next_step_in_async_vector_envs(server_address):
    num_envs = 2
    env = AsyncVectorEnv([make_scene] * num_envs, context="forkserver")
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    vec = T2RewardVectorEnv(env, server_address, **SERVICE)
    try:
        _, infos = vec.reset(seed=2)
        ids = list(infos["episode_id"])
        assert ids == [e.id for e in vec.episodes] and infos["_h_hat"].all()
        closed_at: dict[int, int] = {}
        steps, steps_with_frames = 2 * STEP_LIMIT + 1, 0
        for t, action in enumerate(random_actions(vec.single_action_space, num_envs, steps)):
            _, rewards, terminated, truncated, infos = vec.step(action)
            stepped = infos.get("_env_reward", np.zeros(num_envs, dtype=bool))
            steps_with_frames += int(stepped.any())
            for i in range(num_envs):
                if closed_at.get(i) == t - 1:
                    # The step after the end: gymnasium resets the sub-env, a new episode opens.
                    assert rewards[i] == 0.0 and not stepped[i]
                    assert infos["episode_id"][i] != ids[i] and infos["episode_id"][i] == vec.episodes[i].id
                    assert infos["subgoals"][i] == vec.episodes[i].subgoals
                    ids[i] = infos["episode_id"][i]
                else:
                    assert stepped[i] and infos["episode_id"][i] == ids[i]
                    assert infos["frame_index"][i] % FRAMES_PER_STEP == 0
                if terminated[i] or truncated[i]:
                    assert isinstance(infos["episode_summary"][i], pb.EpisodeSummary)
                    assert vec.episodes[i] is None
                    closed_at[i] = t
        assert closed_at  # an episode ended within the run
        # One message per step in which a sub-env stepped (none when all were reset).
        assert vec.service.messages_sent == steps_with_frames >= steps - 2
    finally:
        vec.close()


@requires_server
def test_with_autoreset_disabled_a_masked_reset_opens_only_the_ended_episodes(server_address):
    num_envs = 2
    env = SyncVectorEnv([make_scene] * num_envs, autoreset_mode=AutoresetMode.DISABLED)
    vec = T2RewardVectorEnv(env, server_address, **SERVICE)
    try:
        vec.reset(seed=3)
        ids = [e.id for e in vec.episodes]
        actions = iter(random_actions(vec.single_action_space, num_envs, STEP_LIMIT))
        done = np.zeros(num_envs, dtype=bool)
        while not done.any():
            _, _, terminated, truncated, infos = vec.step(next(actions))
            done = terminated | truncated
        assert [vec.episodes[i] is None for i in range(num_envs)] == list(done)
        assert all(isinstance(infos["episode_summary"][i], pb.EpisodeSummary) for i in np.flatnonzero(done))
        _, infos = vec.reset(options={"reset_mask": done})
        for i in range(num_envs):
            if done[i]:
                assert infos["episode_id"][i] == vec.episodes[i].id != ids[i]
            else:
                assert not infos["_episode_id"][i] and vec.episodes[i].id == ids[i]
    finally:
        vec.close()
