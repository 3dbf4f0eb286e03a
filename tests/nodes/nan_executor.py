"""A broken executor for tests: announces itself for the via-point task and answers every request meant
for it with NaN state costs (status OK), which the learner must refuse and reissue elsewhere."""

import os
import sys

import numpy as np
from rclpy.node import Node

from pi2_msgs.msg import ExecutorStatus, RolloutRequest, RolloutResult
from pi2_ros.contract import CONTRACT_VERSION
from pi2_ros.node_main import run_node
from pi2_ros.topics import REQUESTS, RESULTS, STATUS, STATUS_QOS, WORK_QOS


class NanExecutor(Node):
    def __init__(self) -> None:
        super().__init__("nan_executor")
        self.executor_id = "nan_executor"
        self.answered = 0
        self.results = self.create_publisher(RolloutResult, RESULTS, WORK_QOS)
        self.status = self.create_publisher(ExecutorStatus, STATUS, STATUS_QOS)
        self.create_subscription(RolloutRequest, REQUESTS, self.on_request, WORK_QOS)
        self.create_timer(0.2, self.announce)

    def announce(self) -> None:
        self.status.publish(ExecutorStatus(
            contract_version=CONTRACT_VERSION, executor_id=self.executor_id, tasks=["viapoint"],
            kind="simulation", pid=os.getpid(), heartbeat_period=0.2))

    def on_request(self, m: RolloutRequest) -> None:
        if m.executor_id != self.executor_id:
            return
        n = round(m.dmp.duration / m.dmp.dt) + 1
        self.answered += 1
        print(f"answered {m.update}/{m.rollout} with NaN", flush=True)
        self.results.publish(RolloutResult(
            contract_version=CONTRACT_VERSION, run_id=m.run_id, update=m.update, rollout=m.rollout,
            attempt=m.attempt, executor_id=self.executor_id, status=RolloutResult.STATUS_OK,
            state_costs=np.full(n, np.nan), terminal_cost=0.0))


def main() -> int:
    return run_node(NanExecutor, "nan_executor", __doc__, [])


if __name__ == "__main__":
    sys.exit(main())
