"""A broken executor for tests: announces itself for the via-point task and answers every request meant
for it with NaN state costs (status OK), signed with the run key as a real executor's are: the learner must
refuse them (the executor is genuine, its costs are not) and reissue the roll-outs elsewhere."""

from __future__ import annotations

import os
import sys

import numpy as np
from rclpy.node import Node

from pi2_msgs.msg import ExecutorStatus, RolloutRequest, RolloutResult
from pi2_ros.contract import CONTRACT_VERSION
from pi2_ros.heartbeat import Heartbeat
from pi2_ros.node_main import run_node
from pi2_ros.rollout_endpoint import RolloutEndpoint
from pi2_ros.signing import load_key


class NanExecutor(Node):
    def __init__(self) -> None:
        super().__init__("nan_executor")
        self.executor_id = "nan_executor"
        self.answered = 0
        key = load_key()
        RolloutEndpoint(self, self.on_request, self.executor_id, key)  # single and batched, as every executor
        self.heartbeat = Heartbeat(self, self.status, 0.2, key)

    def status(self) -> ExecutorStatus:
        return ExecutorStatus(contract_version=CONTRACT_VERSION, executor_id=self.executor_id,
                              tasks=["viapoint"], kind="simulation", pid=os.getpid())

    def close(self) -> None:
        self.heartbeat.close()

    def on_request(self, m: RolloutRequest) -> RolloutResult | None:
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
