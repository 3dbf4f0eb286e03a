"""Every registered updater in the core learner: runs, is deterministic, learns; CMA-ES goes through `cma`;
PI2-CMA / PI^BB keep their covariance symmetric positive definite; the benchmark's budget rules."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pi2_ros.core.executors import SerialExecutor
from pi2_ros.core.exploration import ExplorationConfig, make_exploration
from pi2_ros.core.learner import Learner, LearnerConfig, LearnerState
from pi2_ros.core.updaters import UPDATERS, make_updater
from pi2_sim.viapoint import ViaPointTask

ALL = ["pi2", "reinforce", "gpomdp", "reinforce_kc", "enac", "pi2_cma", "pibb", "cmaes", "cmaes_sep"]
OWN_EXPLORATION = ("pi2_cma", "pibb", "cmaes", "cmaes_sep")
GRADIENT = ("reinforce", "gpomdp", "reinforce_kc", "enac")


def _kind(algo: str) -> str:
    # the likelihood-ratio gradients need noise on every parameter (gradient.check_full_draws)
    return "gaussian_episodic" if algo in GRADIENT else "most_active"


#: learning rates that learn on the small arms of these tests (eNAC steps along sigma^2 x the gradient)
TEST_RATES = {"reinforce": 0.3, "gpomdp": 0.3, "reinforce_kc": 0.3, "enac": 1e-3}


def recommended_sigma(n_dofs: int) -> float:
    """The via-point task's exploration scale (one std, what the benchmark protocol's levels multiply)."""
    from pi2_ros.bench.protocol import recommended_sigma as scale

    return scale(n_dofs)


def _params(algo: str, task: ViaPointTask, sigma: float) -> dict:
    if algo in OWN_EXPLORATION:
        return {"sigma": sigma, "n_steps": task.dmp_config.n_steps}
    if algo in GRADIENT:
        return {"learning_rate": TEST_RATES[algo]}
    return {}


def _learner(algo: str, seed: int = 0, n_updates: int = 8, task: ViaPointTask | None = None, **kw) -> Learner:
    task = task or ViaPointTask(n_dofs=2)
    d = task.dmp_config.n_dofs
    sigma = recommended_sigma(d)
    updater = make_updater(algo, **{**_params(algo, task, sigma), **kw})
    explo = make_exploration(
        ExplorationConfig(kind=_kind(algo), sigma=sigma, schedule="linear", floor=0.1, n_updates=n_updates),
        task.activations(),
        d,
    )
    reuse = 5 if updater.accepts_reuse else 0
    return Learner(
        task,
        SerialExecutor(task),
        updater,
        explo,
        LearnerConfig(n_updates=n_updates, n_reuse=reuse),
        rng=seed,
    )


def test_every_updater_is_registered_on_import_of_the_registry():
    assert set(ALL) <= set(UPDATERS)
    for name in ALL:
        assert make_updater(name).name == name
    assert not make_updater("cmaes").accepts_reuse and not make_updater("reinforce").accepts_reuse
    assert make_updater("pi2").accepts_reuse and make_updater("pibb").accepts_reuse


@pytest.mark.parametrize("algo", ALL)
def test_updater_learns_deterministically_in_the_learner(algo):
    a = _learner(algo, seed=3)
    curve_a = a.learn()
    b = _learner(algo, seed=3)
    curve_b = b.learn()
    assert curve_a == curve_b  # bit for bit
    np.testing.assert_array_equal(a.theta, b.theta)
    assert curve_a[-1] < 0.97 * curve_a[0], f"{algo}: {curve_a[0]:.0f} -> {curve_a[-1]:.0f}"
    c = _learner(algo, seed=4).learn()
    assert c != curve_a


@pytest.mark.parametrize("algo", OWN_EXPLORATION)
def test_without_sigma_and_n_steps_the_first_update_uses_the_learners_exploration(algo):
    learner = _learner(algo, n_updates=4, sigma=None, n_steps=None)
    curve = learner.learn()
    assert curve[-1] < curve[0]
    assert learner.updater.n_steps == learner.task.dmp_config.n_steps


def test_cmaes_uses_cma_and_reproduces_bit_for_bit_without_touching_the_global_rng():
    import cma

    state = np.random.get_state()  # noqa: NPY002 -- checking that cma leaves the legacy global RNG alone
    a = _learner("cmaes", seed=11, n_updates=5)
    curve_a = a.learn()
    assert isinstance(a.updater.es, cma.CMAEvolutionStrategy)
    assert a.updater.es.popsize == 10 and a.updater.es.countiter == 5
    # The learning curve evaluates cma's mean.
    np.testing.assert_array_equal(a.theta.ravel(), a.updater.es.mean)
    after = np.random.get_state()  # noqa: NPY002
    assert state[0] == after[0] and np.array_equal(state[1], after[1]) and state[2:] == after[2:]
    b = _learner("cmaes", seed=11, n_updates=5)
    assert b.learn() == curve_a
    np.testing.assert_array_equal(a.theta, b.theta)


@pytest.mark.parametrize("algo", ["cmaes", "cmaes_sep", "enac"])
def test_resuming_mid_run_with_a_prefetched_batch_continues_bit_identically(algo):
    """The state taken inside the loop (the next update's roll-outs already asked for and run) is plain
    JSON data, and a learner restored from it continues bit for bit."""
    from pi2_ros.core.learner import Callback

    full = _learner(algo, seed=5, n_updates=6)
    full_curve = full.learn()
    states = []

    class Snapshot(Callback):
        def on_update(self, learner, info):
            if info.update == 1:
                states.append(json.dumps(learner.state().to_dict()))

    first = _learner(algo, seed=5, n_updates=6)
    first.callbacks = [Snapshot()]
    first.learn()
    (text,) = states
    assert "pickle" not in text and "b64" not in text
    resumed = _learner(algo, seed=5, n_updates=6)
    resumed.load_state(LearnerState.from_dict(json.loads(text)))
    assert resumed.learn(4) == full_curve


@pytest.mark.parametrize("algo", ["cmaes", "cmaes_sep", "pibb", "pi2_cma", "reinforce", "enac"])
def test_resuming_from_a_json_state_continues_bit_identically(algo):
    full = _learner(algo, seed=5, n_updates=6)
    full_curve = full.learn()
    first = _learner(algo, seed=5, n_updates=6)
    first.learn(3)
    state = LearnerState.from_dict(json.loads(json.dumps(first.state().to_dict())))
    resumed = _learner(algo, seed=5, n_updates=6)
    resumed.load_state(state)
    assert resumed.learn(3) == full_curve


@pytest.mark.parametrize("algo", ["pi2_cma", "pibb"])
def test_adapted_covariance_stays_symmetric_positive_definite_and_bounded(algo):
    learner = _learner(algo, seed=2, n_updates=1, cov_rate=1.0, min_std=0.05, max_std=3.0)
    up = learner.updater
    sigma0 = recommended_sigma(2)
    for _ in range(12):
        learner.step()
        cov = up.cov
        assert cov.shape == (2, 10, 10)
        np.testing.assert_array_equal(cov, np.swapaxes(cov, 1, 2))
        vals = np.linalg.eigvalsh(cov)
        assert np.all(vals > 0)
        assert vals.min() >= (0.05 * sigma0) ** 2 * (1 - 1e-9)
        assert vals.max() <= (3.0 * sigma0) ** 2 * (1 + 1e-9)
        np.linalg.cholesky(cov)
    # Adaptation did something: the covariance is no longer sigma0^2 I.
    assert not np.allclose(up.cov, sigma0**2 * np.eye(10)[None], rtol=0.1)


def test_pibb_probabilities_are_eq22_on_total_costs():
    up = make_updater("pibb", c=10.0)
    p = up.probabilities(np.array([1.0, 2.0, 3.0]))
    e = np.exp(-10 * np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(p, e / e.sum())
    np.testing.assert_allclose(up.probabilities(np.full(4, 7.0)), 0.25)


def test_cmaes_rejects_a_changing_population():
    learner = _learner("cmaes", n_updates=2)
    learner.config = LearnerConfig(n_updates=2, n_rollouts=10, n_reuse=5)
    learner.step()
    with pytest.raises(ValueError, match="popsize"):
        learner.step()


@pytest.mark.parametrize("algo", ALL)
def test_every_updater_runs_on_a_dog_sized_problem(algo):
    # 12 DOFs x 50 bases, N = 241 samples, as the paper's robot dog (the arm stands in for the physics).
    task = ViaPointTask(n_dofs=12, n_bases=50, duration=2.4, dt=0.01)
    assert task.dmp_config.n_steps == 241
    learner = _learner(algo, n_updates=2, task=task)
    curve = learner.learn()
    assert len(curve) == 3 and np.all(np.isfinite(curve))
    assert learner.theta.shape == (12, 50)


def test_rollouts_to_reach():
    from pi2_ros.bench.viapoint import rollouts_to_reach

    assert rollouts_to_reach([0, 10, 20, 30], np.array([9.0, 5.0, 3.0, 1.0]), 3.0) == 20
    assert rollouts_to_reach([0, 10], np.array([9.0, 5.0]), 1.0) is None


def test_cmaes_takes_one_sigma_per_dof_as_per_coordinate_scales():
    import numpy as np

    from pi2_ros.core.updaters import make_updater

    updater = make_updater("cmaes", sigma=[1.0, 10.0], n_steps=4)
    theta = np.zeros((2, 3))
    eps = updater.propose(theta, np.random.default_rng(0), 400, 0)
    assert eps.shape == (400, 4, 2, 3)
    spread = eps[:, 0].std(axis=(0, 2))
    assert 7 < spread[1] / spread[0] < 13, spread
    with pytest.raises(ValueError, match="sigma"):
        make_updater("cmaes", sigma=[1.0, -1.0])


@pytest.mark.parametrize("algo", ALL)
def test_coupled_exploration_keeps_every_updater_in_the_coupled_subspace(algo):
    """DOF 2 explores as DOF 0 mirrored (sign -1): every proposal and every theta obey it (CMA-ES searches
    the free DOFs only, the learner projects the others' proposals)."""
    task = ViaPointTask(n_dofs=3)
    sigma = recommended_sigma(3)
    updater = make_updater(algo, **_params(algo, task, sigma))
    explo = make_exploration(
        ExplorationConfig(kind=_kind(algo), sigma=sigma, schedule="constant", coupled_to=[0, 1, 0],
                          coupling_sign=[1, 1, -1]),
        task.activations(), 3,
    )
    sent = []

    class Spy(SerialExecutor):
        def execute(self, requests):
            sent.extend(r for r in requests if not r.evaluation)
            return super().execute(requests)

    learner = Learner(task, Spy(task), updater, explo,
                      LearnerConfig(n_updates=4, n_reuse=5 if updater.accepts_reuse else 0), rng=1)
    theta0 = learner.theta.copy()
    learner.learn()
    assert all(np.array_equal(r.eps[:, 2], -r.eps[:, 0]) for r in sent)
    assert any(np.any(r.eps[:, 0] != 0) for r in sent)
    # theta moves only along the coupling: DOF 2's change mirrors DOF 0's
    delta = learner.theta - theta0
    np.testing.assert_allclose(delta[2], -delta[0], rtol=1e-9, atol=1e-9 * np.abs(delta).max())
    assert np.any(delta[0] != 0)
