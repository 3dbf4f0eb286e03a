"""The executor's end of the roll-out topics: requests come single or batched, results go back alike.

An executor node hands each request message to its ``handle`` function, which returns the result message (or
None when the request is not for this executor, or when the result will come later, as on a robot). A
RolloutRequestBatch is answered with one RolloutResultBatch of the results ``handle`` returned, a single
RolloutRequest with a single RolloutResult. Topics and QoS: :mod:`pi2_ros.topics`, msg_defs/README.md.

An executor shared by several runs (learners) answers their batches in turn (:mod:`pi2_ros.fair_queue`):
before it starts a batch, it takes every batch already received, and serves the runs round-robin.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node

from pi2_msgs.msg import RolloutRequest, RolloutRequestBatch, RolloutResult, RolloutResultBatch
from pi2_ros.contract import CONTRACT_VERSION, batch_requests
from pi2_ros.fair_queue import FairQueue
from pi2_ros.topics import REQUEST_BATCHES, REQUESTS, RESULT_BATCHES, RESULTS, WORK_QOS

__all__ = ["RolloutEndpoint"]


class RolloutEndpoint:
    """Subscribes ``node`` to both request topics and publishes on both result topics.

    Args:
        node: the executor node.
        handle: request message -> result message, or None (not answered now).
    """

    def __init__(self, node: Node, handle: Callable[[RolloutRequest], RolloutResult | None]) -> None:
        self._handle = handle
        self._results = node.create_publisher(RolloutResult, RESULTS, WORK_QOS)
        self._batches = node.create_publisher(RolloutResultBatch, RESULT_BATCHES, WORK_QOS)
        node.create_subscription(RolloutRequest, REQUESTS, self._on_request, WORK_QOS)
        self._batch_sub = node.create_subscription(RolloutRequestBatch, REQUEST_BATCHES, self._on_batch,
                                                   WORK_QOS)
        self._queue: FairQueue[RolloutRequestBatch] = FairQueue()
        self._serve_later = node.create_guard_condition(self._serve_next)

    def _on_request(self, m: RolloutRequest) -> None:
        result = self._handle(m)
        if result is not None:
            self._results.publish(result)

    def _on_batch(self, batch: RolloutRequestBatch) -> None:
        self._put(batch)
        self._serve_next()

    def _put(self, batch: RolloutRequestBatch) -> None:
        self._queue.put(batch.requests[0].run_id if batch.requests else "", batch)

    def _take_received(self) -> None:
        """Queue every batch already received (those the executor would call back next), so that the turn
        sees every run's."""
        while True:
            with self._batch_sub.handle:
                taken = self._batch_sub.handle.take_message(self._batch_sub.msg_type, self._batch_sub.raw)
            if taken is None:
                return
            self._put(taken[0])

    def _serve_next(self) -> None:
        """Answer the batch whose run's turn it is; the next one after the executor has spun once more
        (heartbeats and new batches in between)."""
        self._take_received()
        batch = self._queue.get()
        if batch is None:
            return
        results = [r for r in map(self._handle, batch_requests(batch)) if r is not None]
        if results:
            self._batches.publish(RolloutResultBatch(contract_version=CONTRACT_VERSION, results=results))
        if len(self._queue):
            self._serve_later.trigger()

    def publish(self, result: RolloutResult) -> None:
        """Send a result that ``handle`` did not return (one that finished later)."""
        self._results.publish(result)
