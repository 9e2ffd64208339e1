"""Boxes from pixels (t2reward.perception): the CSRT tracker against the scenes' mask
boxes on a rendered pick-and-place, lost objects reported missing, MaskBoxes against
the scenes' own boxes, PixelBoxes under T2RewardWrapper against the real server, and
the SAM 2 adapter's contract with SAM 2's predictor API (a small fake predictor: the
sam2 package and its weights are not installed here)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pybullet as p
import pytest

from t2reward.gym import T2RewardWrapper
from t2reward.perception import (
    BoxSource,
    CsrtTracker,
    MaskBoxes,
    PixelBoxes,
    Sam2Boxes,
    sam2_video_boxes,
)

from .conftest import requires_server

MAX_ERROR = 5
"""Pixels a tracked box may be off the mask box, on any of its four sides."""


def error(box, truth) -> int:
    """The largest difference of two boxes' sides, in pixels."""
    return max(abs(a - b) for a, b in zip(box[1:5], truth[1:5]))


def by_label(frame) -> dict:
    return {d[0]: d for d in frame}


def segmentation(env) -> np.ndarray:
    """A tabletop scene's segmentation mask of its current state, rendered the way the
    scene renders its own (TabletopScene.render: TinyRenderer, object and link ids)."""
    scene = env.unwrapped._scene
    camera = scene.camera
    *_, mask = p.getCameraImage(
        camera.width,
        camera.height,
        camera.view_matrix,
        camera.projection_matrix,
        renderer=p.ER_TINY_RENDERER,
        flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        physicsClientId=scene._client,
    )
    return np.reshape(mask, (camera.height, camera.width))


def scene_masks(env) -> MaskBoxes:
    """MaskBoxes over the scene's own segmentation and labels (the RGB frame unread)."""
    return MaskBoxes(lambda _rgb: segmentation(env), env.unwrapped._scene._labels)


@pytest.fixture
def make():
    made = []

    def _make(env_id, **kwargs):
        env = gymnasium.make(env_id, **kwargs)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


def test_every_source_is_a_box_source():
    assert isinstance(CsrtTracker(), BoxSource)
    assert isinstance(MaskBoxes(lambda rgb: rgb, {}), BoxSource)
    assert isinstance(Sam2Boxes(FakeImagePredictor()), BoxSource)


# --- CsrtTracker ------------------------------------------------------------------


def test_the_tracker_keeps_the_carried_cube_within_5_px_of_its_mask_box(make):
    """One pick-and-place of StackTower's expert (the yellow cube onto the red one),
    24 rendered frames: the tracker, seeded with the first frame's boxes of all four
    cubes, sees only the RGB frames. The env renders a step's frames inside step() and
    render() returns only the last, so the frames are rendered here one by one from
    the primitive's pose updates, as TabletopEnv._run does."""
    env = make("t2reward:StackTower-v0", motion_frames=24, settle_frames=0)
    _, info = env.reset(seed=0)
    first = by_label(info["detections"][0])
    tracker = CsrtTracker()
    assert tracker.start(env.render(), info["detections"][0]) == info["detections"][0]

    scene = env.unwrapped
    primitive = scene._primitive(scene.expert_action())
    assert primitive.description == "pick the yellow cube, place it on the red cube"
    assert len(primitive.frames) == 24
    errors: dict[str, list[int]] = {label: [] for label in first}
    for update in primitive.frames:
        update()
        frame = scene._scene.render()
        tracked = by_label(tracker.update(frame.rgb))
        for label, truth in by_label(frame.detections).items():
            if label in tracked:
                errors[label].append(error(tracked[label], truth))
        # The carried cube is reported on every frame.
        assert "yellow cube" in tracked

    carried = errors["yellow cube"]
    assert len(carried) == 24 and max(carried) <= MAX_ERROR, carried
    # The cube did travel: its box moved far more than the tolerance.
    end = by_label(frame.detections)["yellow cube"]
    assert error(end, first["yellow cube"]) > 5 * MAX_ERROR
    # The cubes left standing are reported on every frame, where their masks are.
    for label in ("gray cube", "green cube"):
        assert len(errors[label]) == 24 and max(errors[label]) <= MAX_ERROR, (label, errors[label])
    # The red cube, covered by the yellow one at the end, is within 5 px whenever reported.
    assert max(errors["red cube"]) <= MAX_ERROR
    assert tracker.lost == []


def test_a_frame_of_noise_reports_every_object_missing(make):
    env = make("t2reward:PlaceSameColor-v0", motion_frames=1, settle_frames=0)
    _, info = env.reset(seed=0)
    tracker = CsrtTracker()
    rgb = env.render()
    tracker.start(rgb, info["detections"][0])
    # The same frame again: every object where it was.
    again = tracker.update(rgb)
    assert [d[0] for d in again] == [d[0] for d in info["detections"][0]]
    assert all(error(a, b) <= 1 for a, b in zip(again, info["detections"][0]))
    noise = np.random.default_rng(0).integers(0, 256, rgb.shape, dtype=np.uint8)
    assert tracker.update(noise) == []
    # CSRT itself claims most of them (its boxes land on noise): the look check drops them.
    assert all(match < 0.5 for match in tracker.last_look_match.values()), tracker.last_look_match
    # With the look check off, CSRT's own verdict passes boxes through on the same noise.
    unchecked = CsrtTracker(min_look_match=0.0)
    unchecked.start(rgb, info["detections"][0])
    assert unchecked.update(noise) != []


def test_an_object_that_jumps_away_is_missing_and_the_others_stay(make):
    """With one frame per step, the expert's first step carries the red cube from the
    tray into its bowl between two frames: the tracker cannot follow (its box lands on
    the green cube beside it) and reports the cube missing, from then on."""
    env = PixelBoxes(make("t2reward:PlaceSameColor-v0", motion_frames=1, settle_frames=0), CsrtTracker())
    _, info = env.reset(seed=0)
    assert info["detections"] == info["env_detections"]
    for _ in range(2):
        _, _, _, _, info = env.step(env.unwrapped.expert_action())
        seen, truth = by_label(info["detections"][0]), by_label(info["env_detections"][-1])
        assert "red cube" in truth and "red cube" not in seen
        for label, box in seen.items():
            assert error(box, truth[label]) <= MAX_ERROR, label
    assert info["action"] == "pick the green cube, place it in the green bowl"
    assert sorted(truth) == sorted([*seen, "red cube", "green cube"])


def test_frames_must_be_rgb_arrays():
    tracker = CsrtTracker()
    with pytest.raises(ValueError, match="uint8 RGB"):
        tracker.start(np.zeros((8, 8), dtype=np.uint8), [])
    with pytest.raises(ValueError):
        CsrtTracker(min_look_match=1.5)


# --- MaskBoxes --------------------------------------------------------------------


def test_mask_boxes_match_the_scene_boxes(make):
    """CleanupDesk has a cabinet whose drawer is a link: its boxes come from values
    with a link index, like every labelled body's."""
    env = make("t2reward:CleanupDesk-v0", motion_frames=2, settle_frames=0)
    _, info = env.reset(seed=4)
    source = scene_masks(env)
    assert source.start(env.render(), []) == info["detections"][0]
    _, _, _, _, info = env.step(env.unwrapped.expert_action())
    assert source.update(env.render()) == info["detections"][-1]
    assert "drawer" in by_label(info["detections"][-1])


def test_mask_boxes_read_mujoco_segmentations():
    from t2reward.envs.kitchen.scene import GEOM_TYPE

    segmentation = np.full((6, 8, 2), -1, dtype=np.int32)
    segmentation[1:3, 2:5] = (0, GEOM_TYPE)  # geom 0: the kettle
    segmentation[4:6, 0:2] = (2, GEOM_TYPE)  # geom 2: the kettle too
    segmentation[0:2, 6:8] = (1, GEOM_TYPE)  # geom 1: the microwave
    segmentation[5, 7] = (1, GEOM_TYPE + 1)  # id 1 of another object type: not a geom
    lookup = np.array([0, 1, 0, -1])
    source = MaskBoxes.mujoco(lambda _rgb: segmentation, lookup, ["kettle", "microwave"], min_pixels=1)
    assert source.update(np.zeros((6, 8, 3), dtype=np.uint8)) == [("kettle", 0, 1, 5, 6), ("microwave", 6, 0, 8, 2)]


# --- PixelBoxes -------------------------------------------------------------------


def test_pixel_boxes_need_rgb_frames(make):
    with pytest.raises(ValueError, match="rgb_array"):
        PixelBoxes(make("t2reward:StackTower-v0", render_mode=None), CsrtTracker())


def play(env, seed):
    _, info = env.reset(seed=seed)
    infos = [info]
    while True:
        _, reward, terminated, truncated, info = env.step(env.unwrapped.expert_action())
        infos.append(dict(info, reward=reward))
        if terminated or truncated:
            return infos


@requires_server
def test_pixel_boxes_play_an_episode_under_the_reward_wrapper(server_address):
    """The expert's PlaceSameColor episode (two steps) three times, one frame per step:
    with the env's own boxes, through PixelBoxes with the scene's masks (the same boxes,
    so the same rewards), and through PixelBoxes with the tracker, which loses each
    cube the expert carries away; the server counts those frames as unobserved."""

    def scene():
        return gymnasium.make("t2reward:PlaceSameColor-v0", motion_frames=1, settle_frames=0)

    def wrapped(env):
        return T2RewardWrapper(env, server_address, vlm_backend="rules", seed=3)

    own = wrapped(scene())
    masked_scene = scene()
    masked = wrapped(PixelBoxes(masked_scene, scene_masks(masked_scene)))
    tracker = CsrtTracker()
    tracked = wrapped(PixelBoxes(scene(), tracker))
    try:
        runs = {name: play(env, seed=0) for name, env in (("own", own), ("masks", masked), ("tracker", tracked))}
        summaries = {"own": own.last_summary, "masks": masked.last_summary, "tracker": tracked.last_summary}
    finally:
        for env in (own, masked, tracked):
            env.close()

    for infos in runs.values():
        assert len(infos) == 3 and all(infos[-1]["subgoals_gt"])
        assert all(len(info["detections"]) == 1 and len(info["h_hat"]) == 4 for info in infos)
    # The masks' boxes are the env's, and so are the service's answers.
    assert [i["detections"] for i in runs["masks"]] == [i["detections"] for i in runs["own"]]
    assert [i["h_hat"] for i in runs["masks"][1:]] == [i["h_hat"] for i in runs["own"][1:]]
    assert [i["reward"] for i in runs["masks"][1:]] == [i["reward"] for i in runs["own"][1:]]
    assert summaries["own"].counters.unobserved == 0

    # The tracker's boxes went to the service: the carried cubes are absent, and each
    # subgoal-frame with its target absent is one the server counted unobserved.
    targets = [f"{c} cube" for c in ("red", "green", "yellow", "blue")]
    absent = 0
    for info in runs["tracker"][1:]:
        seen, truth = by_label(info["detections"][0]), by_label(info["env_detections"][0])
        absent += sum(t not in seen for t in targets)
        assert all(error(box, truth[label]) <= MAX_ERROR for label, box in seen.items())
    assert absent == 3 and tracker.tracked and summaries["tracker"].counters.unobserved == absent
    assert summaries["tracker"].frames == 2 and summaries["tracker"].decisions == 2
    # Unobserved, the red cube's subgoal holds where it was; observed in its bowl, it rises.
    assert runs["tracker"][-1]["h_hat"][0] == pytest.approx(runs["tracker"][0]["h_hat"][0], abs=0.05)
    assert runs["own"][-1]["h_hat"][0] > runs["tracker"][-1]["h_hat"][0] + 0.1


# --- Sam2Boxes: the contract with SAM 2's predictors ---------------------------------

BACKGROUND = (40, 40, 40)


def squares_frame(squares: dict[tuple[int, int, int], tuple[int, int, int]], size=(48, 64)) -> np.ndarray:
    """An RGB frame of solid squares: colour -> (x, y, side)."""
    frame = np.full((*size, 3), BACKGROUND, dtype=np.uint8)
    for colour, (x, y, side) in squares.items():
        frame[y : y + side, x : x + side] = colour
    return frame


class FakeImagePredictor:
    """SAM2ImagePredictor's API (set_image, predict) on frames of solid squares: the
    mask of a box prompt is every pixel of the colour that most of the prompt's
    non-background pixels have; no such pixel, an empty mask of low quality. Records
    what it is called with."""

    def __init__(self):
        self.image: np.ndarray | None = None
        self.images: list[tuple[tuple[int, ...], np.dtype]] = []
        self.prompts: list[tuple[np.ndarray, bool]] = []

    def set_image(self, image):
        self.image = np.asarray(image)
        self.images.append((self.image.shape, self.image.dtype))

    def predict(self, point_coords=None, point_labels=None, box=None, mask_input=None, multimask_output=True):
        assert self.image is not None, "set_image first"
        self.prompts.append((np.array(box), multimask_output))
        x1, y1, x2, y2 = (int(round(v)) for v in box)
        patch = self.image[y1:y2, x1:x2].reshape(-1, 3)
        patch = patch[(patch != BACKGROUND).any(axis=1)]
        height, width = self.image.shape[:2]
        if len(patch) == 0:
            return np.zeros((1, height, width), dtype=np.float32), np.array([0.05]), np.zeros((1, 256, 256))
        colours, counts = np.unique(patch, axis=0, return_counts=True)
        mask = (self.image == colours[np.argmax(counts)]).all(axis=2)
        return mask[None].astype(np.float32), np.array([0.93]), np.zeros((1, 256, 256))


RED, BLUE = (200, 30, 30), (30, 30, 200)


def test_sam2_boxes_follow_objects_through_the_image_predictor():
    predictor = FakeImagePredictor()
    source = Sam2Boxes(predictor)
    first = squares_frame({RED: (4, 6, 10), BLUE: (40, 20, 8)})
    # Loose seed boxes, as a detector gives them: the masks tighten them.
    assert source.start(first, [("red cube", 2, 4, 16, 18), ("blue cube", 38, 18, 50, 30)]) == [
        ("red cube", 4, 6, 14, 16),
        ("blue cube", 40, 20, 48, 28),
    ]
    boxes = []
    for step in range(1, 6):
        frame = squares_frame({RED: (4 + 3 * step, 6 + step, 10), BLUE: (40, 20, 8)})
        boxes.append(source.update(frame))
    assert boxes[-1] == [("red cube", 19, 11, 29, 21), ("blue cube", 40, 20, 48, 28)]
    # The blue square goes: no mask, so absent, and not looked for again.
    assert source.update(squares_frame({RED: (19, 11, 10)})) == [("red cube", 19, 11, 29, 21)]
    assert source.lost == ["blue cube"] and source.tracked == ["red cube"]
    assert source.update(squares_frame({RED: (19, 11, 10), BLUE: (40, 20, 8)})) == [("red cube", 19, 11, 29, 21)]
    # What SAM 2 was given: RGB HxWx3 uint8 images, one xyxy box per prompt, one mask asked.
    assert all(shape == (48, 64, 3) and dtype == np.uint8 for shape, dtype in predictor.images)
    assert all(box.shape == (4,) and multimask is False for box, multimask in predictor.prompts)
    # Each prompt is the object's box in the frame before.
    assert predictor.prompts[2][0].tolist() == [4, 6, 14, 16]


def test_sam2_boxes_start_afresh_each_episode_and_take_rgba_frames():
    source = Sam2Boxes(FakeImagePredictor())
    source.start(squares_frame({RED: (4, 6, 10)}), [("red cube", 4, 6, 14, 16), ("ghost", 30, 30, 40, 40)])
    assert source.lost == ["ghost"]
    rgba = np.dstack([squares_frame({BLUE: (30, 30, 6)}), np.full((48, 64), 255, dtype=np.uint8)])
    assert source.start(rgba, [("blue cube", 30, 30, 36, 36)]) == [("blue cube", 30, 30, 36, 36)]
    assert source.lost == [] and source.tracked == ["blue cube"]


class FakeVideoPredictor:
    """SAM2VideoPredictor's API (init_state, add_new_points_or_box, propagate_in_video)
    over prepared per-frame masks; mask logits are +8 on the mask, -8 elsewhere."""

    def __init__(self, masks: list[dict[int, np.ndarray]]):
        self.masks = masks
        self.prompts: list[tuple[int, int, list[float]]] = []

    def init_state(self, video_path, offload_video_to_cpu=False, offload_state_to_cpu=False):
        return {"video_path": video_path}

    def add_new_points_or_box(self, inference_state, frame_idx, obj_id, points=None, labels=None, box=None):
        self.prompts.append((frame_idx, obj_id, np.asarray(box).tolist()))
        return frame_idx, [p[1] for p in self.prompts], None

    def propagate_in_video(self, inference_state, start_frame_idx=None, max_frame_num_to_track=None, reverse=False):
        obj_ids = sorted({p[1] for p in self.prompts})
        for index, frame in enumerate(self.masks):
            logits = np.stack([np.where(frame[o], 8.0, -8.0)[None] for o in obj_ids])
            yield index, obj_ids, logits


def test_sam2_video_boxes_turn_a_recording_into_frames_of_boxes():
    def mask(x1, y1, x2, y2):
        m = np.zeros((20, 30), dtype=bool)
        m[y1:y2, x1:x2] = True
        return m

    empty = np.zeros((20, 30), dtype=bool)
    predictor = FakeVideoPredictor(
        [
            {0: mask(1, 1, 5, 5), 1: mask(20, 10, 25, 15)},
            {0: mask(3, 2, 7, 6), 1: empty},
            {0: mask(5, 3, 9, 7), 1: mask(21, 10, 26, 15)},
        ]
    )
    frames = sam2_video_boxes(predictor, "episode-frames", [("red cube", 1, 1, 5, 5), ("bowl", 20, 10, 25, 15)])
    assert predictor.prompts == [(0, 0, [1, 1, 5, 5]), (0, 1, [20, 10, 25, 15])]
    assert frames == [
        [("red cube", 1, 1, 5, 5), ("bowl", 20, 10, 25, 15)],
        [("red cube", 3, 2, 7, 6)],
        [("red cube", 5, 3, 9, 7), ("bowl", 21, 10, 26, 15)],
    ]
    with pytest.raises(TypeError, match="sam2_video_boxes"):
        Sam2Boxes(predictor)


def test_sam2_from_a_checkpoint_needs_the_sam2_package():
    try:
        import sam2  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("sam2 is installed: building from a checkpoint would load real weights")
    with pytest.raises(ImportError, match="pip install sam2"):
        Sam2Boxes.from_checkpoint("configs/sam2.1/sam2.1_hiera_t.yaml", "sam2.1_hiera_tiny.pt")
