"""The FrankaKitchen tasks as this project states a scene: per task its subgoal
sentence, the label of the object whose box decides it, the labels it refers to,
and which MuJoCo bodies (or geoms) make up each label.

Pure data: importing this module loads neither MuJoCo nor gymnasium-robotics, so a
plan can be built where the simulator is not installed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..subgoal import Subgoal

TASK_NAMES = (
    "microwave",
    "kettle",
    "bottom burner",
    "top burner",
    "light switch",
    "slide cabinet",
    "hinge cabinet",
)
"""FrankaKitchen's task keys (``OBS_ELEMENT_GOALS`` of gymnasium-robotics), in the
order its docs list the classic four-task goal first."""

DEFAULT_TASKS = ("microwave", "kettle", "light switch", "slide cabinet")
"""The D4RL kitchen-complete goal: the tasks an episode gets unless told otherwise."""


@dataclass(frozen=True)
class KitchenTask:
    """One FrankaKitchen task: its clause in the episode's task text, its subgoal, and
    the relation (a key of ``t2reward.envs.kitchen.plan.AFFORDANCES``) that decides it
    from boxes."""

    name: str
    phrase: str
    subgoal: Subgoal
    relation: str


TASKS: dict[str, KitchenTask] = {
    "microwave": KitchenTask(
        "microwave",
        "open the microwave",
        Subgoal("The microwave door is open.", "microwave door", ("microwave door",)),
        "opened",
    ),
    "kettle": KitchenTask(
        "kettle",
        "move the kettle to the top left burner",
        Subgoal("The kettle is on the top left burner.", "kettle", ("top left burner",)),
        "on burner",
    ),
    "bottom burner": KitchenTask(
        "bottom burner",
        "turn on the bottom left burner",
        Subgoal("The bottom left burner knob is turned on.", "bottom left knob", ("bottom left knob",)),
        "knob turned",
    ),
    "top burner": KitchenTask(
        "top burner",
        "turn on the top left burner",
        Subgoal("The top left burner knob is turned on.", "top left knob", ("top left knob",)),
        "knob turned",
    ),
    "light switch": KitchenTask(
        "light switch",
        "turn on the light switch",
        Subgoal("The light switch is turned on.", "light switch", ("light switch",)),
        "switch toggled",
    ),
    "slide cabinet": KitchenTask(
        "slide cabinet",
        "slide the cabinet door open",
        Subgoal("The slide cabinet door is open.", "slide cabinet door", ("slide cabinet door",)),
        "opened",
    ),
    "hinge cabinet": KitchenTask(
        "hinge cabinet",
        "open the hinge cabinet door",
        Subgoal("The hinge cabinet door is open.", "hinge cabinet door", ("hinge cabinet door",)),
        "opened",
    ),
}


@dataclass(frozen=True)
class LabelPart:
    """The geoms one label stands for: those of ``body`` and of its descendants (less
    the subtrees of other labelled bodies); or, with ``near`` or ``front``, only some
    geoms of ``body`` itself: those whose local (x, y) lies within ``radius`` of
    ``near`` (the oven's burner plates are geoms of one body), or whose local z is
    above ``front`` (a knob's handle, without the round base behind it)."""

    body: str
    near: tuple[float, float] | None = None
    radius: float = 0.05
    front: float | None = None

    @property
    def whole(self) -> bool:
        """Whether the part is the body's whole subtree."""
        return self.near is None and self.front is None


LABELS: dict[str, tuple[LabelPart, ...]] = {
    "microwave door": (LabelPart("microdoorroot"),),
    "microwave": (LabelPart("microroot"),),
    "kettle": (LabelPart("kettleroot"),),
    "light switch": (LabelPart("lightswitchroot"),),
    "slide cabinet door": (LabelPart("slidelink"),),
    "hinge cabinet door": (LabelPart("hingerightdoor"),),
    "hinge cabinet left door": (LabelPart("hingeleftdoor"),),
    # The knobs: the front panel holds them 2 x 2, each under the burner it lights. A
    # knob's box is its handle (a bar and the red mark at its end): the round base
    # behind it looks the same at any angle, the bar's box turns with the knob.
    "bottom left knob": (LabelPart("knob 2", front=0.025),),
    "top left knob": (LabelPart("knob 4", front=0.025),),
    "bottom right knob": (LabelPart("knob 1", front=0.025),),
    "top right knob": (LabelPart("knob 3", front=0.025),),
    # The burners: a plate and a rim, geoms of the oven body at the burner's place.
    "bottom left burner": (LabelPart("ovenroot", near=(-0.24, -0.119)),),
    "top left burner": (LabelPart("ovenroot", near=(-0.237, 0.322)),),
    "bottom right burner": (LabelPart("ovenroot", near=(0.206, -0.119)),),
    "top right burner": (LabelPart("ovenroot", near=(0.204, 0.322)),),
}
"""Every label the scene reports in ``info["detections"]``, and what it is made of."""


def check_tasks(tasks: Sequence[str]) -> tuple[str, ...]:
    """``tasks`` as a tuple, after checking every name is a FrankaKitchen task and
    none repeats."""
    tasks = tuple(tasks)
    unknown = [t for t in tasks if t not in TASKS]
    if unknown:
        raise ValueError(f"unknown kitchen tasks {unknown}: the tasks are {list(TASK_NAMES)}")
    if len(set(tasks)) != len(tasks) or not tasks:
        raise ValueError(f"tasks must be one or more distinct names, not {list(tasks)}")
    return tasks


def task_text(tasks: Sequence[str]) -> str:
    """The episode's instruction: the tasks' clauses in order, e.g. "Open the
    microwave, move the kettle to the top left burner and turn on the light switch"."""
    phrases = [TASKS[t].phrase for t in check_tasks(tasks)]
    text = phrases[0] if len(phrases) == 1 else ", ".join(phrases[:-1]) + " and " + phrases[-1]
    return text[0].upper() + text[1:]
