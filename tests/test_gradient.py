"""Gradient estimators of pi2_ros.core.gradient against cases whose true gradient is known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from pi2_ros.core.exploration import GaussianExploration, MostActiveBasisExploration
from pi2_ros.core.gradient import (
    enac_gradient,
    gpomdp_gradient,
    noise_draws,
    noise_std,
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
    np.testing.assert_allclose(noise_std(draws), [1.0, 2.0, 4.0], rtol=0.05)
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
    # J = a^T (theta + eps) is exactly linear in psi = eps / sigma^2, so the regression J = psi^T w + v has
    # the exact solution w = sigma^2 a (= F^-1 grad, F = I / sigma^2) and a tiny ridge leaves it.
    rng = np.random.default_rng(3)
    d, b, k, sigma = 2, 3, 50, 0.3
    a = rng.standard_normal(d * b)
    eps = sigma * rng.standard_normal((k, 1, d, b))
    costs = _quadratic(np.ones((d, b)), eps, a, np.zeros((d * b, d * b)))
    w = enac_gradient(noise_draws(eps), np.full(d, sigma), costs, ridge=1e-10)
    np.testing.assert_allclose(w, sigma**2 * a.reshape(d, b), rtol=1e-6)


def test_estimators_ignore_dofs_without_noise():
    eps = np.zeros((4, 3, 2, 2))
    eps[:, :, 0] = np.random.default_rng(4).standard_normal((4, 1, 2))
    costs = np.arange(4.0)
    draws = noise_draws(eps)
    sigma = noise_std(draws)
    assert sigma[1] == 0.0
    for g in (
        reinforce_gradient(draws, sigma, costs),
        gpomdp_gradient(draws, sigma, np.repeat(costs[:, None], 3, axis=1) / 3),
        enac_gradient(draws, sigma, costs),
    ):
        assert np.all(np.isfinite(g)) and np.all(g[1] == 0.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_learning_rate_must_be_positive(bad):
    from pi2_ros.core.updaters import make_updater

    with pytest.raises(ValueError, match="learning_rate"):
        make_updater("reinforce", learning_rate=bad)
