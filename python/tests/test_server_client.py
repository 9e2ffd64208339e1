"""The client against the real server (``t2reward serve --vlm rules``)."""

import gymnasium
import numpy as np
import pytest

import t2reward
from t2reward.trace import subgoal_key

from .conftest import requires_server

pytestmark = requires_server

SMALL = (320, 240)


@pytest.fixture
def client(server_address):
    with t2reward.Client(server_address, timeout=30.0) as client:
        yield client


@pytest.fixture
def scene():
    env = gymnasium.make("PlaceSameColor-v0", render_size=SMALL, motion_frames=2, settle_frames=2)
    _, info = env.reset(seed=0)
    yield env, info
    env.close()


def open_scene(client, env, info, **options):
    return client.open_episode(env.render(), env.unwrapped.task, info["detections"][0], vlm_backend="rules", **options)


def test_round_trip_plans_the_scene_and_answers_each_decision(client, scene):
    env, info = scene
    episode = open_scene(client, env, info, seed=11, particles=200, trace_length=64)
    # The rules planner derives the subgoals of docs/demo-tasks.md.
    assert sorted(subgoal_key(s) for s in episode.subgoals) == sorted(
        subgoal_key(s.text) for s in env.unwrapped.subgoals
    )
    assert episode.response.filter.seed == 11 and episode.response.filter.particles == 200
    assert (episode.response.image_size.width, episode.response.image_size.height) == SMALL
    stream = episode.stream()
    sent = 0
    for step in range(2):
        _, _, _, _, info = env.step(env.unwrapped.expert_action())
        index = stream.send_step(info["detections"])
        sent += len(info["detections"])
        update = stream.update_for(index, timeout=10.0)
        assert update.frame_index == index and update.decision == step + 1
        assert len(update.h_hat) == len(episode.subgoals) == len(update.delta)
        assert all(0.0 <= h <= 1.0 for h in update.h_hat)
    state = episode.get(include_trace=True)
    assert state.counters.frames == sent and state.counters.decisions == 2
    # The trace was asked for at open (it is off by default): one row per frame.
    assert not state.trace_off
    assert [row.frame_index for row in state.trace if row.frame_index > 0] == list(range(1, sent + 1))
    assert sum(row.HasField("reward") for row in state.trace) == 2
    assert state.task == env.unwrapped.task
    summary = episode.close()
    assert summary.frames == sent and summary.decisions == 2
    assert summary.total_reward == pytest.approx(state.counters.total_reward)
    with pytest.raises(t2reward.EpisodeNotFound):
        client.get_episode(episode.id)


def test_the_trace_is_off_unless_asked_for(client, scene):
    env, info = scene
    with open_scene(client, env, info) as episode:
        episode.push([info["detections"][0]])
        state = episode.get(include_trace=True)
        assert state.trace_off and len(state.trace) == 0
        assert state.filter.trace_length == 0


def test_unknown_episode_is_episode_not_found(client):
    for call in (
        lambda: client.get_episode("0" * 32),
        lambda: client.close_episode("0" * 32),
        lambda: client.push_frames("0" * 32, []),
    ):
        with pytest.raises(t2reward.EpisodeNotFound) as caught:
            call()
        assert caught.value.code.name == "NOT_FOUND"


def test_a_bad_box_is_invalid_argument_and_leaves_the_episode_usable(client, scene):
    env, info = scene
    with open_scene(client, env, info) as episode:
        with pytest.raises(t2reward.InvalidArgument):
            episode.push([[("red cube", 50, 10, 40, 20)]])  # x1 > x2
        stream = episode.stream()
        stream.send([("red cube", 10, 10, 20, float("nan"))], decision=True)
        with pytest.raises(t2reward.InvalidArgument):
            stream.next_update(timeout=10.0)
        index = episode.stream().send(info["detections"][0], decision=True)
        assert episode.stream().update_for(index, timeout=10.0).frame_index == index


def test_a_repeated_frame_index_is_invalid_argument(client, scene):
    env, info = scene
    with open_scene(client, env, info) as episode:
        stream = episode.stream()
        first = stream.send(info["detections"][0], decision=True)
        stream.update_for(first, timeout=10.0)
        stream.send(info["detections"][0], decision=True, index=first)
        with pytest.raises(t2reward.InvalidArgument):
            stream.next_update(timeout=10.0)


def test_frames_of_a_closed_episode_are_not_found(client, scene):
    env, info = scene
    episode = open_scene(client, env, info)
    episode.close()
    with pytest.raises(t2reward.EpisodeNotFound):
        client.push_frames(episode.id, [])


def test_errors_carry_the_servers_kind(client, scene):
    env, info = scene
    with pytest.raises(t2reward.EpisodeNotFound) as unknown:
        client.get_episode("0" * 32)
    assert unknown.value.kind == "episode_not_found"
    episode = open_scene(client, env, info)
    with pytest.raises(t2reward.InvalidArgument) as bad_box:
        episode.push([[("red cube", 50, 10, 40, 20)]])  # x1 > x2
    assert bad_box.value.kind == "invalid_frame"
    episode.close()
    with pytest.raises(t2reward.EpisodeNotFound) as closed:
        client.push_frames(episode.id, [])
    assert closed.value.kind == "episode_closed"
    with pytest.raises(t2reward.InvalidArgument) as outside_the_language:
        client.open_episode(env.render(), "Juggle the bowls", info["detections"][0], vlm_backend="rules")
    assert outside_the_language.value.kind == "invalid_plan"


def test_a_plan_given_in_full_needs_no_image(client, scene):
    env, info = scene
    planned = open_scene(client, env, info)
    planned.close()
    plan = planned.plan
    episode = client.open_episode(
        None,
        env.unwrapped.task,
        info["detections"][0],
        image_size=SMALL,
        plan={
            "objects": list(plan.objects),
            "subgoals": [{"text": s.text, "target": s.target, "references": list(s.references)} for s in plan.subgoals],
            "initial_status": [s.initially_satisfied for s in plan.subgoals],
            "affordances": [s.affordance for s in plan.subgoals],
        },
    )
    assert episode.subgoals == planned.subgoals
    assert [s.source for s in episode.response.setup.stages] == ["override"] * len(episode.response.setup.stages)
    assert [s.initially_satisfied for s in episode.plan.subgoals] == info["subgoals_gt"]
    assert np.isfinite(episode.close().total_reward)
