"""Noise a real tracker and VLM bring, applied to recorded frames at evaluation time.

Every draw comes from a generator seeded by (noise level, scene, trajectory), so a
level perturbs a trajectory the same way for every method and on every run.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass

import numpy as np

from .dataset import Box


@dataclass(frozen=True)
class NoiseLevel:
    """What goes wrong, and how often."""

    name: str
    jitter_px: float = 0.0
    """Standard deviation of Gaussian noise added to each box coordinate, pixels."""
    dropout: float = 0.0
    """Probability that one object is missing from one frame (occlusion)."""
    frame_miss: float = 0.0
    """Probability that a whole frame has no detections (the tracker lost it)."""
    label_swap: float = 0.0
    """Probability that two objects of a frame swap their labels."""
    vqa_error: float = 0.0
    """Probability that a yes/no answer of the VLM is wrong (h0, and every answer of
    the per-frame VLM-score baseline)."""
    false_frame: float = 0.0
    """Probability per object and frame that the tracker reports one wrong box: it
    latches onto a neighbour for a frame, or onto clutter elsewhere in the image."""
    drift: float = 0.0
    """Probability per object and frame that its box starts to drift: it slides off
    the object at a few pixels per frame for several frames, then snaps back."""
    swap: float = 0.0
    """Probability per frame that two objects' identities swap, and stay swapped for
    several frames (the tracker confused them as they passed)."""
    occlusion: float = 0.0
    """Probability per object and frame that it goes missing for a run of frames."""
    run_frames: tuple[int, int] = (3, 8)
    """How long a drift, a swap or an occlusion lasts, frames (inclusive range)."""

    def describe(self) -> str:
        parts = [
            f"VQA error {self.vqa_error:.0%}" if self.vqa_error else "",
            f"{self.dropout:.0%} dropout" if self.dropout else "",
            f"{self.jitter_px:g} px jitter" if self.jitter_px else "",
            f"{self.frame_miss:.0%} frame misses" if self.frame_miss else "",
            f"{self.label_swap:.0%} label swaps" if self.label_swap else "",
            f"{self.false_frame:.0%} lone false boxes" if self.false_frame else "",
            f"{self.drift:.1%} drifts" if self.drift else "",
            f"{self.swap:.1%} lasting identity swaps" if self.swap else "",
            f"{self.occlusion:.0%} occlusion runs" if self.occlusion else "",
            f"runs of {self.run_frames[0]}–{self.run_frames[1]} frames" if self.correlated else "",
        ]
        return ", ".join(p for p in parts if p) or "no noise"

    @property
    def correlated(self) -> bool:
        return bool(self.drift or self.swap or self.occlusion)

    def as_dict(self) -> dict:
        return asdict(self)


LEVELS = {
    level.name: level
    for level in (
        NoiseLevel("clean"),
        NoiseLevel("paper-like", jitter_px=2.0, dropout=0.10, vqa_error=0.20),
        NoiseLevel("hard", jitter_px=4.0, dropout=0.20, frame_miss=0.05, label_swap=0.02, vqa_error=0.30),
        NoiseLevel(
            "tracker-like",
            jitter_px=2.0,
            dropout=0.05,
            vqa_error=0.20,
            false_frame=0.03,
            drift=0.01,
            swap=0.005,
            occlusion=0.02,
        ),
    )
}
"""The levels the harness runs by default. ``paper-like`` is the goal's setting (VQA
error 20 %, 10 % dropout, 2 px jitter); ``tracker-like`` has the errors of a real
tracker, which are correlated in time: drifting boxes, lasting identity swaps,
occlusion runs, and lone false boxes."""


def rng_for(level: NoiseLevel, scene: str, trajectory: int, stream: str) -> np.random.Generator:
    """An independent generator per (level, scene, trajectory, purpose)."""
    key = [zlib.crc32(level.name.encode()), zlib.crc32(scene.encode()), trajectory, zlib.crc32(stream.encode())]
    return np.random.default_rng(key)


def jitter_box(box: Box, sigma: float, rng: np.random.Generator, size: tuple[int, int]) -> Box:
    """``box`` with each coordinate moved by N(0, sigma^2), kept inside the image and at
    least one pixel wide and high."""
    label, *coords = box
    if sigma <= 0.0:
        return box
    x1, y1, x2, y2 = (np.asarray(coords) + rng.normal(0.0, sigma, 4)).tolist()
    width, height = size
    x1, x2 = sorted((min(max(x1, 0.0), width - 1.0), min(max(x2, 0.0), float(width))))
    y1, y2 = sorted((min(max(y1, 0.0), height - 1.0), min(max(y2, 0.0), float(height))))
    return (label, x1, y1, max(x2, x1 + 1.0), max(y2, y1 + 1.0))


def perturb_frames(
    frames: list[list[Box]], level: NoiseLevel, rng: np.random.Generator, size: tuple[int, int]
) -> list[list[Box]]:
    """The frames as a noisy tracker would report them."""
    tracker = TrackerErrors(level, rng, size)
    noisy = []
    for frame in frames:
        if rng.random() < level.frame_miss:
            noisy.append([])
            continue
        frame = tracker.apply(frame)
        kept = [jitter_box(d, level.jitter_px, rng, size) for d in frame if not rng.random() < level.dropout]
        if len(kept) >= 2 and rng.random() < level.label_swap:
            i, j = rng.choice(len(kept), size=2, replace=False)
            (li, *bi), (lj, *bj) = kept[i], kept[j]
            kept[i], kept[j] = (lj, *bi), (li, *bj)
        noisy.append(kept)
    return noisy


class TrackerErrors:
    """The time-correlated errors of a tracker, as state carried from frame to frame:
    which boxes drift (and by how much so far), which identities are swapped and which
    objects are hidden, each for a run of frames; plus lone false boxes. A level
    without them returns the frames unchanged and draws nothing."""

    def __init__(self, level: NoiseLevel, rng: np.random.Generator, size: tuple[int, int]):
        self.level, self.rng, self.size = level, rng, size
        self.active = level.correlated or level.false_frame > 0
        self.drifts: dict[str, tuple[int, float, float, float, float]] = {}
        """label -> (frames left, dx, dy per frame, offset x, offset y so far)."""
        self.hidden: dict[str, int] = {}
        self.swapped: tuple[str, str, int] | None = None

    def _run_length(self) -> int:
        low, high = self.level.run_frames
        return int(self.rng.integers(low, high + 1))

    def apply(self, frame: list[Box]) -> list[Box]:
        if not self.active or not frame:
            return frame
        level, rng = self.level, self.rng
        labels = [d[0] for d in frame]
        if self.swapped is None and len(frame) >= 2 and rng.random() < level.swap:
            i, j = rng.choice(len(frame), size=2, replace=False)
            self.swapped = (labels[i], labels[j], self._run_length())
        out = []
        for label, *box in frame:
            if label not in self.hidden and rng.random() < level.occlusion:
                self.hidden[label] = self._run_length()
            if label in self.hidden:
                continue
            if label not in self.drifts and rng.random() < level.drift:
                angle = rng.uniform(0.0, 2.0 * np.pi)
                speed = rng.uniform(2.0, 5.0)
                self.drifts[label] = (self._run_length(), speed * np.cos(angle), speed * np.sin(angle), 0.0, 0.0)
            if label in self.drifts:
                left, dx, dy, ox, oy = self.drifts[label]
                ox, oy = ox + dx, oy + dy
                self.drifts[label] = (left, dx, dy, ox, oy)
                box = [box[0] + ox, box[1] + oy, box[2] + ox, box[3] + oy]
            if rng.random() < level.false_frame:
                box = self._false_box(label, box, frame)
            out.append((label, *self._inside(box)))
        if self.swapped is not None:
            a, b, _ = self.swapped
            out = [(b if lbl == a else a if lbl == b else lbl, *bx) for lbl, *bx in out]
        self._advance()
        return out

    def _false_box(self, label: str, box: list[float], frame: list[Box]) -> list[float]:
        """A neighbour's box, or a box of the object's size on clutter elsewhere."""
        others = [d for d in frame if d[0] != label]
        if others and self.rng.random() < 0.5:
            return list(others[int(self.rng.integers(len(others)))][1:])
        w, h = box[2] - box[0], box[3] - box[1]
        width, height = self.size
        x = self.rng.uniform(0.0, max(width - w, 1.0))
        y = self.rng.uniform(0.0, max(height - h, 1.0))
        return [x, y, x + w, y + h]

    def _inside(self, box: list[float]) -> tuple[float, float, float, float]:
        width, height = self.size
        x1, y1, x2, y2 = box
        x1, x2 = min(max(x1, 0.0), width - 1.0), min(max(x2, 1.0), float(width))
        y1, y2 = min(max(y1, 0.0), height - 1.0), min(max(y2, 1.0), float(height))
        return (x1, y1, max(x2, x1 + 1.0), max(y2, y1 + 1.0))

    def _advance(self) -> None:
        self.hidden = {k: v - 1 for k, v in self.hidden.items() if v > 1}
        self.drifts = {k: (v[0] - 1, *v[1:]) for k, v in self.drifts.items() if v[0] > 1}
        if self.swapped is not None:
            a, b, left = self.swapped
            self.swapped = (a, b, left - 1) if left > 1 else None


def perturb_initial(
    initial: list[Box], level: NoiseLevel, rng: np.random.Generator, size: tuple[int, int]
) -> list[Box]:
    """The first frame's boxes: jittered only. The first frame is the one the objects
    are found in (the VLM names them, the tracker is prompted on them), so nothing of
    it is missing or mislabelled."""
    return [jitter_box(d, level.jitter_px, rng, size) for d in initial]


def wrong_answers(truth: np.ndarray, error: float, rng: np.random.Generator) -> np.ndarray:
    """``truth`` (booleans, any shape) with each answer flipped with probability ``error``."""
    return np.logical_xor(truth, rng.random(truth.shape) < error)
