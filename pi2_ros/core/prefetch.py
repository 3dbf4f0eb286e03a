"""Pipelining of the learning loop: the next update's new roll-outs run in one batch with the evaluation.

After update u the noiseless evaluation of theta_{u+1} and the new roll-outs of update u+1 need only
theta_{u+1}, so the learner submits them together (``LearnerConfig.pipeline_evaluation``): executors spread
over several machines then get one batch per update instead of two. A :class:`Prefetch` is those new
roll-outs, from the moment they are sampled until the next update consumes them:

1. ``Prefetch(requests, eps)`` when they are submitted with the evaluation;
2. :meth:`Prefetch.precompute` while they run: their projection coefficients (PI2 needs the noise only
   through them), so that this work overlaps the roll-outs instead of following them;
3. :meth:`Prefetch.collected` when the evaluation's batch returns: their results.

The generator is drawn in the same order with and without pipelining, so the run is bit-identical either
way. A prefetch survives a snapshot (:meth:`to_dict` / :meth:`from_dict`) once its results are in.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pi2_ros.core.pi2 import Projection
from pi2_ros.core.task import RolloutRequest, RolloutResult

__all__ = ["Prefetch"]


@dataclass
class Prefetch:
    """New roll-outs of one update that were submitted ahead of it.

    Attributes:
        requests: the roll-out requests (all of update ``update``).
        eps: their noise stacked, (K, N, D, B); each request's eps is a view of it.
        coefficients: (K, N, D) projection coefficients of ``eps``, once :meth:`precompute` ran.
        results: their results, once collected (one per request, in order).
    """

    requests: list[RolloutRequest]
    eps: np.ndarray
    coefficients: np.ndarray | None = None
    results: list[RolloutResult] | None = field(default=None)

    @property
    def update(self) -> int:
        return int(self.requests[0].update)

    def precompute(self, projection: Projection) -> None:
        """Compute the coefficients of every roll-out's noise (done while the roll-outs run)."""
        self.coefficients = projection.coefficients(self.eps)

    def collected(self, results: list[RolloutResult]) -> None:
        """Attach the roll-outs' results."""
        self.results = list(results)

    def ready_for(self, update: int) -> bool:
        """Whether these are update ``update``'s new roll-outs and their results are in."""
        return bool(self.requests) and self.results is not None and self.update == update

    def noise_of_successes(self, projection: Projection) -> tuple[np.ndarray, np.ndarray]:
        """(eps, coefficients) of the roll-outs that succeeded, (K_ok, N, D, B) and (K_ok, N, D): the
        precomputed arrays when every roll-out succeeded, else recomputed from the survivors."""
        assert self.results is not None
        ok = [k for k, r in enumerate(self.results) if r.ok]
        if len(ok) == len(self.requests) and self.coefficients is not None:
            return self.eps, self.coefficients
        eps = self.eps[ok]
        return eps, projection.coefficients(eps)

    # --- snapshots: the layout of LearnerState.prefetched ----------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: {"update", "eps": {shape, data}, "seeds", "results": [{status, message, state_costs,
        terminal_cost, measurements}]}."""
        assert self.results is not None
        return {
            "update": self.update,
            "eps": {"shape": list(self.eps.shape), "data": self.eps.ravel().tolist()},
            "seeds": [r.seed for r in self.requests],
            "results": [
                {"status": r.status, "message": r.message, "state_costs": np.asarray(r.state_costs).tolist(),
                 "terminal_cost": float(r.terminal_cost), "measurements": dict(r.measurements)}
                for r in self.results
            ],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], run_id: str, theta: np.ndarray) -> Prefetch:
        """Inverse of :meth:`to_dict`; ``theta``: the parameters the roll-outs ran with (D, B)."""
        eps = np.asarray(data["eps"]["data"], dtype=float).reshape(data["eps"]["shape"])
        u = int(data["update"])
        requests = [
            RolloutRequest(run_id, u, k, theta.copy(), eps[k], seed=data["seeds"][k]) for k in range(len(eps))
        ]
        results = [
            RolloutResult(
                run_id, u, k, r["status"], r["message"], np.asarray(r["state_costs"], float),
                float(r["terminal_cost"]), dict(r["measurements"]),
            )
            for k, r in enumerate(data["results"])
        ]
        return cls(requests, eps, results=results)
