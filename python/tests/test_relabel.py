"""t2reward.relabel: a Minari dataset recorded from PlaceSameColor-v0 with detections in
its infos, relabelled through ``t2reward relabel`` and through the service, gets
exactly the rewards T2RewardWrapper returned online for the same frames and seeds."""

from __future__ import annotations

import gymnasium
import minari
import numpy as np
import pytest

import t2reward
from t2reward import relabel
from t2reward.gym import T2RewardWrapper

from .conftest import BINARY, requires_server

pytestmark = requires_server

SMALL = (320, 240)
EPISODES = 3
BASE_SEED = 40
SOURCE = "t2reward/place-same-color-random-v0"
FILTER = {"reward_mode": "signed", "subgoal_weights": [1.0, 1.0, 1.0, 1.0]}


class OnlineRewards(T2RewardWrapper):
    """The service's rewards while recording, episode ``k`` opened with filter seed
    BASE_SEED + k, as relabelling seeds episode ``k``."""

    def __init__(self, env: gymnasium.Env, address: str):
        super().__init__(env, address)
        self.rewards: list[list[float]] = []
        self.h_hat: list[list[list[float]]] = []

    def _open_episode(self, task, initial):
        seed = BASE_SEED + len(self.rewards)
        self.rewards.append([])
        self.h_hat.append([])
        return self.client.open_episode(self.env.render(), task, initial, vlm_backend="rules", seed=seed, **FILTER)

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        self.rewards[-1].append(reward)
        self.h_hat[-1].append(info["h_hat"])
        return obs, reward, terminated, truncated, info


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, server_address):
    """The source dataset in a temporary MINARI_DATASETS_PATH, and the wrapper that
    stepped it (its online rewards)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("MINARI_DATASETS_PATH", str(tmp_path_factory.mktemp("minari")))
        online: list[OnlineRewards] = []

        def wrap(env):
            online.append(OnlineRewards(env, server_address))
            return online[0]

        dataset = relabel.record_dataset(
            SOURCE, "PlaceSameColor-v0", EPISODES, seed=3, env_kwargs={"render_size": SMALL}, wrap=wrap
        )
        yield dataset, online[0]


def test_the_recorded_dataset_holds_the_detections_task_and_image_size(recorded):
    dataset, online = recorded
    assert dataset.total_episodes == EPISODES == len(online.rewards)
    for episode, rewards in zip(dataset.iterate_episodes(), online.rewards):
        steps = len(episode.rewards)
        assert steps == len(rewards) and steps >= 5
        assert set(relabel.INFO_KEYS) <= set(episode.infos)
        frames = [relabel.decode_frames(entry) for entry in episode.infos["detections"]]
        assert len(frames) == steps + 1 and len(frames[0]) == 1
        assert all(len(step) == 16 for step in frames[1:])  # motion and settle frames
        assert {d[0] for d in frames[0][0]} >= {"red cube", "red bowl", "gray tray"}
        assert episode.infos["task"][0].decode().startswith("Place the cubes")
        assert episode.infos["image_size"][0].tolist() == list(SMALL)


@pytest.mark.parametrize("via", relabel.VIAS)
def test_relabelled_rewards_are_the_online_rewards_for_the_same_seeds(recorded, server_address, via):
    source, online = recorded
    new_id = f"t2reward/place-same-color-{via}-v0"
    result = relabel.relabel_dataset(
        SOURCE, new_id, via=via, seed=BASE_SEED, address=server_address, binary=BINARY, **FILTER
    )
    assert new_id in minari.list_local_datasets()
    new = minari.load_dataset(new_id)
    assert (new.total_episodes, new.total_steps) == (source.total_episodes, source.total_steps)
    assert [e.seed for e in result.episodes] == [BASE_SEED + i for i in range(EPISODES)]
    for old, relabelled, returned, expected, h_hat in zip(
        source.iterate_episodes(), new.iterate_episodes(), result.episodes, online.rewards, online.h_hat
    ):
        np.testing.assert_array_equal(relabelled.actions, old.actions)
        np.testing.assert_array_equal(relabelled.observations, old.observations)
        np.testing.assert_array_equal(relabelled.terminations, old.terminations)
        np.testing.assert_array_equal(relabelled.truncations, old.truncations)
        assert relabelled.infos.keys() == old.infos.keys()
        # Replaced: the env's rewards are whole subgoals, the filter's are not.
        assert not np.array_equal(relabelled.rewards, old.rewards)
        # Bit for bit the wrapper's, whichever way they were computed.
        assert relabelled.rewards.tolist() == returned.rewards.tolist() == expected
        assert returned.h_hat.tolist() == h_hat
    assert new.storage.metadata["t2reward_relabel"]["via"] == via


def test_a_plan_given_by_the_caller_is_used_both_ways(recorded, server_address):
    source, online = recorded
    inputs = list(relabel.episode_inputs(source))[:1]
    # The rules planner's own plan for the first episode, given whole: no planner runs.
    with t2reward.Client(server_address) as client:
        first = inputs[0]
        episode = client.open_episode(
            None, first.task, first.initial_detections, vlm_backend="rules", image_size=first.image_size
        )
        plan = {
            "objects": list(episode.plan.objects),
            "subgoals": [
                {"text": s.text, "target": s.target, "references": list(s.references)} for s in episode.plan.subgoals
            ],
            "initial_status": [s.initially_satisfied for s in episode.plan.subgoals],
            "affordances": [s.affordance for s in episode.plan.subgoals],
        }
        episode.close()
    results = [
        relabel.relabel_episodes(
            inputs, via=via, seed=BASE_SEED, address=server_address, binary=BINARY, plan=plan, planner="", **FILTER
        )[0]
        for via in relabel.VIAS
    ]
    assert results[0].rewards.tolist() == results[1].rewards.tolist() == online.rewards[0]
    # A part of a plan is completed by the planner, which cannot write programs for
    # subgoals it did not plan: both ways refuse it alike.
    for via in relabel.VIAS:
        with pytest.raises((relabel.RelabelError, t2reward.InvalidArgument), match="give plan.affordances"):
            relabel.relabel_episodes(
                inputs, via=via, address=server_address, binary=BINARY, plan={"subgoals": plan["subgoals"]}
            )


def test_another_seed_gives_other_rewards(recorded):
    """The equality above is the seeds': the filter's noise differs with the seed."""
    source, online = recorded
    inputs = list(relabel.episode_inputs(source))
    assert [len(e.steps) for e in inputs] == [len(r) for r in online.rewards]
    shifted = relabel.relabel_episodes(inputs, seed=BASE_SEED + 1, binary=BINARY, **FILTER)
    assert [e.seed for e in shifted] == [BASE_SEED + 1 + i for i in range(EPISODES)]
    assert all(e.rewards.tolist() != rewards for e, rewards in zip(shifted, online.rewards))


def test_the_command_line_writes_the_same_rewards(recorded, capsys):
    _, online = recorded
    new_id = "t2reward/place-same-color-cli-v0"
    argv = ["--dataset", SOURCE, "--new-dataset", new_id, "--seed", str(BASE_SEED), "--bin", str(BINARY)]
    argv += ["--filter", "reward_mode=signed", "--filter", "subgoal_weights=[1, 1, 1, 1]"]
    assert relabel.main(argv) == 0
    assert f"wrote {new_id}: {EPISODES} episodes" in capsys.readouterr().out
    assert [e.rewards.tolist() for e in minari.load_dataset(new_id).iterate_episodes()] == online.rewards
    # The new id must be new; nothing is relabelled otherwise.
    assert relabel.main(argv) == 1
    assert "exists already" in capsys.readouterr().err


@pytest.mark.filterwarnings("ignore:.*(eval_env|env_spec):UserWarning")
def test_a_dataset_without_detections_is_refused(recorded):
    source, _ = recorded
    episode = source[0]
    buffer = minari.data_collector.EpisodeBuffer(
        observations=episode.observations,
        actions=episode.actions,
        rewards=list(episode.rewards),
        terminations=list(episode.terminations),
        truncations=list(episode.truncations),
    )
    bare = minari.create_dataset_from_buffers(
        "t2reward/no-infos-v0",
        [buffer],
        observation_space=source.observation_space,
        action_space=source.action_space,
        algorithm_name="copy",
        author="t2reward",
        author_email="t2reward@localhost",
        code_permalink="python/tests/test_relabel.py",
        description="no infos",
    )
    with pytest.raises(relabel.RelabelError, match="no infos\\['detections'\\]"):
        relabel.relabel_dataset(bare, "t2reward/no-infos-relabelled-v0", binary=BINARY)


def test_the_data_collector_callback_records_what_the_collector_does():
    env = gymnasium.make("PlaceSameColor-v0", render_size=SMALL, boxes="projected")
    try:
        obs, info = env.reset(seed=0)
        step = relabel.DetectionsStepDataCallback()(env=env, obs=obs, info=info)
        expected = relabel.recorded_infos(env, info)
        assert step["info"].keys() == expected.keys() == set(relabel.INFO_KEYS)
        assert step["info"]["detections"] == expected["detections"]
        assert relabel.decode_frames(step["info"]["detections"]) == [[tuple(d) for d in info["detections"][0]]]
        assert step["observation"] is obs and step["action"] is None
    finally:
        env.close()
