"""A slow executor for tests: the via-point arm's real roll-outs, each followed by SECONDS of busy Python
(holding the interpreter as a simulator would), so that a batch lasts longer than the learner's heartbeat
timeout. Usage: slow_executor.py EXECUTOR_ID SECONDS."""

from __future__ import annotations

import sys
import time

from viapoint_executor import ViaPointExecutor

from pi2_msgs.msg import RolloutRequest, RolloutResult
from pi2_ros.contract import accept_request, result_to_msg
from pi2_ros.core.task import run_rollout
from pi2_ros.node_main import run_node
from pi2_ros.tasks import TaskCache


class SlowExecutor(ViaPointExecutor):
    def __init__(self, executor_id: str, seconds: float) -> None:
        super().__init__("slow_executor", executor_id)
        self.seconds = seconds
        self.tasks = TaskCache()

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
