"""A slow executor for tests: the via-point arm's real roll-outs, each followed by SECONDS of busy Python
(holding the interpreter as a simulator would), so that a batch lasts longer than the learner's heartbeat
timeout. Usage: slow_executor.py EXECUTOR_ID SECONDS."""

from __future__ import annotations

import os
import sys
import time

from rclpy.node import Node

from pi2_msgs.msg import ExecutorStatus, RolloutRequest, RolloutResult
from pi2_ros.contract import CONTRACT_VERSION, accept_request, result_to_msg
from pi2_ros.core.task import run_rollout
from pi2_ros.heartbeat import Heartbeat
from pi2_ros.node_main import run_node
from pi2_ros.rollout_endpoint import RolloutEndpoint
from pi2_ros.signing import load_key
from pi2_ros.tasks import TaskCache


class SlowExecutor(Node):
    def __init__(self, executor_id: str, seconds: float) -> None:
        super().__init__("slow_executor")
        self.executor_id, self.seconds = executor_id, seconds
        self.tasks = TaskCache()
        key = load_key()
        RolloutEndpoint(self, self.on_request, executor_id, key)
        self.heartbeat = Heartbeat(self, self.status, 0.2, key)

    def status(self) -> ExecutorStatus:
        return ExecutorStatus(contract_version=CONTRACT_VERSION, executor_id=self.executor_id,
                              tasks=["viapoint"], kind="simulation", pid=os.getpid())

    def close(self) -> None:
        self.heartbeat.close()

    def on_request(self, m: RolloutRequest) -> RolloutResult:
        request, context, task = accept_request(m, ["viapoint"], self.tasks)
        result = run_rollout(task, request)
        end = time.perf_counter() + self.seconds
        while time.perf_counter() < end:  # busy, not sleeping: the roll-out thread keeps the interpreter
            pass
        return result_to_msg(result, self.executor_id, context.attempt, self.seconds)


def main() -> int:
    executor_id, seconds = sys.argv[1], float(sys.argv[2])
    return run_node(lambda: SlowExecutor(executor_id, seconds), "slow_executor", __doc__, [])


if __name__ == "__main__":
    sys.exit(main())
