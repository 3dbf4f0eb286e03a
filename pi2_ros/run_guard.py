"""One live run per run id on a ROS domain: a learner refuses to start under an id a live run already has.

Every learner publishes its RunInfo latched (TRANSIENT_LOCAL) for as long as it lives, so a learner that
starts gets the RunInfo of every live learner once discovery has matched them. Before training it waits
until each other RunInfo publisher it discovered has delivered (bounded), and refuses to start if one of
them names its run id and started no later than itself (of two learners started at once, the later
stamp gives way). Two runs under one id would otherwise be one stream of policy updates to every plotter
and recorder on the domain; results cannot cross over between them (they are signed over each learner
start's nonce: :mod:`pi2_ros.acceptance`).
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile

from pi2_msgs.msg import RunInfo
from pi2_ros.topics import LATCHED_QOS, RUN_INFO

__all__ = ["RunIdGuard"]

_MAX_SEEN = 1000
# Latched like the publishers, but deeper: each learner's own RunInfo arrives here too, and with depth 1 it
# would replace another learner's before the callback takes it.
_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=LATCHED_QOS.reliability,
                  durability=LATCHED_QOS.durability)


def _stamp(m: RunInfo) -> tuple[int, int]:
    return int(m.stamp.sec), int(m.stamp.nanosec)


class RunIdGuard:
    """Watches /pi2/run_info for another live run with ``own``'s run id.

    Args:
        node: the learner node (whose executor spins the subscription).
        own: this learner's RunInfo, as it publishes it.
    """

    def __init__(self, node: Node, own: RunInfo) -> None:
        self.node = node
        self.own = own
        self._others: set[tuple[str, tuple[int, int], str]] = set()  # other learners' (id, stamp, task)
        self.conflict: RunInfo | None = None
        node.create_subscription(RunInfo, RUN_INFO, self._on_info, _QOS)

    def _on_info(self, m: RunInfo) -> None:
        if m == self.own:
            return
        if len(self._others) < _MAX_SEEN:
            self._others.add((m.run_id[:256], _stamp(m), m.task[:256]))
        if m.run_id == self.own.run_id and _stamp(m) <= _stamp(self.own) and self.conflict is None:
            self.conflict = m

    def found(self) -> bool:
        """Whether another live run with this run id has been seen."""
        return self.conflict is not None

    def settled(self) -> bool:
        """Whether every other RunInfo publisher discovered so far has delivered its RunInfo."""
        return len(self._others) >= self.node.count_publishers(RUN_INFO) - 1

    def check(self, spin_until: Callable[[Callable[[], bool], float], None],
              timeout: float = 5.0) -> str | None:
        """Wait (spinning with ``spin_until(condition, timeout)``) until every other learner's RunInfo is in,
        at most ``timeout`` s; returns why this run must not start, or None."""
        spin_until(lambda: self.found() or self.settled(), timeout)
        if self.conflict is None:
            return None
        c = self.conflict
        return (f"another live run on this ROS domain has run id {c.run_id!r} (task {c.task!r}, started at "
                f"{c.stamp.sec}.{c.stamp.nanosec:09d} s): choose another run id")
