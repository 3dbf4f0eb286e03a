"""A simulated executor node: runs roll-out requests on an in-process task and returns their cost streams.

``ros2 run pi2_sim arm_sim`` hosts the via-point arm, ``ros2 run pi2_sim dog_sim`` the pybullet dog. The
node is thin: :mod:`pi2_ros.contract` turns a request into core objects (refusing a malformed one with a
result that says why), :func:`pi2_ros.core.task.run_rollout` executes it, and the contract turns the result
back into a message. Topics and QoS are described in msg_defs/README.md.
"""

from __future__ import annotations

import json
import os
import socket
import time

import numpy as np
from rclpy.node import Node

from pi2_msgs.msg import ExecutorStatus, RolloutRequest, RolloutResult
from pi2_ros.contract import (
    CONTRACT_VERSION,
    ContractError,
    dmp_to_msg,
    refused_result,
    request_from_msg,
    result_to_msg,
)
from pi2_ros.core.task import Task, run_rollout
from pi2_ros.node_main import run_node
from pi2_ros.parameters import Param, declare_all
from pi2_ros.topics import REQUESTS, RESULTS, STATUS, STATUS_QOS, WORK_QOS
from pi2_sim.tasks import make_task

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
        self._cache: dict[tuple[str, str], Task] = {}
        self._done = 0
        self._results = self.create_publisher(RolloutResult, RESULTS, WORK_QOS)
        self._status = self.create_publisher(ExecutorStatus, STATUS, STATUS_QOS)
        self.create_subscription(RolloutRequest, REQUESTS, self._on_request, WORK_QOS)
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

    def _task(self, name: str, params: dict) -> Task:
        key = (name, json.dumps(params, sort_keys=True))
        if key not in self._cache:
            self._cache[key] = make_task(name, params)
        return self._cache[key]

    def _check_matches(self, task: Task, context) -> None:
        """The request's DMP must be the one this task integrates, or its costs would mean nothing."""
        mine, theirs = task.dmp(), context.dmp
        a, b = dmp_to_msg(mine, task.start, task.goal), dmp_to_msg(theirs, context.start, context.goal)
        for name in ("n_dofs", "n_bases", "duration", "dt", "alpha_z", "beta_z", "alpha_x", "tau",
                     "amplitude_scaling"):
            if getattr(a, name) != getattr(b, name):
                raise ContractError(
                    f"request's DMP has {name} = {getattr(b, name)},"
                    f" task {context.task!r} has {getattr(a, name)}"
                )
        for name, a, b in (("start", task.start, context.start), ("goal", task.goal, context.goal),
                           ("fit_amplitude", mine.fit_amplitude, theirs.fit_amplitude)):
            if not np.array_equal(np.asarray(a, float), np.asarray(b, float), equal_nan=True):
                raise ContractError(f"request's DMP {name} differs from the task's")

    def _on_request(self, m: RolloutRequest) -> None:
        if m.executor_id and m.executor_id != self.executor_id:
            return
        t0 = time.perf_counter()
        try:
            request, context = request_from_msg(m)
            if context.task not in self.tasks:
                raise ContractError(f"unknown task {context.task!r}: this executor runs {self.tasks}")
            try:
                task = self._task(context.task, context.task_params)
            except ValueError as exc:
                raise ContractError(str(exc)) from exc
            self._check_matches(task, context)
        except ContractError as exc:
            self.get_logger().warning(f"refused roll-out {m.update}/{m.rollout} of run {m.run_id!r}: {exc}")
            self._results.publish(refused_result(m, self.executor_id, str(exc)))
            return
        result = run_rollout(task, request, keep_trajectory=context.return_trajectory)
        self._done += 1
        elapsed = time.perf_counter() - t0
        self._results.publish(result_to_msg(result, self.executor_id, context.attempt, elapsed))


DESCRIPTION_ARM = "Executor node for the planar multi-DOF via-point arm (numpy kinematics)."
DESCRIPTION_DOG = "Executor node for the 12-DOF robot dog jumping a gap (pybullet, DIRECT mode)."


def main_arm() -> int:
    return run_node(
        lambda: SimExecutorNode("arm_sim", ["viapoint"]), "pi2_sim arm_sim", DESCRIPTION_ARM, PARAMS
    )


def main_dog() -> int:
    return run_node(lambda: SimExecutorNode("dog_sim", ["dog"]), "pi2_sim dog_sim", DESCRIPTION_DOG, PARAMS)
