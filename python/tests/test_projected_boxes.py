"""Boxes from projected geometry: the projection itself, the cabinet's occlusion and
a scene that steps without rendering."""

import gymnasium
import numpy as np
import pytest

from t2reward.envs.camera import Camera
from t2reward.envs.projected_boxes import Enclosure, PinholeProjection, box_corners, project_boxes


def test_the_projection_agrees_with_the_camera():
    camera = Camera(width=320, height=240)
    projection = PinholeProjection(camera.view_matrix, camera.projection_matrix, 320, 240)
    points = np.array([[0.5, 0.0, 0.0], [0.3, -0.4, 0.1], [0.7, 0.35, 0.02]])
    expected = np.array([camera.project(q) for q in points])
    assert np.allclose(projection.pixels(points), expected)
    # The workspace centre is the image centre.
    assert np.allclose(expected[0], [160.0, 120.0], atol=1e-6)


def test_boxes_are_clipped_to_the_image_and_dropped_out_of_view():
    projection = PinholeProjection(Camera().view_matrix, Camera().projection_matrix, 640, 480)
    assert projection.box(np.array([-20.0, 10.5, 30.2, 40.0])) == (0, 10, 31, 40)
    assert projection.box(np.array([600.0, 470.0, 700.0, 500.0])) == (600, 470, 640, 480)
    assert projection.box(np.array([-50.0, 10.0, -5.0, 40.0])) is None


def test_parts_sharing_a_label_merge_and_labels_keep_their_order():
    camera = Camera()
    projection = PinholeProjection(camera.view_matrix, camera.projection_matrix, camera.width, camera.height)
    extents = {1: np.array([[10.0, 10.0, 20.0, 20.0]]), 2: np.array([[30.0, 5.0, 40.0, 15.0]]), 3: np.zeros((0, 4))}
    boxes = project_boxes(projection, extents, {2: "b", 1: "a", 3: "c", 4: "a"})
    assert boxes == [("b", 30, 5, 40, 15), ("a", 10, 10, 20, 20)]


def cabinet():
    camera = Camera()
    projection = PinholeProjection(camera.view_matrix, camera.projection_matrix, camera.width, camera.height)
    enclosure = Enclosure((-0.1, -0.14, 0.01), (0.11, 0.14, 0.13), door_edge=[(0.11, -0.14, 0.13), (0.11, 0.14, 0.13)])
    pose = (np.array([0.4, 0.0, 0.0]), np.eye(3))
    return projection, enclosure, pose


def test_a_box_inside_the_cabinet_is_hidden_behind_its_closed_door():
    projection, enclosure, pose = cabinet()
    cube = box_corners((0.02, 0.02, 0.02), (0.45, 0.0, 0.05))[None]
    door = enclosure.door_edge + pose[0]
    extents, _ = enclosure.visible_extents(cube, pose, projection, door)
    assert len(extents) == 0
    # Without the door, the cube is seen through the opening.
    extents, owner = enclosure.visible_extents(cube, pose, projection, None)
    assert len(extents) == 1 and owner.tolist() == [0]


def test_a_box_beside_the_cabinet_is_whole_and_one_sticking_out_is_cut_at_the_front():
    projection, enclosure, pose = cabinet()
    beside = box_corners((0.02, 0.02, 0.02), (0.45, 0.3, 0.02))
    extents, _ = enclosure.visible_extents(beside[None], pose, projection, None)
    assert np.allclose(extents[0], projection.extent(beside))
    # A board from 0.1 m inside to 0.1 m in front of the opening (x 0.41..0.61).
    board = box_corners((0.1, 0.1, 0.01), (0.51, 0.0, 0.03))
    extents, _ = enclosure.visible_extents(board[None], pose, projection, None)
    whole = projection.extent(board)
    front_part = projection.extent(box_corners((0.05, 0.1, 0.01), (0.56, 0.0, 0.03)))
    # Seen: the part in front of the cabinet, and what the opening shows of the rest.
    merged = np.concatenate([extents[:, :2].min(axis=0), extents[:, 2:].max(axis=0)])
    assert np.allclose(merged[[0, 2, 3]], whole[[0, 2, 3]])
    assert front_part[1] > merged[1] > whole[1]


@pytest.mark.parametrize("env_id", ["PlaceSameColor-v0", "CleanupDesk-v0"])
def test_a_projected_scene_steps_without_rendering_and_renders_on_request(env_id, monkeypatch):
    env = gymnasium.make(env_id, boxes="projected", render_size=(160, 120))
    try:
        scene = env.unwrapped._scene
        renders = []
        original = scene.render
        monkeypatch.setattr(scene, "render", lambda: renders.append(1) or original())
        _, info = env.reset(seed=3)
        _, _, _, _, info = env.step(env.unwrapped.expert_action())
        assert len(info["detections"]) == env.unwrapped.frames_per_step and info["succeeded"]
        assert renders == []
        image = env.render()
        assert image.shape == (120, 160, 3) and renders == [1]
        # The scene has not moved since: the image is kept.
        assert np.array_equal(env.render(), image) and renders == [1]
        # The next skill moves an object: the next image is rendered anew.
        env.step(env.unwrapped.expert_action())
        assert not np.array_equal(env.render(), image) and renders == [1, 1]
    finally:
        env.close()


def test_an_unknown_box_source_is_refused():
    with pytest.raises(ValueError, match="boxes must be one of"):
        gymnasium.make("MakeLine-v0", boxes="lidar")
