"""A broken executor for tests: announces itself for the via-point task and answers every request meant
for it with NaN state costs (status OK), which the learner must refuse and reissue elsewhere."""

from __future__ import annotations

import os
import sys

import numpy as np
from rclpy.node import Node

from pi2_msgs.msg import ExecutorStatus, RolloutRequest, RolloutResult
from pi2_ros.contract import CONTRACT_VERSION
from pi2_ros.node_main import run_node
from pi2_ros.rollout_endpoint import RolloutEndpoint
from pi2_ros.topics import STATUS, STATUS_QOS


class NanExecutor(Node):
    def __init__(self) -> None:
        super().__init__("nan_executor")
        self.executor_id = "nan_executor"
        self.answered = 0
        self.status = self.create_publisher(ExecutorStatus, STATUS, STATUS_QOS)
        RolloutEndpoint(self, self.on_request)  # single and batched requests, as every executor
        self.create_timer(0.2, self.announce)

    def announce(self) -> None:
        self.status.publish(ExecutorStatus(
            contract_version=CONTRACT_VERSION, executor_id=self.executor_id, tasks=["viapoint"],
            kind="simulation", pid=os.getpid(), heartbeat_period=0.2))

    def on_request(self, m: RolloutRequest) -> RolloutResult | None:
        if m.executor_id != self.executor_id:
            return None
        n = round(m.dmp.duration / m.dmp.dt) + 1
        self.answered += 1
        print(f"answered {m.update}/{m.rollout} with NaN", flush=True)
        return RolloutResult(
            contract_version=CONTRACT_VERSION, run_id=m.run_id, update=m.update, rollout=m.rollout,
            attempt=m.attempt, executor_id=self.executor_id, status=RolloutResult.STATUS_OK,
            state_costs=np.full(n, np.nan), terminal_cost=0.0)


def main() -> int:
    return run_node(NanExecutor, "nan_executor", __doc__, [])


if __name__ == "__main__":
    sys.exit(main())
