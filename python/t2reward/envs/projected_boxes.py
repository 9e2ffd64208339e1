"""Object boxes from geometry instead of a rendered mask: each labelled part's hull
points are posed in the world and projected through the camera, so a frame's boxes
cost microseconds where TinyRenderer costs tens of milliseconds.

A projected box is the box of the whole object; a mask box is the box of its visible
pixels. They agree for an object in full view. Two kinds of occlusion the scenes
have are modelled: what lies inside a cabinet (an ``Enclosure``) is seen only
through its opening and above its door, and a cube whose top or bottom is covered
by a nearer cube across its whole width (a tower) loses the covered rows
(``cover_stacked``). Other occlusion (a cube behind a bowl's rim or a drawer's
wall) is not: there the projected box holds the hidden part too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .bounding_boxes import Detection


def box_corners(half_extents: np.ndarray | tuple[float, float, float], centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The 8 corners of an axis-aligned box, (8, 3)."""
    h = np.asarray(half_extents, dtype=float)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    return np.asarray(centre, dtype=float) + signs * h


def rotation_from_quaternion(q: tuple[float, float, float, float]) -> np.ndarray:
    """3 x 3 rotation of a unit quaternion (x, y, z, w), pybullet's order."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class Enclosure:
    """A box-shaped cabinet open at its +x face, whose walls hide what is inside:
    ``lower`` and ``upper`` bound its inside, in its body's frame. What is inside is
    seen only through the opening, and above its door (the drawer's front panel,
    whose top edge is ``door_edge``, two points in the door's frame)."""

    def __init__(self, lower, upper, door_edge=None):
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.door_edge = None if door_edge is None else np.asarray(door_edge, dtype=float)
        (_, y0, z0), (x1, y1, z1) = self.lower, self.upper
        self._opening = np.array([[x1, y, z] for y in (y0, y1) for z in (z0, z1)])

    def visible_extents(
        self,
        boxes: np.ndarray,
        pose: tuple[np.ndarray, np.ndarray],
        projection: PinholeProjection,
        door: np.ndarray | None,
        door_own: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The image extents, (n, 4), of what is seen of boxes ((k, 8, 3) corners in
        world coordinates, aligned with the cabinet), and for each extent the index
        of its box: the part in front of the opening as it is, the part inside
        clipped to the opening (and above ``door``, the door's top edge in world
        coordinates, except for the boxes ``door_own`` marks: the door's own). A box
        not within the opening's width and height is whole."""
        position, rotation = pose
        local = (boxes - position) @ rotation
        eps = 1e-6
        lateral = local[..., 1:]
        within = np.all((lateral >= self.lower[1:] - eps) & (lateral <= self.upper[1:] + eps), axis=(1, 2))
        front = self.upper[0]
        x_min, x_max = local[..., 0].min(axis=1), local[..., 0].max(axis=1)
        index = np.arange(len(boxes))
        pieces = [projection.extents(boxes[~within])]
        owners = [index[~within]]
        # The door hides the lower part of what stands behind it, inside or out.
        door_y = np.full(len(boxes), np.inf)
        if door is not None:
            door_top = projection.pixels(door)[:, 1].min()
            behind = x_max <= ((door - position) @ rotation)[:, 0].min() + eps
            if door_own is not None:
                behind &= ~door_own
            door_y[behind] = door_top
        outside = within & (x_max > front + eps)
        if outside.any():
            part = local[outside].copy()
            part[..., 0] = np.maximum(part[..., 0], front)
            seen = projection.extents(part @ rotation.T + position)
            seen[:, 3] = np.minimum(seen[:, 3], door_y[outside])
            pieces.append(seen)
            owners.append(index[outside])
        inside = within & (x_min < front - eps)
        if inside.any():
            part = local[inside].copy()
            part[..., 0] = np.minimum(part[..., 0], front)
            window = projection.extents((self._opening @ rotation.T + position)[None])[0]
            seen = projection.extents(part @ rotation.T + position)
            seen[:, :2] = np.maximum(seen[:, :2], window[:2])
            seen[:, 2:] = np.minimum(seen[:, 2:], window[2:])
            if door is not None:
                own = np.zeros(len(seen), bool) if door_own is None else door_own[inside]
                seen[~own, 3] = np.minimum(seen[~own, 3], door_top)
            pieces.append(seen)
            owners.append(index[inside])
        extents, owner = np.concatenate(pieces), np.concatenate(owners)
        keep = (extents[:, 2] > extents[:, 0]) & (extents[:, 3] > extents[:, 1])
        return extents[keep], owner[keep]


class PinholeProjection:
    """World points to pixel coordinates with pybullet's view and projection
    matrices (column-major OpenGL), for an image of ``width`` x ``height``."""

    def __init__(self, view: tuple[float, ...], projection: tuple[float, ...], width: int, height: int):
        v = np.asarray(view, dtype=float).reshape(4, 4).T
        pr = np.asarray(projection, dtype=float).reshape(4, 4).T
        self._matrix = pr @ v
        self.width = int(width)
        self.height = int(height)

    def pixels(self, points: np.ndarray) -> np.ndarray:
        """(n, 2) pixel coordinates (x right, y down) of (n, 3) world points."""
        clip = points @ self._matrix[:3, :3].T + self._matrix[:3, 3]
        w = points @ self._matrix[3, :3] + self._matrix[3, 3]
        x = (clip[:, 0] / w + 1.0) * (self.width / 2.0)
        y = (1.0 - clip[:, 1] / w) * (self.height / 2.0)
        return np.stack([x, y], axis=1)

    def extent(self, points: np.ndarray) -> np.ndarray:
        """(x_min, y_min, x_max, y_max) of the points' projection, in pixels."""
        px = self.pixels(points)
        return np.concatenate([px.min(axis=0), px.max(axis=0)])

    def extents(self, boxes: np.ndarray) -> np.ndarray:
        """(k, 4) extents of (k, m, 3) point groups."""
        k, m = boxes.shape[:2]
        px = self.pixels(boxes.reshape(-1, 3)).reshape(k, m, 2)
        return np.concatenate([px.min(axis=1), px.max(axis=1)], axis=1)

    def box(self, extent: np.ndarray) -> tuple[int, int, int, int] | None:
        """The pixel box (x1, y1, x2, y2; x2, y2 exclusive, like a mask box) of an
        extent, clipped to the image; None when it is out of view.

        The edges are rounded as pybullet's TinyRenderer fills pixels (measured on
        the scenes: a mask box's columns start at the ceiling of the leftmost x and
        end before the ceiling of the rightmost; its rows run from the floor of the
        top y to before the floor of the bottom y)."""
        x1, y1, x2, y2 = (float(v) for v in extent)
        bx1 = max(0, math.ceil(x1))
        by1 = max(0, math.floor(y1))
        bx2 = min(self.width, math.ceil(x2))
        by2 = min(self.height, math.floor(y2))
        if bx2 <= bx1 or by2 <= by1:
            return None
        return bx1, by1, bx2, by2


COVER_TOLERANCE_PX = 0.0


def cover_stacked(extents: dict[int, np.ndarray], depths: dict[int, float]) -> None:
    """Takes from each single-piece extent the rows a nearer one covers across its
    whole width at its top or bottom end (in place); one covered entirely is emptied.
    ``depths`` holds the distance from the camera of the parts taking part."""
    tol = COVER_TOLERANCE_PX
    parts = [v for v in depths if len(extents[v]) == 1]
    covered = {}
    for a in parts:
        x1, y1, x2, y2 = extents[a][0]
        for b in parts:
            if b == a or depths[b] >= depths[a]:
                continue
            bx1, by1, bx2, by2 = extents[b][0]
            if bx1 > x1 + tol or bx2 < x2 - tol or by2 <= y1 or by1 >= y2:
                continue
            if by1 <= y1 + tol:
                y1 = max(y1, by2)
            elif by2 >= y2 - tol:
                y2 = min(y2, by1)
        covered[a] = np.array([[x1, y1, x2, y2]]) if y2 > y1 else np.zeros((0, 4))
    extents.update(covered)


def project_boxes(
    projection: PinholeProjection,
    extents: Mapping[int, np.ndarray],
    labels: Mapping[int, str],
) -> list[Detection]:
    """One box per label whose parts are in view, in the order of ``labels``;
    ``extents`` holds the image extents, (n, 4), of each part's visible pieces. Parts
    sharing a label are merged, as the mask boxes merge their pixels."""
    by_label: dict[str, list[np.ndarray]] = {}
    for value, label in labels.items():
        if value in extents:
            by_label.setdefault(label, []).append(extents[value])
    detections: list[Detection] = []
    for label, pieces in by_label.items():
        stacked = np.concatenate(pieces) if len(pieces) > 1 else pieces[0] if pieces else None
        if stacked is None or len(stacked) == 0:
            continue
        box = projection.box(np.concatenate([stacked[:, :2].min(axis=0), stacked[:, 2:].max(axis=0)]))
        if box is not None:
            detections.append((label, *box))
    return detections
