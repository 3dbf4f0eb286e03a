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


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_learning_rate_must_be_positive(bad):
    from pi2_ros.core.updaters import make_updater

    with pytest.raises(ValueError, match="learning_rate"):
        make_updater("reinforce", learning_rate=bad)
