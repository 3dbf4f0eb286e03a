"""The paper's gradient baselines as updaters: REINFORCE (optimal baseline), GPOMDP and episodic Natural
Actor-Critic (Theodorou, Buchli & Schaal, ICRA 2010, section IV: "comparison with REINFORCE, GPOMDP, eNAC").

Policy (the same as PI2's): the DMP with Gaussian parameter noise, roll-out k executing theta + eps_{k,t}, eps
drawn by the learner's exploration model.  The likelihood-ratio ("characteristic eligibility") of a draw v
of N(0, sigma_d^2) on parameter (d, b) is v / sigma_d^2.  Which samples of eps are draws is read off the noise
itself (:func:`noise_draws`): a parameter's noise is a new draw where it changes value -- every sample for
per-step Gaussian noise, the first sample for episodic noise, the start of every segment for the paper's
most-active-basis noise (one draw per basis and roll-out).  sigma_d is not passed to updaters (the
:class:`~pi2_ros.core.updaters.RolloutBatch` carries no noise model), so it is estimated from the batch's
draws as their root mean square per DOF (:func:`noise_std`; the ML estimate for zero-mean Gaussian draws),
which keeps the gradient estimates unbiased in scale under annealing up to that estimate's sampling error.

Cost of a roll-out (what the gradients descend): the cost of executing theta + eps_t,
    J_k = phi_N + sum_t [q_t + 0.5 (theta + eps_t)^T R (theta + eps_t)],
i.e. Table I step 6's cost of the executed parameters (no M_t projection: that is PI2's own construction).

Estimators (h: one parameter (d, b); <.> the mean over the K roll-outs; psi_k = sum of roll-out k's
eligibilities; Psi_{k,t} = the sum of those drawn at or before sample t):

* REINFORCE (Williams 1992) with the optimal baseline per parameter (Peters & Schaal 2008, "Reinforcement
  learning of motor skills with policy gradients", eq. 9-10): b_h = <psi_h^2 J> / <psi_h^2>,
  g_h = <psi_h (J - b_h)>.
* GPOMDP (Baxter & Bartlett 2001) / policy-gradient theorem form with time-dependent optimal baselines
  (Peters & Schaal 2008, eq. 13-14): g_h = sum_t <Psi_{t,h} (r_t - b_{t,h})>,
  b_{t,h} = <Psi_{t,h}^2 r_t> / <Psi_{t,h}^2>, r_t the immediate cost (phi_N added at the last sample).
  Draws after t cannot affect r_t, which is what lowers the variance compared with REINFORCE.
* eNAC (Peters & Schaal 2008, "Natural Actor-Critic", Neurocomputing 71, Table 2): regress the roll-out
  costs on [psi_k, 1]: J_k ~= psi_k^T w + v; w is the natural gradient F^-1 g.  With fewer roll-outs than
  parameters (K = 10 against D x B = 20..500 here) the normal equations are singular, so the regression is
  ridge-regularised in its dual form, w = Psi_c^T (Psi_c Psi_c^T + lambda I)^-1 J_c (centred Psi, J, which
  solves for the offset v exactly), lambda = ``ridge`` x trace(Psi_c Psi_c^T) / K.

Update (all three): theta <- theta - learning_rate * gradient (costs are minimised).  The learning rate is
the one tuned setting (``pi2 bench sweep``; tuned values per DOF count in :data:`TUNED_LEARNING_RATES`,
figures in docs/updaters.md).  These estimators assume on-policy roll-outs: reused roll-outs
(``batch.reused``) are ignored (``accepts_reuse = False``; run them with n_reuse = 0).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pi2_ros.core.pi2 import _r_diagonal, validate_costs
from pi2_ros.core.updaters import RolloutBatch, Updater, UpdateResult, register_updater

__all__ = [
    "ENAC",
    "GPOMDP",
    "REINFORCE",
    "TUNED_LEARNING_RATES",
    "GradientUpdater",
    "enac_gradient",
    "episodic_costs",
    "gpomdp_gradient",
    "immediate_costs",
    "noise_draws",
    "noise_std",
    "reinforce_gradient",
    "tuned_learning_rate",
]

#: Learning rates tuned on the via-point task by ``pi2 bench sweep`` (docs/updaters.md), by DOF count.
TUNED_LEARNING_RATES: dict[str, dict[int, float]] = {
    "reinforce": {2: 3.0, 10: 0.3, 50: 0.1},
    "gpomdp": {2: 3.0, 10: 0.3, 50: 0.1},
    "enac": {2: 0.015, 10: 0.02, 50: 0.1},
}


def tuned_learning_rate(algo: str, n_dofs: int) -> float:
    """:data:`TUNED_LEARNING_RATES`, interpolated in log(rate) over log(d) for other DOF counts."""
    table = TUNED_LEARNING_RATES[algo]
    if n_dofs in table:
        return table[n_dofs]
    ds = sorted(table)
    return float(np.exp(np.interp(np.log(n_dofs), np.log(ds), np.log([table[d] for d in ds]))))


# --- shared pieces ------------------------------------------------------------------------------------


def noise_draws(eps: np.ndarray) -> np.ndarray:
    """The independent Gaussian draws in the noise, placed at the sample where each was drawn.

    Args:
        eps: (K, N, D, B) noise.

    Returns:
        (K, N, D, B): eps[:, 0] at t = 0; eps[:, t] where eps changed from t - 1, else 0.  For the
        exploration models of :mod:`pi2_ros.core.exploration` the non-zero entries are exactly the draws.
    """
    eps = np.asarray(eps, dtype=float)
    draws = np.zeros_like(eps)
    draws[:, 0] = eps[:, 0]
    changed = eps[:, 1:] != eps[:, :-1]
    draws[:, 1:] = np.where(changed, eps[:, 1:], 0.0)
    return draws


def noise_std(draws: np.ndarray) -> np.ndarray:
    """Per-DOF root mean square of the non-zero draws, (D,) (0 where a DOF got no noise)."""
    d = np.asarray(draws, dtype=float)
    sq = np.einsum("kndb,kndb->d", d, d)
    count = np.count_nonzero(d, axis=(0, 1, 3))
    return np.sqrt(np.where(count > 0, sq / np.maximum(count, 1), 0.0))


def _eligibility(draws: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """grad_theta log N(v; 0, sigma^2) = v / sigma^2 per draw; 0 for DOFs without noise."""
    inv_var = np.where(sigma > 0, 1.0 / np.where(sigma > 0, sigma, 1.0) ** 2, 0.0)
    return draws * inv_var[None, None, :, None]


def immediate_costs(batch: RolloutBatch) -> np.ndarray:
    """r_t = q_t + 0.5 (theta + eps_t)^T R (theta + eps_t), phi_N added at the last sample, (K, N)."""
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


def _optimal_baseline_gradient(psi: np.ndarray, cost: np.ndarray) -> np.ndarray:
    # g_h = <psi_h (J - b_h)>, b_h = <psi_h^2 J> / <psi_h^2>; psi (K, ...), cost broadcastable to psi.
    p2 = psi * psi
    den = p2.mean(axis=0)
    b = np.where(den > 0, (p2 * cost).mean(axis=0) / np.where(den > 0, den, 1.0), 0.0)
    return (psi * (cost - b[None])).mean(axis=0)


def reinforce_gradient(draws: np.ndarray, sigma: np.ndarray, costs: np.ndarray) -> np.ndarray:
    """Episodic REINFORCE with the optimal per-parameter baseline.

    Args:
        draws: (K, N, D, B) from :func:`noise_draws`; sigma: (D,) noise std; costs: (K,) J_k.

    Returns:
        (D, B) estimate of dE[J]/dtheta.
    """
    psi = _eligibility(draws, sigma).sum(axis=1)
    return _optimal_baseline_gradient(psi, np.asarray(costs, dtype=float)[:, None, None])


def gpomdp_gradient(draws: np.ndarray, sigma: np.ndarray, step_costs: np.ndarray) -> np.ndarray:
    """GPOMDP with time-dependent optimal baselines.

    Args:
        draws: (K, N, D, B); sigma: (D,); step_costs: (K, N) immediate costs r_t.

    Returns:
        (D, B) estimate of dE[J]/dtheta: sum over t of the optimal-baseline estimate for r_t with the
        eligibility of the draws made up to t.
    """
    psi_t = np.cumsum(_eligibility(draws, sigma), axis=1)  # (K, N, D, B)
    r = np.asarray(step_costs, dtype=float)[:, :, None, None]
    p2 = psi_t * psi_t
    den = p2.mean(axis=0)
    b = np.where(den > 0, (p2 * r).mean(axis=0) / np.where(den > 0, den, 1.0), 0.0)
    return (psi_t * (r - b[None])).mean(axis=0).sum(axis=0)


def enac_gradient(draws: np.ndarray, sigma: np.ndarray, costs: np.ndarray, ridge: float = 1e-3) -> np.ndarray:
    """Episodic Natural Actor-Critic: the natural gradient w from J_k ~= psi_k^T w + v (ridge, dual form).

    Args:
        draws: (K, N, D, B); sigma: (D,); costs: (K,) J_k; ridge: lambda relative to trace / K.

    Returns:
        (D, B) natural gradient (F^-1 g; for Gaussian noise F = Sigma^-1, so w ~= Sigma dE[J]/dtheta).
    """
    psi = _eligibility(draws, sigma).sum(axis=1)
    k = psi.shape[0]
    x = psi.reshape(k, -1)
    xc = x - x.mean(axis=0)
    j = np.asarray(costs, dtype=float)
    jc = j - j.mean()
    gram = xc @ xc.T
    lam = ridge * np.trace(gram) / k
    if not lam > 0:
        return np.zeros(psi.shape[1:])
    w = xc.T @ np.linalg.solve(gram + lam * np.eye(k), jc)
    return w.reshape(psi.shape[1:])


# --- updaters -----------------------------------------------------------------------------------------


class GradientUpdater(Updater):
    """theta <- theta - learning_rate * gradient estimate from the on-policy roll-outs of the batch.

    Args:
        learning_rate: step size [theta units per cost-gradient unit]; see :data:`TUNED_LEARNING_RATES`.
        max_step: optional bound on the largest |delta theta| component (theta units), None = none; a
            safeguard for robot runs, off in the benchmark.
    """

    accepts_reuse = False

    def __init__(self, learning_rate: float = 1.0, max_step: float | None = None) -> None:
        if not (np.isfinite(learning_rate) and learning_rate > 0):
            raise ValueError(
                f"{type(self).__name__}: learning_rate must be finite and > 0, got {learning_rate}"
            )
        if max_step is not None and not max_step > 0:
            raise ValueError(f"{type(self).__name__}: max_step must be > 0 or None, got {max_step}")
        self.learning_rate = float(learning_rate)
        self.max_step = None if max_step is None else float(max_step)

    def gradient(self, batch: RolloutBatch, draws: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """(D, B) descent direction estimate (subclasses)."""
        raise NotImplementedError

    @staticmethod
    def on_policy(batch: RolloutBatch) -> RolloutBatch:
        """The batch without reused roll-outs (their noise is not a draw of the current policy)."""
        if batch.reused is None or not np.any(batch.reused):
            return batch
        keep = ~np.asarray(batch.reused, dtype=bool)
        return RolloutBatch(
            theta=batch.theta,
            eps=np.asarray(batch.eps)[keep],
            state_costs=np.asarray(batch.state_costs)[keep],
            terminal_costs=np.asarray(batch.terminal_costs)[keep],
            basis=batch.basis,
            activations=batch.activations,
            control_weights=batch.control_weights,
            update=batch.update,
            reused=np.zeros(int(keep.sum()), dtype=bool),
            coefficients=None if batch.coefficients is None else np.asarray(batch.coefficients)[keep],
        )

    def update(self, batch: RolloutBatch) -> UpdateResult:
        batch = self.on_policy(batch)
        theta = np.asarray(batch.theta, dtype=float)
        if len(batch.eps) < 2:
            # A gradient (and a baseline) needs at least two roll-outs; keep theta.
            return UpdateResult(theta=theta.copy(), info={"gradient_norm": 0.0, "skipped": True})
        draws = noise_draws(batch.eps)
        sigma = noise_std(draws)
        grad = self.gradient(batch, draws, sigma)
        step = -self.learning_rate * grad
        if self.max_step is not None:
            top = np.abs(step).max(initial=0.0)
            if top > self.max_step:
                step *= self.max_step / top
        return UpdateResult(
            theta=theta + step,
            info={"gradient_norm": float(np.linalg.norm(grad)), "noise_std": sigma.tolist()},
        )

    def state_dict(self) -> dict[str, Any]:
        return {}


@register_updater("reinforce")
class REINFORCE(GradientUpdater):
    """Episodic REINFORCE with the optimal baseline (:func:`reinforce_gradient`)."""

    def gradient(self, batch: RolloutBatch, draws: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        return reinforce_gradient(draws, sigma, episodic_costs(batch))


@register_updater("gpomdp")
class GPOMDP(GradientUpdater):
    """GPOMDP with time-dependent optimal baselines (:func:`gpomdp_gradient`)."""

    def gradient(self, batch: RolloutBatch, draws: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        return gpomdp_gradient(draws, sigma, immediate_costs(batch))


@register_updater("enac")
class ENAC(GradientUpdater):
    """Episodic Natural Actor-Critic (:func:`enac_gradient`).

    Args:
        learning_rate: step along the natural gradient; ridge: regression regulariser (see module doc).
    """

    def __init__(
        self, learning_rate: float = 1.0, ridge: float = 1e-3, max_step: float | None = None
    ) -> None:
        super().__init__(learning_rate, max_step)
        if not ridge > 0:
            raise ValueError(f"ENAC: ridge must be > 0, got {ridge}")
        self.ridge = float(ridge)

    def gradient(self, batch: RolloutBatch, draws: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        return enac_gradient(draws, sigma, episodic_costs(batch), self.ridge)
