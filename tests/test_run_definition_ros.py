"""One run definition over ROS: the learner started as `ros2 run` runs it (lib/pi2_ros/learner --ros-args
-p ...) and the same run through `pi2 train` record the same configuration and a bit-identical curve; every
registered updater trains from the node's defaults with nothing but its name set."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from pi2_ros.config import build_learner, resolve
from pi2_ros.core.executors import SerialExecutor
from pi2_ros.core.updaters import UPDATERS
from pi2_ros.processes import NodeProcess, ros2_run_path
from pi2_ros.recording.run import load_run
from pi2_ros.tasks import make_task


def _in_process_curve(algorithm: str, overrides: dict) -> list[float]:
    cfg = resolve("viapoint", algorithm, overrides)
    task = make_task(cfg.task, cfg.task_params)
    return build_learner(cfg, task, SerialExecutor(task)).learn()


@pytest.fixture
def executor(tmp_path):
    proc = NodeProcess("executor", [str(ros2_run_path("pi2_ros", "executor")), "--ros-args",
                                    "-p", "executor_id:=ex0", "-p", "heartbeat_period:=0.2"],
                       log_path=tmp_path / "executor.log")
    yield proc
    proc.stop()


@pytest.mark.timeout(300)
@pytest.mark.parametrize("algo", ["cmaes"])
def test_ros2_run_learner_and_pi2_train_build_the_same_run(tmp_path, executor, algo):
    args = ["-p", "task:=viapoint", "-p", "task_params:='{\"n_dofs\": 2}'", "-p", f"algorithm:={algo}",
            "-p", "n_updates:=3", "-p", "seed:=1", "-p", "run_id:=same", "-p", "executor_wait:=120.0"]
    argv = [str(ros2_run_path("pi2_ros", "learner")), "--ros-args", *args,
            "-p", f"bag:={tmp_path / 'by_hand'}"]
    by_hand = NodeProcess("learner", argv, log_path=tmp_path / "learner.log")
    assert by_hand.wait(240) == 0, by_hand.output()
    executor.stop()
    train = subprocess.run(
        [str(Path(sys.prefix) / "bin" / "pi2"), "train", "--task", "viapoint", "--dofs", "2", "--algo", algo,
         "--updates", "3", "--seed", "1", "--run-id", "same", "--bag", str(tmp_path / "train"),
         "--log-dir", str(tmp_path / "logs")], capture_output=True, text=True, timeout=240)
    assert train.returncode == 0, train.stdout + train.stderr
    a, b = load_run(tmp_path / "by_hand"), load_run(tmp_path / "train")
    assert a.run_info.config_yaml == b.run_info.config_yaml
    assert a.curve() == b.curve() and len(a.curve()) == 3
    # ... and it is the run resolve() defines, computed in-process
    assert [c for _, c in a.curve()] == _in_process_curve(
        algo, {"task_params": {"n_dofs": 2}, "n_updates": 3, "seed": 1})[1:]


@pytest.mark.timeout(400)
def test_every_registered_updater_trains_from_the_learner_nodes_defaults(tmp_path, executor):
    learners = {}
    try:  # side by side, one executor serving them all (each learner takes only its own run's results)
        for algo in sorted(UPDATERS):
            argv = [str(ros2_run_path("pi2_ros", "learner")), "--ros-args", "-p", f"algorithm:={algo}",
                    "-p", "n_updates:=2", "-p", f"bag:={tmp_path / algo}", "-p", "executor_wait:=120.0"]
            learners[algo] = NodeProcess(f"learner_{algo}", argv, log_path=tmp_path / f"{algo}.log")
        for learner in learners.values():
            assert learner.wait(240) == 0, learner.output()
    finally:
        for learner in learners.values():
            learner.stop()
    for algo in sorted(UPDATERS):
        run = load_run(tmp_path / algo)
        assert run.config == resolve("viapoint", algo, {"n_updates": 2, "run_id": run.config.learner.run_id})
        assert [c for _, c in run.curve()] == _in_process_curve(algo, {"n_updates": 2})[1:]
