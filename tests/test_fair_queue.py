"""The executor's turn-taking across runs (pi2_ros.fair_queue)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from pi2_ros.fair_queue import FairQueue


def test_runs_take_turns_and_each_run_keeps_its_order():
    q: FairQueue[str] = FairQueue()
    for item in ["a1", "a2", "a3", "b1", "c1", "b2"]:
        q.put(item[0], item)
    assert len(q) == 6
    assert [q.get() for _ in range(7)] == ["a1", "b1", "c1", "a2", "b2", "a3", None]
    assert len(q) == 0


@given(st.lists(st.tuples(st.sampled_from("abcd"), st.integers()), max_size=60))
def test_every_item_once_in_run_order_and_no_run_waits_more_than_one_turn_per_other_run(puts):
    q: FairQueue[tuple[str, int, int]] = FairQueue()
    for n, (run, value) in enumerate(puts):
        q.put(run, (run, n, value))
    out = []
    while (item := q.get()) is not None:
        out.append(item)
    assert sorted(out, key=lambda x: x[1]) == [(r, n, v) for n, (r, v) in enumerate(puts)]
    for run in set(r for r, _ in puts):
        mine = [n for r, n, _ in out if r == run]
        assert mine == sorted(mine)
    # between two items of one run, every other run that still has items is served at most once
    for i, (run, _, _) in enumerate(out):
        later = [j for j in range(i + 1, len(out)) if out[j][0] == run]
        if later:
            between = [out[j][0] for j in range(i + 1, later[0])]
            assert len(between) == len(set(between))


def test_an_executor_answers_the_runs_in_turn_not_first_come_first_served(tmp_path, ros_context):
    """Run "a" queues four batches, then run "b" one, while the executor is frozen: once it runs again,
    b's batch is answered second (its turn), not fifth (behind a's backlog). The batches are small (40 kB)
    so that all five wait in the frozen executor's shared-memory and socket buffers; large ones would
    overflow them and reach it only by retransmission, after it had served a's."""
    import signal
    import time

    import numpy as np
    import rclpy
    from rosprocs import start_executor, wait_executor_matched

    from pi2_msgs.msg import RolloutRequestBatch, RolloutResultBatch
    from pi2_ros.contract import RequestContext, request_batch
    from pi2_ros.core.task import RolloutRequest
    from pi2_ros.signing import load_key
    from pi2_ros.tasks import make_task
    from pi2_ros.topics import REQUEST_BATCHES, RESULT_BATCHES, WORK_QOS

    task = make_task("viapoint", {"n_dofs": 2})
    cfg = task.dmp_config
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 2}, dmp=task.dmp(), start=task.start,
                         goal=task.goal, executor_id="arm_fair")
    rng = np.random.default_rng(0)
    key = load_key()  # the test stands for the learners: it holds the run key

    def batch(run: str, update: int) -> RolloutRequestBatch:
        eps = rng.normal(size=(cfg.n_steps, cfg.n_dofs, cfg.n_bases))
        requests = [RolloutRequest(run, update, i, task.initial_theta(), eps) for i in range(5)]
        return key.sign(request_batch([(r, ctx) for r in requests]))

    node = rclpy.create_node("pi2_test_fair", context=ros_context)
    spin = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    spin.add_node(node)
    answered: list[tuple[str, int]] = []
    node.create_subscription(RolloutResultBatch, RESULT_BATCHES,
                             lambda m: answered.append((m.results[0].run_id, m.results[0].update)), WORK_QOS)
    pub = node.create_publisher(RolloutRequestBatch, REQUEST_BATCHES, WORK_QOS)
    executor = start_executor(tmp_path, "arm_fair")
    try:
        wait_executor_matched(node, spin, pub, RESULT_BATCHES, executor)
        executor.signal_group(signal.SIGSTOP)
        for m in [batch("a", u) for u in range(4)] + [batch("b", 0)]:
            pub.publish(m)
        executor.signal_group(signal.SIGCONT)
        deadline = time.monotonic() + 60
        while len(answered) < 5:
            assert time.monotonic() < deadline, (answered, executor.output())
            spin.spin_once(timeout_sec=0.05)
    finally:
        executor.signal_group(signal.SIGCONT)
        executor.stop()
        spin.shutdown()
        node.destroy_node()
    assert sorted(answered) == [("a", 0), ("a", 1), ("a", 2), ("a", 3), ("b", 0)]
    assert [u for r, u in answered if r == "a"] == [0, 1, 2, 3]
    assert answered.index(("b", 0)) <= 2, answered  # first come, first served: 4
