"""The executor's end of the roll-out topics: requests come single or batched, results go back alike.

An executor node hands each request message to its ``handle`` function, which returns the result message (or
None when the request is not for this executor, or when the result will come later, as on a robot). A
RolloutRequestBatch is answered with one RolloutResultBatch of the results ``handle`` returned, a single
RolloutRequest with a single RolloutResult. Topics and QoS: :mod:`pi2_ros.topics`, msg_defs/README.md.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node

from pi2_msgs.msg import RolloutRequest, RolloutRequestBatch, RolloutResult, RolloutResultBatch
from pi2_ros.contract import CONTRACT_VERSION, batch_requests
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
        node.create_subscription(RolloutRequestBatch, REQUEST_BATCHES, self._on_batch, WORK_QOS)

    def _on_request(self, m: RolloutRequest) -> None:
        result = self._handle(m)
        if result is not None:
            self._results.publish(result)

    def _on_batch(self, batch: RolloutRequestBatch) -> None:
        results = [r for r in map(self._handle, batch_requests(batch)) if r is not None]
        if results:
            self._batches.publish(RolloutResultBatch(contract_version=CONTRACT_VERSION, results=results))

    def publish(self, result: RolloutResult) -> None:
        """Send a result that ``handle`` did not return (one that finished later)."""
        self._results.publish(result)
