"""``KitchenRewardWrapper``: ``T2RewardWrapper`` with the kitchen's own plan.

The service's VLM stages are skipped: every episode opens with
``kitchen_plan(env.tasks, initial_status=<the reset's ground truth>)``, its objects,
subgoals and affordance programs (``plan``)."""

from __future__ import annotations

from typing import cast

import numpy as np

from ...client import Episode
from ...gym import T2RewardWrapper
from .plan import kitchen_plan


class KitchenRewardWrapper(T2RewardWrapper):
    """Rewards from the service for a ``KitchenScene`` (or a wrapper of one), the plan
    given whole; the other arguments are ``T2RewardWrapper``'s."""

    def _open_episode(self, task: str, initial: list) -> Episode:
        scene = self.env.unwrapped
        plan = kitchen_plan(scene.tasks, initial_status=scene.status)  # type: ignore[attr-defined]
        return self.client.open_episode(
            cast(np.ndarray, self.env.render()),
            task,
            initial,
            plan=plan,
            labels=self._labels,
            vlm_backend=self._vlm_backend,
            timeout=self._open_timeout,
            **self._filter_options,
        )
