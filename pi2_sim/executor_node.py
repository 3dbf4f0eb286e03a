"""A simulated executor node: runs roll-out requests on an in-process task and returns their cost streams.

``ros2 run pi2_sim arm_sim`` hosts the via-point arm, ``ros2 run pi2_sim dog_sim`` the pybullet dog. The
node is thin: :mod:`pi2_ros.contract` turns a request into core objects (refusing a malformed one with a
result that says why), :func:`pi2_ros.core.task.run_rollout` executes it, and the contract turns the result
back into a message. Topics and QoS are described in msg_defs/README.md.
"""

from __future__ import annotations

import os
import socket
import time

from rclpy.node import Node

from pi2_msgs.msg import ExecutorStatus, RolloutRequest, RolloutResult
from pi2_ros.contract import CONTRACT_VERSION, ContractError, accept_request, refused_result, result_to_msg
from pi2_ros.core.task import run_rollout
from pi2_ros.node_main import run_node
from pi2_ros.parameters import Param, declare_all
from pi2_ros.rollout_endpoint import RolloutEndpoint
from pi2_ros.topics import STATUS, STATUS_QOS
from pi2_sim.tasks import TaskCache

PARAMS = [
    Param("executor_id", "", "unique id of this executor; empty: <node name>_<host>_<pid>"),
    Param("heartbeat_period", 0.5, "seconds between two ExecutorStatus messages", low=0.01, high=60.0),
]


class SimExecutorNode(Node):
    """Serves roll-out requests for the tasks in ``tasks`` (task names of :data:`pi2_sim.tasks.TASKS`)."""

    def __init__(self, node_name: str, tasks: list[str]) -> None:
        super().__init__(node_name)
        p = declare_all(self, PARAMS)
        self.executor_id = p["executor_id"] or f"{node_name}_{socket.gethostname()}_{os.getpid()}"
        self.tasks = list(tasks)
        self.heartbeat_period = p["heartbeat_period"]
        self._task_for = TaskCache()
        self._done = 0
        self._status = self.create_publisher(ExecutorStatus, STATUS, STATUS_QOS)
        RolloutEndpoint(self, self._serve)
        self.create_timer(self.heartbeat_period, self._announce)
        self._announce()
        self.get_logger().info(f"executor {self.executor_id} ready for tasks {self.tasks}")

    def _announce(self, state: int = ExecutorStatus.STATE_IDLE) -> None:
        self._status.publish(ExecutorStatus(
            contract_version=CONTRACT_VERSION, executor_id=self.executor_id, tasks=self.tasks,
            kind="simulation", host=socket.gethostname(), pid=os.getpid(), state=state,
            rollouts_done=self._done, heartbeat_period=self.heartbeat_period,
            stamp=self.get_clock().now().to_msg(),
        ))

    def _serve(self, m: RolloutRequest) -> RolloutResult | None:
        """Run one request meant for this executor (a refused result for a malformed one)."""
        if m.executor_id and m.executor_id != self.executor_id:
            return None
        t0 = time.perf_counter()
        try:
            request, context, task = accept_request(m, self.tasks, self._task_for)
        except ContractError as exc:
            self.get_logger().warning(f"refused roll-out {m.update}/{m.rollout} of run {m.run_id!r}: {exc}")
            return refused_result(m, self.executor_id, str(exc))
        result = run_rollout(task, request, keep_trajectory=context.return_trajectory)
        self._done += 1
        elapsed = time.perf_counter() - t0
        return result_to_msg(result, self.executor_id, context.attempt, elapsed)


DESCRIPTION_ARM = "Executor node for the planar multi-DOF via-point arm (numpy kinematics)."
DESCRIPTION_DOG = "Executor node for the 12-DOF robot dog jumping a gap (pybullet, DIRECT mode)."


def main_arm() -> int:
    return run_node(
        lambda: SimExecutorNode("arm_sim", ["viapoint"]), "pi2_sim arm_sim", DESCRIPTION_ARM, PARAMS
    )


def main_dog() -> int:
    return run_node(lambda: SimExecutorNode("dog_sim", ["dog"]), "pi2_sim dog_sim", DESCRIPTION_DOG, PARAMS)
