"""The kitchen's plan, given whole to the service as plan overrides: objects,
subgoals, initial status and one affordance program per subgoal, so no VLM stage
runs (``Client.open_episode(image, task, detections, plan=kitchen_plan(tasks))``).

The programs are written for the scene's default camera (``scene.DEFAULT_CAMERA``);
their thresholds are fractions of the objects' own boxes, so they hold at any image
size. Each one flips near where FrankaKitchen's own check (joints within 0.3 of the
goal) flips when the task's joints are driven from start to goal (docs/kitchen.md).
The relations:

- **opened** (microwave, slide cabinet, hinge cabinet): the door's box centre has
  left a box around where it started (``initial[...]``), sized by the door's box;
- **on burner** (kettle): the kettle's centre is over the top left burner's first box
  (the kettle hides the burner it stands on);
- **switch toggled** (light switch): the switch's centre has moved from where it
  started by more than a quarter of its size: the small lever swings sideways;
- **knob turned** (burner knobs): the knob's handle is turned off the vertical. The
  handle's centre does not move as it turns, its box changes shape: the program
  places the regions beside the centre so that the evidence margin ``d0 - d1`` is
  the handle's width less 0.8 of its height, in pixels (a vertical handle is about
  5 x 11 pixels at 320 x 240, one turned to the goal about 11 x 11).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .tasks import DEFAULT_TASKS, TASKS, check_tasks

OPENED_MARGINS = {
    "microwave door": (0.15, 0.18),
    "slide cabinet door": (0.12, 0.2),
    "hinge cabinet door": (0.5, 0.25),
}
"""Per door, the half-size of its "still closed" box as fractions of its first box's
(width, height)."""

SWITCH_MARGIN = 0.25
"""How far the light switch's centre must move, as a fraction of its first box."""
KNOB_ASPECT = 0.8
"""A knob's handle counts as turned once its box is wider than this times its height."""
KETTLE_BELOW = 0.3
"""How far under the burner's box the kettle's centre may be, in burner heights."""


def opened_program(label: str, dx: float, dy: float) -> str:
    """The door ``label`` is open: its centre is out of the box of half-size ``dx``
    times its first width and ``dy`` times its first height around where it began."""
    closed = f"expand(start.center, {dx} * start.width, {dy} * start.height)"
    return (
        f"# opened: {label}\n"
        "def satisfied(boxes):\n"
        f'    start = initial["{label}"]\n'
        f"    return workspace() - {closed}\n"
        "\n"
        "def unsatisfied(boxes):\n"
        f'    start = initial["{label}"]\n'
        f"    return {closed}\n"
    )


def on_burner_program(burner: str = "top left burner", below: float = KETTLE_BELOW) -> str:
    """The kettle stands on ``burner``: its centre is over that burner's first box
    (the kettle hides the burner it stands on), half a burner to either side, from two
    burner heights above its top edge to ``below`` of its height under its bottom
    edge (a kettle's box rises above what it stands on)."""
    return (
        f"# on burner: the kettle on the {burner}\n"
        "def satisfied(boxes):\n"
        f'    burner = initial["{burner}"]\n'
        "    top = burner.y1 - 2 * burner.height\n"
        f"    bottom = burner.y2 + {below} * burner.height\n"
        "    return rect(burner.x1 - 0.5 * burner.width, top, burner.x2 + 0.5 * burner.width, bottom)\n"
        "\n"
        "def unsatisfied(boxes):\n"
        "    return workspace() - satisfied(boxes)\n"
    )


def switch_program(label: str, margin: float = SWITCH_MARGIN) -> str:
    """The switch ``label`` is toggled: its centre is ``margin`` of its size or more
    away from where it started."""
    still = f"expand(start.center, {margin} * start.width, {margin} * start.height)"
    return (
        f"# switch toggled: {label}\n"
        "def satisfied(boxes):\n"
        f'    start = initial["{label}"]\n'
        f"    return workspace() - {still}\n"
        "\n"
        "def unsatisfied(boxes):\n"
        f'    start = initial["{label}"]\n'
        f"    return {still}\n"
    )


def knob_program(label: str, aspect: float = KNOB_ASPECT) -> str:
    """The knob ``label`` is turned: its handle's box is wider than ``aspect`` times
    its height. Both regions are points beside the handle's centre, so that
    ``d0 - d1`` is that difference in pixels."""
    turn = f"knob.width - {aspect} * knob.height"
    return (
        f"# knob turned: {label}\n"
        "def satisfied(boxes):\n"
        f'    knob = boxes["{label}"]\n'
        f"    turn = {turn}\n"
        "    return shift(knob.center, max(-turn, 0), 0)\n"
        "\n"
        "def unsatisfied(boxes):\n"
        f'    knob = boxes["{label}"]\n'
        f"    turn = {turn}\n"
        "    return shift(knob.center, -max(turn, 0), 0)\n"
    )


def affordance_program(task: str) -> str:
    """The program of ``task``'s subgoal."""
    kitchen_task = TASKS[task]
    target = kitchen_task.subgoal.target
    if kitchen_task.relation == "opened":
        return opened_program(target, *OPENED_MARGINS[target])
    if kitchen_task.relation == "on burner":
        return on_burner_program()
    if kitchen_task.relation == "switch toggled":
        return switch_program(target)
    if kitchen_task.relation == "knob turned":
        return knob_program(target)
    raise ValueError(f"no program for relation {kitchen_task.relation!r}")


def program_labels(task: str) -> tuple[str, ...]:
    """The labels ``task``'s subgoal and program read: its target and references."""
    subgoal = TASKS[task].subgoal
    return tuple(dict.fromkeys((subgoal.target, *subgoal.references)))


def kitchen_plan(tasks: Sequence[str] = DEFAULT_TASKS, initial_status: Sequence[bool] | None = None) -> dict[str, Any]:
    """The whole plan of an episode of ``tasks``, as the mapping ``Client.open_episode``
    takes for ``plan=``: ``objects`` (every label a subgoal or program reads),
    ``subgoals`` (text, target, references), ``initial_status`` (all False, the
    kitchen's start, unless given: pass the reset's ``info["subgoals_gt"]``) and
    ``affordances``."""
    tasks = check_tasks(tasks)
    status = [False] * len(tasks) if initial_status is None else [bool(s) for s in initial_status]
    if len(status) != len(tasks):
        raise ValueError(f"{len(status)} initial statuses for {len(tasks)} tasks")
    objects = list(dict.fromkeys(label for t in tasks for label in program_labels(t)))
    subgoals = [
        {
            "text": TASKS[t].subgoal.text,
            "target": TASKS[t].subgoal.target,
            "references": list(TASKS[t].subgoal.references),
        }
        for t in tasks
    ]
    return {
        "objects": objects,
        "subgoals": subgoals,
        "initial_status": status,
        "affordances": [affordance_program(t) for t in tasks],
    }


def program_file(task: str) -> str:
    """``task``'s program as a source file of ``crates/affordance/fixtures``: a header
    saying where it comes from, then the program."""
    return (
        f'# FrankaKitchen, task "{task}": the program t2reward.envs.kitchen.plan gives the\n'
        f'# subgoal "{TASKS[task].subgoal.text}" (python/tests/test_kitchen.py checks that\n'
        "# this file is what `python -m t2reward.envs.kitchen.fixtures` writes).\n" + affordance_program(task)
    )


def fixture_name(task: str) -> str:
    """``task``'s file name among ``crates/affordance/fixtures``."""
    return "kitchen_" + task.replace(" ", "_") + ".py"
