"""Ground-truth spatial relations between objects, decided on world positions.

These give ``info["subgoals_gt"]``: the simulator's answer to the sentences of
docs/demo-tasks.md, which the service estimates from image boxes alone."""

from __future__ import annotations

import numpy as np

from .tabletop_scene import CUBE_SIZE

RESTING_TOLERANCE = 0.01
"""How far (m) a cube's centre may be from a resting height and still rest there."""


def rests_at(position: np.ndarray, support_height: float) -> bool:
    """The cube's bottom face is on a surface at ``support_height``."""
    return abs(position[2] - (support_height + CUBE_SIZE / 2.0)) <= RESTING_TOLERANCE


def inside_bowl(cube: np.ndarray, bowl: np.ndarray, inner_radius: float, floor_height: float) -> bool:
    """The cube rests on the bowl's floor (not on another cube in it, not above it)."""
    horizontal = np.linalg.norm(cube[:2] - bowl[:2])
    return bool(horizontal <= inner_radius - CUBE_SIZE / 2.0) and rests_at(cube, bowl[2] + floor_height)


def on_flat(cube: np.ndarray, centre: np.ndarray, half_extent: float, floor_height: float) -> bool:
    """The cube rests on a flat square surface (a tray) centred at ``centre``."""
    inside = bool(np.all(np.abs(cube[:2] - centre[:2]) <= half_extent - CUBE_SIZE / 2.0))
    return inside and rests_at(cube, centre[2] + floor_height)


def on_top_of(upper: np.ndarray, lower: np.ndarray) -> bool:
    """``upper`` sits directly on ``lower`` (cubes)."""
    aligned = np.linalg.norm(upper[:2] - lower[:2]) <= 0.25 * CUBE_SIZE
    return bool(aligned and abs(upper[2] - lower[2] - CUBE_SIZE) <= RESTING_TOLERANCE)


def left_of(left: np.ndarray, right: np.ndarray, gap_range: tuple[float, float] = (1.1, 2.5)) -> bool:
    """``left`` stands next to ``right`` on its left (world -y, image left), on one line
    parallel to the image rows, both on the table; the centre distance is between
    ``gap_range`` cube edges."""
    dy = right[1] - left[1]
    level = abs(right[0] - left[0]) <= 0.5 * CUBE_SIZE
    return bool(
        level
        and gap_range[0] * CUBE_SIZE <= dy <= gap_range[1] * CUBE_SIZE
        and rests_at(left, 0.0)
        and rests_at(right, 0.0)
    )
