"""CMA-ES (Hansen) as an updater, through the maintained ``cma`` package (``cma.CMAEvolutionStrategy``).

CMA-ES is the black-box optimiser a practitioner would try first on a DMP task.  This adapter does not
implement CMA-ES: it maps the learner's loop onto cma's ask/tell interface.

* The search space is theta flattened, (D x B,); the mean starts at the learner's theta and sigma0 is
  ``sigma`` (theta units).  Full covariance (cma's default).
* ``propose`` = ``es.ask()``: popsize = the number of roll-outs the learner asks for (K); roll-out k
  executes x_k held over the whole movement, i.e. eps_k = x_k - theta at every sample.
* ``update`` = ``es.tell(X, J)`` with J_k the cost of executing x_k (:func:`~pi2_ros.core.gradient.
  episodic_costs`: phi_N + sum_t q_t + 0.5 sum_t x_k^T R x_k, the learning-curve cost of x_k), then
  theta <- ``es.mean`` (the distribution mean: the learning curve evaluates CMA's mean, as for PI2).
  A failed roll-out (dropped by the learner) is told as the worst cost of the batch.
* Full covariance (``cmaes``) or separable, diagonal covariance (``cmaes_sep``: cma's own ``CMA_diagonal``
  option, Ros & Hansen 2008), which learns faster in many dimensions.
* Determinism: cma's normal draws come from a numpy Generator of the adapter's own (cma option ``randn``),
  seeded with one draw from the learner's Generator when the strategy is created; cma's ``seed`` option is
  NaN so cma never touches numpy's global RNG.  The same seed reproduces the run bit for bit.  cma's
  termination criteria are ignored (the learner decides when to stop).
* Reuse: not accepted (``accepts_reuse = False``; cma's tell takes only its own asked solutions); reused
  roll-outs in a batch are ignored -- run it with n_reuse = 0.
* Start-up: the ``propose`` hook is not told N (samples per roll-out); pass ``n_steps`` or the first update
  explores with the learner's exploration model, is a plain PI2 update (bootstrap), and sigma0 (if ``sigma``
  is None) is estimated from that batch's noise.
* State (``state_dict``): plain data -- the start (mean, sigma0, popsize, the Generator's seed) and the
  fitness values told so far.  ``load_state_dict`` rebuilds the strategy and replays its ask/tell history:
  the asked solutions follow from the seed, so the replayed strategy is the original bit for bit.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from pi2_ros.core.updaters.base import RolloutBatch, Updater, UpdateResult, episodic_costs
from pi2_ros.core.updaters.gradient import noise_draws

__all__ = ["CMAES", "SeparableCMAES"]

class _GeneratorRandn:
    """cma's ``randn(lam, N)`` drawn from a numpy Generator."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


class CMAES(Updater):
    """CMA-ES from ``cma`` on theta (module docstring).

    Args:
        sigma: initial step size sigma0 [theta units], one value or one per DOF (then cma's per-coordinate
            ``CMA_stds`` carry the ratios, e.g. the dog's hips explore less); None = RMS of the first batch's
            noise.
        n_steps: samples per roll-out N; None = learnt from the first (bootstrap) batch.
        options: extra ``cma.CMAOptions`` (e.g. {"CMA_diagonal": True}); popsize, randn, seed and verbosity
            are set by the adapter.
    """

    name = "cmaes"
    accepts_reuse = False
    #: cma options of this variant, under ``options``
    default_options: ClassVar[dict[str, Any]] = {}

    def __init__(
        self,
        sigma: float | list[float] | None = None,
        n_steps: int | None = None,
        options: dict[str, Any] | None = None,
    ) -> None:
        per_dof = None if sigma is None else np.atleast_1d(np.asarray(sigma, dtype=float))
        if per_dof is not None and not (np.all(np.isfinite(per_dof)) and np.all(per_dof > 0)):
            raise ValueError(f"CMAES: sigma must be finite and > 0, got {sigma}")
        if n_steps is not None and n_steps < 1:
            raise ValueError(f"CMAES: n_steps must be >= 1, got {n_steps}")
        self.sigma = None if per_dof is None else float(per_dof.max())
        self._dof_scale = None if per_dof is None or per_dof.size == 1 else per_dof / per_dof.max()
        self.n_steps = None if n_steps is None else int(n_steps)
        self.options = {**self.default_options, **(options or {})}
        self.es: Any = None
        self._seed: int | None = None  # of the Generator behind cma's randn
        self._popsize: int | None = None
        self._told: list[list[float]] = []  # fitness told per generation (the replayable history)
        self._asked: np.ndarray | None = None  # (popsize, D*B) the solutions of the last ask, all DOFs
        self._asked_free: np.ndarray | None = None  # the same as cma asked them (free DOFs only)
        self._source: np.ndarray | None = None  # coupling (Updater.couple); None = every DOF free
        self._sign: np.ndarray | None = None
        self._theta0: np.ndarray | None = None  # (D, B) the mean cma started from

    def couple(self, source: np.ndarray, sign: np.ndarray) -> None:
        """Search only the free DOFs (source[i] == i); a coupled DOF moves as sign[i] x its source, i.e.
        theta = theta_0 + C (x - x_0) with C the coupling and theta_0 the mean cma started from."""
        if self.es is not None:
            raise RuntimeError("CMAES: the coupling must be set before the first proposal")
        self._source, self._sign = np.asarray(source, dtype=int), np.asarray(sign, dtype=float)

    def _free(self, n_dofs: int) -> np.ndarray:
        everything = np.arange(n_dofs)
        return everything if self._source is None else np.flatnonzero(self._source == everything)

    def _expand(self, x: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """(P, F*B) solutions over the free DOFs -> (P, D*B) over all (as is without a coupling)."""
        if self._source is None:
            return x
        assert self._sign is not None and self._theta0 is not None
        free = self._free(shape[0])
        step = (x - self._theta0[free].ravel()[None]).reshape(len(x), len(free), shape[1])
        full = step[:, np.searchsorted(free, self._source), :] * self._sign[None, :, None]
        return (self._theta0[None] + full).reshape(len(x), -1)

    def _make_es(self, theta: np.ndarray, popsize: int, seed: int) -> None:
        import cma

        self._seed, self._popsize = int(seed), int(popsize)
        opts = {
            **self.options,
            "popsize": int(popsize),
            "randn": _GeneratorRandn(self._seed),
            "seed": np.nan,  # "do nothing": never seed (or draw from) numpy's global RNG
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        }
        assert self.sigma is not None
        free = self._free(theta.shape[0])
        self._theta0 = np.array(theta, dtype=float)
        if self._dof_scale is not None:
            if self._dof_scale.size != theta.shape[0]:
                raise ValueError(f"CMAES: {self._dof_scale.size} sigmas for {theta.shape[0]} DOFs")
            opts["CMA_stds"] = np.repeat(self._dof_scale[free], theta.shape[1]).tolist()
        self.es = cma.CMAEvolutionStrategy(np.asarray(theta, dtype=float)[free].ravel(), self.sigma, opts)

    def propose(
        self, theta: np.ndarray, rng: np.random.Generator, n_rollouts: int, update: int
    ) -> np.ndarray | None:
        if self.n_steps is None or (self.es is None and self.sigma is None):
            return None  # bootstrap update with the learner's exploration (module docstring)
        if self.es is None:
            self._make_es(theta, n_rollouts, int(rng.integers(0, 2**63 - 1)))
        if n_rollouts != self.es.popsize:
            raise ValueError(
                f"CMAES: the learner asks for {n_rollouts} roll-outs but cma's popsize is {self.es.popsize};"
                " run CMA-ES with n_reuse = 0 and a fixed n_rollouts"
            )
        self._ask(np.shape(theta))
        assert self._asked is not None
        eps = self._asked - np.asarray(theta, dtype=float).ravel()[None]
        return np.repeat(eps.reshape(n_rollouts, 1, *np.shape(theta)), self.n_steps, axis=1)

    def _ask(self, shape: tuple[int, ...]) -> None:
        self._asked_free = np.array(self.es.ask(), dtype=float)
        self._asked = self._expand(self._asked_free, shape)  # type: ignore[arg-type]

    def _tell(self, fitness: list[float]) -> None:
        self.es.tell(list(self._asked_free), fitness)
        self._told.append(list(fitness))
        self._asked = self._asked_free = None

    def update(self, batch: RolloutBatch) -> UpdateResult:
        theta = np.asarray(batch.theta, dtype=float)
        if self.es is None or self._asked is None:
            # Bootstrap: the batch is the learner's noise, not cma's solutions.
            res = batch.pi2()
            return UpdateResult(theta=theta + res.delta_theta, info={"bootstrap": True})
        new = np.ones(len(batch.eps), dtype=bool) if batch.reused is None else ~np.asarray(batch.reused)
        x_batch = (theta[None] + np.asarray(batch.eps, dtype=float)[new, 0]).reshape(int(new.sum()), -1)
        costs = episodic_costs(batch)[new]
        # Match executed solutions to the asked ones (failed roll-outs are missing from the batch).
        f = np.full(len(self._asked), np.nan)
        for xk, jk in zip(x_batch, costs, strict=True):
            hit = np.flatnonzero(np.all(np.isclose(self._asked, xk, rtol=1e-12, atol=1e-12), axis=1))
            if hit.size == 0:
                raise RuntimeError("CMAES: a roll-out's parameters are not among cma's asked solutions")
            f[hit[0]] = jk
        if np.all(np.isnan(f)):
            raise RuntimeError("CMAES: no roll-out of cma's population succeeded")
        f = np.where(np.isnan(f), np.nanmax(f), f)
        self._tell(f.tolist())
        mean = self._expand(np.asarray(self.es.mean, dtype=float)[None], theta.shape)
        return UpdateResult(
            theta=mean.reshape(theta.shape).copy(),
            info={"sigma": float(self.es.sigma), "best_cost": float(np.min(f))},
        )

    def tell(self, batch: RolloutBatch, result: UpdateResult) -> None:
        if self.n_steps is None:
            self.n_steps = int(np.shape(batch.eps)[1])
        if self.sigma is None:
            d = noise_draws(batch.eps)
            count = np.count_nonzero(d)
            self.sigma = float(np.sqrt(np.sum(d * d) / count)) if count else 1.0

    def state_dict(self) -> dict[str, Any]:
        """Plain data: the strategy's start and the fitness told per generation (module docstring)."""
        return {
            "sigma": self.sigma,
            "n_steps": self.n_steps,
            "theta0": None if self._theta0 is None else self._theta0.tolist(),
            "seed": self._seed,
            "popsize": self._popsize,
            "told": [list(f) for f in self._told],
            "asked": self._asked is not None,  # a population asked and not yet told (a prefetched batch)
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Rebuild the strategy from :meth:`state_dict` by replaying its asks and tells."""
        if not state:
            return
        self.sigma = None if state.get("sigma") is None else float(state["sigma"])
        self.n_steps = None if state.get("n_steps") is None else int(state["n_steps"])
        self.es, self._told, self._asked, self._asked_free = None, [], None, None
        if state.get("seed") is None:
            return
        theta0 = np.asarray(state["theta0"], dtype=float)
        if theta0.ndim != 2:
            raise ValueError(f"CMAES state: theta0 must be (D, B), got shape {theta0.shape}")
        self._make_es(theta0, int(state["popsize"]), int(state["seed"]))
        for fitness in state.get("told", []):
            f = [float(v) for v in fitness]
            if len(f) != self._popsize:
                raise ValueError(f"CMAES state: {len(f)} fitness values for a population of {self._popsize}")
            self._ask(theta0.shape)
            self._tell(f)
        if state.get("asked"):
            self._ask(theta0.shape)


class SeparableCMAES(CMAES):
    """CMA-ES with a diagonal covariance (sep-CMA-ES: cma's ``CMA_diagonal`` option), same interface."""

    name = "cmaes_sep"
    default_options: ClassVar[dict[str, Any]] = {"CMA_diagonal": True}
