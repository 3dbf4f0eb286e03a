"""The learning loop: determinism, reuse bookkeeping, callbacks, resume, executors."""

import json

import numpy as np
import pytest

from pi2_ros.core.dmp import DMP, DMPConfig
from pi2_ros.core.executors import PoolExecutor, SerialExecutor
from pi2_ros.core.exploration import ExplorationConfig, make_exploration
from pi2_ros.core.learner import Callback, Learner, LearnerConfig, LearnerState, rollout_total_costs
from pi2_ros.core.task import CostTerms, RolloutRequest, RolloutResult, Task
from pi2_ros.core.updaters import make_updater
from pi2_sim.viapoint import ViaPointTask


def small_task():
    return ViaPointTask(n_dofs=2, n_bases=5, duration=0.5, dt=0.02)


def make_learner(seed=0, task=None, executor=None, n_updates=8, callbacks=(), state=None, **cfg):
    task = task or small_task()
    ex = make_exploration(
        ExplorationConfig(sigma=20.0, schedule="linear", floor=0.1, n_updates=n_updates),
        task.activations(),
        task.dmp_config.n_dofs,
    )
    return Learner(
        task,
        executor or SerialExecutor(task),
        make_updater("pi2"),
        ex,
        LearnerConfig(n_updates=n_updates, **cfg),
        rng=seed,
        callbacks=callbacks,
        state=state,
    )


def test_learning_smoke_cost_decreases():
    curve = make_learner(n_updates=25).learn()
    assert len(curve) == 26
    assert curve[-1] < 0.8 * curve[0]


def test_same_seed_bit_identical_curve():
    a = make_learner(seed=3).learn()
    b = make_learner(seed=3).learn()
    c = make_learner(seed=4).learn()
    assert a == b
    assert a != c


def test_updates_steps_the_same_run_as_learn_and_stops_where_a_callback_says():
    events = []

    class Rec(Callback):
        def on_start(self, learner):
            events.append("start")

        def on_update(self, learner, info):
            events.append(info.update)
            return info.update < 2  # stop after update 2

        def on_end(self, learner):
            events.append("end")

    whole = make_learner(seed=5, n_updates=6).learn(3)
    stepped = make_learner(seed=5, n_updates=6, callbacks=[Rec()])
    seen = []
    for info in stepped.updates(3):
        seen.append((info.update, len(stepped.curve)))  # each yield follows that update's evaluation
    assert seen == [(0, 2), (1, 3), (2, 4)]
    assert stepped.curve == whole
    stopped = make_learner(seed=5, n_updates=6, callbacks=[Rec()])
    events.clear()
    assert [i.update for i in stopped.updates()] == [0, 1, 2]  # the stopping update is yielded, then it ends
    assert events == ["start", 0, 1, 2, "end"]


def test_rollout_counts_and_reuse():
    infos = []

    class Rec(Callback):
        def on_update(self, learner, info):
            infos.append(info)

    learner = make_learner(n_updates=3, callbacks=[Rec()])
    learner.learn()
    assert [i.n_rollouts for i in infos] == [10, 15, 20]
    assert [int(i.reused.sum()) for i in infos] == [0, 5, 5]
    assert [len(i.reused) for i in infos] == [10, 10, 10]


def test_reused_rollouts_keep_executed_parameters():
    captured = {}

    class Rec(Callback):
        def on_rollouts(self, learner, requests, results):
            if not requests[0].evaluation:
                captured.setdefault(requests[0].update, (requests, results))

    learner = make_learner(n_updates=2, callbacks=[Rec()])
    learner.step()
    # Every kept roll-out's theta_new + eps' equals the theta_old + eps it executed.
    executed = {tuple(np.round(r.parameters().ravel(), 9)) for r in captured[0][0]}
    kept = learner.theta[None, None] + learner._reuse_eps
    for k in range(len(kept)):
        assert tuple(np.round(kept[k].ravel(), 9)) in executed
    # And their stored state costs are those reported by the executor.
    q_exec = {tuple(r.state_costs) for r in captured[0][1]}
    for q in learner._reuse_q:
        assert tuple(q) in q_exec


def test_reuse_keeps_the_best():
    learner = make_learner(n_updates=1)
    learner.step()
    costs = rollout_total_costs(
        learner.theta,
        learner._reuse_eps,
        learner._reuse_q,
        learner._reuse_phi,
        learner.basis,
        learner.control_weights,
    )
    assert np.all(np.diff(costs) >= 0)


def test_callbacks_order_and_stop():
    events = []

    class Rec(Callback):
        def on_start(self, learner):
            events.append("start")

        def on_rollouts(self, learner, requests, results):
            events.append("eval" if requests[0].evaluation else f"rollouts{len(requests)}")

        def on_update(self, learner, info):
            events.append(f"update{info.update}")
            return info.update < 1  # stop after the second update

        def on_end(self, learner):
            events.append("end")

    curve = make_learner(n_updates=10, callbacks=[Rec()], pipeline_evaluation=False).learn()
    assert events == [
        "eval", "start", "rollouts10", "eval", "update0", "rollouts5", "eval", "update1", "end"
    ]
    assert len(curve) == 3
    # Pipelined: each evaluation carries the next update's new roll-outs in the same batch.
    events.clear()
    curve = make_learner(n_updates=10, callbacks=[Rec()]).learn()
    assert events == ["eval", "start", "eval", "update0", "eval", "update1", "end"]
    assert len(curve) == 3


class _Batches:
    """Serial execution that remembers the size of every batch."""

    def __init__(self, task):
        self.inner = SerialExecutor(task)
        self.sizes = []

    def execute(self, requests):
        self.sizes.append(len(requests))
        return self.inner.execute(requests)


def test_pipelined_evaluation_is_bit_identical_and_halves_the_batches():
    task = small_task()
    plain_ex, piped_ex = _Batches(task), _Batches(task)
    plain = make_learner(seed=5, task=task, executor=plain_ex, n_updates=6, pipeline_evaluation=False)
    piped = make_learner(seed=5, task=task, executor=piped_ex, n_updates=6)
    assert plain.learn() == piped.learn()
    assert np.array_equal(plain.theta, piped.theta)
    assert plain.curve_rollouts == piped.curve_rollouts
    assert len(plain_ex.sizes) == 13 and plain_ex.sizes[:3] == [1, 10, 1]
    assert piped_ex.sizes == [11] + [6] * 5 + [1]


def test_resume_from_a_state_holding_prefetched_rollouts_is_bit_identical():
    full = make_learner(seed=12, n_updates=6)
    full_curve = full.learn()
    first = make_learner(seed=12, n_updates=6)
    snapshots = []

    class Snap(Callback):
        def on_update(self, learner, info):
            if info.update == 2:
                snapshots.append(json.loads(json.dumps(learner.state().to_dict())))
                return False
            return None

    first.callbacks.append(Snap())
    first.learn()
    assert snapshots[0]["prefetched"] is not None, "the snapshot should carry the prefetched roll-outs"
    resumed = make_learner(seed=999, n_updates=6, state=LearnerState.from_dict(snapshots[0]))
    resumed.learn(3)
    assert resumed.curve == full_curve
    assert np.array_equal(resumed.theta, full.theta)


def test_resume_from_state_is_bit_identical():
    full = make_learner(seed=11, n_updates=6)
    full_curve = full.learn()
    first = make_learner(seed=11, n_updates=6)
    first.learn(3)
    state = LearnerState.from_dict(json.loads(json.dumps(first.state().to_dict())))
    resumed = make_learner(seed=999, n_updates=6, state=state)  # seed ignored: the state carries the rng
    curve = resumed.learn(3)
    assert curve == full_curve
    assert np.array_equal(resumed.theta, full.theta)


class _Failing:
    """Serial executor whose roll-outs for which ``fails(request)`` is true come back failed."""

    def __init__(self, task, fails):
        self.inner = SerialExecutor(task)
        self.fails = fails

    def execute(self, requests):
        out = self.inner.execute(requests)
        return [
            RolloutResult(r.run_id, r.update, r.index, "failed", "boom") if self.fails(r) else o
            for r, o in zip(requests, out, strict=True)
        ]


def test_failed_rollouts_are_dropped():
    infos = []

    class Rec(Callback):
        def on_update(self, learner, info):
            infos.append(info)

    task = small_task()
    flaky = _Failing(task, lambda r: r.index == 0)
    make_learner(task=task, executor=flaky, n_updates=2, callbacks=[Rec()]).learn()
    assert [i.n_failed for i in infos] == [1, 1]
    assert len(infos[0].reused) == 9


def test_failed_prefetched_rollout_gives_the_same_run_pipelined_or_not():
    """A failed roll-out throws away the batch the learner assembled while it ran: same run either way."""
    task = small_task()

    def fails(r):
        return (r.update, r.index) == (3, 1)

    plain = make_learner(seed=8, task=task, executor=_Failing(task, fails), n_updates=6,
                         pipeline_evaluation=False)
    piped = make_learner(seed=8, task=task, executor=_Failing(task, fails), n_updates=6)
    assert plain.learn() == piped.learn()
    assert np.array_equal(plain.theta, piped.theta)


def test_reuse_buffer_coefficients_match_its_noise():
    from pi2_ros.core.pi2 import projection_coefficients

    learner = make_learner(seed=2, n_updates=3)
    learner.learn()
    expected = projection_coefficients(learner._reuse_eps, learner.basis, learner.control_weights)
    assert np.array_equal(learner._reuse_coef, expected)


def test_nan_cost_from_task_names_rollout():
    class Broken:
        def __init__(self, task):
            self.inner = SerialExecutor(task)

        def execute(self, requests):
            out = self.inner.execute(requests)
            for req, res in zip(requests, out, strict=True):
                if not req.evaluation and req.index == 2:
                    res.state_costs = res.state_costs.copy()
                    res.state_costs[4] = np.nan
            return out

    task = small_task()
    with pytest.raises(ValueError, match="roll-out 2"):
        make_learner(task=task, executor=Broken(task)).learn(1)


def _factory():
    return small_task()


def test_pool_executor_matches_serial():
    task = small_task()
    rng = np.random.default_rng(0)
    n, d, b = task.dmp_config.n_steps, 2, 5
    reqs = [
        RolloutRequest("r", 0, k, task.initial_theta(), rng.standard_normal((n, d, b)) * 10, seed=k)
        for k in range(5)
    ]
    serial = SerialExecutor(task).execute(reqs)
    with PoolExecutor(_factory, n_workers=2, start_method="fork") as pool:
        pooled = pool.execute(reqs)
    assert [r.index for r in pooled] == list(range(5))
    for s, p in zip(serial, pooled, strict=True):
        assert p.ok and np.array_equal(s.state_costs, p.state_costs)


class _ReachTask(Task):
    """Two DOFs, the second with start == goal: the learner must run without NaN and reduce the cost."""

    def __init__(self):
        self.dmp_config = DMPConfig(2, 4, 0.5, 0.05)
        self.start = np.array([0.0, 0.3])
        self.goal = np.array([1.0, 0.3])
        self._dmp = DMP(self.dmp_config)
        self._theta0 = self._dmp.fit(np.stack([np.linspace(0, 1, 11), np.full(11, 0.3)], axis=1))

    def dmp(self):
        return self._dmp

    def initial_theta(self):
        return self._theta0.copy()

    def control_weights(self):
        return np.array([1e-6, 1e-6])

    def simulate(self, parameters):
        return self._dmp.integrate(parameters, self.start, self.goal)

    def cost(self, states):
        q = np.zeros(self.dmp_config.n_steps)
        q[5] = 100 * (states.y[5, 0] - 0.9) ** 2 + 100 * (states.y[5, 1] - 0.5) ** 2
        return CostTerms(q, 0.0, {})


def test_start_equals_goal_dof_learns_without_nan():
    task = _ReachTask()
    ex = make_exploration(ExplorationConfig(sigma=5.0, schedule="constant"), task.activations(), 2)
    learner = Learner(task, SerialExecutor(task), make_updater("pi2"), ex, LearnerConfig(n_updates=15), rng=1)
    curve = learner.learn()
    assert np.all(np.isfinite(curve)) and np.all(np.isfinite(learner.theta))
    assert curve[-1] < curve[0]
