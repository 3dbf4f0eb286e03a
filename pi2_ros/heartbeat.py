"""An executor's heartbeat: its signed ExecutorStatus every period, from a thread of its own.

The learner counts an executor as dead when its heartbeats stop for ``heartbeat_timeout`` seconds. Were they
sent by a timer of the node's executor, they would stop while a callback runs a batch of roll-outs, and a
batch longer than the timeout would get its executor declared dead every time. Here a thread publishes
them, whatever the roll-outs do: a Python thread gets the interpreter at least every switch interval (5 ms)
while the roll-out thread computes, and rclpy's publishers may be used from any thread.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from rclpy.node import Node

from pi2_msgs.msg import ExecutorStatus
from pi2_ros.signing import RunKey
from pi2_ros.topics import STATUS, STATUS_QOS

__all__ = ["Heartbeat"]


class Heartbeat:
    """Publishes ``status()`` on /pi2/executors now and every ``period`` seconds until :meth:`close`.

    Args:
        node: the executor node (its clock stamps each message).
        status: builds the message (its stamp, key_id and signature are set here).
        period: seconds between two messages.
        key: the run key the message is signed with.
    """

    def __init__(self, node: Node, status: Callable[[], ExecutorStatus], period: float, key: RunKey) -> None:
        self._node = node
        self._status = status
        self.period = period
        self._key = key
        self._pub = node.create_publisher(ExecutorStatus, STATUS, STATUS_QOS)
        self._stop = threading.Event()
        self._lock = threading.Lock()  # stamps leave in order: the learner drops one older than one it took
        self.beat()
        self._thread = threading.Thread(target=self._run, name="heartbeat", daemon=True)
        self._thread.start()

    def beat(self, state: int | None = None) -> None:
        """Publish one status message now (``state``: instead of the one ``status()`` says)."""
        m = self._status()
        if state is not None:
            m.state = state
        m.heartbeat_period = float(self.period)
        m.key_id = self._key.key_id
        with self._lock:
            m.stamp = self._node.get_clock().now().to_msg()
            self._pub.publish(self._key.sign(m))

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            try:
                self.beat()
            except Exception:  # the context is shutting down under us (Ctrl-C): the node is ending anyway
                if self._stop.is_set() or not self._node.context.ok():
                    return
                raise

    def close(self) -> None:
        """Stop the thread (before the node is destroyed)."""
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
