"""The updater interface shared by PI2 and alternative policy-improvement rules, plus a registry by name.

An :class:`Updater` turns a :class:`RolloutBatch` (the roll-outs of one update, noise relative to the current
theta) into new parameters.  Updaters that shape their own exploration override the optional hooks:

* ``propose(theta, rng, n_rollouts, update)`` -- return noise (n, N, D, B) to use instead of the learner's
  exploration model (CMA-ES asks its own samples; PI2-CMA samples from its adapted covariance), or None.
* ``tell(batch, result)`` -- called after :meth:`update`; adaptive updaters learn from it (e.g. covariance).
* ``state_dict`` / ``load_state_dict`` -- serialisable internal state, so a run can be resumed.

Register a new rule with ``@register_updater("name")``; :func:`make_updater` builds one from its name, which
is how the CLI (``--algo``) and the ROS parameters select it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pi2_ros.core.pi2 import PI2Result, pi2_update

__all__ = [
    "PI2",
    "UPDATERS",
    "RolloutBatch",
    "UpdateResult",
    "Updater",
    "make_updater",
    "register_updater",
]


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


UPDATERS: dict[str, Callable[..., Updater]] = {}


def register_updater(name: str) -> Callable[[type[Updater]], type[Updater]]:
    """Class decorator adding an updater to :data:`UPDATERS` under ``name``."""

    def deco(cls: type[Updater]) -> type[Updater]:
        if name in UPDATERS and UPDATERS[name] is not cls:
            raise ValueError(f"updater name {name!r} is already registered by {UPDATERS[name]!r}")
        cls.name = name
        UPDATERS[name] = cls
        return cls

    return deco


def make_updater(name: str, **kwargs: Any) -> Updater:
    """Instantiate a registered updater; unknown names list the registered ones."""
    try:
        factory = UPDATERS[name]
    except KeyError:
        raise ValueError(f"unknown updater {name!r}; registered: {', '.join(sorted(UPDATERS))}") from None
    return factory(**kwargs)


@register_updater("pi2")
class PI2(Updater):
    """PI2 of Table I (see :mod:`pi2_ros.core.pi2`): theta <- theta + delta theta.

    Args:
        c: sensitivity of eq. (22) (10 in the paper).
        time_weighting: the (N - i) weights of step 4.
    """

    def __init__(self, c: float = 10.0, time_weighting: bool = True) -> None:
        self.c = float(c)
        self.time_weighting = bool(time_weighting)

    def update(self, batch: RolloutBatch) -> UpdateResult:
        res = batch.pi2(c=self.c, time_weighting=self.time_weighting)
        return UpdateResult(
            theta=np.asarray(batch.theta, dtype=float) + res.delta_theta,
            info={"probabilities": res.probabilities, "cost_to_go": res.cost_to_go},
        )


# The alternative updaters register themselves on import; importing them here (after everything they use is
# defined) makes every name available wherever the registry is (CLI --algo, the learner node's `algorithm`).
from pi2_ros.core import cmaes as _cmaes  # noqa: E402,F401
from pi2_ros.core import gradient as _gradient  # noqa: E402,F401
from pi2_ros.core import pi2_cma as _pi2_cma  # noqa: E402,F401
