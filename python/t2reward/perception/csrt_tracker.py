"""``CsrtTracker``: boxes from RGB frames alone, by OpenCV's CSRT tracker.

This is the box source for an env that has no segmentation to read (a real camera) and
no SAM 2 checkpoint at hand: one CSRT tracker (discriminative correlation filter with
channel and spatial reliability; OpenCV's contrib tracking module) per object, seeded
with the first frame's boxes, each updated on every later frame. It needs nothing but
``opencv-contrib-python-headless`` (the ``sim`` extra), runs on a CPU, and follows an
object that moves a fraction of its size between frames (video, not one frame per
decision: docs/perception.md).

CSRT's own failure signal is weak: on a frame of noise, or when the object has jumped
away, it often still reports success, on whatever lies where the object was or on a
neighbour. So each reported box is also checked against the object's look in the
first frame: the colours of the middle of the box (the part that is the object, not
its background) must mostly be colours of the middle of the seed box. A box that
fails is left out of that frame (the object is unobserved, as when it is hidden); the
tracker goes on, and the object is reported again once its box looks like it again.

A tracker whose CSRT update fails is dropped for the rest of the episode: after a
failed update OpenCV's CSRT state is no longer usable. Nothing is re-seeded: the
source has no detector of its own, so an object it lost stays absent until the next
``start``. ``lost`` names the objects dropped so far.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .box_source import Detection, clip_box

MIN_LOOK_MATCH = 0.5
"""The least fraction of a box's middle whose colours the seed's middle has, for the
box to count as the object."""

COLOR_LEVELS = 8
"""Levels per channel of the colour histogram the look check compares (8 x 8 x 8 bins)."""

SEED_BIN_SHARE = 0.01
"""A colour bin holding less than this share of the seed's middle is not the object's."""


def _cv2() -> Any:
    try:
        import cv2
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise ImportError(
            "CsrtTracker needs OpenCV's contrib modules: pip install 't2reward[sim]' "
            "(or opencv-contrib-python-headless)"
        ) from error
    return cv2


def _csrt_factory(cv2: Any) -> Any:
    """OpenCV's CSRT constructor: ``cv2.TrackerCSRT.create`` (4.5.1 on, 5.x); the
    contrib build is needed, the main opencv-python wheels have no CSRT."""
    tracker = getattr(cv2, "TrackerCSRT", None)
    create = getattr(tracker, "create", None) or getattr(cv2, "TrackerCSRT_create", None)
    if create is None:
        raise ImportError(
            f"OpenCV {cv2.__version__} has no CSRT tracker: install opencv-contrib-python-headless "
            "(the contrib build; opencv-python and opencv-python-headless lack it)"
        )
    return create


def _middle(box: Detection) -> tuple[int, int, int, int]:
    """The middle half of a box (a quarter of its size off each side), at least 1 px."""
    _, x1, y1, x2, y2 = box
    dx, dy = (x2 - x1) // 4, (y2 - y1) // 4
    return x1 + dx, y1 + dy, max(x1 + dx + 1, x2 - dx), max(y1 + dy + 1, y2 - dy)


@dataclass
class _Track:
    label: str
    tracker: Any
    colors: np.ndarray
    """The colour bins of the seed's middle (boolean, COLOR_LEVELS ** 3)."""


class CsrtTracker:
    """A ``BoxSource`` of one OpenCV CSRT tracker per seeded object (see the module
    doc). ``min_look_match`` sets the look check (0 turns it off: every box CSRT
    reports is passed on); ``params``, a ``cv2.TrackerCSRT_Params``, CSRT's own
    settings."""

    def __init__(self, *, min_look_match: float = MIN_LOOK_MATCH, params: Any = None):
        if not 0.0 <= min_look_match <= 1.0:
            raise ValueError(f"min_look_match must be within [0, 1], not {min_look_match}")
        self._cv2 = _cv2()
        self._create = _csrt_factory(self._cv2)
        self.min_look_match = float(min_look_match)
        self.params = params
        self._tracks: list[_Track] = []
        self.lost: list[str] = []
        """Labels whose CSRT update failed this episode, in the order they were lost."""
        self.last_look_match: dict[str, float] = {}
        """Per tracked label the look match of its box in the last frame."""

    def start(self, rgb: np.ndarray, detections: Sequence[Detection]) -> list[Detection]:
        bgr = self._bgr(rgb)
        height, width = bgr.shape[:2]
        self._tracks, self.lost, self.last_look_match = [], [], {}
        seeded = []
        for detection in detections:
            box = clip_box(*detection[:5], width, height)
            if box is None:
                continue
            _, x1, y1, x2, y2 = box
            tracker = self._create() if self.params is None else self._create(self.params)
            tracker.init(bgr, (x1, y1, x2 - x1, y2 - y1))
            self._tracks.append(_Track(box[0], tracker, self._colors(bgr, box) >= SEED_BIN_SHARE))
            seeded.append(box)
        return seeded

    def update(self, rgb: np.ndarray) -> list[Detection]:
        bgr = self._bgr(rgb)
        height, width = bgr.shape[:2]
        boxes, kept = [], []
        for track in self._tracks:
            ok, (x, y, w, h) = track.tracker.update(bgr)
            if not ok:
                self.lost.append(track.label)
                self.last_look_match.pop(track.label, None)
                continue
            kept.append(track)
            box = clip_box(track.label, x, y, x + w, y + h, width, height)
            if box is None:
                self.last_look_match[track.label] = 0.0
                continue
            match = float(self._colors(bgr, box)[track.colors].sum())
            self.last_look_match[track.label] = match
            if match >= self.min_look_match:
                boxes.append(box)
        self._tracks = kept
        return boxes

    @property
    def tracked(self) -> list[str]:
        """Labels still tracked (reported whenever their box passes the look check)."""
        return [t.label for t in self._tracks]

    def _bgr(self, rgb: np.ndarray) -> np.ndarray:
        image = np.asarray(rgb)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] not in (3, 4):
            raise ValueError(f"frames must be HxWx3 (or HxWx4) uint8 RGB, not {image.dtype} {image.shape}")
        return np.ascontiguousarray(image[:, :, 2::-1])

    def _colors(self, bgr: np.ndarray, box: Detection) -> np.ndarray:
        """The share of the box's middle in each colour bin."""
        x1, y1, x2, y2 = _middle(box)
        levels = (bgr[y1:y2, x1:x2].reshape(-1, 3) // (256 // COLOR_LEVELS)).astype(np.intp)
        bins = (levels[:, 0] * COLOR_LEVELS + levels[:, 1]) * COLOR_LEVELS + levels[:, 2]
        counts = np.bincount(bins, minlength=COLOR_LEVELS**3)
        return counts / max(1, counts.sum())
