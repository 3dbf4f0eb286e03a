"""What the tests' stand-in executors share: a node that announces itself for the via-point task with
heartbeats signed with the run key (every 0.2 s) and answers the requests meant for it, single and batched
as every executor, with :meth:`ViaPointExecutor.on_request`."""

from __future__ import annotations

import os

from rclpy.node import Node

from pi2_msgs.msg import ExecutorStatus, RolloutRequest, RolloutResult
from pi2_ros.contract import CONTRACT_VERSION
from pi2_ros.heartbeat import Heartbeat
from pi2_ros.rollout_endpoint import RolloutEndpoint
from pi2_ros.signing import load_key


class ViaPointExecutor(Node):
    def __init__(self, node_name: str, executor_id: str) -> None:
        super().__init__(node_name)
        self.executor_id = executor_id
        key = load_key()
        RolloutEndpoint(self, self.on_request, executor_id, key)
        self.heartbeat = Heartbeat(self, self.status, 0.2, key)

    def status(self) -> ExecutorStatus:
        return ExecutorStatus(contract_version=CONTRACT_VERSION, executor_id=self.executor_id,
                              tasks=["viapoint"], kind="simulation", pid=os.getpid())

    def close(self) -> None:
        self.heartbeat.close()

    def on_request(self, m: RolloutRequest) -> RolloutResult | None:
        """The answer to a request meant for this executor (None: none)."""
        raise NotImplementedError
