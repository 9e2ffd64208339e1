"""CleanupDesk-v0: open the drawer, then put the red cube and the blue cube in it.

A cabinet with one drawer (a prismatic joint) stands at the back of the table; a red
and a blue cube stand beside it. The action space is the paper's skill list for
Cleanup-desk (appendix, Action Space), Discrete(5):

    0 PICK RED   1 PICK BLUE   2 PLACE DRAWER   3 PULL HANDLE   4 PUSH HANDLE

PICK lifts a cube (one at a time; a cube in a closed drawer cannot be reached),
PLACE DRAWER puts the held cube into the open drawer (with the drawer closed, the
cube goes back where it was picked from and the skill counts as failed), PULL/PUSH
open and close the drawer (with the gripper empty); what lies in the drawer moves
with it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
from gymnasium import spaces

from . import relations
from .cabinet_urdf import CabinetShape
from .gripper import Gripper
from .layout import normalise_position, sample_separated
from .motion import straight_path
from .subgoal import Subgoal
from .tabletop_env import Primitive, TabletopEnv
from .tabletop_scene import CUBE_SIZE, TabletopScene

CUBES = ("red", "blue")
SKILLS = (("PICK", "red"), ("PICK", "blue"), ("PLACE", "drawer"), ("PULL", "handle"), ("PUSH", "handle"))
CABINET = CabinetShape()
DRAWER_JOINT = 0
DRAWER_SLOTS = [np.array([0.05, -0.06]), np.array([0.05, 0.06])]
"""Where placed cubes go, in the drawer's frame (joint at 0): near its front, so they
are in the part that comes out of the cabinet."""
HOLD_HEIGHT = CABINET.height + 0.08
OPEN_FRACTION = 0.5
"""The drawer counts as open past this fraction of its travel."""
REACHABLE_FRACTION = 0.9
"""The drawer's content can be reached, and cubes placed in it, past this fraction."""


class CleanupDeskEnv(TabletopEnv):
    task = "Open the drawer, then put the red cube and the blue cube in the drawer"
    subgoals = (
        Subgoal("The drawer is open.", "drawer", ("drawer",)),
        Subgoal("The red cube is inside the drawer.", "red cube", ("drawer",)),
        Subgoal("The blue cube is inside the drawer.", "blue cube", ("drawer",)),
    )
    skills = SKILLS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.action_space = spaces.Discrete(len(SKILLS))
        # Per cube xyz, cabinet xy, drawer opening, held cube (one-hot).
        size = 3 * len(CUBES) + 2 + 1 + len(CUBES)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)

    def _build(self, scene: TabletopScene) -> None:
        self._cubes = {c: scene.add_cube(f"{c} cube", c) for c in CUBES}
        self._cabinet = scene.add_cabinet("drawer", CABINET, (0.38, 0.0))
        self._gripper = Gripper()

    def _layout(self, rng: np.random.Generator) -> None:
        cabinet_xy = np.array([rng.uniform(0.33, 0.4), rng.uniform(-0.08, 0.08)])
        self._scene.set_position(self._cabinet, (*cabinet_xy, 0.0))
        self._scene.set_joint(self._cabinet, DRAWER_JOINT, 0.0)
        # Beside the drawer's path, within reach of the camera.
        keep_clear = CABINET.width / 2.0 + 0.06
        spots = sample_separated(
            rng, len(CUBES), (0.45, 0.7), (-0.4, 0.4), 0.1, accept=lambda xy: abs(xy[1] - cabinet_xy[1]) >= keep_clear
        )
        for colour, xy in zip(CUBES, spots):
            self._scene.set_position(self._cubes[colour], (*xy, CUBE_SIZE / 2.0))
        self._gripper.clear()

    # --- state ------------------------------------------------------------------

    def _position(self, colour: str) -> np.ndarray:
        return self._scene.position(self._cubes[colour])

    @property
    def _opening(self) -> float:
        return self._scene.joint(self._cabinet, DRAWER_JOINT)

    def _in_drawer_frame(self, point: np.ndarray) -> np.ndarray:
        """``point`` relative to the drawer as it stands at joint 0."""
        return point - self._scene.position(self._cabinet) - np.array([self._opening, 0.0, 0.0])

    def _in_drawer(self, colour: str) -> bool:
        local = self._in_drawer_frame(self._position(colour))
        front = CABINET.front - CABINET.panel
        back = front - CABINET.drawer_depth + CABINET.panel
        half_width = CABINET.drawer_width / 2.0 - CABINET.panel
        inside = (
            back + CUBE_SIZE / 2.0 <= local[0] <= front - CUBE_SIZE / 2.0
            and abs(local[1]) <= half_width - CUBE_SIZE / 2.0
        )
        return bool(inside and relations.rests_at(local, CABINET.drawer_floor_height))

    def _subgoal_status(self) -> list[bool]:
        return [self._opening > OPEN_FRACTION * CABINET.travel] + [self._in_drawer(c) for c in CUBES]

    # --- skills -----------------------------------------------------------------

    def _primitive(self, action) -> Primitive:
        skill, thing = SKILLS[int(action)]
        name = f"{skill} {thing.upper()}"
        reachable = self._opening >= REACHABLE_FRACTION * CABINET.travel
        if skill == "PICK":
            if not self._gripper.empty or (self._in_drawer(thing) and not reachable):
                return Primitive(name, succeeded=False)
            self._gripper.take(thing, self._position(thing))
            return Primitive(name, True, self._lift_frames(self._cubes[thing], HOLD_HEIGHT))
        if skill == "PLACE":
            if self._gripper.empty:
                return Primitive(name, succeeded=False)
            if not reachable:
                held, picked_from = self._gripper.release()
                return Primitive(name, False, self._carry_frames(self._cubes[held], picked_from, HOLD_HEIGHT))
            taken = [
                self._in_drawer_frame(self._position(c))[:2]
                for c in CUBES
                if c != self._gripper.held and self._in_drawer(c)
            ]
            slot = next(s for s in DRAWER_SLOTS if all(np.linalg.norm(s - t) > CUBE_SIZE for t in taken))
            cabinet = self._scene.position(self._cabinet)
            end = np.array(
                [
                    cabinet[0] + slot[0] + self._opening,
                    cabinet[1] + slot[1],
                    CABINET.drawer_floor_height + CUBE_SIZE / 2.0,
                ]
            )
            held, _ = self._gripper.release()
            return Primitive(name, True, self._carry_frames(self._cubes[held], end, HOLD_HEIGHT))
        # PULL / PUSH: needs the gripper free.
        goal = CABINET.travel if skill == "PULL" else 0.0
        if not self._gripper.empty or abs(self._opening - goal) < 1e-6:
            return Primitive(name, succeeded=self._gripper.empty)
        contents = [c for c in CUBES if self._in_drawer(c)]
        start = self._opening
        frames: list[Callable[[], None]] = []
        for q in straight_path(np.array([start, 0, 0]), np.array([goal, 0, 0]), self.motion_frames):
            frames.append(functools.partial(self._slide, float(q[0]), contents))
        return Primitive(name, True, frames)

    def _slide(self, opening: float, contents: list[str]) -> None:
        shift = opening - self._opening
        self._scene.set_joint(self._cabinet, DRAWER_JOINT, opening)
        for colour in contents:
            self._scene.set_position(self._cubes[colour], self._position(colour) + np.array([shift, 0.0, 0.0]))

    # --- policy interface -------------------------------------------------------

    def _observe(self) -> np.ndarray:
        parts = [normalise_position(self._position(c)) for c in CUBES]
        parts.append(normalise_position(self._scene.position(self._cabinet))[:2])
        parts.append(np.array([2.0 * self._opening / CABINET.travel - 1.0]))
        parts.append(self._gripper.one_hot(CUBES))
        return np.clip(np.concatenate(parts), -1.0, 1.0).astype(np.float32)

    def expert_action(self) -> int:
        """Open the drawer, then each cube into it."""
        if not self._gripper.empty:
            # Into the open drawer, or (closed) back to where it came from.
            return SKILLS.index(("PLACE", "drawer"))
        if self._opening < REACHABLE_FRACTION * CABINET.travel:
            return SKILLS.index(("PULL", "handle"))
        for i, colour in enumerate(CUBES):
            if not self._in_drawer(colour):
                return i
        return SKILLS.index(("PULL", "handle"))
