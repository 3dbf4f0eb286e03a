"""A separate process that echoes every pi2_msgs message type: /pi2_test/<Type> -> /pi2_test/<Type>/echo.

Run with the venv's python; prints "echo ready" once all publishers and subscriptions exist.
"""

import sys

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from pi2_msgs import msg
from pi2_ros.node_main import run_node

TYPES = ["DmpDefinition", "RolloutRequest", "RolloutResult", "ExecutorStatus", "PolicyUpdate", "RunInfo"]
QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


class Echo(Node):
    def __init__(self) -> None:
        super().__init__("pi2_test_echo")
        self._keep = []
        for name in TYPES:
            cls = getattr(msg, name)
            pub = self.create_publisher(cls, f"/pi2_test/{name}/echo", QOS)
            self._keep.append(self.create_subscription(cls, f"/pi2_test/{name}", pub.publish, QOS))


def main() -> int:
    def make() -> Echo:
        node = Echo()
        print("echo ready", flush=True)
        return node

    return run_node(make, "echo", __doc__, [])


if __name__ == "__main__":
    sys.exit(main())
