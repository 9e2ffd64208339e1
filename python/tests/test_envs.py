"""The tabletop scenes: gymnasium conformance, experts, random play, detections."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from t2reward.envs import SCENES

SCENE_IDS = list(SCENES)
SMALL = (160, 120)


@pytest.fixture(params=["mask", "projected"])
def make(request):
    """Makes scenes whose boxes come from rendered masks or from projected geometry:
    every behaviour holds for both."""
    made = []

    def _make(env_id, **kwargs):
        env = gymnasium.make(env_id, boxes=request.param, **kwargs)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


def centre(box):
    _, x1, y1, x2, y2 = box
    return np.array([(x1 + x2) / 2.0, (y1 + y2) / 2.0])


def boxes(frame):
    return {d[0]: d for d in frame}


def run_expert(env, seed):
    _, info = env.reset(seed=seed)
    infos, rewards = [info], []
    while True:
        _, reward, terminated, truncated, info = env.step(env.unwrapped.expert_action())
        infos.append(info)
        rewards.append(reward)
        if terminated or truncated:
            return infos, rewards, terminated


@pytest.mark.parametrize("env_id", SCENE_IDS)
def test_check_env_passes_without_warnings(make, env_id):
    env = make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("env_id", SCENE_IDS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_expert_completes_the_task_within_the_step_limit(make, env_id, seed):
    env = make(env_id)
    infos, rewards, terminated = run_expert(env, seed)
    assert terminated, f"expert stopped at {infos[-1]['subgoals_gt']} after {len(rewards)} steps"
    assert all(infos[-1]["subgoals_gt"])
    assert all(info["succeeded"] for info in infos[1:])
    # The env reward counts subgoals newly done minus undone: the expert never undoes.
    assert min(rewards) >= 0
    assert sum(rewards) == len(env.unwrapped.subgoals) - sum(infos[0]["subgoals_gt"])


@pytest.mark.parametrize("env_id", SCENE_IDS)
def test_random_policy_runs_and_reports_well_formed_frames(make, env_id):
    env = make(env_id, render_size=SMALL, motion_frames=2, settle_frames=1)
    labels = set(env.unwrapped.labels)
    width, height = SMALL
    for episode in range(2):
        obs, info = env.reset(seed=100 + episode)
        env.action_space.seed(episode)
        assert len(info["detections"]) == 1
        status = info["subgoals_gt"]
        steps = 0
        while True:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            steps += 1
            assert env.observation_space.contains(obs)
            assert reward == sum(info["subgoals_gt"]) - sum(status)
            status = info["subgoals_gt"]
            assert len(info["detections"]) == 3
            for frame in info["detections"]:
                for label, x1, y1, x2, y2 in frame:
                    assert label in labels
                    assert 0 <= x1 < x2 <= width and 0 <= y1 < y2 <= height
            if terminated or truncated:
                break
        assert truncated or all(status)
        assert steps <= env.spec.max_episode_steps
    assert env.render().shape == (height, width, 3)


@pytest.mark.parametrize("env_id", SCENE_IDS)
def test_reset_is_seeded(make, env_id):
    env = make(env_id, render_size=SMALL)
    first, info_a = env.reset(seed=7)
    again, info_b = env.reset(seed=7)
    other, _ = env.reset(seed=8)
    assert np.array_equal(first, again) and info_a == info_b
    assert not np.array_equal(first, other)


@pytest.mark.parametrize("env_id", SCENE_IDS)
def test_every_object_is_seen_where_the_camera_projects_it(make, env_id):
    env = make(env_id)
    _, info = env.reset(seed=3)
    image = env.render()
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    seen = boxes(info["detections"][0])
    camera = env.unwrapped.camera
    for label, position in env.unwrapped.object_positions().items():
        if label.endswith("cube"):
            _, x1, y1, x2, y2 = seen[label]
            u, v = camera.project(position)
            assert x1 <= u <= x2 and y1 <= v <= y2, (label, (u, v), seen[label])
    # Every task object is visible in the first frame.
    assert set(seen) == set(env.unwrapped.labels)


@pytest.mark.parametrize("env_id", SCENE_IDS)
def test_a_moving_object_is_recorded_in_every_frame_of_the_step(make, env_id):
    env = make(env_id, motion_frames=5, settle_frames=3)
    _, info = env.reset(seed=0)
    before = boxes(info["detections"][0])
    _, _, _, _, info = env.step(env.unwrapped.expert_action())
    frames = [boxes(f) for f in info["detections"]]
    assert len(frames) == 8
    # At rest after the motion: the last frames repeat the final one.
    assert frames[4] == frames[5] == frames[6] == frames[7]
    moved = [label for label in before if label in frames[-1] and before[label] != frames[-1][label]]
    assert moved, "the expert's first skill moved nothing"
    path = [centre(f[moved[0]]) for f in frames if moved[0] in f]
    assert len({tuple(c) for c in path}) >= 3, path


def inside_shrunk(inner, outer, margin=0.2):
    """docs/demo-tasks.md's *inside*: the centre lies in the box shrunk by a margin
    (a fifth of its size per side, as the rules planner's template has it)."""
    _, x1, y1, x2, y2 = outer
    dx, dy = margin * (x2 - x1), margin * (y2 - y1)
    u, v = centre(inner)
    return x1 + dx < u < x2 - dx and y1 + dy < v < y2 - dy


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_cubes_are_seen_inside_their_bowl_and_on_the_tray(make, seed):
    env = make("PlaceSameColor-v0")
    infos, _, _ = run_expert(env, seed=seed)
    first = boxes(infos[0]["detections"][0])
    final = boxes(infos[-1]["detections"][-1])
    for colour in ("red", "green", "yellow", "blue"):
        assert inside_shrunk(first[f"{colour} cube"], first["gray tray"])
    for colour in ("red", "green"):
        assert inside_shrunk(final[f"{colour} cube"], final[f"{colour} bowl"])
        assert not inside_shrunk(first[f"{colour} cube"], first[f"{colour} bowl"])
    for colour in ("yellow", "blue"):
        assert inside_shrunk(final[f"{colour} cube"], final["gray tray"])


def test_moving_a_cube_off_the_tray_is_an_undone_subgoal(make):
    env = make("PlaceSameColor-v0", render_size=SMALL)
    _, info = env.reset(seed=0)
    assert info["subgoals_gt"] == [False, False, True, True]
    _, reward, _, _, info = env.step((2, 0))  # yellow cube into the red bowl (a tuple works too)
    assert reward == -1 and info["subgoals_gt"] == [False, False, False, True]


def test_the_tower_is_seen_bottom_to_top(make):
    env = make("StackTower-v0")
    infos, _, _ = run_expert(env, seed=5)
    final = boxes(infos[-1]["detections"][-1])
    order = ["red cube", "yellow cube", "gray cube", "green cube"]
    centres = [centre(final[label]) for label in order]
    # Image y grows downwards: each cube higher in the tower is higher in the image.
    assert all(a[1] > b[1] for a, b in zip(centres, centres[1:])), centres
    for lower, upper in zip(order, order[1:]):
        _, lx1, _, lx2, _ = final[lower]
        _, ux1, _, ux2, _ = final[upper]
        assert ux1 < lx2 and lx1 < ux2  # horizontally overlapping


def test_a_covered_cube_cannot_be_picked_and_undoing_costs_reward(make):
    env = make("StackTower-v0", render_size=SMALL)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([1, 0]))  # yellow onto red
    assert reward == 1 and info["subgoals_gt"] == [True, False, False]
    last = info["detections"][-1]
    _, reward, _, _, info = env.step(np.array([0, 2]))  # red is covered
    assert not info["succeeded"] and reward == 0
    assert all(frame == last for frame in info["detections"])
    _, reward, _, _, info = env.step(np.array([1, 4]))  # yellow back to the table
    assert reward == -1 and info["subgoals_gt"] == [False, False, False]


def test_the_line_is_seen_left_to_right(make):
    env = make("MakeLine-v0")
    infos, _, _ = run_expert(env, seed=6)
    final = boxes(infos[-1]["detections"][-1])
    centres = [centre(final[f"{c} cube"]) for c in ("red", "green", "blue")]
    heights = [final[f"{c} cube"][4] - final[f"{c} cube"][2] for c in ("red", "green", "blue")]
    assert centres[0][0] < centres[1][0] < centres[2][0]
    assert max(c[1] for c in centres) - min(c[1] for c in centres) < min(heights) / 2


def test_placing_next_to_a_held_or_missing_spot_puts_the_cube_back(make):
    env = make("MakeLine-v0", render_size=SMALL)
    env.reset(seed=0)
    skills = env.unwrapped.skills
    start = env.unwrapped.object_positions()["red cube"]
    _, _, _, _, info = env.step(skills.index(("PICK", "red")))
    assert info["succeeded"]
    _, _, _, _, info = env.step(skills.index(("PICK", "green")))  # one cube at a time
    assert not info["succeeded"]
    _, _, _, _, info = env.step(skills.index(("PLACE2LEFT", "red")))  # next to itself
    assert not info["succeeded"]
    assert np.allclose(env.unwrapped.object_positions()["red cube"], start)


def test_the_drawer_moves_when_opened_and_hides_its_content_when_closed(make):
    env = make("CleanupDesk-v0")
    infos, _, _ = run_expert(env, seed=7)
    closed = boxes(infos[0]["detections"][0])["drawer"]
    opened = boxes(infos[1]["detections"][-1])["drawer"]
    height = closed[4] - closed[2]
    assert np.linalg.norm(centre(opened) - centre(closed)) > 0.3 * height
    final = boxes(infos[-1]["detections"][-1])
    for colour in ("red", "blue"):
        assert inside_shrunk(final[f"{colour} cube"], final["drawer"])
    _, reward, _, _, info = env.step(env.unwrapped.skills.index(("PUSH", "handle")))
    assert reward == -1 and info["subgoals_gt"] == [False, True, True]
    hidden = boxes(info["detections"][-1])
    assert "red cube" not in hidden and "blue cube" not in hidden
    assert centre(hidden["drawer"]) == pytest.approx(centre(closed), abs=1.0)


def test_placing_into_a_closed_drawer_puts_the_cube_back(make):
    env = make("CleanupDesk-v0", render_size=SMALL)
    env.reset(seed=0)
    skills = env.unwrapped.skills
    start = env.unwrapped.object_positions()["red cube"]
    env.step(skills.index(("PICK", "red")))
    _, _, _, _, info = env.step(skills.index(("PULL", "handle")))  # hand is full
    assert not info["succeeded"] and info["subgoals_gt"][0] is False
    _, reward, _, _, info = env.step(skills.index(("PLACE", "drawer")))
    assert not info["succeeded"] and reward == 0
    assert np.allclose(env.unwrapped.object_positions()["red cube"], start)


def test_smaller_render_size_scales_the_boxes(make):
    full = make("StackTower-v0")
    small = make("StackTower-v0", render_size=(320, 240))
    _, a = full.reset(seed=9)
    _, b = small.reset(seed=9)
    assert len(a["detections"][0]) == len(b["detections"][0]) == 4
    for big, little in zip(a["detections"][0], b["detections"][0]):
        assert big[0] == little[0]
        assert np.allclose(np.array(big[1:]) / 2.0, little[1:], atol=2.0)
