"""Boxes projected from the scenes' geometry lie where the recorded mask boxes are.

The recorded trajectories are replayed with ``boxes="projected"`` (the policies and
the scene's motion do not depend on how boxes are made, so the replay passes through
the recorded poses) and every box is compared with the recorded one. A projected box
is the whole object where the mask holds its visible pixels: a cube partly behind a
bowl's rim or a drawer's wall differs by the hidden part (a cube in the drawer, for
most of a CleanupDesk trajectory, is 6 px taller than its visible part), so some
boxes per scene are allowed to be further off, none by more than a cube's size."""

from __future__ import annotations

import numpy as np
import pytest

from bench.accuracy.dataset import load_scene
from bench.accuracy.frame_ground_truth import with_frame_ground_truth
from bench.accuracy.generate import record_index, scene_class
from t2reward.envs import SCENES


def replayed(generator: dict) -> list[int]:
    """Three expert, two random and the do/undo trajectory of a scene's dataset."""
    expert, trajectories = generator["expert"], generator["trajectories"]
    return [0, 1, 2, expert, expert + 1, trajectories]


NEAR_PX = 3
SHARE_NEAR = 0.85
FAR_PX = 30
"""A cube's projected height at 640 x 480 is about 30 px."""


@pytest.mark.parametrize("scene", list(SCENES))
def test_projected_boxes_lie_within_a_few_pixels_of_the_recorded_mask_boxes(scene):
    stored = load_scene(scene)
    g = stored.generator
    env = with_frame_ground_truth(scene_class(scene))(boxes="projected", settle_frames=g["settle_frames"])
    errors, missing, extra = [], 0, 0
    try:
        for index in replayed(g):
            again = record_index(env, scene, g["seed"], index, g["trajectories"], g["expert"], g["random_rate"])
            recorded = stored.trajectories[index]
            assert again.actions == recorded.actions and again.truth == recorded.truth
            for mine, theirs in zip([again.initial, *again.frames], [recorded.initial, *recorded.frames]):
                boxes = {d[0]: np.array(d[1:]) for d in mine}
                for label, *box in theirs:
                    if label not in boxes:
                        missing += 1
                        continue
                    errors.append(np.abs(boxes.pop(label) - np.array(box)).max())
                extra += len(boxes)
    finally:
        env.close()
    errors = np.array(errors)
    assert missing == 0, f"{missing} recorded boxes were not projected"
    # A projected object that the mask missed: one hidden entirely (not modelled).
    assert extra <= 0.01 * len(errors), f"{extra} projected boxes have no recorded box"
    near = np.mean(errors <= NEAR_PX)
    assert near >= SHARE_NEAR, f"{near:.3f} of {len(errors)} boxes within {NEAR_PX} px"
    assert errors.max() <= FAR_PX, f"a box {errors.max()} px off"
