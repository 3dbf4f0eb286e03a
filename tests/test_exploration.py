"""Exploration noise models, annealing schedules and the compact noise form."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from pi2_ros.core.dmp import DMP, DMPConfig
from pi2_ros.core.exploration import (
    ExplorationConfig,
    ExponentialSchedule,
    GaussianExploration,
    LinearSchedule,
    MostActiveBasisExploration,
    compress_noise,
    expand_noise,
    make_exploration,
    make_schedule,
)


def activations(n_bases=10):
    return DMP(DMPConfig(3, n_bases, 0.5, 0.01)).activations()


def test_most_active_has_one_nonzero_per_dof_and_is_held():
    psi = activations()
    ex = MostActiveBasisExploration(psi, 3, sigma=[1.0, 2.0, 3.0])
    eps = ex.sample(np.random.default_rng(0), 5, 0)
    assert eps.shape == (5, 51, 3, 10)
    nz = eps != 0
    assert np.all(nz.sum(axis=3) == 1)
    assert np.array_equal(np.argmax(nz, axis=3)[0, :, 0], np.argmax(psi, axis=1))
    # Held constant while the same basis stays most active: S = number of segments.
    starts, values = compress_noise(eps[0])
    assert np.array_equal(starts, ex.segment_starts)
    assert values.shape == (len(ex.segment_starts), 3, 10)


def test_most_active_noise_stops_after_zero_after():
    ex = MostActiveBasisExploration(activations(), 3, sigma=1.0, zero_after=30)
    eps = ex.sample(np.random.default_rng(1), 4, 0)
    assert np.all(eps[:, 30:] == 0) and np.all(np.count_nonzero(eps[:, :30], axis=3) == 1)


def test_most_active_std_per_dof():
    ex = MostActiveBasisExploration(activations(), 3, sigma=[1.0, 2.0, 4.0])
    eps = ex.sample(np.random.default_rng(0), 4000, 0)
    vals = eps[:, ex.segment_starts].sum(axis=3)  # the non-zero value of each segment
    assert vals.std(axis=(0, 1)) == pytest.approx([1.0, 2.0, 4.0], rel=0.05)


def test_gaussian_per_step_and_episodic():
    ex = GaussianExploration(51, 2, 10, sigma=3.0)
    eps = ex.sample(np.random.default_rng(0), 200, 0)
    assert eps.std() == pytest.approx(3.0, rel=0.02)
    ep = GaussianExploration(51, 2, 10, sigma=3.0, per_step=False).sample(np.random.default_rng(0), 3, 0)
    assert np.all(ep == ep[:, :1])


def test_schedules():
    assert ExponentialSchedule(0.5).factor(3) == pytest.approx(0.125)
    assert ExponentialSchedule(0.5, floor=0.2).factor(3) == pytest.approx(0.2)
    lin = LinearSchedule(100, floor=0.1)
    assert lin.factor(0) == 1.0 and lin.factor(50) == 0.5 and lin.factor(99) == pytest.approx(0.1)
    assert make_schedule("constant").factor(1000) == 1.0
    with pytest.raises(ValueError, match="schedule"):
        make_schedule("cosine")


def test_annealing_reduces_std():
    ex = make_exploration(ExplorationConfig(kind="gaussian", sigma=2.0, schedule="linear"), activations(), 3)
    assert ex.std(0) == pytest.approx([2, 2, 2]) and ex.std(50) == pytest.approx([1, 1, 1])


def test_same_seed_same_noise():
    ex = make_exploration(ExplorationConfig(sigma=1.0), activations(), 3)
    a = ex.sample(np.random.default_rng(7), 3, 2)
    b = ex.sample(np.random.default_rng(7), 3, 2)
    assert np.array_equal(a, b)


def test_bad_config():
    with pytest.raises(ValueError, match="sigma"):
        GaussianExploration(5, 2, 3, sigma=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="sigma"):
        GaussianExploration(5, 2, 3, sigma=-1.0)
    with pytest.raises(ValueError, match="kind"):
        make_exploration(ExplorationConfig(kind="pink"), activations(), 3)


@settings(max_examples=50, deadline=None)
@given(
    eps=hnp.arrays(
        float,
        st.tuples(st.integers(1, 30), st.integers(1, 3), st.integers(1, 4)),
        elements=st.sampled_from([0.0, 1.0, -2.5, 3.25]),
    )
)
def test_compress_expand_round_trip(eps):
    starts, values = compress_noise(eps)
    assert starts[0] == 0 and np.all(np.diff(starts) > 0)
    assert np.array_equal(expand_noise(starts, values, eps.shape[0]), eps)


def test_compress_per_step_gaussian_keeps_every_step():
    eps = np.random.default_rng(0).standard_normal((51, 2, 3))
    starts, _ = compress_noise(eps)
    assert len(starts) == 51


def test_expand_refuses_bad_input():
    with pytest.raises(ValueError, match="begin at 0"):
        expand_noise(np.array([1]), np.zeros((1, 1, 1)), 5)
    with pytest.raises(ValueError, match="increasing"):
        expand_noise(np.array([0, 3, 2]), np.zeros((3, 1, 1)), 5)
    with pytest.raises(ValueError, match="values"):
        expand_noise(np.array([0, 2]), np.zeros((3, 1, 1)), 5)


def test_coupled_dofs_get_the_sources_noise_with_its_sign():
    psi = activations()
    base = ExplorationConfig(sigma=[1.0, 2.0, 3.0], schedule="constant")
    coupled = ExplorationConfig(sigma=[1.0, 2.0, 3.0], schedule="constant", coupled_to=[0, 1, 0],
                                coupling_sign=[1.0, 1.0, -1.0])
    free = make_exploration(base, psi, 3).sample(np.random.default_rng(4), 6, 0)
    eps = make_exploration(coupled, psi, 3).sample(np.random.default_rng(4), 6, 0)
    assert np.array_equal(eps[:, :, :2], free[:, :, :2])  # the same draws for the free DOFs
    assert np.array_equal(eps[:, :, 2], -eps[:, :, 0])
    assert np.any(eps[:, :, 0] != 0)


def test_coupled_most_active_noise_tied_before_expansion_equals_tying_the_expanded_noise():
    psi = activations()
    config = ExplorationConfig(sigma=[1.0, 2.0, 3.0], schedule="linear", n_updates=5, coupled_to=[0, 1, 0],
                               coupling_sign=[1.0, 1.0, -1.0])
    coupled = make_exploration(config, psi, 3)
    fast = coupled.sample(np.random.default_rng(9), 4, 2)
    slow = coupled._tie(coupled.base.sample(np.random.default_rng(9), 4, 2))  # the generic path
    assert np.array_equal(fast, slow)


@pytest.mark.parametrize(
    ("source", "sign", "match"),
    [([0, 1], None, "3 integer DOF indices"), ([0, 2, 1], None, "free"), ([0, 1, 3], None, r"\[0, 3\)"),
     ([0, 1, 0], [1.0, 1.0, 0.5], "coupling_sign")],
)
def test_bad_couplings_are_refused_naming_what_is_wrong(source, sign, match):
    cfg = ExplorationConfig(sigma=1.0, coupled_to=source, coupling_sign=sign)
    with pytest.raises(ValueError, match=match):
        make_exploration(cfg, activations(), 3)
