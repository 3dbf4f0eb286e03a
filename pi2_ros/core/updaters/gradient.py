"""The paper's gradient baselines as updaters: REINFORCE (optimal baseline), GPOMDP and episodic Natural
Actor-Critic (Theodorou, Buchli & Schaal, ICRA 2010, section IV: "comparison with REINFORCE, GPOMDP, eNAC").

Policy: the DMP with Gaussian parameter noise, roll-out k executing theta + eps_{k,t}, eps drawn by the run's
exploration model with the per-DOF std sigma_d that the learner hands over (``RolloutBatch.noise_std``).
The likelihood ratio ("characteristic eligibility") of a draw v of N(0, sigma_d^2) added to parameter
(d, b) is grad_theta log N(v; 0, sigma_d^2) = v / sigma_d^2.  Which samples of eps are draws is read off the
noise itself (:func:`noise_draws`): a parameter's noise is a new draw where it changes value -- the first
sample for episodic noise (``gaussian_episodic``, drawn once per roll-out and held: the default these
methods run with), every sample for per-step Gaussian noise (``gaussian``).

These are the two noise models under which the score-function estimate is the gradient of the expected
cost: every parameter is perturbed at every sample, so theta enters the executed movement only through
theta + eps.  The paper's most-active-basis noise perturbs one basis weight per DOF at a time; a weight
then also acts, unperturbed, where it is not the most active, and that effect has no likelihood ratio --
the estimate misses it (measured: cosine 0.3-0.8 with the true gradient at 2 DOF).  The updaters therefore
refuse noise that perturbs only part of a DOF's parameters at a draw (:func:`check_full_draws`).

Cost of a roll-out (what the gradients descend): J_k = phi_N + sum_t [q_t + 0.5 (theta + eps_t)^T R
(theta + eps_t)] (:func:`~pi2_ros.core.updaters.base.episodic_costs`).

Estimators (h: one parameter (d, b); <.> the mean over the K roll-outs; psi_k = sum of roll-out k's
eligibilities; Psi_{k,t} = the sum of those drawn at or before sample t):

* REINFORCE (Williams 1992) with the optimal baseline per parameter (Peters & Schaal 2008, "Reinforcement
  learning of motor skills with policy gradients", eq. 9-10): b_h = <psi_h^2 J> / <psi_h^2>,
  g_h = <psi_h (J - b_h)>.
* GPOMDP (Baxter & Bartlett 2001) with time-dependent optimal baselines (Peters & Schaal 2008, eq. 13-14):
  g_h = sum_t <Psi_{t,h} (r_t - b_{t,h})>, b_{t,h} = <Psi_{t,h}^2 r_t> / <Psi_{t,h}^2>, r_t the immediate
  cost (phi_N added at the last sample).  With episodic noise every draw is made at t = 0, so GPOMDP and
  REINFORCE differ only in their baselines; with per-step noise draws after t do not count for r_t.
* eNAC (Peters & Schaal 2008, "Natural Actor-Critic", Neurocomputing 71, Table 2): least squares
  J_k = psi_k^T w + v over roll-outs executed with the same theta; w is the natural gradient F^-1 g.  The
  regression is determined only with at least as many roll-outs as unknowns (free parameters + 1), so, as
  Peters and Schaal accumulate episodes until the estimate is determined, :class:`ENAC` keeps theta fixed
  and collects on-policy roll-outs over updates until it has ``rollouts_per_unknown`` x (P + 1) of them,
  then steps (P: free parameters, 21 / 101 / 501 for the 2 / 10 / 50-DOF arm).

* REINFORCE-KC ("known control"): the control cost 0.5 (theta + eps_t)^T R (theta + eps_t) is the learner's
  own (a task reports q_t and phi_N only: docs/core.md), so the part of J_k it contributes is known roll-out
  by roll-out.  Its linear part L_k = sum_t theta^T R eps_{k,t} has the exact likelihood-ratio expectation
  E[psi L] = N R theta, and its even part has expectation 0 against psi.  The estimate is
  REINFORCE(T + (1 - c) L) + c N R theta (T_k = phi_N + sum_t q_t), unbiased for any fixed c; c is the
  least-squares coefficient of T + L on L over the batch, clipped to [0, 1] (:func:`known_control_gradient`).
  Where the batch's task and control costs vary independently c is near 1 and the control term's share of
  the estimate's variance goes; where they cancel (at the optimum T's gradient is -N R theta) c is near 0
  and the estimate is REINFORCE's, whose variance then is small.  Its step is the implicit
  (proximal) step on the known quadratic: the new theta minimises g_T^T (theta' - theta) +
  |theta' - theta|^2 / (2 lr) + 0.5 N theta'^T R theta' (g_T = estimate - N R theta, the task's part), which
  is delta theta = -lr estimate / (1 + lr N R) per parameter: stable in the control directions at any
  learning rate.

Update of REINFORCE, GPOMDP and eNAC: theta <- theta - learning_rate * estimate (costs are minimised).  All
four estimators assume on-policy roll-outs: reused roll-outs (``batch.reused``) are ignored
(``accepts_reuse = False``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pi2_ros.core.pi2 import _r_diagonal, validate_costs
from pi2_ros.core.updaters.base import RolloutBatch, Updater, UpdateResult, episodic_costs, immediate_costs

__all__ = [
    "ENAC",
    "GPOMDP",
    "REINFORCE",
    "GradientUpdater",
    "check_full_draws",
    "eligibility",
    "enac_regression",
    "gpomdp_gradient",
    "known_control_gradient",
    "noise_draws",
    "reinforce_gradient",
]


# --- shared pieces ------------------------------------------------------------------------------------


def noise_draws(eps: np.ndarray) -> np.ndarray:
    """The independent Gaussian draws in the noise, placed at the sample where each was drawn.

    Args:
        eps: (K, N, D, B) noise.

    Returns:
        (K, N, D, B): eps[:, 0] at t = 0; eps[:, t] where eps changed from t - 1, else 0.
    """
    eps = np.asarray(eps, dtype=float)
    draws = np.zeros_like(eps)
    draws[:, 0] = eps[:, 0]
    changed = eps[:, 1:] != eps[:, :-1]
    draws[:, 1:] = np.where(changed, eps[:, 1:], 0.0)
    return draws


def check_full_draws(draws: np.ndarray, sigma: np.ndarray, who: str = "gradient") -> None:
    """Raise ValueError unless every draw perturbs every parameter of its (noisy) DOF.

    A sample t of roll-out k and DOF d either draws new values for all B parameters of d or for none
    (episodic noise: t = 0 only; per-step noise: every t).  Noise on some bases only (the paper's
    most-active-basis noise) has no likelihood-ratio gradient for theta (module docstring).
    """
    noisy = np.asarray(sigma) > 0
    drawn = draws[:, :, noisy, :] != 0.0  # (K, N, D', B)
    count = drawn.sum(axis=-1)
    partial = (count > 0) & (count < draws.shape[-1])
    # a Gaussian draw is exactly equal to the previous value (or 0) with probability 0; one basis missing
    # by coincidence would still be caught, so allow none
    if np.any(partial):
        raise ValueError(
            f"{who}: the exploration noise perturbs only some of a DOF's parameters at a time (e.g. the "
            "most-active-basis noise); its likelihood-ratio estimate misses theta's unperturbed effect. "
            "Run it with gaussian_episodic (default) or per-step gaussian noise."
        )


def eligibility(draws: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """grad_theta log N(v; 0, sigma_d^2) = v / sigma_d^2 per draw v, (K, N, D, B); 0 for DOFs without noise.

    Args:
        draws: (K, N, D, B) from :func:`noise_draws`; sigma: (D,) the std the draws were made with.
    """
    sigma = np.asarray(sigma, dtype=float)
    inv_var = np.where(sigma > 0, 1.0 / np.where(sigma > 0, sigma, 1.0) ** 2, 0.0)
    return draws * inv_var[None, None, :, None]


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
    psi = eligibility(draws, sigma).sum(axis=1)
    return _optimal_baseline_gradient(psi, np.asarray(costs, dtype=float)[:, None, None])


def gpomdp_gradient(draws: np.ndarray, sigma: np.ndarray, step_costs: np.ndarray) -> np.ndarray:
    """GPOMDP with time-dependent optimal baselines.

    Args:
        draws: (K, N, D, B); sigma: (D,); step_costs: (K, N) immediate costs r_t.

    Returns:
        (D, B) estimate of dE[J]/dtheta: sum over t of the optimal-baseline estimate for r_t with the
        eligibility of the draws made up to t.
    """
    psi_t = np.cumsum(eligibility(draws, sigma), axis=1)  # (K, N, D, B)
    r = np.asarray(step_costs, dtype=float)[:, :, None, None]
    p2 = psi_t * psi_t
    den = p2.mean(axis=0)
    b = np.where(den > 0, (p2 * r).mean(axis=0) / np.where(den > 0, den, 1.0), 0.0)
    return (psi_t * (r - b[None])).mean(axis=0).sum(axis=0)


def known_control_gradient(
    draws: np.ndarray, sigma: np.ndarray, task_costs: np.ndarray, control_linear: np.ndarray,
    control_gradient: np.ndarray,
) -> tuple[np.ndarray, float]:
    """REINFORCE's estimate of dE[J]/dtheta with the known control cost as a control variate.

    Args:
        draws: (K, N, D, B) from :func:`noise_draws`; sigma: (D,) noise std;
        task_costs: (K,) T_k = phi_N + sum_t q_t, the part of J_k the task reports;
        control_linear: (K,) L_k = sum_t theta^T R eps_{k,t}, the part of roll-out k's control cost linear in
            its noise; control_gradient: (D, B) E[psi L] (N R theta without a DOF coupling).

    Returns:
        (D, B) estimate REINFORCE(T + (1 - c) L) + c control_gradient, and c in [0, 1]: the least-squares
        coefficient of T + L on L over the batch (module docstring).
    """
    t = np.asarray(task_costs, dtype=float)
    lin = np.asarray(control_linear, dtype=float)
    y = t + lin
    lc = lin - lin.mean()
    ss = float(lc @ lc)
    c = float(np.clip(lc @ (y - y.mean()) / ss, 0.0, 1.0)) if ss > 0 else 0.0
    grad = reinforce_gradient(draws, sigma, t + (1.0 - c) * lin) + c * np.asarray(control_gradient)
    return grad, c


def enac_regression(psi: np.ndarray, costs: np.ndarray) -> tuple[np.ndarray, float]:
    """eNAC's least squares J_k = psi_k^T w + v (Peters & Schaal 2008, Table 2).

    Args:
        psi: (K, P) summed eligibilities of K roll-outs of the same policy; costs: (K,) J_k.

    Returns:
        (w (P,), v): the natural gradient and the value. Determined when K >= P + 1 and psi has full column
        rank; otherwise numpy's minimum-norm solution (the caller decides how many roll-outs it needs).
    """
    x = np.concatenate([np.asarray(psi, dtype=float), np.ones((len(psi), 1))], axis=1)
    sol, *_ = np.linalg.lstsq(x, np.asarray(costs, dtype=float), rcond=None)
    return sol[:-1], float(sol[-1])


# --- updaters -----------------------------------------------------------------------------------------


class GradientUpdater(Updater):
    """theta <- theta - learning_rate * gradient estimate from the on-policy roll-outs of the batch.

    Args:
        learning_rate: step size [theta units per cost-gradient unit].
        max_step: optional bound on the largest |delta theta| component (theta units), None = none; a
            safeguard for robot runs, off in the benchmark.
    """

    accepts_reuse = False

    def __init__(self, learning_rate: float = 1.0, max_step: float | None = None, trust: float | None = None
                 ) -> None:
        self.learning_rate = self._positive("learning_rate", learning_rate)
        self.max_step = None if max_step is None else self._positive("max_step", max_step)
        self.trust = None if trust is None else self._positive("trust", trust)
        #: diagnostics of the last update, merged into its UpdateResult.info
        self.info: dict[str, Any] = {}
        self._source: np.ndarray | None = None
        self._sign: np.ndarray | None = None

    def couple(self, source: np.ndarray, sign: np.ndarray) -> None:
        """Kept for the rules whose estimate depends on it (eNAC's unknowns, REINFORCE-KC's exact parts):
        DOF i explores as sign[i] x DOF source[i], so a coupled DOF's draws copy its source's."""
        self._source, self._sign = np.asarray(source, dtype=int), np.asarray(sign, dtype=float)

    def _positive(self, name: str, value: Any) -> float:
        # a keyword from a user's settings file: anything but a finite number > 0 is refused by name
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        if isinstance(value, bool) or not (math.isfinite(number) and number > 0):
            raise ValueError(f"{type(self).__name__}: {name} must be a finite number > 0, got {value!r}")
        return number

    def gradient(self, batch: RolloutBatch, draws: np.ndarray, sigma: np.ndarray) -> np.ndarray | None:
        """(D, B) descent direction estimate, or None to keep theta this update (subclasses)."""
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
            noise_std=batch.noise_std,
        )

    def update(self, batch: RolloutBatch) -> UpdateResult:
        batch = self.on_policy(batch)
        theta = np.asarray(batch.theta, dtype=float)
        if batch.noise_std is None:
            raise ValueError(f"{type(self).__name__}: the batch does not say its noise std (noise_std)")
        if len(batch.eps) < 2:
            # A gradient (and a baseline) needs at least two roll-outs; keep theta.
            return UpdateResult(theta=theta.copy(), info={"gradient_norm": 0.0, "skipped": True})
        sigma = np.broadcast_to(batch.noise_std, (theta.shape[0],))
        draws = noise_draws(batch.eps)
        check_full_draws(draws, sigma, type(self).__name__)
        self.info = {}
        grad = self.gradient(batch, draws, sigma)
        if grad is None:
            return UpdateResult(theta=theta.copy(), info={"gradient_norm": 0.0, "skipped": True})
        step = self.step(grad)
        if self.trust is not None:
            step = self.within_trust(step, sigma)
        if self.max_step is not None:
            top = np.abs(step).max(initial=0.0)
            if top > self.max_step:
                step *= self.max_step / top
        return UpdateResult(theta=theta + step,
                            info={"gradient_norm": float(np.linalg.norm(grad)), **self.info})

    def step(self, grad: np.ndarray) -> np.ndarray:
        """delta theta for the estimate ``grad`` (D, B): -learning_rate x grad."""
        return -self.learning_rate * grad

    def within_trust(self, step: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """``step`` (D, B) shortened per DOF so that its root mean square over the DOF's bases is at most
        ``trust`` x sigma_d, the std the batch explored with: the estimate is the gradient of the cost
        smoothed over that noise and says nothing of the cost further out."""
        assert self.trust is not None
        rms = np.sqrt(np.mean(step * step, axis=1))
        bound = self.trust * np.asarray(sigma, dtype=float)
        scale = np.where(rms > bound, bound / np.where(rms > 0, rms, 1.0), 1.0)
        self.info["trust_scale"] = float(scale.min(initial=1.0))
        return step * scale[:, None]


class REINFORCE(GradientUpdater):
    """Episodic REINFORCE with the optimal baseline (:func:`reinforce_gradient`)."""

    name = "reinforce"

    def gradient(self, batch: RolloutBatch, draws: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        return reinforce_gradient(draws, sigma, episodic_costs(batch))


class REINFORCEKC(GradientUpdater):
    """REINFORCE with the known control cost: its control variate and its implicit step
    (:func:`known_control_gradient`; module docstring).

    With a DOF coupling (DOF d explores as sign_d x DOF source_d, the dog's mirror) the exact parts follow the
    coupled noise: E[psi_d L] = sign_d sum over d' coupled to the same source of sign_d' N R_d' theta_d', and
    the implicit step's curvature is the sum of N R over those DOFs.

    Args: as :class:`GradientUpdater`.
    """

    name = "reinforce_kc"

    def __init__(self, learning_rate: float = 1.0, max_step: float | None = None, trust: float | None = 2.0
                 ) -> None:
        super().__init__(learning_rate, max_step, trust)
        self._curvature: np.ndarray | None = None

    def _exact_parts(self, theta: np.ndarray, nr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # (E[psi L], curvature of the summed control cost along each parameter's noise direction)
        if self._source is None:
            return nr * theta, nr
        assert self._sign is not None
        src, sign = self._source, self._sign[:, None]
        signed, curv = np.zeros_like(theta), np.zeros_like(theta)
        np.add.at(signed, src, sign * nr * theta)
        np.add.at(curv, src, nr)
        return sign * signed[src], curv[src]

    def gradient(self, batch: RolloutBatch, draws: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        q, phi = validate_costs(batch.state_costs, batch.terminal_costs)
        theta = np.asarray(batch.theta, dtype=float)
        r = _r_diagonal(batch.control_weights, *theta.shape)
        eps = np.asarray(batch.eps, dtype=float)
        lin = np.einsum("db,kndb->k", r * theta, eps)
        exact, self._curvature = self._exact_parts(theta, q.shape[1] * r)
        exact[np.asarray(sigma) <= 0] = 0.0  # a DOF without noise has no estimate, and keeps its theta
        grad, c = known_control_gradient(draws, sigma, q.sum(axis=1) + phi, lin, exact)
        self.info = {"control_variate": c}
        return grad

    def step(self, grad: np.ndarray) -> np.ndarray:
        assert self._curvature is not None
        return -self.learning_rate * grad / (1.0 + self.learning_rate * self._curvature)


class GPOMDP(GradientUpdater):
    """GPOMDP with time-dependent optimal baselines (:func:`gpomdp_gradient`)."""

    name = "gpomdp"

    def gradient(self, batch: RolloutBatch, draws: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        return gpomdp_gradient(draws, sigma, immediate_costs(batch))


class ENAC(GradientUpdater):
    """Episodic Natural Actor-Critic with a determined regression (:func:`enac_regression`).

    theta stays fixed while the on-policy roll-outs of successive updates are collected; once there are
    ceil(rollouts_per_unknown x (P + 1)) of them (P: free parameters, i.e. those of DOFs that carry their
    own noise), it regresses and steps along w, and collection starts again at the new theta.

    Args:
        learning_rate: step along the natural gradient [dimensionless: w is in theta units x cost];
        rollouts_per_unknown: roll-outs per unknown of the regression, >= 1 (1 = just determined);
        max_step: as :class:`GradientUpdater`.
    """

    name = "enac"

    def __init__(
        self, learning_rate: float = 1.0, rollouts_per_unknown: float = 1.0, max_step: float | None = None
    ) -> None:
        super().__init__(learning_rate, max_step)
        if not (np.isfinite(rollouts_per_unknown) and rollouts_per_unknown >= 1.0):
            raise ValueError(f"ENAC: rollouts_per_unknown must be >= 1, got {rollouts_per_unknown}")
        self.rollouts_per_unknown = float(rollouts_per_unknown)
        self._psi: list[np.ndarray] = []  # (P_free,) per collected roll-out
        self._costs: list[float] = []

    def needed(self, n_dofs: int, n_bases: int) -> int:
        """Roll-outs per regression: ceil(rollouts_per_unknown x (free parameters + 1))."""
        free = n_dofs if self._source is None else int(np.sum(self._source == np.arange(n_dofs)))
        return math.ceil(self.rollouts_per_unknown * (free * n_bases + 1))

    def gradient(self, batch: RolloutBatch, draws: np.ndarray, sigma: np.ndarray) -> np.ndarray | None:
        d, b = np.shape(batch.theta)
        free = np.arange(d) if self._source is None else np.flatnonzero(self._source == np.arange(d))
        psi = eligibility(draws, sigma).sum(axis=1)  # (K, D, B)
        self._psi.extend(psi[:, free].reshape(len(psi), -1))
        self._costs.extend(episodic_costs(batch).tolist())
        if len(self._costs) < self.needed(d, b):
            return None
        w, _ = enac_regression(np.array(self._psi), np.array(self._costs))
        self._psi, self._costs = [], []
        grad = np.zeros((d, b))
        grad[free] = w.reshape(len(free), b)
        if self._source is None:
            return grad
        # a coupled DOF moves as sign x its source: the step keeps theta in the coupled subspace
        assert self._sign is not None
        return grad[self._source] * self._sign[:, None]

    def state_dict(self) -> dict[str, Any]:
        return {"psi": [p.tolist() for p in self._psi], "costs": list(self._costs)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not state:
            return
        self._psi = [np.asarray(p, dtype=float) for p in state.get("psi", [])]
        self._costs = [float(c) for c in state.get("costs", [])]
