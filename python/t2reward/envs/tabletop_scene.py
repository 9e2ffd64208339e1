"""One headless pybullet world holding a scene's objects, rendered by TinyRenderer.

The scenes are kinematic: objects are moved by setting their poses along simple
paths (no dynamics are stepped), so a primitive skill always does exactly what it
says and runs fast on a CPU."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from .bounding_boxes import Detection, boxes_from_mask
from .bowl_mesh import BowlShape
from .cabinet_urdf import CabinetShape
from .camera import Camera
from .colors import rgba
from .projected_boxes import (
    Enclosure,
    PinholeProjection,
    box_corners,
    cover_stacked,
    project_boxes,
    rotation_from_quaternion,
)

CUBE_SIZE = 0.04
"""Edge of every cube, metres (CLIPort's blocks)."""

TABLE_RGBA = (0.32, 0.30, 0.28, 1.0)
TABLE_EXTENT = ((0.15, 0.85), (-0.6, 0.6))
"""The table top: the workspace and a margin. TinyRenderer's cost grows with the
pixels a surface covers, so the table ends there instead of an infinite plane."""


@dataclass(frozen=True)
class TrayShape:
    """A flat tray: a thin board with a low rim; origin at the centre of its bottom."""

    size: float = 0.22
    board: float = 0.01
    rim_height: float = 0.015
    rim: float = 0.008

    @property
    def floor_height(self) -> float:
        return self.board


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered image and the boxes of the labelled objects visible in it."""

    rgb: np.ndarray
    detections: list[Detection]


def segment_value(body: int, link: int = -1) -> int:
    """pybullet's segmentation value for a body's link with OBJECT_AND_LINKINDEX."""
    return body + ((link + 1) << 24)


class TabletopScene:
    """A pybullet DIRECT client with a table, labelled objects and a camera."""

    def __init__(self, camera: Camera):
        self.camera = camera
        self._client = p.connect(p.DIRECT)
        self._labels: dict[int, str] = {}
        self._hulls: dict[int, np.ndarray] = {}
        """Hull points of each labelled part, in its body's (or link's) frame."""
        self._box_hulls: set[int] = set()
        """Parts whose hull is made of boxes (8 corners each, in order)."""
        self._enclosures: dict[int, Enclosure] = {}
        """Cabinets by body: what is inside them is hidden."""
        self._view = camera.view_matrix
        self._projection = camera.projection_matrix
        self._pinhole = PinholeProjection(self._view, self._projection, camera.width, camera.height)
        (x0, x1), (y0, y1) = TABLE_EXTENT
        table = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=[(x1 - x0) / 2, (y1 - y0) / 2, 0.005],
            rgbaColor=list(TABLE_RGBA),
            physicsClientId=self._client,
        )
        self.table = p.createMultiBody(
            0.0, -1, table, [(x0 + x1) / 2, (y0 + y1) / 2, -0.005], physicsClientId=self._client
        )

    @property
    def closed(self) -> bool:
        return self._client < 0

    def close(self) -> None:
        if self._client >= 0:
            p.disconnect(physicsClientId=self._client)
            self._client = -1

    @property
    def labels(self) -> list[str]:
        """The labels objects are reported under, in the order they were added."""
        return list(dict.fromkeys(self._labels.values()))

    def labelled_positions(self) -> dict[str, np.ndarray]:
        """World position of every labelled body (its base; a labelled link reports
        the position of its body's base)."""
        return {name: self.position(value & ((1 << 24) - 1)) for value, name in self._labels.items()}

    def label(self, body: int, name: str, link: int = -1, hull: np.ndarray | None = None) -> None:
        """Reports ``body``'s ``link`` as ``name`` in detections. ``hull`` holds points
        (in the link's frame) whose convex hull is the part's shape, for boxes made
        without rendering; without it, the corners of the part's visual boxes."""
        value = segment_value(body, link)
        self._labels[value] = name
        if hull is None:
            self._hulls[value] = self._visual_box_corners(body, link)
            self._box_hulls.add(value)
        else:
            self._hulls[value] = np.asarray(hull, dtype=float)

    def _visual_box_corners(self, body: int, link: int) -> np.ndarray:
        corners = []
        for shape in p.getVisualShapeData(body, physicsClientId=self._client):
            if shape[1] != link:
                continue
            if shape[2] != p.GEOM_BOX:
                raise ValueError(f"body {body} link {link}: give the hull of a non-box visual shape")
            rotation = rotation_from_quaternion(shape[6])
            corners.append(box_corners(np.asarray(shape[3]) / 2.0) @ rotation.T + np.asarray(shape[5]))
        if not corners:
            raise ValueError(f"body {body} link {link} has no visual shape")
        return np.concatenate(corners)

    def add_cube(self, label: str, color: str) -> int:
        half = [CUBE_SIZE / 2.0] * 3
        visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba(color), physicsClientId=self._client)
        body = p.createMultiBody(0.0, -1, visual, [0.0, 0.0, CUBE_SIZE / 2.0], physicsClientId=self._client)
        self.label(body, label)
        return body

    def add_bowl(self, label: str, color: str, shape: BowlShape) -> int:
        # pybullet reads the mesh when the shape is made, so the file can go at once.
        with tempfile.TemporaryDirectory(prefix="t2reward-bowl-") as tmp:
            mesh = Path(tmp) / "bowl.obj"
            mesh.write_text(shape.to_obj())
            visual = p.createVisualShape(
                p.GEOM_MESH, fileName=str(mesh), rgbaColor=rgba(color), physicsClientId=self._client
            )
        body = p.createMultiBody(0.0, -1, visual, [0.0, 0.0, 0.0], physicsClientId=self._client)
        self.label(body, label, hull=np.unique(shape.triangles().reshape(-1, 3), axis=0))
        return body

    def add_tray(self, label: str, color: str, shape: TrayShape) -> int:
        s, b, rh, r = shape.size, shape.board, shape.rim_height, shape.rim
        boxes = [
            ((s / 2, s / 2, b / 2), (0.0, 0.0, b / 2)),
            ((s / 2, r / 2, rh / 2), (0.0, (s - r) / 2, b + rh / 2)),
            ((s / 2, r / 2, rh / 2), (0.0, -(s - r) / 2, b + rh / 2)),
            ((r / 2, s / 2, rh / 2), ((s - r) / 2, 0.0, b + rh / 2)),
            ((r / 2, s / 2, rh / 2), (-(s - r) / 2, 0.0, b + rh / 2)),
        ]
        colour = rgba(color)
        visual = p.createVisualShapeArray(
            shapeTypes=[p.GEOM_BOX] * len(boxes),
            halfExtents=[list(h) for h, _ in boxes],
            visualFramePositions=[list(o) for _, o in boxes],
            rgbaColors=[colour] * len(boxes),
            physicsClientId=self._client,
        )
        body = p.createMultiBody(0.0, -1, visual, [0.0, 0.0, 0.0], physicsClientId=self._client)
        self.label(body, label)
        return body

    def add_cabinet(self, drawer_label: str, shape: CabinetShape, position: tuple[float, float]) -> int:
        """A fixed cabinet whose drawer (link 0, joint 0) is labelled ``drawer_label``."""
        with tempfile.TemporaryDirectory(prefix="t2reward-cabinet-") as tmp:
            urdf = Path(tmp) / "cabinet.urdf"
            urdf.write_text(shape.to_urdf())
            body = p.loadURDF(
                str(urdf), [position[0], position[1], 0.0], useFixedBase=True, physicsClientId=self._client
            )
        self.label(body, drawer_label, link=0)
        t = shape.panel
        # The top edge of the drawer's front panel (cabinet_urdf: from 2 t to h - t).
        door_top = shape.height - t
        door_x = shape.front
        self._enclosures[body] = Enclosure(
            (-(shape.depth / 2.0 - t), -(shape.width / 2.0 - t), t),
            (shape.front, shape.width / 2.0 - t, shape.height - t),
            door_edge=[(door_x, -(shape.width / 2.0 - t), door_top), (door_x, shape.width / 2.0 - t, door_top)],
        )
        return body

    def set_position(self, body: int, position: np.ndarray | tuple[float, float, float]) -> None:
        p.resetBasePositionAndOrientation(
            body, [float(c) for c in position], [0.0, 0.0, 0.0, 1.0], physicsClientId=self._client
        )

    def position(self, body: int) -> np.ndarray:
        pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=self._client)
        return np.asarray(pos, dtype=float)

    def set_joint(self, body: int, joint: int, value: float) -> None:
        p.resetJointState(body, joint, value, physicsClientId=self._client)

    def joint(self, body: int, joint: int) -> float:
        return float(p.getJointState(body, joint, physicsClientId=self._client)[0])

    def _pose(self, value: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a labelled part's frame."""
        body, link = value & ((1 << 24) - 1), (value >> 24) - 1
        if link < 0:
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self._client)
        else:
            state = p.getLinkState(body, link, physicsClientId=self._client)
            pos, orn = state[4], state[5]
        return np.asarray(pos, dtype=float), rotation_from_quaternion(orn)

    def projected_boxes(self) -> list[Detection]:
        """The labelled objects' boxes from their posed hulls, without rendering
        (``projected_boxes`` module: whole objects, occlusion not applied)."""
        extents: dict[int, np.ndarray] = {}
        boxed: dict[int, np.ndarray] = {}
        depths: dict[int, float] = {}
        eye = np.asarray(self.camera.eye, dtype=float)
        for value, hull in self._hulls.items():
            position, rotation = self._pose(value)
            points = hull @ rotation.T + position
            if value in self._box_hulls and len(hull) == 8:
                depths[value] = float(np.linalg.norm(points.mean(axis=0) - eye))
            if self._enclosures and value in self._box_hulls:
                boxed[value] = points.reshape(-1, 8, 3)
            else:
                extents[value] = self._pinhole.extent(points)[None]
        if boxed:
            # The scenes have one cabinet at most; a second would need the pieces the
            # first leaves visible kept in 3D.
            body, enclosure = next(iter(self._enclosures.items()))
            values = list(boxed)
            counts = [len(boxed[v]) for v in values]
            part = np.repeat(np.arange(len(values)), counts)
            own = np.repeat([v == segment_value(body, 0) for v in values], counts)
            seen, owner = enclosure.visible_extents(
                np.concatenate([boxed[v] for v in values]),
                self._pose(segment_value(body)),
                self._pinhole,
                self._door(body, enclosure),
                own,
            )
            for i, value in enumerate(values):
                extents[value] = seen[part[owner] == i]
        cover_stacked(extents, depths)
        return project_boxes(self._pinhole, extents, self._labels)

    def _door(self, body: int, enclosure: Enclosure) -> np.ndarray | None:
        """The cabinet's door edge (its drawer's front panel) in world coordinates."""
        if enclosure.door_edge is None:
            return None
        position, rotation = self._pose(segment_value(body, 0))
        return enclosure.door_edge @ rotation.T + position

    def render(self) -> RenderedFrame:
        width, height, rgba_px, _, mask = p.getCameraImage(
            self.camera.width,
            self.camera.height,
            self._view,
            self._projection,
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            physicsClientId=self._client,
        )
        rgb = np.ascontiguousarray(np.reshape(rgba_px, (height, width, 4))[:, :, :3], dtype=np.uint8)
        mask = np.reshape(mask, (height, width))
        return RenderedFrame(rgb=rgb, detections=boxes_from_mask(mask, self._labels))
