"""FrankaKitchen (gymnasium-robotics' MuJoCo kitchen) as a t2reward scene.

    import gymnasium, t2reward.envs.kitchen
    env = gymnasium.make("t2reward/FrankaKitchen-v0", tasks=["microwave", "kettle"])
    plan = t2reward.envs.kitchen.kitchen_plan(["microwave", "kettle"])

``KitchenScene`` (``scene``) wraps FrankaKitchen-v1 in this project's env protocol
(task text, RGB ``render()``, ``info["detections"]`` from MuJoCo segmentation,
``info["subgoals_gt"]`` from FrankaKitchen's own completion check);
``kitchen_plan`` (``plan``) is the episode's whole plan, affordance programs
included, for ``Client.open_episode(plan=...)``; ``policies`` and ``record`` make
trajectories in the accuracy benchmark's format. Importing this package registers
the env; MuJoCo loads only when one is made (docs/kitchen.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from gymnasium.envs.registration import register, registry

from .plan import affordance_program, kitchen_plan
from .tasks import DEFAULT_TASKS, LABELS, TASK_NAMES, TASKS, task_text

if TYPE_CHECKING:
    from .scene import KitchenScene

ENV_ID = "t2reward/FrankaKitchen-v0"
MAX_EPISODE_STEPS = 280
"""FrankaKitchen-v1's own step limit."""

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="t2reward.envs.kitchen.scene:KitchenScene", max_episode_steps=MAX_EPISODE_STEPS)

__all__ = [
    "DEFAULT_TASKS",
    "ENV_ID",
    "LABELS",
    "TASKS",
    "TASK_NAMES",
    "KitchenScene",
    "affordance_program",
    "kitchen_plan",
    "task_text",
]


def __getattr__(name: str) -> Any:
    if name == "KitchenScene":
        from .scene import KitchenScene

        return KitchenScene
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
