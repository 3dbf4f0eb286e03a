"""The generic executor node runs a batch's requests together and answers each one (pi2_ros.executor_node)."""

from __future__ import annotations

import time

import numpy as np


def test_a_batch_runs_in_one_pass_with_the_in_process_results_and_a_bad_request_refused_alone(tmp_path,
                                                                                              ros_context):
    import rclpy
    from rosprocs import start_executor, wait_executor_matched

    from pi2_msgs.msg import RolloutRequestBatch, RolloutResult, RolloutResultBatch
    from pi2_ros.contract import RequestContext, request_batch
    from pi2_ros.core.executors import SerialExecutor
    from pi2_ros.core.task import RolloutRequest
    from pi2_ros.signing import load_key
    from pi2_ros.tasks import make_task
    from pi2_ros.topics import REQUEST_BATCHES, RESULT_BATCHES, WORK_QOS

    task = make_task("viapoint", {"n_dofs": 10})
    cfg = task.dmp_config
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 10}, dmp=task.dmp(), start=task.start,
                         goal=task.goal, executor_id="arm_batch")
    other = RequestContext(**{**ctx.__dict__, "task": "dog", "task_params": {}})  # not served by arm_sim
    rng = np.random.default_rng(0)
    theta = task.initial_theta()
    requests = [RolloutRequest("batch", 0, i, theta, 10 * rng.normal(size=(cfg.n_steps, 10, cfg.n_bases)))
                for i in range(5)]
    requests.append(RolloutRequest("batch", 0, 5, theta, np.zeros((cfg.n_steps, 10, cfg.n_bases)),
                                   evaluation=True))
    contexts = [ctx, ctx, other, ctx, ctx, ctx]
    key = load_key()
    sent = key.sign(request_batch(list(zip(requests, contexts, strict=True))))
    expected = SerialExecutor(task).execute(requests)

    node = rclpy.create_node("pi2_test_batch", context=ros_context)
    spin = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    spin.add_node(node)
    answers: list[RolloutResultBatch] = []
    node.create_subscription(RolloutResultBatch, RESULT_BATCHES, answers.append, WORK_QOS)
    pub = node.create_publisher(RolloutRequestBatch, REQUEST_BATCHES, WORK_QOS)
    executor = start_executor(tmp_path, "arm_batch")
    try:
        wait_executor_matched(node, spin, pub, RESULT_BATCHES, executor)
        deadline = time.monotonic() + 60
        while not answers:  # discovery may match the publisher before the executor's subscription has data
            assert time.monotonic() < deadline, executor.output()
            pub.publish(sent)
            end = time.monotonic() + 1.0
            while not answers and time.monotonic() < end:
                spin.spin_once(timeout_sec=0.05)
    finally:
        executor.stop()
        spin.shutdown()
        node.destroy_node()
    results = answers[0].results
    assert [r.rollout for r in results] == [0, 1, 2, 3, 4, 5]  # one answer each, in request order
    refused = results[2]
    assert refused.status == RolloutResult.STATUS_REFUSED and "dog" in refused.message, refused.message
    for r, want in zip(results, expected, strict=True):
        if r.rollout == 2:
            continue
        assert r.status == RolloutResult.STATUS_OK, r.message
        # one vectorised pass over the five served requests: the serial in-process results, bit for bit
        np.testing.assert_array_equal(np.asarray(r.state_costs), want.state_costs)
        assert r.execution_time > 0
        assert key.verify(r, sent.requests[r.rollout].nonce)
    # run together: the five share one pass's wall time equally (one at a time, each would have its own)
    assert len({r.execution_time for r in results if r.rollout != 2}) == 1


def test_every_request_of_a_batch_call_that_raises_gets_a_signed_refusal_and_the_endpoint_serves_on(
        ros_context):
    import rclpy

    from pi2_msgs.msg import RolloutRequestBatch, RolloutResult, RolloutResultBatch
    from pi2_ros.contract import RequestContext, request_batch
    from pi2_ros.core.task import RolloutRequest
    from pi2_ros.rollout_endpoint import RolloutEndpoint
    from pi2_ros.signing import RunKey
    from pi2_ros.tasks import make_task
    from pi2_ros.topics import REQUEST_BATCHES, RESULT_BATCHES, WORK_QOS

    key = RunKey.generate()
    calls: list[tuple[int, list[int]]] = []

    def handle(m):
        raise AssertionError("the requests of a batch go to handle_batch")

    def handle_batch(ms):
        calls.append((ms[0].update, [m.rollout for m in ms]))
        if ms[0].update == 0:
            raise RuntimeError("boom")
        return [None]  # update 1: one answer for two requests

    task = make_task("viapoint", {"n_dofs": 2})
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 2}, dmp=task.dmp(), start=task.start,
                         goal=task.goal, executor_id="ep", nonce="n0")
    zeros = np.zeros((task.dmp_config.n_steps, 2, task.dmp_config.n_bases))

    def batch(update: int) -> RolloutRequestBatch:
        theta = task.initial_theta()
        b = request_batch([(RolloutRequest("r", update, i, theta, zeros), ctx) for i in range(3)])
        b.requests[1].contract_version = 99  # refused by the endpoint's checks, never handled
        return key.sign(b)

    served = rclpy.create_node("pi2_test_endpoint", context=ros_context)
    RolloutEndpoint(served, handle, "ep", key, handle_batch)
    sender = rclpy.create_node("pi2_test_sender", context=ros_context)
    answers: dict[int, RolloutResultBatch] = {}
    sender.create_subscription(RolloutResultBatch, RESULT_BATCHES,
                               lambda m: answers.setdefault(m.results[0].update, m), WORK_QOS)
    pub = sender.create_publisher(RolloutRequestBatch, REQUEST_BATCHES, WORK_QOS)
    spin = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    spin.add_node(served)
    spin.add_node(sender)
    try:
        for update in (0, 1):
            deadline = time.monotonic() + 30
            while update not in answers:  # sent again until answered: the first may precede matching
                assert time.monotonic() < deadline, f"no answer to batch {update}"
                pub.publish(batch(update))
                end = time.monotonic() + 0.5
                while update not in answers and time.monotonic() < end:
                    spin.spin_once(timeout_sec=0.05)
    finally:
        spin.shutdown()
        served.destroy_node()
        sender.destroy_node()
    assert calls and all(rollouts == [0, 2] for _, rollouts in calls)  # the bad request never handled
    for update, why in ((0, "RuntimeError: boom"), (1, "handle_batch returned 1 results for 2 requests")):
        results = answers[update].results
        assert [r.rollout for r in results] == [0, 1, 2]
        assert all(r.status == RolloutResult.STATUS_REFUSED for r in results)
        assert "contract version 99" in results[1].message, results[1].message
        assert why in results[0].message and why in results[2].message, results[0].message
        assert all(key.verify(r, "n0") for r in results)
