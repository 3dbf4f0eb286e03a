"""Gradient estimators of pi2_ros.core.updaters.gradient against cases whose true gradient is known."""

from __future__ import annotations

import numpy as np
import pytest

from pi2_ros.core.exploration import GaussianExploration, MostActiveBasisExploration
from pi2_ros.core.updaters import RolloutBatch, make_updater
from pi2_ros.core.updaters.gradient import (
    check_full_draws,
    eligibility,
    enac_regression,
    gpomdp_gradient,
    known_control_gradient,
    noise_draws,
    reinforce_gradient,
)


def test_noise_draws_recover_the_draws_of_each_exploration_model():
    rng = np.random.default_rng(0)
    psi = np.exp(-0.5 * ((np.linspace(0, 1, 51)[:, None] - np.linspace(0, 1, 5)[None]) / 0.1) ** 2)
    eps = MostActiveBasisExploration(psi, 3, sigma=[1.0, 2.0, 4.0]).sample(rng, 400, 0)
    draws = noise_draws(eps)
    n_seg = len(np.unique(np.argmax(psi, axis=1)))
    # One draw per DOF and basis-activity segment; holding the value is not a new draw.
    assert np.count_nonzero(draws[0, :, 0]) == n_seg
    per_step = GaussianExploration(7, 2, 3, sigma=3.0).sample(rng, 2000, 0)
    np.testing.assert_array_equal(noise_draws(per_step), per_step)
    episodic = GaussianExploration(7, 2, 3, sigma=3.0, per_step=False).sample(rng, 5, 0)
    assert np.count_nonzero(noise_draws(episodic)[:, 1:]) == 0


def _quadratic(theta: np.ndarray, x: np.ndarray, a: np.ndarray, h: np.ndarray) -> np.ndarray:
    # J(theta + eps) = a^T u + 0.5 u^T H u, u = theta + eps, per roll-out.
    u = theta.ravel()[None] + x.reshape(len(x), -1)
    return u @ a + 0.5 * np.einsum("ki,ij,kj->k", u, h, u)


def test_reinforce_matches_the_true_gradient_of_a_linear_quadratic_toy():
    # E[J] over eps ~ N(0, sigma^2 I) has gradient a + H theta (H symmetric), independent of sigma.
    rng = np.random.default_rng(1)
    d, b, k, sigma = 2, 2, 200_000, 0.5
    theta = np.array([[1.0, -2.0], [0.5, 0.0]])
    a = np.array([1.0, -1.0, 2.0, 0.5])
    h = np.diag([2.0, 1.0, 0.5, 3.0])
    eps = sigma * rng.standard_normal((k, 1, d, b))
    costs = _quadratic(theta, eps, a, h)
    grad = reinforce_gradient(noise_draws(eps), np.full(d, sigma), costs)
    true = (a + h @ theta.ravel()).reshape(d, b)
    np.testing.assert_allclose(grad, true, atol=0.03)


def test_gpomdp_equals_reinforce_for_one_step_and_credits_only_earlier_draws():
    rng = np.random.default_rng(2)
    k, sigma = 100_000, 1.0
    eps1 = sigma * rng.standard_normal((k, 1, 1, 2))
    costs = _quadratic(np.zeros((1, 2)), eps1, np.array([1.0, 3.0]), np.eye(2))
    np.testing.assert_allclose(
        gpomdp_gradient(noise_draws(eps1), np.ones(1), costs[:, None]),
        reinforce_gradient(noise_draws(eps1), np.ones(1), costs),
        rtol=1e-12,
    )
    # Two samples; parameter a is drawn at t = 0, parameter b at t = 1 (a is held).  Linear immediate costs
    # r_0 = c1 u_a, r_1 = c2 u_b + c3 u_a with u = theta + eps: the true gradient is (c1 + c3, c2).
    c1, c2, c3 = 2.0, -1.0, 0.5
    theta = np.array([[0.3, -0.7]])
    va, vb = rng.standard_normal(k), rng.standard_normal(k)
    eps = np.zeros((k, 2, 1, 2))
    eps[:, :, 0, 0] = va[:, None]
    eps[:, 1, 0, 1] = vb
    u = theta[None, None] + eps
    r = np.stack([c1 * u[:, 0, 0, 0], c2 * u[:, 1, 0, 1] + c3 * u[:, 1, 0, 0]], axis=1)
    g = gpomdp_gradient(noise_draws(eps), np.ones(1), r)
    np.testing.assert_allclose(g, [[c1 + c3, c2]], atol=0.02)


def test_enac_recovers_the_natural_gradient_of_a_linear_cost_exactly():
    # J = a^T (theta + eps) is exactly linear in psi = eps / sigma^2, so the determined regression
    # J = psi^T w + v has the exact solution w = sigma^2 a (= F^-1 grad, F = I / sigma^2).
    rng = np.random.default_rng(3)
    d, b, k, sigma = 2, 3, 50, 0.3
    a = rng.standard_normal(d * b)
    eps = sigma * rng.standard_normal((k, 1, d, b))
    costs = _quadratic(np.ones((d, b)), eps, a, np.zeros((d * b, d * b)))
    psi = eligibility(noise_draws(eps), np.full(d, sigma)).sum(axis=1).reshape(k, -1)
    w, _ = enac_regression(psi, costs)
    np.testing.assert_allclose(w, sigma**2 * a, rtol=1e-9)


def test_estimators_ignore_dofs_without_noise():
    eps = np.zeros((4, 3, 2, 2))
    eps[:, :, 0] = np.random.default_rng(4).standard_normal((4, 1, 2))
    costs = np.arange(4.0)
    draws = noise_draws(eps)
    sigma = np.array([1.0, 0.0])
    for g in (
        reinforce_gradient(draws, sigma, costs),
        gpomdp_gradient(draws, sigma, np.repeat(costs[:, None], 3, axis=1) / 3),
    ):
        assert np.all(np.isfinite(g)) and np.all(g[1] == 0.0)


# --- the likelihood-ratio gradient against finite differences on a small DMP-like task -------------------
# Executed parameters u_t = theta + eps_t act on a linear system through time-varying bases g_t (as a DMP's
# forcing term does): y_T = sum_t g_t . u_t per DOF; J = sum_d (y_T,d - target_d)^2 + 0.5 sum_t u_t^T u_t.
# J is quadratic in the u_t, so grad E[J] (any zero-mean noise) is the gradient of the noiseless cost, which
# central finite differences give exactly.

_N, _D, _B = 6, 2, 3
_G = np.abs(np.random.default_rng(7).standard_normal((_N, _D, _B)))
_TARGET = np.array([2.0, -1.0])


def _toy_step_costs(theta: np.ndarray, eps: np.ndarray) -> np.ndarray:
    u = theta[None, None] + eps  # (K, N, D, B)
    y = np.einsum("kndb,ndb->kd", u, _G)
    r = 0.5 * np.einsum("kndb,kndb->kn", u, u)
    r[:, -1] += np.sum((y - _TARGET) ** 2, axis=1)
    return r


def _finite_difference(theta: np.ndarray, h: float = 1e-5) -> np.ndarray:
    grad = np.zeros_like(theta)
    zero = np.zeros((1, _N, _D, _B))
    for idx in np.ndindex(theta.shape):
        step = np.zeros_like(theta)
        step[idx] = h
        up, down = _toy_step_costs(theta + step, zero).sum(), _toy_step_costs(theta - step, zero).sum()
        grad[idx] = (up - down) / (2 * h)
    return grad


@pytest.mark.parametrize("per_step", [False, True])
def test_likelihood_ratio_gradients_match_finite_differences(per_step):
    rng = np.random.default_rng(8)
    theta = rng.standard_normal((_D, _B))
    sigma = np.array([0.3, 0.6])
    true = _finite_difference(theta)
    k = 20_000
    eps = GaussianExploration(_N, _D, _B, sigma, per_step=per_step).sample(rng, k, 0)
    draws = noise_draws(eps)
    check_full_draws(draws, sigma)
    r = _toy_step_costs(theta, eps)
    for g in (reinforce_gradient(draws, sigma, r.sum(axis=1)), gpomdp_gradient(draws, sigma, r)):
        cosine = np.sum(g * true) / (np.linalg.norm(g) * np.linalg.norm(true))
        assert cosine > 0.999
        np.testing.assert_allclose(g, true, atol=0.08 * np.abs(true).max())


def test_most_active_noise_is_refused_and_would_bias_the_estimate():
    rng = np.random.default_rng(9)
    theta = rng.standard_normal((_D, _B))
    psi = np.exp(-0.5 * ((np.linspace(0, 1, _N)[:, None] - np.linspace(0, 1, _B)[None]) / 0.2) ** 2)
    eps = MostActiveBasisExploration(psi, _D, sigma=0.3).sample(rng, 20_000, 0)
    draws = noise_draws(eps)
    with pytest.raises(ValueError, match="gaussian_episodic"):
        check_full_draws(draws, np.full(_D, 0.3))
    # what the refusal protects against: the same estimator is far from the true gradient here
    g = reinforce_gradient(draws, np.full(_D, 0.3), _toy_step_costs(theta, eps).sum(axis=1))
    true = _finite_difference(theta)
    assert np.sum(g * true) / (np.linalg.norm(g) * np.linalg.norm(true)) < 0.97


def _toy_batch(theta: np.ndarray, eps: np.ndarray, sigma: np.ndarray) -> RolloutBatch:
    # state costs: everything but the 0.5 u^T u control part, which the batch adds with R = 1
    u = theta[None, None] + eps
    r = _toy_step_costs(theta, eps) - 0.5 * np.einsum("kndb,kndb->kn", u, u)
    return RolloutBatch(theta, eps, r, np.zeros(len(eps)), _G, np.ones((_N, _B)), np.ones(_D),
                        noise_std=sigma)


def test_reinforce_updater_steps_along_the_estimate_with_the_batch_noise_std():
    rng = np.random.default_rng(10)
    theta, sigma = rng.standard_normal((_D, _B)), np.array([0.3, 0.6])
    eps = GaussianExploration(_N, _D, _B, sigma, per_step=False).sample(rng, 50, 0)
    res = make_updater("reinforce", learning_rate=0.1).update(_toy_batch(theta, eps, sigma))
    g = reinforce_gradient(noise_draws(eps), sigma, _toy_step_costs(theta, eps).sum(axis=1))
    np.testing.assert_allclose(res.theta, theta - 0.1 * g, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="noise std"):
        make_updater("gpomdp").update(_toy_batch(theta, eps, None))


def test_enac_collects_until_its_regression_is_determined_then_steps():
    rng = np.random.default_rng(11)
    theta, sigma = rng.standard_normal((_D, _B)), np.array([0.3, 0.6])
    enac = make_updater("enac", learning_rate=0.5)
    assert enac.needed(_D, _B) == _D * _B + 1  # 7 unknowns: w (6) and v
    batches = [GaussianExploration(_N, _D, _B, sigma, per_step=False).sample(rng, 4, u) for u in range(2)]
    first = enac.update(_toy_batch(theta, batches[0], sigma))
    np.testing.assert_array_equal(first.theta, theta)  # 4 of 7 roll-outs: theta stays
    assert len(enac.state_dict()["costs"]) == 4
    second = enac.update(_toy_batch(theta, batches[1], sigma))
    eps = np.concatenate(batches)
    psi = eligibility(noise_draws(eps), sigma).sum(axis=1).reshape(len(eps), -1)
    w, _ = enac_regression(psi, _toy_step_costs(theta, eps).sum(axis=1))
    np.testing.assert_allclose(second.theta, theta - 0.5 * w.reshape(_D, _B), rtol=1e-10)
    assert enac.state_dict()["costs"] == []


# --- REINFORCE-KC: the known control cost as a control variate, and its implicit step --------------------


def _kc_parts(theta: np.ndarray, eps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # the toy's task costs T_k (everything but 0.5 u^T u), L_k = sum_t theta^T eps_t, and N theta (R = 1)
    u = theta[None, None] + eps
    task = (_toy_step_costs(theta, eps) - 0.5 * np.einsum("kndb,kndb->kn", u, u)).sum(axis=1)
    return task, np.einsum("db,kndb->k", theta, eps), _N * theta


@pytest.mark.parametrize("per_step", [False, True])
def test_known_control_estimate_matches_finite_differences(per_step):
    rng = np.random.default_rng(12)
    theta, sigma = rng.standard_normal((_D, _B)), np.array([0.3, 0.6])
    eps = GaussianExploration(_N, _D, _B, sigma, per_step=per_step).sample(rng, 20_000, 0)
    g, c = known_control_gradient(noise_draws(eps), sigma, *_kc_parts(theta, eps))
    true = _finite_difference(theta)
    assert 0.0 <= c <= 1.0
    np.testing.assert_allclose(g, true, atol=0.05 * np.abs(true).max())


def _optimum_of_toy() -> np.ndarray:
    # the noiseless toy cost is quadratic in theta: solve grad = 0 from finite differences
    n = _D * _B
    g0 = _finite_difference(np.zeros((_D, _B))).ravel()
    h = np.stack([_finite_difference(np.eye(n)[i].reshape(_D, _B)).ravel() - g0 for i in range(n)], axis=1)
    return np.linalg.solve(h, -g0).reshape(_D, _B)


def test_known_control_variate_cuts_the_error_where_the_control_cost_dominates_and_fades_at_the_optimum():
    # Batches of 10, as the benchmark's. Where the task's gradient is zero and theta is large (the task's
    # target reached with big parameters), the control cost's linear part is most of each roll-out's cost
    # variation: c goes to 1 and the estimate's error falls well below REINFORCE's. At the optimum the task's
    # and the control cost's gradients cancel: c is 0 in most batches and the error is not above REINFORCE's.
    rng = np.random.default_rng(13)
    sigma = np.array([0.3, 0.3])
    opt = _optimum_of_toy()
    # theta with y_T on target: shift the optimum along a direction of the bases' null space, scaled up
    null = np.zeros((_D, _B))
    for d in range(_D):
        basis = _G[:, d].sum(axis=0)
        v = np.array([basis[1], -basis[0], 0.0])
        null[d] = 20.0 * v / np.linalg.norm(v)
    for theta, expect_c in ((opt + null, "high"), (opt, "low")):
        true = _finite_difference(theta)
        err_kc, err_rf, cs = [], [], []
        for _ in range(400):
            eps = GaussianExploration(_N, _D, _B, sigma, per_step=False).sample(rng, 10, 0)
            task, lin, exact = _kc_parts(theta, eps)
            g, c = known_control_gradient(noise_draws(eps), sigma, task, lin, exact)
            u = theta[None, None] + eps
            full = task + 0.5 * np.einsum("kndb,kndb->k", u, u)
            err_kc.append(np.sum((g - true) ** 2))
            err_rf.append(np.sum((reinforce_gradient(noise_draws(eps), sigma, full) - true) ** 2))
            cs.append(c)
        if expect_c == "high":
            assert np.mean(cs) > 0.8 and np.mean(err_kc) < 0.2 * np.mean(err_rf)
        else:
            assert np.median(cs) < 0.3 and np.mean(err_kc) < 1.1 * np.mean(err_rf)


def test_reinforce_kc_takes_the_implicit_step_on_the_known_control_cost():
    rng = np.random.default_rng(14)
    theta, sigma, lr = rng.standard_normal((_D, _B)), np.array([0.3, 0.6]), 0.7
    eps = GaussianExploration(_N, _D, _B, sigma, per_step=False).sample(rng, 10, 0)
    res = make_updater("reinforce_kc", learning_rate=lr, trust=None).update(_toy_batch(theta, eps, sigma))
    g, c = known_control_gradient(noise_draws(eps), sigma, *_kc_parts(theta, eps))
    assert res.info["control_variate"] == c
    delta = res.theta - theta
    # delta minimises g_T . delta + |delta|^2 / (2 lr) + 0.5 N |theta + delta|^2 (R = 1): its gradient is 0
    g_task = g - _N * theta
    np.testing.assert_allclose(g_task + delta / lr + _N * (theta + delta), 0.0, atol=1e-9)
    np.testing.assert_allclose(res.theta, theta - lr * g / (1 + lr * _N), rtol=1e-12)


@pytest.mark.parametrize("algo", ["reinforce", "reinforce_kc"])
def test_the_trust_region_bounds_each_dofs_step_by_its_noise_and_keeps_the_direction(algo):
    rng = np.random.default_rng(16)
    theta, sigma = 3.0 * rng.standard_normal((_D, _B)), np.array([0.03, 0.6])
    eps = GaussianExploration(_N, _D, _B, sigma, per_step=False).sample(rng, 10, 0)
    free = make_updater(algo, learning_rate=0.5, trust=None).update(_toy_batch(theta, eps, sigma))
    bounded = make_updater(algo, learning_rate=0.5, trust=2.0).update(_toy_batch(theta, eps, sigma))
    step, free_step = bounded.theta - theta, free.theta - theta
    rms = np.sqrt(np.mean(step**2, axis=1))
    assert np.all(rms <= 2.0 * sigma * (1 + 1e-12))
    assert rms[0] == pytest.approx(2.0 * sigma[0])  # DOF 0's free step is far beyond 2 x 0.03: shortened
    for d in range(_D):  # same direction, each DOF scaled on its own
        cos = step[d] @ free_step[d] / (np.linalg.norm(step[d]) * np.linalg.norm(free_step[d]))
        assert cos == pytest.approx(1.0)
    assert 0.0 < bounded.info["trust_scale"] < 1.0
    with pytest.raises(ValueError, match="trust"):
        make_updater(algo, trust=0.0)


def test_reinforce_kc_exact_parts_follow_a_dof_coupling():
    # DOF 1 explores as -1 x DOF 0: its eligibility is -eps_0 / sigma^2, so the exact part of DOF 1 is what
    # REINFORCE's estimate of the control cost's linear part converges to, -(N R_0 theta_0 - N R_1 theta_1).
    rng = np.random.default_rng(15)
    theta = rng.standard_normal((2, _B))
    up = make_updater("reinforce_kc")
    up.couple(np.array([0, 0]), np.array([1.0, -1.0]))
    nr = np.array([[2.0], [3.0]]) * np.ones((2, _B))
    exact, curvature = up._exact_parts(theta, nr)
    eps0 = 0.5 * rng.standard_normal((200_000, 1, 1, _B))
    eps = np.concatenate([eps0, -eps0], axis=2)
    lin = np.einsum("db,kndb->k", nr / 1 * theta, eps)
    estimate = reinforce_gradient(noise_draws(eps), np.array([0.5, 0.5]), lin)
    np.testing.assert_allclose(exact, estimate, atol=0.05 * np.abs(exact).max())
    np.testing.assert_allclose(curvature, 5.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "fast", None, True, [1.0]])
@pytest.mark.parametrize("keyword", ["learning_rate", "trust", "max_step"])
def test_a_bad_rate_trust_or_step_bound_is_refused_by_name(bad, keyword):
    if bad is None and keyword != "learning_rate":
        make_updater("reinforce_kc", **{keyword: None})  # None: off
        return
    with pytest.raises(ValueError, match=keyword):
        make_updater("reinforce_kc", **{keyword: bad})
