"""PI2 of Table I as an updater: theta <- theta + delta theta (the update itself: :mod:`pi2_ros.core.pi2`)."""

from __future__ import annotations

import numpy as np

from pi2_ros.core.updaters.base import RolloutBatch, Updater, UpdateResult

__all__ = ["PI2"]


class PI2(Updater):
    """PI2 of Table I (see :mod:`pi2_ros.core.pi2`): theta <- theta + delta theta.

    Args:
        c: sensitivity of eq. (22) (10 in the paper).
        time_weighting: the (N - i) weights of step 4.
    """

    name = "pi2"

    def __init__(self, c: float = 10.0, time_weighting: bool = True) -> None:
        self.c = float(c)
        self.time_weighting = bool(time_weighting)

    def update(self, batch: RolloutBatch) -> UpdateResult:
        res = batch.pi2(c=self.c, time_weighting=self.time_weighting)
        return UpdateResult(
            theta=np.asarray(batch.theta, dtype=float) + res.delta_theta,
            info={"probabilities": res.probabilities, "cost_to_go": res.cost_to_go},
        )
