"""The executor node for any installed task: runs roll-out requests in-process and returns their cost streams.

``ros2 run pi2_ros executor --ros-args -p task:=NAME`` serves task NAME, any task a package registers
(:mod:`pi2_ros.tasks`); with ``task`` unset it serves every installed task. ``ros2 run pi2_sim arm_sim`` and
``dog_sim`` are this node for the via-point arm and the dog. The node is thin: :mod:`pi2_ros.contract`
turns a request into core objects (refusing a malformed one with a result that says why),
:func:`pi2_ros.core.executors.batch_executor` runs a batch's requests (in one vectorised pass when the task
can, as the via-point arm can; else one after the other), and the contract turns each result back into a
message.
Topics and QoS are described in msg_defs/README.md.
"""

from __future__ import annotations

import os
import socket
import time
from typing import Any

from rclpy.node import Node

from pi2_msgs.msg import ExecutorStatus, RolloutRequest, RolloutResult
from pi2_ros.contract import (
    CONTRACT_VERSION,
    ContractError,
    DmpDefinitions,
    accept_requests,
    refused_result,
    result_to_msg,
)
from pi2_ros.core.executors import batch_executor
from pi2_ros.heartbeat import Heartbeat
from pi2_ros.node_main import run_node
from pi2_ros.parameters import Param, ParameterError, declare_all
from pi2_ros.rollout_endpoint import RolloutEndpoint
from pi2_ros.signing import KEY_FILE_PARAM, KeyFileError, load_key
from pi2_ros.tasks import TaskCache, registered, task_spec

PARAMS = [
    Param("task", "", "task to serve, any installed one; empty: every installed task"),
    Param("executor_id", "", "unique id of this executor; empty: <node name>_<host>_<pid>"),
    Param("heartbeat_period", 0.5, "seconds between two ExecutorStatus messages", low=0.01, high=60.0),
    KEY_FILE_PARAM,
]


class TaskExecutorNode(Node):
    """Serves roll-out requests for its ``task`` parameter's task (or ``task``, when given, fixes it).

    Raises:
        ParameterError: the task is not installed (the message lists the installed ones).
    """

    def __init__(self, node_name: str = "executor", task: str | None = None) -> None:
        super().__init__(node_name)
        p = declare_all(self, PARAMS)
        self.executor_id = p["executor_id"] or f"{node_name}_{socket.gethostname()}_{os.getpid()}"
        name = task or p["task"]
        if name:
            try:
                task_spec(name)
            except ValueError as exc:
                raise ParameterError(f"parameter 'task': {exc}") from exc
        self.tasks = [name] if name else sorted(registered())
        self.heartbeat_period = p["heartbeat_period"]
        self._task_for = TaskCache()
        self._definitions = DmpDefinitions()
        self._done = 0
        try:
            key = load_key(p["key_file"])
        except KeyFileError as exc:
            raise ParameterError(f"parameter 'key_file': {exc}") from exc
        self._endpoint = RolloutEndpoint(self, self._serve, self.executor_id, key, self._serve_batch)
        self._heartbeat = Heartbeat(self, self._status, self.heartbeat_period, key)
        self.get_logger().info(
            f"executor {self.executor_id} ready for tasks {self.tasks} (run key {key.key_id})")

    def _status(self) -> ExecutorStatus:
        busy = ExecutorStatus.STATE_BUSY if self._endpoint.busy else ExecutorStatus.STATE_IDLE
        return ExecutorStatus(
            contract_version=CONTRACT_VERSION, executor_id=self.executor_id, tasks=self.tasks,
            kind="simulation", host=socket.gethostname(), pid=os.getpid(), state=busy,
            rollouts_done=self._done)

    def close(self) -> None:
        self._heartbeat.close()

    def _serve(self, m: RolloutRequest) -> RolloutResult:
        """Run one request meant for this executor (a refused result for a malformed one)."""
        return self._serve_batch([m])[0]

    def _serve_batch(self, ms: list[RolloutRequest]) -> list[RolloutResult]:
        """Run the requests of a batch meant for this executor, in order; a malformed one is refused alone.

        Consecutive requests for the same task (and trajectory choice) run together through
        :func:`~pi2_ros.core.executors.batch_executor`; each result's ``execution_time`` is its share of
        their wall time [s] (equal shares: one pass computes them together).
        """
        out: list[RolloutResult | None] = [None] * len(ms)
        groups: list[tuple[Any, bool, list[tuple[int, Any, int]]]] = []  # (task, trajectory, [(i, req, try)])
        for i, (m, accepted) in enumerate(zip(ms, accept_requests(ms, self.tasks, self._task_for,
                                                                   self._definitions), strict=True)):
            if isinstance(accepted, ContractError):
                self.get_logger().warning(
                    f"refused roll-out {m.update}/{m.rollout} of run {m.run_id!r}: {accepted}")
                out[i] = refused_result(m, self.executor_id, str(accepted))
                continue
            if isinstance(accepted, Exception):  # e.g. a task too large to build (MemoryError)
                self.get_logger().error(f"roll-out {m.update}/{m.rollout} of run {m.run_id!r}: "
                                        f"{type(accepted).__name__}: {accepted}")
                out[i] = refused_result(m, self.executor_id, f"{type(accepted).__name__}: {accepted}")
                continue
            request, context, task = accepted
            keep = context.return_trajectory
            if not groups or groups[-1][0] is not task or groups[-1][1] != keep:
                groups.append((task, keep, []))
            groups[-1][2].append((i, request, context.attempt))
        for task, keep, items in groups:
            t0 = time.perf_counter()
            results = batch_executor(task, keep).execute([request for _, request, _ in items])
            share = (time.perf_counter() - t0) / len(items)
            for (i, _, attempt), result in zip(items, results, strict=True):
                out[i] = result_to_msg(result, self.executor_id, attempt, share)
            self._done += len(items)
        return out  # type: ignore[return-value]  # every entry is set above


DESCRIPTION = ("Executor node for any installed task: runs roll-outs in-process (Task.simulate; a batch in "
               "one pass where the task has simulate_batch).")


def main() -> int:
    return run_node(TaskExecutorNode, "pi2_ros executor", DESCRIPTION, PARAMS)
