"""PI2 with covariance matrix adaptation (PI2-CMA) and its black-box form PI^BB (Stulp & Sigaud 2012).

Both updaters sample their own exploration through the :class:`~pi2_ros.core.updaters.Updater` hooks:
``propose`` draws, per roll-out k and DOF d, eps_{k,d} ~ N(0, Sigma_d) (B-dimensional, Sigma_d the adapted
covariance over that DOF's basis weights) and holds it for the whole movement (episodic noise, as in Stulp &
Sigaud's experiments); ``tell`` adapts Sigma_d from the same probabilities that moved the mean.

* **PI2-CMA** ("Path Integral Policy Improvement with Covariance Matrix Adaptation", ICML 2012): the mean
  update is PI2's Table I (per time step probabilities P_{i,k}, M_t projection, (N - i) psi weighting).  The
  covariance is the probability-weighted second moment of the noise about the *old* mean, averaged over time
  with PI2's (N - i) weights:
      Sigma_d^new = sum_i w_i sum_k P_{i,k} eps_{i,k,d} eps_{i,k,d}^T,   w_i = (N - i) / sum_j (N - j).
* **PI^BB** ("Policy Improvement Methods: Between Black-Box Optimization and Episodic Reinforcement
  Learning", 2012): PI2 reduced to one probability per roll-out from its total cost J_k (black box: no time
  steps, no M_t projection),
      P_k = exp(-h (J_k - min J) / (max J - min J)) / sum,   theta^new = theta + sum_k P_k eps_k,
      Sigma_d^new = sum_k P_k eps_{k,d} eps_{k,d}^T,
  which is CMA-ES's weighted mean update with exponential instead of rank-based weights and without
  evolution paths or step-size control.  J_k is the cost of the executed parameters theta + eps_k
  (:func:`pi2_ros.core.updaters.base.episodic_costs`).

Stabilisation (both): Sigma <- decay^2 [(1 - cov_rate) Sigma + cov_rate Sigma^new] (cov_rate = 1 is Stulp &
Sigaud's plain replacement; decay < 1 is the exploration decay they compare covariance adaptation with, and
the two combine), then symmetrised and its eigenvalues clipped to [(min_std x sigma0)^2, (max_std x
sigma0)^2] -- the lower bound is Stulp & Sigaud's remedy for premature convergence and keeps Sigma symmetric
positive definite.

Start-up: the covariance starts as sigma0^2 I.  ``sigma`` (sigma0, theta units, scalar or per DOF) and
``n_steps`` (N, the samples of a roll-out) can be given; the ``propose`` hook is not told N, so without
``n_steps`` the first update explores with the run's exploration model instead (the learner's noise), is a
plain PI2 update, and sigma0 (if not given) is estimated from that noise (RMS of its draws, per DOF).
Both accept reused roll-outs (``accepts_reuse``): their noise is re-expressed about the current mean by the
learner, and for PI^BB their cost is exact (the cost of the executed parameters does not depend on the mean).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pi2_ros.core.updaters.base import RolloutBatch, Updater, UpdateResult, episodic_costs
from pi2_ros.core.updaters.gradient import noise_draws

__all__ = ["PI2CMA", "PIBB", "CovarianceAdaptation", "clip_covariance", "sample_episodic"]


def _draw_rms(eps: np.ndarray) -> np.ndarray:
    """Per-DOF root mean square of the noise's draws (:func:`noise_draws`), (D,); 0 for a DOF without."""
    d = noise_draws(eps)
    count = np.count_nonzero(d, axis=(0, 1, 3))
    return np.sqrt(np.where(count > 0, np.einsum("kndb,kndb->d", d, d) / np.maximum(count, 1), 0.0))


def clip_covariance(cov: np.ndarray, min_var: np.ndarray, max_var: np.ndarray) -> np.ndarray:
    """Symmetrise each (B, B) block of ``cov`` (D, B, B); clip its eigenvalues to [min_var_d, max_var_d]."""
    sym = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    vals, vecs = np.linalg.eigh(sym)
    vals = np.clip(vals, np.asarray(min_var)[:, None], np.asarray(max_var)[:, None])
    out = np.einsum("dij,dj,dkj->dik", vecs, vals, vecs)
    return 0.5 * (out + np.swapaxes(out, -1, -2))


def sample_episodic(rng: np.random.Generator, cov: np.ndarray, n_rollouts: int, n_steps: int) -> np.ndarray:
    """eps_{k,d} ~ N(0, cov_d) held over all samples: (n_rollouts, n_steps, D, B) from cov (D, B, B)."""
    chol = np.linalg.cholesky(cov)
    z = rng.standard_normal((n_rollouts, cov.shape[0], cov.shape[1]))
    eps = np.einsum("dbc,kdc->kdb", chol, z)
    return np.repeat(eps[:, None], n_steps, axis=1)


class CovarianceAdaptation(Updater):
    """Shared state and sampling of PI2-CMA and PI^BB (see the module docstring for the settings).

    Args:
        sigma: initial std sigma0 [theta units], scalar or (D,); None = from the first batch's noise.
        n_steps: samples per roll-out N; None = learnt from the first batch (which then uses the learner's
            exploration).
        c: eq. (22)'s constant (PI2-CMA) or h (PI^BB), 10 in both papers.
        cov_rate: weight of the new covariance estimate, in (0, 1].
        min_std, max_std: bounds on Sigma's eigenvalues as std relative to sigma0.
        decay: factor on the exploration std per update (1 = none), in (0, 1].
    """

    def __init__(
        self,
        sigma: float | list[float] | None = None,
        n_steps: int | None = None,
        c: float = 10.0,
        cov_rate: float = 1.0,
        min_std: float = 0.05,
        max_std: float = 3.0,
        decay: float = 1.0,
    ) -> None:
        if not (np.isfinite(c) and c > 0):
            raise ValueError(f"{type(self).__name__}: c must be finite and > 0, got {c}")
        if not 0.0 < cov_rate <= 1.0:
            raise ValueError(f"{type(self).__name__}: cov_rate must be in (0, 1], got {cov_rate}")
        if not 0.0 < min_std <= max_std:
            raise ValueError(f"{type(self).__name__}: need 0 < min_std <= max_std, got {min_std}, {max_std}")
        if not 0.0 < decay <= 1.0:
            raise ValueError(f"{type(self).__name__}: decay must be in (0, 1], got {decay}")
        if n_steps is not None and n_steps < 1:
            raise ValueError(f"{type(self).__name__}: n_steps must be >= 1, got {n_steps}")
        self.sigma = None if sigma is None else np.atleast_1d(np.asarray(sigma, dtype=float))
        if self.sigma is not None and (np.any(self.sigma <= 0) or not np.all(np.isfinite(self.sigma))):
            raise ValueError(f"{type(self).__name__}: sigma must be finite and > 0, got {sigma}")
        self.n_steps = None if n_steps is None else int(n_steps)
        self.c = float(c)
        self.cov_rate = float(cov_rate)
        self.min_std = float(min_std)
        self.max_std = float(max_std)
        self.decay = float(decay)
        self.cov: np.ndarray | None = None  # (D, B, B)
        self.sigma0: np.ndarray | None = None  # (D,)

    # --- covariance ---------------------------------------------------------------------------------

    def _init_cov(self, n_dofs: int, n_bases: int, sigma0: np.ndarray) -> None:
        s = np.broadcast_to(np.asarray(sigma0, dtype=float), (n_dofs,)).copy()
        # A DOF without noise in the first batch keeps a tiny but positive sigma0, so Sigma stays PD.
        s = np.where(s > 0, s, max(float(s.max(initial=0.0)), 1.0) * 1e-6)
        self.sigma0 = s
        self.cov = (s**2)[:, None, None] * np.eye(n_bases)[None]

    def _adapt(self, estimate: np.ndarray) -> None:
        assert self.cov is not None and self.sigma0 is not None
        mixed = self.decay**2 * ((1.0 - self.cov_rate) * self.cov + self.cov_rate * estimate)
        self.cov = clip_covariance(
            mixed, (self.min_std * self.sigma0) ** 2, (self.max_std * self.sigma0) ** 2
        )

    # --- hooks --------------------------------------------------------------------------------------

    def propose(
        self, theta: np.ndarray, rng: np.random.Generator, n_rollouts: int, update: int
    ) -> np.ndarray | None:
        d, b = np.shape(theta)
        if self.n_steps is None:
            return None  # N not known yet: the learner's exploration model runs this first batch
        if self.cov is None:
            if self.sigma is None:
                return None
            self._init_cov(d, b, self.sigma)
        assert self.cov is not None
        return sample_episodic(rng, self.cov, n_rollouts, self.n_steps)

    def _bootstrap(self, batch: RolloutBatch) -> bool:
        """Learn N and sigma0 from a batch of the learner's noise; True if the covariance was not set yet."""
        _, n, d, b = np.shape(batch.eps)
        self.n_steps = n if self.n_steps is None else self.n_steps
        if self.cov is None:
            sigma0 = self.sigma if self.sigma is not None else _draw_rms(batch.eps)
            self._init_cov(d, b, sigma0)
            return True
        return False

    def state_dict(self) -> dict[str, Any]:
        return {
            "n_steps": self.n_steps,
            "cov": None if self.cov is None else self.cov.tolist(),
            "sigma0": None if self.sigma0 is None else self.sigma0.tolist(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not state:
            return
        self.n_steps = state.get("n_steps")
        cov, s0 = state.get("cov"), state.get("sigma0")
        self.cov = None if cov is None else np.asarray(cov, dtype=float)
        self.sigma0 = None if s0 is None else np.asarray(s0, dtype=float)

    def _pi2(self, batch: RolloutBatch) -> tuple[np.ndarray, np.ndarray]:
        res = batch.pi2(c=self.c)
        return np.asarray(batch.theta, dtype=float) + res.delta_theta, res.probabilities


class PI2CMA(CovarianceAdaptation):
    """PI2's mean update plus covariance adaptation from the PI2 probabilities (module docstring)."""

    name = "pi2_cma"

    def update(self, batch: RolloutBatch) -> UpdateResult:
        theta, p = self._pi2(batch)
        return UpdateResult(theta=theta, info={"probabilities": p})

    def tell(self, batch: RolloutBatch, result: UpdateResult) -> None:
        if self._bootstrap(batch):
            return  # the first batch was the learner's noise (another distribution): start from sigma0^2 I
        p = np.asarray(result.info["probabilities"], dtype=float)  # (K, N)
        n = p.shape[1]
        w = (n - np.arange(n, dtype=float)) / np.sum(n - np.arange(n, dtype=float))
        eps = np.asarray(batch.eps, dtype=float)
        # Held noise makes this the P-weighted outer product of eps_k; the time sum keeps it general.
        estimate = np.einsum("kn,kndb,kndc->dbc", p * w[None], eps, eps)
        self._adapt(estimate)


class PIBB(CovarianceAdaptation):
    """PI^BB: one probability per roll-out from its total cost; mean and covariance from it (module doc)."""

    name = "pibb"

    def probabilities(self, costs: np.ndarray) -> np.ndarray:
        """P_k = exp(-h (J_k - min J) / (max J - min J)), normalised; uniform if all J are equal, (K,)."""
        j = np.asarray(costs, dtype=float)
        span = j.max() - j.min()
        if not span > 1e-12 * max(np.abs(j).max(), 1e-300):
            return np.full(len(j), 1.0 / len(j))
        e = np.exp(-self.c * (j - j.min()) / span)
        return e / e.sum()

    def update(self, batch: RolloutBatch) -> UpdateResult:
        eps = np.asarray(batch.eps, dtype=float)
        if self.cov is None:
            # First batch from the learner's (time-varying) noise: no single parameter vector per roll-out.
            theta, p = self._pi2(batch)
            return UpdateResult(theta=theta, info={"probabilities": p, "bootstrap": True})
        p = self.probabilities(episodic_costs(batch))
        mean_eps = eps.mean(axis=1)  # held noise: every sample is eps_k
        theta = np.asarray(batch.theta, dtype=float) + np.einsum("k,kdb->db", p, mean_eps)
        return UpdateResult(theta=theta, info={"weights": p})

    def tell(self, batch: RolloutBatch, result: UpdateResult) -> None:
        if self._bootstrap(batch):
            return
        p = np.asarray(result.info["weights"], dtype=float)
        mean_eps = np.asarray(batch.eps, dtype=float).mean(axis=1)
        self._adapt(np.einsum("k,kdb,kdc->dbc", p, mean_eps, mean_eps))
