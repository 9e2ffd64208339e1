"""The *inside* relation's affordance in Python: what the reference program

    def satisfied(boxes):
        c = boxes["<reference>"]
        return shrink(c, 0.2 * c.width, 0.2 * c.height)

gives in the affordance language (``unsatisfied`` left out, so it is
``workspace() - satisfied(boxes)``), evaluated as ``crates/affordance`` evaluates it:
the distances ``d0``/``d1`` of the target box's centre from the unsatisfied and the
satisfied region, over the image diagonal, 0 inside a region (edges included).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# A rectangle (x1, y1, x2, y2) in pixels, closed.
Rect = tuple[float, float, float, float]

#: The program a client sends for "<target> is inside <reference>".
INSIDE_PROGRAM = (
    'def satisfied(boxes):\n    c = boxes["{reference}"]\n    return shrink(c, 0.2 * c.width, 0.2 * c.height)\n'
)


def inside_program(reference: str) -> str:
    return INSIDE_PROGRAM.format(reference=reference)


def _inset(lo: float, hi: float, d: float) -> tuple[float, float]:
    a, b = lo + d, hi - d
    if a <= b:
        return a, b
    mid = 0.5 * (lo + hi)
    return mid, mid


def shrink(box: Rect, dx: float, dy: float) -> Rect:
    """``shrink(b, dx, dy)``: edges moved inwards; edges that would cross meet at the
    centre."""
    x1, x2 = _inset(box[0], box[2], dx)
    y1, y2 = _inset(box[1], box[3], dy)
    return (x1, y1, x2, y2)


def _degenerate(r: Rect) -> bool:
    return r[0] >= r[2] or r[1] >= r[3]


def _intersection(a: Rect, b: Rect) -> Rect | None:
    x1, y1 = max(a[0], b[0]), max(a[1], b[1])
    x2, y2 = min(a[2], b[2]), min(a[3], b[3])
    return (x1, y1, x2, y2) if x1 <= x2 and y1 <= y2 else None


def subtract(a: Rect, b: Rect) -> list[Rect]:
    """``closure(a \\ b)`` as up to four pieces: left and right slabs of ``a``'s full
    height, top and bottom slabs over the x-range shared with ``b``."""
    apart = a[2] < b[0] or a[0] > b[2] or a[3] < b[1] or a[1] > b[3]
    common = _intersection(a, b)
    negligible = not _degenerate(a) and (common is None or _degenerate(common))
    if apart or negligible:
        return [a]
    pieces = []
    if a[0] < b[0]:
        pieces.append((a[0], a[1], min(a[2], b[0]), a[3]))
    if a[2] > b[2]:
        pieces.append((max(a[0], b[2]), a[1], a[2], a[3]))
    mx1, mx2 = max(a[0], b[0]), min(a[2], b[2])
    if mx1 <= mx2:
        if a[1] < b[1]:
            pieces.append((mx1, a[1], mx2, min(a[3], b[1])))
        if a[3] > b[3]:
            pieces.append((mx1, max(a[1], b[3]), mx2, a[3]))
    return pieces


def distance(rects: list[Rect], x: float, y: float) -> float | None:
    """Distance from (x, y) to the nearest rectangle, 0 inside; ``None`` for no
    rectangles."""
    best = None
    for x1, y1, x2, y2 in rects:
        dx = max(x1 - x, x - x2, 0.0)
        dy = max(y1 - y, y - y2, 0.0)
        d2 = dx * dx + dy * dy
        best = d2 if best is None or d2 < best else best
    return None if best is None else math.sqrt(best)


@dataclass(frozen=True)
class InsideAffordance:
    """``d0``, ``d1`` of one *inside* subgoal in a ``width`` x ``height`` image."""

    width: float
    height: float

    @property
    def diagonal(self) -> float:
        return math.hypot(self.width, self.height)

    def distances(self, target: Rect, reference: Rect) -> tuple[float, float] | None:
        """``(d0, d1)``, or ``None`` when the program has no value (an empty region)."""
        w, h = reference[2] - reference[0], reference[3] - reference[1]
        satisfied = shrink(reference, 0.2 * w, 0.2 * h)
        unsatisfied = subtract((0.0, 0.0, self.width, self.height), satisfied)
        cx, cy = 0.5 * (target[0] + target[2]), 0.5 * (target[1] + target[3])
        d1 = distance([satisfied], cx, cy)
        d0 = distance(unsatisfied, cx, cy)
        if d0 is None or d1 is None:
            return None
        inv = 1.0 / self.diagonal
        d0, d1 = d0 * inv, d1 * inv
        if not (math.isfinite(d0) and math.isfinite(d1)):
            return None
        return d0, d1


def _inset_many(lo: np.ndarray, hi: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a, b = lo + d, hi - d
    crossed = a > b
    if crossed.any():
        mid = 0.5 * (lo + hi)
        a, b = np.where(crossed, mid, a), np.where(crossed, mid, b)
    return a, b


def inside_distances(
    targets: np.ndarray, references: np.ndarray, width, height, inv_diagonal
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``InsideAffordance.distances`` for M subgoals at once: ``targets`` and
    ``references`` are M x 4 boxes (x1, y1, x2, y2), ``width``, ``height`` and
    ``inv_diagonal`` (``1 / hypot(width, height)``) scalars or one per row. Returns
    ``(d0, d1, valid)``; where ``valid`` is False the program has no value (the scalar
    function's ``None``) and ``d0``, ``d1`` mean nothing. Every distance is computed with
    the scalar function's operations in its order, so the values agree exactly."""
    rx1, ry1, rx2, ry2 = references.T
    # satisfied = shrink(reference, 0.2 w, 0.2 h)
    sx1, sx2 = _inset_many(rx1, rx2, 0.2 * (rx2 - rx1))
    sy1, sy2 = _inset_many(ry1, ry2, 0.2 * (ry2 - ry1))
    cx = 0.5 * (targets[:, 0] + targets[:, 2])
    cy = 0.5 * (targets[:, 1] + targets[:, 3])
    zero = np.zeros_like(cx)
    width = np.broadcast_to(np.asarray(width, dtype=np.float64), cx.shape)
    height = np.broadcast_to(np.asarray(height, dtype=np.float64), cx.shape)

    # unsatisfied = subtract(workspace, satisfied): the whole workspace when the two do
    # not overlap with an area, else up to four slabs around the satisfied region (left
    # and right of full height, top and bottom over the shared x-range).
    mx1, mx2 = np.maximum(zero, sx1), np.minimum(width, sx2)
    my1, my2 = np.maximum(zero, sy1), np.minimum(height, sy2)
    apart = (width < sx1) | (zero > sx2) | (height < sy1) | (zero > sy2)
    cut = ~(apart | (mx1 >= mx2) | (my1 >= my2))
    # Rows: the workspace, the four slabs, the satisfied region.
    x1 = np.stack((zero, zero, mx2, mx1, mx1, sx1))
    x2 = np.stack((width, np.minimum(width, sx1), width, mx2, mx2, sx2))
    y1 = np.stack((zero, zero, zero, zero, my2, sy1))
    y2 = np.stack((height, height, height, np.minimum(height, sy1), height, sy2))
    # The right slab starts at max(0, x2) = mx2 unless it is empty; the bottom slab at
    # max(0, y2) = my2 likewise (where it is used, the satisfied region is inside).
    x1[2] = np.maximum(zero, sx2)
    y1[4] = np.maximum(zero, sy2)
    present = np.stack((~cut, cut & (zero < sx1), cut & (width > sx2), cut & (zero < sy1), cut & (height > sy2)))
    dx = np.maximum(np.maximum(x1 - cx, cx - x2), 0.0)
    dy = np.maximum(np.maximum(y1 - cy, cy - y2), 0.0)
    squared = dx * dx + dy * dy
    best = np.where(present, squared[:5], np.inf).min(axis=0)
    inv_diagonal = np.asarray(inv_diagonal, dtype=np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        d0 = np.sqrt(best) * inv_diagonal
        d1 = np.sqrt(squared[5]) * inv_diagonal
    valid = present.any(axis=0) & np.isfinite(d0) & np.isfinite(d1)
    return d0, d1, valid
