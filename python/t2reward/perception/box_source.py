"""``BoxSource``: what turns an episode's RGB frames into object boxes.

The service scores an episode from per-frame object boxes. The tabletop scenes and the
kitchen report boxes taken from the simulator's own segmentation, which a real robot
does not have; the paper takes them from SAM 2 run on the camera's video. A box source
is the piece between the two: seeded with the first frame and that frame's boxes (what
``OpenEpisode`` gets, from a detector, a person or the simulator), it follows the
objects through the frames that come after. ``t2reward.perception.PixelBoxes`` puts one
under ``T2RewardWrapper`` in place of the env's own boxes.

A box source speaks the package's detection form, the one the scenes report and
``t2reward.convert`` sends: ``(label, x1, y1, x2, y2)`` in pixels, x2 and y2 exclusive
(``t2reward.envs.bounding_boxes.Detection``). An object the source has lost is left out
of a frame's list; the service treats an absent object as unobserved in that frame,
not as moved.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from ..envs.bounding_boxes import Detection

__all__ = ["BoxSource", "Detection", "clip_box"]


@runtime_checkable
class BoxSource(Protocol):
    """Boxes for a stream of RGB frames (HxWx3 uint8), one call per frame."""

    def start(self, rgb: np.ndarray, detections: Sequence[Detection]) -> list[Detection]:
        """Seeds the source with an episode's first frame and the boxes of the objects
        in it, forgetting any earlier episode; returns that frame's boxes as the source
        reports them (the seeds it could take, or its own boxes for them)."""
        ...

    def update(self, rgb: np.ndarray) -> list[Detection]:
        """The boxes of the seeded objects in the next frame; an object not found is
        absent."""
        ...


def clip_box(label: str, x1: float, y1: float, x2: float, y2: float, width: int, height: int) -> Detection | None:
    """The box in whole pixels, cut to a ``width`` x ``height`` image; None when nothing
    of it is left inside."""
    left, top = max(0, int(round(x1))), max(0, int(round(y1)))
    right, bottom = min(int(width), int(round(x2))), min(int(height), int(round(y2)))
    if right <= left or bottom <= top:
        return None
    return (label, left, top, right, bottom)
