"""The PI2 parameter update of Theodorou, Buchli & Schaal (ICRA 2010), Table I, vectorised.

Shapes: K roll-outs, N time samples, D DOFs, B basis functions per DOF.  Each DOF is its own 1-D policy of
Table I (its own g_t, M_t, theta); the DOFs share the roll-outs' cost-to-go S, which couples them.

Step by step (Table I):

2.1  M_t = R^-1 g_t g_t^T / (g_t^T R^-1 g_t): rank-1 projection onto g_t in the R metric.  Where
     g_t^T R^-1 g_t ~ 0 (g - y0 = 0, or the phase has died out) the parameters have no effect on the
     dynamics at t, M_t is undefined and that (t, DOF) is left out of steps 3-4 (M_t eps_t := 0, weight 0).
2.2  S(tau_i,k) = phi_N,k + sum_{j>=i} q_j,k
                  + 1/2 sum_{j>=i+1} (theta + M_j eps_j,k)^T R (theta + M_j eps_j,k)
2.3  P(tau_i,k) = exp(-c (S - min_k S) / (max_k S - min_k S)) / sum_k(...), c = 10 (eq. 22).  Where
     max == min (all roll-outs equally good from t_i on) P = 1/K.
3.1  delta theta_i = sum_k P(tau_i,k) M_i,k eps_i,k
4    delta theta^m = sum_i (N - i) w^m_i delta theta^m_i / sum_i (N - i) w^m_i,
     w^m_i the activation of basis m
5    theta <- theta + delta theta   (done by the caller / :class:`pi2_ros.core.updaters.PI2`)

Because eq. (22) normalises by max - min, the update is invariant to adding a constant to S and to scaling
all costs (q, phi and R) by a positive factor.  The implementation exploits the latter to stay finite for
huge cost ranges: all costs are divided by their largest magnitude before S is formed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "PI2Result",
    "Projection",
    "control_costs",
    "pi2_update",
    "projected_noise",
    "projection_coefficients",
    "rollout_control_costs",
    "validate_costs",
]


@dataclass
class PI2Result:
    """Output of :func:`pi2_update`.

    Attributes:
        delta_theta: (D, B) the update of step 4.
        probabilities: (K, N) P(tau_i,k) of eq. (22); each column sums to 1.
        cost_to_go: (K, N) S(tau_i,k) of step 2.2 (in the caller's units).
        coefficients: (K, N, D) c such that M_t eps_t = c R^-1 g_t (0 where M_t is undefined).
        r_inv_basis: (N, D, B) R^-1 g_t.
    """

    delta_theta: np.ndarray
    probabilities: np.ndarray
    cost_to_go: np.ndarray
    coefficients: np.ndarray
    r_inv_basis: np.ndarray

    @property
    def projected_noise(self) -> np.ndarray:
        """M_t eps_t, (K, N, D, B) (built on demand: the update itself never needs the full array)."""
        return self.coefficients[..., None] * self.r_inv_basis[None]


def validate_costs(state_costs: np.ndarray, terminal_costs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Check shapes (K, N) and (K,) and finiteness; a NaN/inf is reported with its roll-out index."""
    q = np.asarray(state_costs, dtype=float)
    phi = np.asarray(terminal_costs, dtype=float).reshape(-1)
    if q.ndim != 2:
        raise ValueError(f"state_costs must be (K, N), got shape {q.shape}")
    if phi.shape != (q.shape[0],):
        raise ValueError(f"terminal_costs must be (K,) = ({q.shape[0]},), got shape {phi.shape}")
    bad_q = ~np.isfinite(q)
    if bad_q.any():
        k, i = np.argwhere(bad_q)[0]
        raise ValueError(f"roll-out {k}: state cost at time step {i} is {q[k, i]} (must be finite)")
    bad_phi = ~np.isfinite(phi)
    if bad_phi.any():
        k = int(np.flatnonzero(bad_phi)[0])
        raise ValueError(f"roll-out {k}: terminal cost is {phi[k]} (must be finite)")
    return q, phi


def _r_diagonal(control_weights: np.ndarray, n_dofs: int, n_bases: int) -> np.ndarray:
    r = np.asarray(control_weights, dtype=float)
    if r.ndim == 0:
        r = np.full((n_dofs, n_bases), float(r))
    elif r.shape == (n_dofs,):
        r = np.repeat(r[:, None], n_bases, axis=1)
    elif r.shape != (n_dofs, n_bases):
        raise ValueError(
            f"control weights R must be scalar, ({n_dofs},) or ({n_dofs}, {n_bases}), got {r.shape}"
        )
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError("control weights R must be finite and > 0 (R^-1 is used in M_t)")
    return r


def projected_noise(
    eps: np.ndarray, basis: np.ndarray, control_weights: np.ndarray, rel_tol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray]:
    """M_t eps_t of Table I step 2.1 for every roll-out, sample and DOF.

    Args:
        eps: (K, N, D, B) noise; basis: g_t, (N, D, B); control_weights: diagonal of R, (D,) or (D, B).
        rel_tol: g^T R^-1 g below rel_tol * its maximum (or exactly 0) counts as ~0.

    Returns:
        (m_eps (K, N, D, B), valid (N, D) bool -- where M_t is defined).
    """
    coef, r_inv_g, _, valid = _projection(eps, basis, control_weights, rel_tol)
    return coef[..., None] * r_inv_g[None], valid


def _basis_terms(
    basis: np.ndarray, control_weights: np.ndarray, rel_tol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What M_t needs of g_t alone: (R^-1 g (N, D, B), g^T R^-1 g (N, D), valid (N, D))."""
    g = np.asarray(basis, dtype=float)
    _, n_d, n_b = g.shape
    r_inv = 1.0 / _r_diagonal(control_weights, n_d, n_b)
    r_inv_g = r_inv[None] * g
    denom = np.einsum("ndb,ndb->nd", g, r_inv_g)
    top = denom.max(initial=0.0)
    valid = denom > rel_tol * top if top > 0 else np.zeros(denom.shape, dtype=bool)
    return r_inv_g, denom, valid


def _coefficient_terms(g: np.ndarray, denom: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(g_t flat (N * D, B), contiguous; 1 / g^T R^-1 g where valid, else 0, (N, D))."""
    n, n_d, n_b = g.shape
    return g.reshape(n * n_d, n_b), valid / np.where(valid, denom, 1.0)


def _coefficients(eps: np.ndarray, g_flat: np.ndarray, factor: np.ndarray) -> np.ndarray:
    # M eps = R^-1 g (g^T eps) / (g^T R^-1 g): a scalar per (k, t, dof) times R^-1 g.
    k = eps.shape[0]
    n, n_d = factor.shape
    g_eps = np.einsum("kib,ib->ki", eps.reshape(k, n * n_d, g_flat.shape[1]), g_flat)
    return g_eps.reshape(k, n, n_d) * factor[None]


def projection_coefficients(
    eps: np.ndarray, basis: np.ndarray, control_weights: np.ndarray, rel_tol: float = 1e-12
) -> np.ndarray:
    """The scalars c of M_t eps_t = c R^-1 g_t (Table I step 2.1), (K, N, D); 0 where M_t is undefined.

    Each roll-out's row depends on that roll-out's noise alone (bit for bit), so a caller that keeps
    roll-outs from one update to the next (the learner's reuse) can compute them once per roll-out and pass
    them to :func:`pi2_update` and :func:`rollout_control_costs` as ``coefficients``.

    Args:
        eps: (K, N, D, B) noise; basis: g_t, (N, D, B); control_weights: diagonal of R, (D,) or (D, B).
    """
    return Projection(basis, control_weights, rel_tol).coefficients(eps)


class Projection:
    """M_t of Table I step 2.1 for one basis g_t (N, D, B) and R: built once, applied to many roll-outs.

    Attributes:
        r_inv_basis: R^-1 g_t, (N, D, B); denom: g_t^T R^-1 g_t, (N, D), 0 where invalid;
        valid: (N, D) bool, where M_t is defined.
    """

    def __init__(self, basis: np.ndarray, control_weights: np.ndarray, rel_tol: float = 1e-12) -> None:
        self.basis = np.asarray(basis, dtype=float)
        self.control_weights = np.asarray(control_weights, dtype=float)
        self.r_inv_basis, denom, self.valid = _basis_terms(self.basis, self.control_weights, rel_tol)
        self.denom = denom * self.valid
        # the flat basis is copied once here, not at every call (a task's g_t need not be contiguous)
        g_flat, self._factor = _coefficient_terms(self.basis, denom, self.valid)
        self._g_flat = np.ascontiguousarray(g_flat)

    def coefficients(self, eps: np.ndarray) -> np.ndarray:
        """:func:`projection_coefficients` of eps (K, N, D, B), (K, N, D)."""
        return _coefficients(np.asarray(eps, dtype=float), self._g_flat, self._factor)

    def control_costs(self, theta: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
        """0.5 (theta + M_t eps_t)^T R (theta + M_t eps_t), (K, N), from eps's coefficients (K, N, D)."""
        return _factored_control_costs(
            np.asarray(theta, dtype=float), np.asarray(coefficients, dtype=float), self.basis, self.denom,
            self.control_weights,
        )


def _projection(
    eps: np.ndarray | None,
    basis: np.ndarray,
    control_weights: np.ndarray,
    rel_tol: float = 1e-12,
    coefficients: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """M_t eps_t in factored form: (coef (K, N, D), R^-1 g (N, D, B), g^T R^-1 g (N, D), valid (N, D)).

    ``coefficients``: coef already computed (:func:`projection_coefficients`); eps is then not read."""
    g = np.asarray(basis, dtype=float)
    r_inv_g, denom, valid = _basis_terms(g, control_weights, rel_tol)
    coef = (_coefficients(eps, *_coefficient_terms(g, denom, valid)) if coefficients is None
            else np.asarray(coefficients, float))
    return coef, r_inv_g, denom * valid, valid


def control_costs(theta: np.ndarray, m_eps: np.ndarray, control_weights: np.ndarray) -> np.ndarray:
    """0.5 (theta + M_t eps_t)^T R (theta + M_t eps_t) per roll-out and sample, (K, N)."""
    theta = np.asarray(theta, dtype=float)
    r = _r_diagonal(control_weights, *theta.shape)
    # Expanded so no (K, N, D, B) temporary beyond m_eps itself is needed.
    k, n = m_eps.shape[:2]
    flat = m_eps.reshape(k * n, -1)
    base = np.sum(r * theta * theta)
    cross = flat @ (r * theta).ravel()
    quad = np.einsum("ij,ij->i", flat * r.ravel(), flat)
    return 0.5 * (base + 2.0 * cross + quad).reshape(k, n)


def _factored_control_costs(
    theta: np.ndarray, coef: np.ndarray, basis: np.ndarray, denom: np.ndarray, control_weights: np.ndarray
) -> np.ndarray:
    # 0.5 (theta + M eps)^T R (theta + M eps) with M eps = coef R^-1 g: R cancels against R^-1, leaving
    # theta^T R theta + 2 coef g^T theta + coef^2 g^T R^-1 g -- no (K, N, D, B) array needed.
    r = _r_diagonal(control_weights, *theta.shape)
    g_theta = np.einsum("ndb,db->nd", basis, theta)
    return 0.5 * (
        np.sum(r * theta * theta)
        + 2.0 * np.einsum("knd,nd->kn", coef, g_theta)
        + np.einsum("knd,knd,nd->kn", coef, coef, denom)
    )


def rollout_control_costs(
    theta: np.ndarray,
    eps: np.ndarray | None,
    basis: np.ndarray,
    control_weights: np.ndarray,
    coefficients: np.ndarray | None = None,
) -> np.ndarray:
    """0.5 (theta + M_t eps_t)^T R (theta + M_t eps_t), (K, N), for eps (K, N, D, B) and g_t (N, D, B).

    ``coefficients``: eps's :func:`projection_coefficients`, (K, N, D), if the caller has them (eps may
    then be None)."""
    theta = np.asarray(theta, dtype=float)
    basis = np.asarray(basis, dtype=float)
    if eps is not None:
        eps = np.asarray(eps, dtype=float)
    coef, _, denom, _ = _projection(eps, basis, control_weights, coefficients=coefficients)
    return _factored_control_costs(theta, coef, basis, denom, control_weights)


def pi2_update(
    theta: np.ndarray,
    eps: np.ndarray | None,
    state_costs: np.ndarray,
    terminal_costs: np.ndarray,
    basis: np.ndarray,
    activations: np.ndarray,
    control_weights: np.ndarray,
    c: float = 10.0,
    time_weighting: bool = True,
    coefficients: np.ndarray | None = None,
) -> PI2Result:
    """One PI2 update (Table I steps 2-4).

    Args:
        theta: (D, B) current parameters; the roll-outs executed theta + eps_t.
        eps: (K, N, D, B) noise of every roll-out at every sample; None when ``coefficients`` are given
            (the update needs eps only through them).
        state_costs: (K, N) q_t; terminal_costs: (K,) phi_N.
        basis: g_t of eq. (21), (N, D, B).
        activations: basis activations w^m_t, (N, B) (shared by all DOFs) or (N, D, B).
        control_weights: diagonal of R, (D,) or (D, B), > 0.
        c: the constant of eq. (22).
        time_weighting: use the (N - i) factor of step 4 (True in the paper).
        coefficients: eps's :func:`projection_coefficients`, (K, N, D), when the caller already has them
            (the learner computes each roll-out's once); the update is then the same bit for bit.

    Returns:
        :class:`PI2Result`; ``theta + result.delta_theta`` is the new theta.

    Raises:
        ValueError: inconsistent shapes, NaN/inf costs (naming the roll-out), non-positive R.
    """
    theta = np.asarray(theta, dtype=float)
    q, phi = validate_costs(state_costs, terminal_costs)
    if theta.ndim != 2:
        raise ValueError(f"theta must be (D, B), got shape {theta.shape}")
    n_d, n_b = theta.shape
    n_k, n = q.shape
    if eps is None and coefficients is None:
        raise ValueError("pi2_update needs eps or its coefficients")
    if eps is not None:
        eps = np.asarray(eps, dtype=float)
        if eps.shape != (n_k, n, n_d, n_b):
            raise ValueError(f"eps must be (K, N, D, B) = {(n_k, n, n_d, n_b)}, got {eps.shape}")
    if coefficients is not None:
        coefficients = np.asarray(coefficients, dtype=float)
        if coefficients.shape != (n_k, n, n_d):
            raise ValueError(f"coefficients must be (K, N, D) = {(n_k, n, n_d)}, got {coefficients.shape}")
    # A NaN or inf in eps always reaches its coefficients (inf * 0 is NaN), so checking those suffices.
    checked = eps if coefficients is None else coefficients
    if not np.all(np.isfinite(checked)):
        k = int(np.flatnonzero(~np.isfinite(checked).reshape(n_k, -1).all(axis=1))[0])
        raise ValueError(f"roll-out {k}: exploration noise contains NaN or inf")
    basis = np.asarray(basis, dtype=float)
    if basis.shape != (n, n_d, n_b):
        raise ValueError(f"basis g_t must be (N, D, B) = {(n, n_d, n_b)}, got {basis.shape}")
    w = np.asarray(activations, dtype=float)
    if w.shape == (n, n_b):
        w = w[:, None, :]
    elif w.shape != (n, n_d, n_b):
        raise ValueError(f"activations must be (N, B) = {(n, n_b)} or (N, D, B), got {w.shape}")
    if not np.isfinite(c) or c <= 0:
        raise ValueError(f"c must be finite and > 0, got {c!r}")

    coef, r_inv_g, denom, valid = _projection(eps, basis, control_weights, coefficients=coefficients)
    ctrl = _factored_control_costs(theta, coef, basis, denom, control_weights)

    # Scale all costs by one positive factor: P is invariant to it and S cannot overflow.
    scale = max(np.abs(q).max(initial=0.0), np.abs(phi).max(initial=0.0), np.abs(ctrl).max(initial=0.0))
    scale = scale if scale > 0 and np.isfinite(scale) else 1.0
    qs, phis, ctrls = q / scale, phi / scale, ctrl / scale
    # S_i = phi + sum_{j>=i} q_j + sum_{j>=i+1} ctrl_j (reverse cumulative sums along time).
    q_to_go = np.cumsum(qs[:, ::-1], axis=1)[:, ::-1]
    c_to_go = np.cumsum(ctrls[:, ::-1], axis=1)[:, ::-1]
    s = phis[:, None] + q_to_go
    s[:, :-1] += c_to_go[:, 1:]

    s_min = s.min(axis=0, keepdims=True)
    s_range = s.max(axis=0, keepdims=True) - s_min
    # Relative tolerance: a range at rounding level of |S| is no information, so P stays uniform there.
    flat = s_range <= 1e-12 * np.maximum(np.abs(s).max(axis=0, keepdims=True), 1e-300)
    expo = np.exp(-c * (s - s_min) / np.where(flat, 1.0, s_range))
    expo = np.where(flat, 1.0, expo)
    p = expo / expo.sum(axis=0, keepdims=True)

    dtheta_t = np.einsum("kn,knd->nd", p, coef)[..., None] * r_inv_g
    time_w = (n - np.arange(n, dtype=float)) if time_weighting else np.ones(n)
    weights = time_w[:, None, None] * w * valid[:, :, None]
    wsum = weights.sum(axis=0)
    num = np.einsum("ndb,ndb->db", weights, dtheta_t)
    delta = np.where(wsum > 0, num / np.where(wsum > 0, wsum, 1.0), 0.0)
    return PI2Result(
        delta_theta=delta, probabilities=p, cost_to_go=s * scale, coefficients=coef, r_inv_basis=r_inv_g
    )
