"""DMP: basis layout, integration, fit from demonstration, amplitude factor and start == goal."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pi2_ros.core.dmp import DMP, DMPConfig, min_jerk


def make(n_dofs=2, n_bases=10, duration=0.5, dt=0.01, **kw):
    return DMP(DMPConfig(n_dofs, n_bases, duration, dt, **kw))


def test_time_grid_and_phase():
    dmp = make()
    cfg = dmp.config
    assert cfg.n_steps == 51
    assert cfg.time_constant == pytest.approx(1.0)
    x = dmp.phase()
    assert x[0] == pytest.approx(1.0)
    assert x[-1] == pytest.approx(np.exp(-25 / 3 / 2))
    assert np.all(np.diff(x) < 0)


def test_centres_span_the_movement_and_widths_follow_dcp_m():
    dmp = make()
    c = dmp.centres
    assert c[0] == pytest.approx(1.0)
    assert c[-1] == pytest.approx(dmp.phase()[-1])
    d = dmp.widths
    assert d[:-1] == pytest.approx(1.0 / (0.55 * np.diff(c)) ** 2)
    assert d[-1] == d[-2]
    # Every basis function is the most active one somewhere in the movement.
    assert set(np.argmax(dmp.activations(), axis=1)) == set(range(10))


def test_min_jerk_boundaries():
    y, yd, ydd = min_jerk(np.array([0.0, 1.0]), np.array([1.0, -1.0]), 0.5, 0.01)
    assert y.shape == (51, 2)
    assert y[0] == pytest.approx([0.0, 1.0])
    assert y[-1] == pytest.approx([1.0, -1.0])
    assert yd[0] == pytest.approx(0) and yd[-1] == pytest.approx(0)
    assert ydd[0] == pytest.approx(0) and ydd[-1] == pytest.approx(0, abs=1e-9)
    # Mid-point velocity of a min-jerk profile is 1.875 A / T.
    assert yd[25, 0] == pytest.approx(1.875 / 0.5)


@pytest.mark.parametrize("method", ["lwr", "lstsq"])
def test_fit_reproduces_min_jerk(method):
    y0, g = np.zeros(3), np.array([0.3, -0.5, 1.2])
    y, yd, ydd = min_jerk(y0, g, 0.5, 0.01)
    dmp = make(n_dofs=3, n_bases=20)
    theta = dmp.fit(y, yd, ydd, method=method)
    tr = dmp.integrate(theta, y0, g)
    amp = np.abs(g - y0)
    assert np.all(np.abs(tr.y - y).max(axis=0) < 0.05 * amp)
    assert np.allclose(dmp.fit_amplitude, g - y0)


def test_zero_theta_is_a_point_attractor():
    dmp = make(n_dofs=1, duration=2.0)
    tr = dmp.integrate(np.zeros((1, 10)), np.zeros(1), np.ones(1))
    assert np.all(np.diff(tr.y[:, 0]) >= -1e-12)
    assert tr.y[-1, 0] == pytest.approx(1.0, abs=0.05)


def test_amplitude_factor_is_one_at_fit_time_and_scales_theta_units():
    y0, g = np.zeros(2), np.array([0.5, 1.0])
    dmp = make()
    theta = dmp.fit(*min_jerk(y0, g, 0.5, 0.01))
    assert dmp.amplitude_factor(y0, g) == pytest.approx([1.0, 1.0])
    assert dmp.amplitude_factor(y0, 2 * g) == pytest.approx([2.0, 2.0])
    # Doubling the amplitude at run time doubles the movement, theta unchanged.
    tr1 = dmp.integrate(theta, y0, g)
    tr2 = dmp.integrate(theta, y0, 2 * g)
    assert np.allclose(tr2.y, 2 * tr1.y)


def test_normalised_theta_units_give_the_same_movement():
    y0, g = np.zeros(2), np.array([0.5, 2.0])
    demo = min_jerk(y0, g, 0.5, 0.01)
    a, b = make(), make()
    th_f = a.fit(*demo)
    th_n = b.fit(*demo, theta_units="normalised")
    assert np.allclose(th_n * (g - y0)[:, None], th_f)
    assert np.allclose(b.fit_amplitude, 1.0)
    assert np.allclose(a.integrate(th_f, y0, g).y, b.integrate(th_n, y0, g).y)
    with pytest.raises(ValueError, match="theta_units"):
        b.fit(*demo, theta_units="radians")


def test_start_equals_goal_does_not_break():
    dmp = make(n_dofs=2)
    y0 = np.array([0.2, 0.2])
    y, yd, ydd = min_jerk(y0, y0, 0.5, 0.01)
    theta = dmp.fit(y, yd, ydd)
    assert np.all(np.isfinite(theta))
    assert dmp.amplitude_factor(y0, y0) == pytest.approx([1.0, 1.0])  # undefined ratio -> s = 1
    tr = dmp.integrate(theta, y0, y0)
    assert np.allclose(tr.y, y0, atol=1e-9)
    # A DMP fitted with an amplitude and run with g == y0 has s = 0: g_t vanishes, nothing is NaN.
    dmp2 = make(n_dofs=1)
    dmp2.fit(*min_jerk(np.zeros(1), np.ones(1), 0.5, 0.01))
    g_t = dmp2.basis_vectors(np.ones(1), np.ones(1))
    assert np.all(g_t == 0)
    tr2 = dmp2.integrate(np.ones((1, 10)), np.ones(1), np.ones(1))
    assert np.all(np.isfinite(tr2.y))


def test_per_step_parameters_equal_fixed_parameters_when_constant():
    dmp = make()
    rng = np.random.default_rng(1)
    theta = rng.standard_normal((2, 10)) * 50
    a = dmp.integrate(theta, np.zeros(2), np.ones(2))
    b = dmp.integrate(np.broadcast_to(theta, (51, 2, 10)).copy(), np.zeros(2), np.ones(2))
    assert np.array_equal(a.y, b.y)


def test_basis_vector_matches_forcing_term():
    dmp = make()
    theta = np.random.default_rng(2).standard_normal((2, 10))
    g_t = dmp.basis_vectors(np.zeros(2), np.ones(2))
    tr = dmp.integrate(theta, np.zeros(2), np.ones(2))
    assert np.allclose(tr.forcing, np.einsum("ndb,db->nd", g_t, theta))


@settings(max_examples=25, deadline=None)
@given(
    n_bases=st.integers(1, 15),
    amp=st.floats(-3, 3, allow_nan=False),
)
def test_integration_is_finite_for_any_amplitude(n_bases, amp):
    dmp = make(n_dofs=1, n_bases=n_bases)
    y, yd, ydd = min_jerk(np.zeros(1), np.array([amp]), 0.5, 0.01)
    theta = dmp.fit(y, yd, ydd)
    tr = dmp.integrate(theta, np.zeros(1), np.array([amp]))
    assert np.all(np.isfinite(tr.y))


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="n_bases"):
        DMPConfig(1, 0, 0.5, 0.01)
    with pytest.raises(ValueError, match="dt"):
        DMPConfig(1, 3, 0.5, 1.0)
    dmp = make()
    with pytest.raises(ValueError, match="theta"):
        dmp.integrate(np.zeros((3, 10)), np.zeros(2), np.ones(2))
    with pytest.raises(ValueError, match="NaN"):
        dmp.integrate(np.full((2, 10), np.nan), np.zeros(2), np.ones(2))
    with pytest.raises(ValueError, match="demonstration"):
        dmp.fit(np.zeros((10, 2)))
    with pytest.raises(ValueError, match="method"):
        dmp.fit(np.zeros((51, 2)), method="magic")
