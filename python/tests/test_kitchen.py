"""The FrankaKitchen scene (``t2reward.envs.kitchen``): boxes from MuJoCo
segmentation, FrankaKitchen's own completion check as ground truth, the kitchen plan
against the real server, and the recorder's file format.

MuJoCo renders off-screen through EGL on the CPU. These tests do not skip when it
cannot: the scene's constructor raises ``EGLUnavailable`` saying what to install, and
they fail with it. After a deliberate change of the scene, write the recorded fixture
(``fixtures/kitchen_microwave.json.gz``) again with
``T2REWARD_UPDATE_FIXTURES=1 .venv/bin/python -m pytest python/tests/test_kitchen.py -k fixture``.
"""

from __future__ import annotations

import os
import sys

# MuJoCo picks its GL backend when it is first imported: before anything imports it.
os.environ["MUJOCO_GL"] = "egl"

import subprocess  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

try:
    import mujoco  # noqa: E402
    from gymnasium_robotics.envs.franka_kitchen.kitchen_env import BONUS_THRESH, OBS_ELEMENT_GOALS  # noqa: E402
except ImportError as error:  # a failure, not a skip: scripts/python-env installs both
    raise ImportError(f"the kitchen tests need mujoco and gymnasium-robotics (scripts/python-env): {error}") from None

from t2reward import Client, InvalidArgument  # noqa: E402
from t2reward.envs import kitchen as kitchen_package  # noqa: E402
from t2reward.envs.kitchen import ENV_ID, LABELS, TASK_NAMES, TASKS, kitchen_plan  # noqa: E402
from t2reward.envs.kitchen import scene as scene_module  # noqa: E402
from t2reward.envs.kitchen.plan import fixture_name, program_file  # noqa: E402
from t2reward.envs.kitchen.policies import RandomPolicy, ScriptedPolicy  # noqa: E402
from t2reward.envs.kitchen.record import dataset_document, record, save  # noqa: E402
from t2reward.envs.kitchen.reward import KitchenRewardWrapper  # noqa: E402
from t2reward.envs.kitchen.scene import KitchenScene, boxes_from_segmentation  # noqa: E402
from t2reward.gym import trace_length_for  # noqa: E402

from .conftest import BINARY, requires_server  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
FIXTURE = Path(__file__).resolve().parent / "fixtures" / "kitchen_microwave.json.gz"
AFFORDANCE_FIXTURES = REPO / "crates" / "affordance" / "fixtures"
STILL = np.zeros(9)


@pytest.fixture(scope="module")
def kitchen():
    """The registered env with every task, through gymnasium's checker and step
    limit; one MuJoCo model and EGL context for the whole module."""
    if os.environ.get("MUJOCO_GL") != "egl":
        pytest.fail(f"MUJOCO_GL is {os.environ.get('MUJOCO_GL')!r}: the kitchen renders through EGL")
    env = gymnasium.make(ENV_ID, tasks=list(TASK_NAMES))
    yield env
    env.close()


class KeepOpen(gymnasium.Wrapper):
    """Leaves the module's env open when a test's wrapper is closed."""

    def close(self) -> None:
        pass


def boxes(frame) -> dict[str, tuple[int, int, int, int]]:
    return {label: tuple(box) for label, *box in frame}


def centre(box) -> np.ndarray:
    return np.array([(box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0])


def drive(env, task: str, fractions) -> list[dict]:
    """Steps with the arm still, ``task`` driven to each fraction in turn; the infos,
    each with the task's joint values after the step as ``"state"``."""
    infos = []
    for f in fractions:
        env.unwrapped.drive(task, f)
        info = env.step(STILL)[4]
        infos.append(dict(info, state=env.unwrapped.task_state(task)))
    return infos


# --- the env --------------------------------------------------------------------


def test_registered_with_the_protocol(kitchen):
    scene = kitchen.unwrapped
    assert isinstance(scene, KitchenScene)
    assert kitchen.spec.id == ENV_ID and kitchen.spec.max_episode_steps == 280
    assert scene.task == (
        "Open the microwave, move the kettle to the top left burner, turn on the bottom left burner, "
        "turn on the top left burner, turn on the light switch, slide the cabinet door open and "
        "open the hinge cabinet door"
    )
    assert [s.text for s in scene.subgoals] == [TASKS[t].subgoal.text for t in TASK_NAMES]
    assert scene.frames_per_step == 1 and trace_length_for(kitchen) == 281
    assert scene.labels == list(LABELS)


def test_reset_renders_and_boxes_come_from_segmentation(kitchen):
    _, info = kitchen.reset(seed=0)
    scene = kitchen.unwrapped
    image = kitchen.render()
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8 and image.std() > 10
    assert info["subgoals_gt"] == [False] * len(TASK_NAMES)
    [frame] = info["detections"]
    # Every labelled object is in view at the start, each box tight around its pixels.
    assert [d[0] for d in frame] == list(LABELS)
    segmentation = scene.segmentation()
    assert boxes_from_segmentation(segmentation, scene._lookup, scene.labels) == frame
    geom = segmentation[..., 1] == mujoco.mjtObj.mjOBJ_GEOM
    label_image = np.where(geom, scene._lookup[np.where(geom, segmentation[..., 0], 0)], -1)
    for index, (label, x1, y1, x2, y2) in enumerate(frame):
        assert 0 <= x1 < x2 <= 320 and 0 <= y1 < y2 <= 240, label
        rows, cols = np.nonzero(label_image == index)
        assert (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1) == (x1, y1, x2, y2), label


def test_the_door_box_moves_and_subgoals_gt_is_the_envs_check(kitchen):
    _, info = kitchen.reset(seed=0)
    scene = kitchen.unwrapped
    column = TASK_NAMES.index("microwave")
    start = boxes(info["detections"][0])
    opening = drive(kitchen, "microwave", np.linspace(0.125, 1.0, 8))
    closing = drive(kitchen, "microwave", np.linspace(0.75, 0.0, 4))
    gt = [i["subgoals_gt"][column] for i in opening + closing]
    # FrankaKitchen's check: the joint within BONUS_THRESH of its goal, reported in
    # step_task_completions every step (remove_task_when_completed=False).
    assert gt == ["microwave" in i["step_task_completions"] for i in opening + closing]
    goal = OBS_ELEMENT_GOALS["microwave"]
    assert gt == [bool(np.linalg.norm(i["state"] - goal) < BONUS_THRESH) for i in opening + closing]
    assert gt[0] is False and gt[7] is True and gt[-1] is False
    assert all(not any(np.delete(i["subgoals_gt"], column)) for i in opening + closing)
    opened = boxes(opening[-1]["detections"][0])
    assert np.linalg.norm(centre(opened["microwave door"]) - centre(start["microwave door"])) > 8
    assert opened["slide cabinet door"] == start["slide cabinet door"]
    closed = boxes(closing[-1]["detections"][0])
    assert np.linalg.norm(centre(closed["microwave door"]) - centre(start["microwave door"])) <= 2
    assert scene.status == closing[-1]["subgoals_gt"]


def test_reward_counts_subgoals_done_and_undone(kitchen):
    kitchen.reset(seed=0)
    rewards = []
    for f in (0.5, 1.0, 1.0, 0.5, 0.0):
        kitchen.unwrapped.drive("slide cabinet", f)
        _, reward, terminated, truncated, info = kitchen.step(STILL)
        rewards.append(reward)
        assert not terminated and not truncated
    assert rewards == [1.0, 0.0, 0.0, 0.0, -1.0]
    assert info["action"] == "arm; drive slide cabinet 0.00"


@pytest.mark.parametrize("task", TASK_NAMES)
def test_each_task_completes_when_its_object_is_driven(kitchen, task):
    _, info = kitchen.reset(seed=0)
    target = TASKS[task].subgoal.target
    start = boxes(info["detections"][0])[target]
    infos = drive(kitchen, task, (0.5, 1.0)) + [kitchen.step(STILL)[4]]
    assert infos[-1]["subgoals_gt"] == [t == task for t in TASK_NAMES]
    end = boxes(infos[-1]["detections"][0])[target]
    assert end != start, f"the box of {target!r} did not change"
    # Kept there by the simulator, not only by drive().
    state = kitchen.unwrapped.task_state(task)
    assert np.linalg.norm(state - OBS_ELEMENT_GOALS[task]) < BONUS_THRESH


def test_renderer_failure_says_what_to_do(monkeypatch):
    def no_context(*args, **kwargs):
        raise RuntimeError("eglInitialize failed")

    monkeypatch.setattr(scene_module.mujoco, "Renderer", no_context)
    with pytest.raises(scene_module.EGLUnavailable, match=r"MUJOCO_GL=egl.*libegl1"):
        scene_module.make_renderer(None, 320, 240)


def test_the_package_imports_without_mujoco():
    """The plan can be built where the simulator is not installed."""
    code = (
        "import sys; sys.modules['mujoco'] = None; sys.modules['gymnasium_robotics'] = None\n"
        "from t2reward.envs.kitchen import kitchen_plan, ENV_ID\n"
        "import gymnasium; assert ENV_ID in gymnasium.registry\n"
        "print(len(kitchen_plan()['affordances']))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "4"
    assert "KitchenScene" in kitchen_package.__all__


# --- the plan and its programs ----------------------------------------------------


def test_plan_is_whole_and_consistent():
    plan = kitchen_plan(["microwave", "kettle"], initial_status=[False, True])
    assert plan["objects"] == ["microwave door", "kettle", "top left burner"]
    assert [s["target"] for s in plan["subgoals"]] == ["microwave door", "kettle"]
    assert plan["initial_status"] == [False, True]
    assert len(plan["affordances"]) == 2 and all("def satisfied(boxes)" in a for a in plan["affordances"])
    with pytest.raises(ValueError, match="unknown kitchen tasks"):
        kitchen_plan(["dishwasher"])
    with pytest.raises(ValueError, match="initial statuses"):
        kitchen_plan(["kettle"], initial_status=[True, False])


@requires_server
@pytest.mark.parametrize("task", TASK_NAMES)
def test_fixture_programs_are_the_plans_and_compile(task):
    path = AFFORDANCE_FIXTURES / fixture_name(task)
    assert path.read_text() == program_file(task), "run python -m t2reward.envs.kitchen.fixtures"
    checked = subprocess.run(
        [str(BINARY), "affordance", "check", "--image", "320x240", "--labels", ",".join(LABELS), str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert (checked.returncode, checked.stdout.strip()) == (0, "ok"), checked.stderr


def test_plan_compiles_against_the_service(server_address, kitchen):
    _, info = kitchen.reset(seed=0)
    plan = kitchen_plan(TASK_NAMES, initial_status=info["subgoals_gt"])
    with Client(server_address) as client:
        episode = client.open_episode(kitchen.render(), kitchen.unwrapped.task, info["detections"][0], plan=plan)
        with episode:
            assert list(episode.plan.objects) == plan["objects"]
            assert [s.affordance for s in episode.plan.subgoals] == plan["affordances"]
            assert {stage.source for stage in episode.response.setup.stages} == {"override"}
            assert episode.response.setup.queries == 0
        broken = dict(plan, affordances=[*plan["affordances"][:-1], "def satisfied(boxes):\n    return shirnk(1)\n"])
        with pytest.raises(InvalidArgument, match="shirnk"):
            client.open_episode(kitchen.render(), kitchen.unwrapped.task, info["detections"][0], plan=broken)


def test_service_follows_a_scripted_trajectory(server_address, kitchen):
    """Two tasks done by the script (the arm moving randomly meanwhile), the others
    untouched: h_hat ends above 0.5 for the first and below for the rest."""
    wrapper = KitchenRewardWrapper(KeepOpen(kitchen), server_address)
    try:
        _, info = wrapper.reset(seed=3)
        assert info["h_hat"] == [0.0] * len(TASK_NAMES)
        policy = ScriptedPolicy(kitchen.unwrapped, ["microwave", "light switch"], seed=3, arm_noise=0.3)
        for _ in range(len(policy)):
            _, _, terminated, _, info = wrapper.step(policy())
            assert not terminated
        done = [TASK_NAMES.index(t) for t in ("microwave", "light switch")]
        assert [info["subgoals_gt"][i] for i in range(len(TASK_NAMES))] == [i in done for i in range(len(TASK_NAMES))]
        for i, h in enumerate(info["h_hat"]):
            assert (h > 0.5) == (i in done), (TASK_NAMES[i], info["h_hat"])
    finally:
        wrapper.close()


# --- recorded trajectories ----------------------------------------------------------


def fixture_trajectories(env) -> list:
    """What ``fixtures/kitchen_microwave.json.gz`` holds: the microwave opened by the
    script with the arm moving randomly, then a short random-arm trajectory."""
    scene = env.unwrapped
    policy = ScriptedPolicy(scene, ["microwave"], seed=11, motion_steps=4, rest_steps=3, arm_noise=0.3, lead_steps=1)
    return [
        record(scene, policy, 11, len(policy), 0, "expert"),
        record(scene, RandomPolicy(scene, seed=12), 12, 4, 1, "random"),
    ]


def fixture_document(env) -> dict:
    generator = {"command": "T2REWARD_UPDATE_FIXTURES=1 pytest python/tests/test_kitchen.py -k fixture"}
    return dataset_document(env.unwrapped, fixture_trajectories(env), generator)


def test_recorded_trajectories_load_as_an_accuracy_dataset(kitchen, tmp_path):
    from bench.accuracy.dataset import load

    path = tmp_path / "FrankaKitchen-v0.json.gz"
    save(fixture_document(kitchen), path)
    dataset = load(path)
    assert dataset.scene == "FrankaKitchen-v0" and dataset.labels == list(LABELS)
    assert dataset.image_size == (320, 240) and dataset.frames_per_step == 1
    assert [g["target"] for g in dataset.subgoals] == [TASKS[t].subgoal.target for t in TASK_NAMES]
    expert, random = dataset.trajectories
    assert (expert.policy, len(expert.frames), len(expert.truth)) == ("expert", 8, 8)
    assert (random.policy, len(random.frames)) == ("random", 4)
    column = TASK_NAMES.index("microwave")
    assert [row[column] for row in expert.truth] == [False] * 3 + [True] * 5
    assert all(dataset.decisions(expert))
    assert expert.actions[1] == "arm; drive microwave 0.25"


def test_recording_matches_the_fixture(kitchen):
    """The scene, its camera, labels and the simulator still give the recorded boxes
    (to a pixel: the GL rasteriser may round an edge differently) and truth."""
    from bench.accuracy.dataset import load

    if os.environ.get("T2REWARD_UPDATE_FIXTURES") == "1":
        save(fixture_document(kitchen), FIXTURE)
    recorded = load(FIXTURE)
    fresh = fixture_trajectories(kitchen)
    assert recorded.labels == list(LABELS) and recorded.task == kitchen.unwrapped.task
    for old, new in zip(recorded.trajectories, fresh, strict=True):
        assert old.truth == new.truth and old.actions == new.actions
        for old_frame, new_frame in zip([old.initial, *old.frames], [new.initial, *new.frames], strict=True):
            assert [d[0] for d in old_frame] == [d[0] for d in new_frame]
            drift = np.abs(np.array([d[1:] for d in old_frame]) - np.array([d[1:] for d in new_frame]))
            assert drift.max() <= 1, (old_frame, new_frame)
