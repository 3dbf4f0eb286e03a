"""The PI2 update of Table I: probabilities, projection, invariances, a hand-computed case, guards."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pi2_ros.core.dmp import DMP, DMPConfig
from pi2_ros.core.pi2 import (
    Projection,
    control_costs,
    pi2_update,
    projected_noise,
    projection_coefficients,
    rollout_control_costs,
)
from pi2_ros.core.updaters import PI2, UPDATERS, RolloutBatch, make_updater


def problem(seed=0, k=6, n_dofs=3, n_bases=5, n_steps=None):
    rng = np.random.default_rng(seed)
    cfg = DMPConfig(n_dofs, n_bases, 0.5, 0.02)
    dmp = DMP(cfg)
    n = cfg.n_steps if n_steps is None else n_steps
    g = dmp.basis_vectors(np.zeros(n_dofs), np.linspace(0.5, 1.5, n_dofs))[:n]
    psi = dmp.activations()[:n]
    return dict(
        theta=rng.standard_normal((n_dofs, n_bases)) * 10,
        eps=rng.standard_normal((k, n, n_dofs, n_bases)),
        state_costs=rng.random((k, n)) * 100,
        terminal_costs=rng.random(k) * 10,
        basis=g,
        activations=psi,
        control_weights=np.linspace(1.0, 0.2, n_dofs),
    )


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), log_scale=st.floats(-200, 200), k=st.integers(1, 12))
def test_probabilities_sum_to_one_at_every_step(seed, log_scale, k):
    p = problem(seed, k=k)
    p["state_costs"] = p["state_costs"] * 10.0**log_scale
    res = pi2_update(**p)
    assert res.probabilities.shape == (k, p["basis"].shape[0])
    assert np.all(np.isfinite(res.probabilities)) and np.all(res.probabilities >= 0)
    assert np.allclose(res.probabilities.sum(axis=0), 1.0)
    assert np.all(np.isfinite(res.delta_theta))


def projection_matrix(g, r):
    """M_t as a B x B matrix for one DOF: apply projected_noise to the unit vectors."""
    b = g.shape[0]
    eye = np.eye(b)[:, None, None, :]  # (B, N=1, D=1, B) -- one 'roll-out' per unit vector
    m_eps, valid = projected_noise(eye, g[None, None, :], np.array([r]))
    assert valid.all()
    return m_eps[:, 0, 0, :].T  # column j = M e_j


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), b=st.integers(1, 8))
def test_m_is_an_r_metric_rank_one_projection(seed, b):
    rng = np.random.default_rng(seed)
    g = rng.standard_normal(b)
    r = rng.uniform(0.1, 10.0, size=b)
    g_arr = g[None, None, :]
    m_eps, _ = projected_noise(np.eye(b)[:, None, None, :], g_arr, r[None, :])
    m = m_eps[:, 0, 0, :].T
    assert np.allclose(m @ m, m, atol=1e-10)  # idempotent
    assert np.linalg.matrix_rank(m, tol=1e-9) == 1
    # M maps R^-1 g to itself and everything onto the direction R^-1 g (Table I step 2.1).
    rinv_g = g / r
    assert np.allclose(m @ rinv_g, rinv_g)
    u = rng.standard_normal(b)
    mu = m @ u
    assert np.allclose(mu, (g @ u) / (g @ rinv_g) * rinv_g)
    # Self-adjoint in the R^-1 ... i.e. R M is symmetric.
    rm = np.diag(r) @ m
    assert np.allclose(rm, rm.T, atol=1e-9)


def test_m_with_uniform_r_projects_onto_g():
    g = np.array([1.0, 2.0, 0.5])
    m = projection_matrix(g, 3.0)
    assert np.allclose(m, np.outer(g, g) / (g @ g))
    assert np.allclose(m @ g, g)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), const=st.floats(-1e6, 1e6, allow_nan=False))
def test_update_invariant_to_constant_added_to_costs(seed, const):
    p = problem(seed)
    base = pi2_update(**p).delta_theta
    p2 = dict(p, terminal_costs=p["terminal_costs"] + const)
    assert np.allclose(pi2_update(**p2).delta_theta, base, rtol=1e-6, atol=1e-9)
    p3 = dict(p, state_costs=p["state_costs"] + const / 100)
    assert np.allclose(pi2_update(**p3).delta_theta, base, rtol=1e-6, atol=1e-9)


def test_update_invariant_to_scaling_all_costs():
    p = problem(3)
    base = pi2_update(**p).delta_theta
    p2 = dict(
        p,
        state_costs=p["state_costs"] * 1e7,
        terminal_costs=p["terminal_costs"] * 1e7,
        control_weights=p["control_weights"] * 1e7,
    )
    assert np.allclose(pi2_update(**p2).delta_theta, base)


def test_hand_computed_one_basis_one_step():
    # N = 1, D = 1, B = 1: M = 1, S_k = phi_k + q_k (no control term from j >= 1), P ~ exp(-10 (S-min)/range).
    eps = np.array([1.0, -2.0, 4.0]).reshape(3, 1, 1, 1)
    q = np.array([[0.0], [1.0], [2.0]])
    res = pi2_update(
        theta=np.array([[5.0]]),
        eps=eps,
        state_costs=q,
        terminal_costs=np.zeros(3),
        basis=np.array([[[0.7]]]),
        activations=np.array([[0.3]]),
        control_weights=np.array([2.0]),
    )
    w = np.exp(-10 * np.array([0.0, 0.5, 1.0]))
    p = w / w.sum()
    assert np.allclose(res.probabilities[:, 0], p)
    assert res.delta_theta[0, 0] == pytest.approx(p @ np.array([1.0, -2.0, 4.0]))


def test_hand_computed_two_steps_with_control_cost():
    # N = 2: S_0 = q_0 + q_1 + 0.5 r (theta + eps_1)^2, S_1 = q_1; time weights (N - i) = 2, 1.
    theta, r = 1.0, 2.0
    eps = np.array([[0.5, -1.0], [-0.5, 2.0]]).reshape(2, 2, 1, 1)
    q = np.array([[1.0, 3.0], [2.0, 1.0]])
    res = pi2_update(
        theta=np.array([[theta]]),
        eps=eps,
        state_costs=q,
        terminal_costs=np.zeros(2),
        basis=np.ones((2, 1, 1)),
        activations=np.array([[1.0], [0.5]]),
        control_weights=np.array([r]),
    )
    s0 = q.sum(axis=1) + 0.5 * r * (theta + eps[:, 1, 0, 0]) ** 2
    s1 = q[:, 1]

    def probs(s):
        e = np.exp(-10 * (s - s.min()) / (s.max() - s.min()))
        return e / e.sum()

    d0 = probs(s0) @ eps[:, 0, 0, 0]
    d1 = probs(s1) @ eps[:, 1, 0, 0]
    expected = (2 * 1.0 * d0 + 1 * 0.5 * d1) / (2 * 1.0 + 1 * 0.5)
    assert res.delta_theta[0, 0] == pytest.approx(expected)
    assert np.allclose(res.cost_to_go, np.stack([s0, s1], axis=1))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_cost_names_the_rollout(bad):
    p = problem(1)
    p["state_costs"][3, 7] = bad
    with pytest.raises(ValueError, match="roll-out 3"):
        pi2_update(**p)
    p = problem(1)
    p["terminal_costs"][4] = bad
    with pytest.raises(ValueError, match="roll-out 4"):
        pi2_update(**p)


def test_equal_costs_give_uniform_probabilities():
    p = problem(2)
    p["state_costs"][:] = 5.0
    p["terminal_costs"][:] = 1.0
    p["theta"][:] = 0.0
    p["control_weights"] = np.full(3, 1e-30)  # make the control cost negligible
    res = pi2_update(**p)
    assert np.allclose(res.probabilities, 1.0 / 6)
    assert np.all(np.isfinite(res.delta_theta))


def test_basis_near_zero_is_guarded():
    p = problem(4)
    p["basis"] = np.zeros_like(p["basis"])  # e.g. start == goal: g - y0 = 0
    res = pi2_update(**p)
    assert np.array_equal(res.delta_theta, np.zeros_like(p["theta"]))
    # Only some steps / DOFs degenerate: the others still update, nothing is NaN.
    p = problem(4)
    p["basis"][:, 1] = 0.0
    p["basis"][:5] = 1e-300
    res = pi2_update(**p)
    assert np.all(np.isfinite(res.delta_theta))
    assert np.all(res.delta_theta[1] == 0) and np.any(res.delta_theta[0] != 0)


def test_huge_cost_ranges():
    p = problem(5)
    p["state_costs"][0] *= 1e300
    p["state_costs"][1] *= 1e-300
    res = pi2_update(**p)
    assert np.all(np.isfinite(res.delta_theta)) and np.allclose(res.probabilities.sum(axis=0), 1)


def test_best_rollout_dominates():
    p = problem(6)
    p["state_costs"][2] *= 1e-6
    p["terminal_costs"][2] = 0.0
    res = pi2_update(**p, c=1e4)
    assert np.allclose(res.probabilities[2, 0], 1.0)


def test_control_costs_expansion_matches_direct():
    p = problem(7)
    m_eps, _ = projected_noise(p["eps"], p["basis"], p["control_weights"])
    direct = 0.5 * np.einsum(
        "kndb,d,kndb->kn", p["theta"] + m_eps, p["control_weights"], p["theta"] + m_eps
    )
    assert np.allclose(control_costs(p["theta"], m_eps, p["control_weights"]), direct)
    assert np.allclose(rollout_control_costs(p["theta"], p["eps"], p["basis"], p["control_weights"]), direct)
    res = pi2_update(**p)
    assert np.allclose(res.projected_noise, m_eps)


def test_shape_and_weight_errors():
    p = problem(8)
    with pytest.raises(ValueError, match="eps"):
        pi2_update(**dict(p, eps=p["eps"][:, :3]))
    with pytest.raises(ValueError, match="R"):
        pi2_update(**dict(p, control_weights=np.zeros(3)))
    with pytest.raises(ValueError, match="terminal_costs"):
        pi2_update(**dict(p, terminal_costs=np.zeros(2)))


def test_registry_and_updater_matches_function():
    assert "pi2" in UPDATERS
    up = make_updater("pi2")
    assert isinstance(up, PI2)
    p = problem(9)
    batch = RolloutBatch(**p)
    out = up.update(batch)
    assert np.allclose(out.theta, p["theta"] + pi2_update(**p).delta_theta)
    with pytest.raises(ValueError, match="registered"):
        make_updater("nope")


def test_one_update_50_dofs_runs():
    # The time is measured by `pi2 bench pi2-update`; here only correctness at that size.
    p = problem(10, k=10, n_dofs=50, n_bases=10)
    res = pi2_update(**p)
    assert res.delta_theta.shape == (50, 10)


def test_coefficients_given_once_give_the_same_update_bit_for_bit():
    p = problem(seed=3, k=7)
    coef = projection_coefficients(p["eps"], p["basis"], p["control_weights"])
    plain, given = pi2_update(**p), pi2_update(**p, coefficients=coef)
    assert np.array_equal(plain.delta_theta, given.delta_theta)
    assert np.array_equal(plain.coefficients, coef)
    # each roll-out's row depends on its own noise only: the learner computes a reused roll-out's once
    rows = np.stack([projection_coefficients(e[None], p["basis"], p["control_weights"])[0] for e in p["eps"]])
    assert np.array_equal(rows, coef)
    proj = Projection(p["basis"], p["control_weights"])
    assert np.array_equal(proj.coefficients(p["eps"][2:5]), coef[2:5])
    assert np.array_equal(
        proj.control_costs(p["theta"], coef),
        rollout_control_costs(p["theta"], p["eps"], p["basis"], p["control_weights"]),
    )
    assert np.array_equal(
        rollout_control_costs(p["theta"], None, p["basis"], p["control_weights"], coefficients=coef),
        rollout_control_costs(p["theta"], p["eps"], p["basis"], p["control_weights"]),
    )


def test_given_coefficients_are_checked():
    p = problem(seed=4, k=5)
    coef = projection_coefficients(p["eps"], p["basis"], p["control_weights"])
    with pytest.raises(ValueError, match="coefficients must be"):
        pi2_update(**p, coefficients=coef[:4])
    p["eps"][3, 7, 1, 2] = np.nan
    bad = projection_coefficients(p["eps"], p["basis"], p["control_weights"])
    with pytest.raises(ValueError, match="roll-out 3: exploration noise"):
        pi2_update(**p, coefficients=bad)


def test_batch_noise_in_parts_is_read_concatenated_and_pi2_needs_only_coefficients():
    p = problem(seed=5, k=6)
    coef = projection_coefficients(p["eps"], p["basis"], p["control_weights"])
    whole = RolloutBatch(**p)
    parts = RolloutBatch(**{**p, "eps": (p["eps"][:2], p["eps"][2:])}, coefficients=coef)
    assert np.array_equal(PI2().update(parts).theta, PI2().update(whole).theta)
    assert parts._eps is None, "PI2 with coefficients must not assemble the noise"
    assert np.array_equal(parts.eps, p["eps"])
    with pytest.raises(ValueError, match="needs eps or its coefficients"):
        pi2_update(**{**p, "eps": None})
