"""``MaskBoxes``: boxes from a segmentation image, as a box source.

A segmentation model (or a simulator's segmentation render) labels every pixel with an
object id; the box of an object is the extent of its pixels. This is what the scenes do
themselves, and ``MaskBoxes`` does it with their own functions
(``t2reward.envs.bounding_boxes.boxes_from_mask`` for pybullet's masks,
``t2reward.envs.kitchen.scene.boxes_from_segmentation`` for MuJoCo's), so the boxes it
reports are the env's boxes to the pixel when it reads the env's segmentation. That
makes it the reference the other sources are measured against, and the adapter for
any model that outputs an id image.

Where the segmentation comes from is the caller's: ``segment`` maps each RGB frame to
its segmentation image, by a model run on the frame, or by rendering the simulator's
segmentation of the state the frame shows (which ignores the frame;
``MaskBoxes.kitchen`` reads the kitchen scene's). The first frame's boxes given to
``start`` are not needed and not used.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..envs.bounding_boxes import MIN_VISIBLE_PIXELS, boxes_from_mask
from .box_source import Detection

Segment = Callable[[np.ndarray], np.ndarray]
"""RGB frame -> its segmentation image."""


class MaskBoxes:
    """A ``BoxSource`` reading boxes from the segmentation ``segment`` gives per frame.

    ``labels`` maps segmentation values to labels, as ``boxes_from_mask`` reads them
    (pybullet: body id plus link index in the high bits; several values may share a
    label). For MuJoCo's HxWx2 segmentation (object id, object type) use
    ``MaskBoxes.mujoco``. An object with fewer than ``min_pixels`` pixels is absent."""

    def __init__(self, segment: Segment, labels: Mapping[int, str], *, min_pixels: int = MIN_VISIBLE_PIXELS):
        self.segment = segment
        self.labels = dict(labels)
        self.min_pixels = int(min_pixels)
        self._mujoco: tuple[np.ndarray, list[str]] | None = None
        """(geom id -> label index, labels) when the segmentations are MuJoCo's."""

    @classmethod
    def mujoco(
        cls,
        segment: Segment,
        lookup: np.ndarray,
        labels: Sequence[str],
        *,
        min_pixels: int = MIN_VISIBLE_PIXELS,
    ) -> MaskBoxes:
        """Boxes from ``mujoco.Renderer`` segmentations (HxWx2: object id, object
        type): ``lookup`` maps geom ids to indices into ``labels``
        (``t2reward.envs.kitchen.scene.label_lookup``). Imports mujoco."""
        from ..envs.kitchen.scene import boxes_from_segmentation  # noqa: F401 - mujoco loads now, not per frame

        source = cls(segment, {}, min_pixels=min_pixels)
        source._mujoco = (np.asarray(lookup), list(labels))
        return source

    @classmethod
    def kitchen(cls, env: Any) -> MaskBoxes:
        """The kitchen scene's own boxes through this source: each frame's boxes from
        ``KitchenScene.segmentation()`` of the scene's current state (the RGB frame is
        not read), with the scene's labels and visibility threshold. ``env`` is the
        scene or a wrapper of it."""
        from ..envs.kitchen.scene import label_lookup

        scene = env.unwrapped
        return cls.mujoco(
            lambda _rgb: scene.segmentation(),
            label_lookup(scene.model, scene.labels),
            scene.labels,
            min_pixels=scene.min_pixels,
        )

    def boxes(self, segmentation: np.ndarray) -> list[Detection]:
        """The boxes of one segmentation image."""
        segmentation = np.asarray(segmentation)
        if self._mujoco is None:
            return boxes_from_mask(segmentation, self.labels, self.min_pixels)
        from ..envs.kitchen.scene import boxes_from_segmentation

        lookup, labels = self._mujoco
        return boxes_from_segmentation(segmentation, lookup, labels, self.min_pixels)

    def start(self, rgb: np.ndarray, detections: Sequence[Detection]) -> list[Detection]:
        return self.update(rgb)

    def update(self, rgb: np.ndarray) -> list[Detection]:
        return self.boxes(self.segment(rgb))
