"""Starting the project's nodes as separate processes in tests (the same entry points ros2 run uses)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import yaml

from pi2_ros.processes import NodeProcess

ENTRY = {
    "learner": "pi2_ros.learner_node:main",
    "arm_sim": "pi2_sim.executor_node:main_arm",
    "dog_sim": "pi2_sim.executor_node:main_dog",
    "hardware_executor": "pi2_ros.executors.hardware.node:main",
}


#: the test nodes (scripts run as processes of their own)
NODES = Path(__file__).parent / "nodes"


def start_test_node(tmp_path: Path, name: str, script: str, *args: str) -> NodeProcess:
    """Start the test node ``NODES / script`` with ``args``, its output in ``tmp_path / <name>.log``."""
    return NodeProcess(name, [sys.executable, str(NODES / script), *args], log_path=tmp_path / f"{name}.log")


def node_argv(entry: str, ros_args: list[str]) -> list[str]:
    module, func = ENTRY[entry].split(":")
    code = f"import sys; from {module} import {func}; sys.exit({func}())"
    return [sys.executable, "-c", code, "--ros-args", *ros_args]


def start_executor(tmp_path: Path, executor_id: str, entry: str = "arm_sim") -> NodeProcess:
    argv = node_argv(entry, ["-p", f"executor_id:={executor_id}", "-p", "heartbeat_period:=0.2"])
    return NodeProcess(executor_id, argv, log_path=tmp_path / f"{executor_id}.log")


def wait_executor_matched(node: Any, spin: Any, pub: Any, results_topic: str, executor: NodeProcess,
                          timeout: float = 60.0) -> None:
    """Spin until ``pub`` reaches the started ``executor``, its results publisher reaches ``node`` and it has
    said it is ready (AssertionError with its output after ``timeout`` s)."""
    import time

    deadline = time.monotonic() + timeout
    while not (pub.get_subscription_count() and node.count_publishers(results_topic)):
        assert time.monotonic() < deadline, executor.output()
        spin.spin_once(timeout_sec=0.05)
    assert executor.wait_for_output("ready", timeout), executor.output()


def write_learner_params(path: Path, **params: Any) -> Path:
    """The learner's parameter file at ``path`` (a path among the values is written as its string)."""
    values = {k: str(v) if isinstance(v, Path) else v for k, v in params.items()}
    path.write_text(yaml.safe_dump({"pi2_learner": {"ros__parameters": values}}))
    return path


def start_learner(tmp_path: Path, name: str = "learner", **params: Any) -> NodeProcess:
    params_file = write_learner_params(tmp_path / f"{name}.yaml", **params)
    return NodeProcess(name, node_argv("learner", ["--params-file", str(params_file)]),
                       log_path=tmp_path / f"{name}.log")
