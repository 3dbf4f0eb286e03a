"""The tests' own in-process nodes: a node spun by the test's thread, and the watcher of a run's topics.

Import after ``pytest.importorskip("rclpy")``; the ``watcher`` fixture (conftest.py) gives a test a
:class:`Watcher` on its own context.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from pi2_msgs.msg import PolicyUpdate, RolloutRequest, RolloutRequestBatch, RolloutResult, RolloutResultBatch
from pi2_ros.contract import batch_requests
from pi2_ros.processes import NodeProcess
from pi2_ros.topics import REQUEST_BATCHES, REQUESTS, RESULT_BATCHES, RESULTS, UPDATES, UPDATES_QOS, WORK_QOS


class SpinningNode:
    """An rclpy node named ``name`` on ``context``, spun only while the test waits in :meth:`spin_until`."""

    def __init__(self, name: str, context) -> None:
        self.node = Node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def spin_until(self, condition: Callable[[], object], timeout: float, what: str | None = None,
                   procs: Sequence[NodeProcess] = ()) -> bool:
        """Spin until ``condition()`` holds, at most ``timeout`` s; whether it holds. With ``what``, a timeout
        raises AssertionError naming ``what`` with the end of each of ``procs``' logs instead."""
        if self._spin(condition, time.monotonic() + timeout) or condition():
            return True
        if what is None:
            return False
        raise self._timed_out(what, procs)

    def _spin(self, condition: Callable[[], object], end: float) -> bool:
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return False

    @staticmethod
    def _timed_out(what: str, procs: Sequence[NodeProcess]) -> AssertionError:
        logs = "\n".join(f"--- {p.name}:\n{p.output()[-3000:]}" for p in procs)
        return AssertionError(f"timed out waiting for {what}\n{logs}")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


class Watcher(SpinningNode):
    """An in-process node that records the policy updates, requests and results on the graph."""

    def __init__(self, context) -> None:
        super().__init__("pi2_test_watcher", context)
        self.updates: list[PolicyUpdate] = []
        self.requests: list[RolloutRequest] = []
        self.results: list[RolloutResult] = []
        self.node.create_subscription(PolicyUpdate, UPDATES, self.updates.append, UPDATES_QOS)
        self.node.create_subscription(RolloutRequest, REQUESTS, self.requests.append, WORK_QOS)
        self.node.create_subscription(RolloutResult, RESULTS, self.results.append, WORK_QOS)
        # the learner sends batches, executors answer them with batches: every roll-out is one entry here
        self.request_batches: list[RolloutRequestBatch] = []
        self.request_sizes: list[list[tuple[int, int]]] = []
        self.result_batches: list[RolloutResultBatch] = []
        self.node.create_subscription(RolloutRequestBatch, REQUEST_BATCHES, self._on_request_batch, WORK_QOS)
        self.node.create_subscription(RolloutResultBatch, RESULT_BATCHES, self._on_result_batch, WORK_QOS)

    def _on_request_batch(self, m: RolloutRequestBatch) -> None:
        self.request_batches.append(m)
        # as sent: (theta length, dmp n_dofs) of every request, before batch_requests fills them in
        self.request_sizes.append([(len(r.theta), r.dmp.n_dofs) for r in m.requests])
        self.requests.extend(batch_requests(m))

    def _on_result_batch(self, m: RolloutResultBatch) -> None:
        self.result_batches.append(m)
        self.results.extend(m.results)

    def exchange(self, send: Callable[[], None], answered: Callable[[], object], timeout: float, what: str,
                 procs: Sequence[NodeProcess] = (), every: float = 1.0) -> None:
        """Call ``send()`` now and every ``every`` s until ``answered()`` (a handshake over the graph)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            send()
            if self._spin(answered, min(deadline, time.monotonic() + every)):
                return
        raise self._timed_out(what, procs)

    def matched(self, topic: str) -> bool:
        return self.node.count_publishers(topic) >= 1


def wait_learner(watcher: Watcher, learner: NodeProcess, procs: Sequence[NodeProcess], timeout: float = 120
                 ) -> int:
    """Wait for the learner process to end; its exit code, once what it sent last has reached ``watcher``."""
    watcher.spin_until(lambda: not learner.alive(), timeout, "the learner to finish", procs)
    code = learner.wait()
    # Drain what is still in flight to the watcher.
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        watcher.executor.spin_once(timeout_sec=0.02)
    return code
