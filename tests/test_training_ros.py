"""Training over ROS: separate learner and executor processes, real DDS, the real via-point task."""

from __future__ import annotations

import signal

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rosnodes import wait_learner  # noqa: E402
from rosprocs import start_executor, start_learner, start_test_node  # noqa: E402

from pi2_msgs import msg  # noqa: E402
from pi2_msgs.msg import (  # noqa: E402
    RolloutRequest,
    RolloutRequestBatch,
    RolloutResult,
)
from pi2_ros.config import build_learner  # noqa: E402
from pi2_ros.contract import CONTRACT_VERSION, RequestContext, request_to_msg  # noqa: E402
from pi2_ros.core.executors import SerialExecutor  # noqa: E402
from pi2_ros.core.task import RolloutRequest as CoreRequest  # noqa: E402
from pi2_ros.learner_node import default_parameters, run_config_from_parameters  # noqa: E402
from pi2_ros.signing import load_key  # noqa: E402
from pi2_ros.tasks import make_task  # noqa: E402
from pi2_ros.topics import (  # noqa: E402
    REQUEST_BATCHES,
    REQUESTS,
    UPDATES,
    WORK_QOS,
)

RUN = {"task": "viapoint", "task_params": '{"n_dofs": 2}', "seed": 3, "n_updates": 8, "run_id": "t",
       "sigma": [20.0], "heartbeat_timeout": 1.0, "executor_wait": 30.0}


def in_process_curve(**params) -> tuple[list[float], np.ndarray]:
    config = run_config_from_parameters({**default_parameters(), **params})
    task = make_task(config.task, config.task_params)
    learner = build_learner(config, task, SerialExecutor(task))
    curve = learner.learn()
    return curve, learner.theta


def test_training_over_ros_with_two_executors_equals_in_process(tmp_path, watcher, procs):
    learner = start_learner(tmp_path, **RUN, min_executors=2)
    procs.append(learner)
    watcher.spin_until(lambda: watcher.matched(UPDATES), 30, "the learner's update publisher", procs)
    procs += [start_executor(tmp_path, "arm_a"), start_executor(tmp_path, "arm_b")]
    assert wait_learner(watcher, learner, procs) == 0, learner.output()
    curve, theta = in_process_curve(**RUN)
    got = [u.noiseless_cost for u in watcher.updates]
    assert len(got) == RUN["n_updates"]
    assert got == curve[1:], "over ROS the learning curve must be bit-identical to in-process"
    assert np.array_equal(np.asarray(watcher.updates[-1].theta), theta.reshape(-1))
    out = learner.output()
    assert "done: 8 updates" in out
    served = out.split("roll-outs per executor ")[1].splitlines()[0]
    assert "'arm_a'" in served and "'arm_b'" in served, f"roll-outs not spread over both executors: {served}"
    # One request batch per executor and update (5 new + 1 evaluation = 3 + 3), answered by one result batch.
    for batch, sizes in zip(watcher.request_batches[1:], watcher.request_sizes[1:], strict=True):
        assert len({m.executor_id for m in batch.requests}) == 1
        # theta and the DMP definition travel once per batch (contract v3), not once per request
        assert len(batch.theta) == 2 * 10 and batch.dmp.n_dofs == 2
        assert set(sizes) == {(0, 0)}, sizes
    # (first: the initial evaluation with the first update's 10 roll-outs; last: the final evaluation)
    sizes = [len(b.requests) for b in watcher.request_batches]
    assert sorted(sizes[:2]) == [5, 6] and set(sizes[2:-1]) == {3} and sizes[-1] == 1, sizes
    # (that executors answer a batch with one result batch is in the learner's bags: test_replay.py)


def test_executor_killed_mid_update_changes_nothing(after_sigkill, tmp_path, watcher, procs):
    params = {**RUN, "n_updates": 400}  # long enough (seconds) that the kill lands mid-run
    learner = start_learner(tmp_path, **params, min_executors=2)
    procs.append(learner)
    watcher.spin_until(lambda: watcher.matched(UPDATES), 30, "the learner's update publisher", procs)
    a, b = start_executor(tmp_path, "arm_a"), start_executor(tmp_path, "arm_b")
    procs += [a, b]
    watcher.spin_until(lambda: len(watcher.updates) >= 2, 60, "two updates", procs)
    # Freeze A: the roll-outs it holds (or is sent next, while it still counts as live) stay outstanding
    # until its heartbeats are missed and the learner reissues them; then kill it.
    a.signal_group(signal.SIGSTOP)
    assert learner.wait_for_output("reissuing", 60), learner.output()
    a.kill()
    assert wait_learner(watcher, learner, procs) == 0, learner.output()
    curve, _ = in_process_curve(**params)
    assert [u.noiseless_cost for u in watcher.updates] == curve[1:]
    out = learner.output()
    assert "arm_a is silent: considered dead" in out or "executor arm_a died" in out, out
    # The frozen executor held roll-outs of an update when it was killed: they were reissued to arm_b.
    reissued = [r for r in watcher.requests if r.attempt > 0]
    assert reissued, "no roll-out was reissued: the kill did not land mid-update"
    assert all(r.executor_id == "arm_b" for r in reissued), [(r.update, r.rollout) for r in reissued]


def test_new_executor_joins_mid_run_and_gets_work(tmp_path, watcher, procs):
    learner = start_learner(tmp_path, **{**RUN, "n_updates": 100_000}, min_executors=1)
    procs.append(learner)
    procs.append(start_executor(tmp_path, "arm_a"))
    watcher.spin_until(lambda: len(watcher.updates) >= 3, 60, "three updates", procs)
    procs.append(start_executor(tmp_path, "arm_late"))
    watcher.spin_until(lambda: any(r.executor_id == "arm_late" for r in watcher.results), 60,
                       "a result from the late executor", procs)
    assert "executor arm_late joined" in learner.output()
    assert learner.stop() == 0


def test_nan_costs_are_refused_and_reissued(tmp_path, watcher, procs):
    params = {**RUN, "n_updates": 3}
    learner = start_learner(tmp_path, **params, min_executors=2)
    procs.append(learner)
    watcher.spin_until(lambda: watcher.matched(UPDATES), 30, "the learner's update publisher", procs)
    bad = start_test_node(tmp_path, "nan_executor", "nan_executor.py")
    procs += [bad, start_executor(tmp_path, "arm_good")]
    assert wait_learner(watcher, learner, procs) == 0, learner.output()
    assert "answered" in bad.output(), "the NaN executor never got work: the test proves nothing"
    assert "state_costs holds a non-finite value (nan)" in learner.output()
    curve, _ = in_process_curve(**params)
    assert [u.noiseless_cost for u in watcher.updates] == curve[1:]


def test_malformed_requests_are_refused_with_reasons_and_the_executor_keeps_serving(tmp_path, watcher, procs):
    procs.append(start_executor(tmp_path, "arm_x"))
    pub = watcher.node.create_publisher(RolloutRequest, REQUESTS, WORK_QOS)
    key = load_key()  # the test stands for the learner: it holds the run key
    task = make_task("viapoint", {"n_dofs": 2})
    n, d, b = task.dmp_config.n_steps, task.dmp_config.n_dofs, task.dmp_config.n_bases
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 2}, dmp=task.dmp(), start=task.start,
                         goal=task.goal, executor_id="arm_x", nonce="n0")

    def request(index: int, sign: bool = True, **changes) -> RolloutRequest:
        theta = task.initial_theta()
        m = request_to_msg(CoreRequest("bad", 0, index, theta, np.zeros((n, d, b))), ctx)
        for k, v in changes.items():
            setattr(m, k, v)
        return key.sign(m) if sign else m

    # Both directions matched before anything is sent: a request published before the executor's subscription
    # has matched this publisher is dropped, and so is a result published before this node's subscription
    # matched the executor's publisher. A valid request sent again until its answer is back proves both.
    watcher.exchange(lambda: pub.publish(request(100)),
                     lambda: any(r.rollout == 100 for r in watcher.results), 60,
                     "the executor's first answer", procs)
    nan_theta = task.initial_theta().reshape(-1)
    nan_theta[3] = np.nan
    big = msg.DmpDefinition(n_dofs=4_000_000_000, n_bases=10, duration=0.5, dt=0.01)
    cases = {
        0: (request(0, theta=np.zeros(d * b + 1)), "theta has 21 values, expected n_dofs * n_bases"),
        1: (request(1, theta=nan_theta), "theta holds a non-finite value"),
        2: (request(2, task="juggling"), "unknown task 'juggling'"),
        3: (request(3, contract_version=CONTRACT_VERSION + 1), f"contract version {CONTRACT_VERSION + 1}"),
        4: (request(4, noise_start_steps=[0, 3], noise=np.ones(d * b)), "noise has 20 values"),
        5: (request(5, task_params='{"n_dofs": 3}'), "request's DMP has n_dofs = 2, task 'viapoint' has 3"),
        6: (request(6, sign=False), "request not signed with this executor's run key"),
        7: (request(7, dmp=big, sign=False), "n_dofs = 4000000000 is beyond the bound 1000"),
        8: (request(8, task_params="[" * 60_000 + "]" * 60_000), "task_params has 120000 characters"),
        9: (request(9, task_params="[" * 30_000 + "]" * 30_000), "task_params is not JSON"),
    }
    for m, _ in cases.values():
        pub.publish(m)
    pub.publish(request(10))
    watcher.spin_until(lambda: {r.rollout for r in watcher.results} >= set(cases) | {10}, 60, "every answer",
                       procs)
    by_index = {r.rollout: r for r in watcher.results}
    for index, (_, reason) in cases.items():
        r = by_index[index]
        assert r.status == RolloutResult.STATUS_REFUSED, (index, r.message)
        assert reason in r.message, (index, r.message)
    assert by_index[10].status == RolloutResult.STATUS_OK
    assert len(by_index[10].state_costs) == n
    assert all(key.verify(r, "n0") for r in watcher.results), "each answer is signed over its request's nonce"
    # a batch is answered by one result batch, a refusal and a result in request order
    batch_pub = watcher.node.create_publisher(RolloutRequestBatch, REQUEST_BATCHES, WORK_QOS)
    batch = lambda *rs: key.sign(RolloutRequestBatch(requests=list(rs)))  # noqa: E731
    watcher.exchange(lambda: batch_pub.publish(batch(request(101))), lambda: watcher.result_batches, 60,
                     "the first answer to a batch", procs)
    watcher.result_batches.clear()
    batch_pub.publish(batch(request(11, task="juggling"), request(12)))
    watcher.spin_until(lambda: watcher.result_batches, 30, "a result batch", procs)
    (answer,) = watcher.result_batches
    assert [(r.rollout, r.status) for r in answer.results] == [
        (11, RolloutResult.STATUS_REFUSED), (12, RolloutResult.STATUS_OK)]


@pytest.mark.parametrize(
    ("params", "named"),
    [({"sigma": [-1.0]}, "sigma"), ({"sigma": -1.0}, "sigma"), ({"sigma": "big"}, "sigma"),
     ({"n_reuse": 20, "n_rollouts": 10}, "n_reuse"),
     ({"task": "juggling"}, "task"), ({"task_params": "[1, 2]"}, "task_params"),
     ({"task_params": '{"n_links": 3}'}, "task_params"), ({"coupling": "mirror"}, "coupling")],
)
def test_bad_learner_parameters_stop_it_at_start_naming_the_parameter(tmp_path, params, named):
    learner = start_learner(tmp_path, **{**RUN, **params})
    code = learner.wait(60)
    assert code == 2, learner.output()
    assert f"parameter '{named}'" in learner.output() or f"({named}" in learner.output(), learner.output()
