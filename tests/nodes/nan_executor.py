"""A broken executor for tests: announces itself for the via-point task and answers every request meant
for it with NaN state costs (status OK), signed with the run key as a real executor's are: the learner must
refuse them (the executor is genuine, its costs are not) and reissue the roll-outs elsewhere."""

from __future__ import annotations

import sys

import numpy as np
from viapoint_executor import ViaPointExecutor

from pi2_msgs.msg import RolloutRequest, RolloutResult
from pi2_ros.contract import CONTRACT_VERSION
from pi2_ros.node_main import run_node


class NanExecutor(ViaPointExecutor):
    def __init__(self) -> None:
        super().__init__("nan_executor", "nan_executor")
        self.answered = 0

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
