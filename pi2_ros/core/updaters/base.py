"""The updater interface shared by PI2 and the alternative policy-improvement rules.

An :class:`Updater` turns a :class:`RolloutBatch` (the roll-outs of one update, noise relative to the current
theta) into new parameters.  Updaters that shape their own exploration override the optional hooks:

* ``propose(theta, rng, n_rollouts, update)`` -- return noise (n, N, D, B) to use instead of the learner's
  exploration model (CMA-ES asks its own samples; PI2-CMA samples from its adapted covariance), or None.
* ``tell(batch, result)`` -- called after :meth:`update`; adaptive updaters learn from it (e.g. covariance).
* ``state_dict`` / ``load_state_dict`` -- internal state as plain data (numbers, strings, lists, dicts:
  what JSON holds), so a run can be resumed; never a pickle.

The registry of names is :mod:`pi2_ros.core.updaters` (its ``__init__``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pi2_ros.core.pi2 import PI2Result, _r_diagonal, pi2_update, validate_costs

__all__ = ["RolloutBatch", "UpdateResult", "Updater", "episodic_costs", "immediate_costs"]


class RolloutBatch:
    """Everything an update may use.  Shapes: K roll-outs, N samples, D DOFs, B bases.

    Attributes:
        theta: (D, B) parameters the noise is relative to (the current theta).
        eps: (K, N, D, B) noise; roll-out k executed theta + eps[k, t] (reused roll-outs included, their eps
            rewritten relative to this theta). It may be given as a sequence of parts along K, which are
            concatenated the first time ``eps`` is read: PI2 with ``coefficients`` never reads it, and the
            dog's batch is 11.6 MB.
        state_costs: (K, N) q_t; terminal_costs: (K,) phi_N.
        basis: g_t of eq. (21), (N, D, B); activations: psi_m(x_t), (N, B).
        control_weights: diagonal of R, (D,) or (D, B).
        update: update index; reused: (K,) bool, True for roll-outs carried over from earlier updates.
        coefficients: (K, N, D) eps's :func:`~pi2_ros.core.pi2.projection_coefficients` when the learner
            has them (it computes each roll-out's once, not at every update it is reused in), else None.
        noise_std: (D,) standard deviation of the run's exploration model at this update [theta units]: the
            std the new roll-outs' noise was drawn with, unless the updater proposed its own (``propose``);
            None when the caller does not know it. The likelihood-ratio gradients need it exactly.
    """

    def __init__(
        self,
        theta: np.ndarray,
        eps: np.ndarray | Sequence[np.ndarray],
        state_costs: np.ndarray,
        terminal_costs: np.ndarray,
        basis: np.ndarray,
        activations: np.ndarray,
        control_weights: np.ndarray,
        update: int = 0,
        reused: np.ndarray | None = None,
        coefficients: np.ndarray | None = None,
        noise_std: np.ndarray | None = None,
    ) -> None:
        self.theta = theta
        self._eps_parts = tuple(eps) if isinstance(eps, (tuple, list)) else None
        self._eps = None if self._eps_parts is not None else eps
        self.state_costs = state_costs
        self.terminal_costs = terminal_costs
        self.basis = basis
        self.activations = activations
        self.control_weights = control_weights
        self.update = update
        self.reused = reused
        self.coefficients = coefficients
        self.noise_std = None if noise_std is None else np.asarray(noise_std, dtype=float)

    @property
    def eps(self) -> np.ndarray:
        if self._eps is None:
            self._eps = np.concatenate(self._eps_parts)
            self._eps_parts = None
        return self._eps

    def __repr__(self) -> str:
        return (f"RolloutBatch(update={self.update}, K={len(self.state_costs)}, theta shape "
                f"{np.shape(self.theta)})")

    def pi2(self, c: float = 10.0, time_weighting: bool = True) -> PI2Result:
        """The PI2 update of Table I on this batch (:func:`pi2_ros.core.pi2.pi2_update`)."""
        return pi2_update(
            self.theta, self.eps if self.coefficients is None else None, self.state_costs,
            self.terminal_costs, self.basis, self.activations, self.control_weights, c=c,
            time_weighting=time_weighting, coefficients=self.coefficients,
        )


@dataclass
class UpdateResult:
    """New parameters plus whatever diagnostics the rule produces (e.g. "probabilities": (K, N))."""

    theta: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)


class Updater(ABC):
    """A policy-improvement rule.  Only :meth:`update` is required."""

    name: str = ""
    #: Whether the rule is valid on roll-outs carried over from earlier updates (the learner's n_reuse):
    #: True for PI2-style weighting, False for on-policy estimators (gradients) and CMA-ES, which use only
    #: the batch's new roll-outs; benchmarks run those with n_reuse = 0.
    accepts_reuse: bool = True

    @abstractmethod
    def update(self, batch: RolloutBatch) -> UpdateResult:
        """New parameters from one batch of roll-outs."""

    def propose(
        self, theta: np.ndarray, rng: np.random.Generator, n_rollouts: int, update: int
    ) -> np.ndarray | None:
        """Noise (n_rollouts, N, D, B) this updater wants executed, or None to use the learner's model."""
        return None

    def tell(self, batch: RolloutBatch, result: UpdateResult) -> None:  # noqa: B027 -- optional hook
        """Hook after :meth:`update` for rules that adapt their exploration."""

    def couple(self, source: np.ndarray, sign: np.ndarray) -> None:  # noqa: B027 -- optional hook
        """Told once by the learner when the run's exploration couples DOFs (DOF i moves as sign[i] x DOF
        source[i]). The learner makes :meth:`propose`'s noise obey the coupling; an updater that must know
        its executed samples exactly (CMA-ES) searches the free DOFs only."""

    def state_dict(self) -> dict[str, Any]:
        """JSON-serialisable internal state (lists, numbers, strings)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:  # noqa: B027 -- stateless by default
        """Restore what :meth:`state_dict` returned."""


def immediate_costs(batch: RolloutBatch) -> np.ndarray:
    """r_t = q_t + 0.5 (theta + eps_t)^T R (theta + eps_t), phi_N added at the last sample, (K, N): the cost
    of executing theta + eps_t (Table I step 6's cost of the executed parameters, no M_t projection)."""
    q, phi = validate_costs(batch.state_costs, batch.terminal_costs)
    theta = np.asarray(batch.theta, dtype=float)
    r = _r_diagonal(batch.control_weights, *theta.shape)
    u = theta[None, None] + np.asarray(batch.eps, dtype=float)
    cost = q + 0.5 * np.einsum("kndb,db,kndb->kn", u, r, u)
    cost[:, -1] += phi
    return cost


def episodic_costs(batch: RolloutBatch) -> np.ndarray:
    """J_k = sum_t r_t of :func:`immediate_costs`, (K,): the cost of executing theta + eps_t."""
    return immediate_costs(batch).sum(axis=1)
