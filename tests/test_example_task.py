"""A task from another package: examples/pi2_throw, installed into a throw-away prefix (pip --target), is
found through the pi2.tasks entry points and trained over ROS with `pi2 train --task throw`."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from pi2_ros.recording.run import load_run

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "pi2_throw"
PI2 = Path(sys.prefix) / "bin" / "pi2"


@pytest.fixture(scope="module")
def overlay(tmp_path_factory):
    """The example installed into a prefix of its own, and the environment that puts it beside pi2."""
    root = tmp_path_factory.mktemp("overlay")
    src = root / "src"
    shutil.copytree(EXAMPLE, src)  # pip builds in the source folder: keep the repository clean
    prefix = root / "prefix"
    pip = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                          "--no-deps", "--no-build-isolation", "--no-compile", "--target", str(prefix),
                          str(src)], capture_output=True, text=True, timeout=240)
    assert pip.returncode == 0, pip.stdout + pip.stderr
    paths = [str(prefix), *filter(None, [os.environ.get("PYTHONPATH")])]
    ament = [os.environ.get("AMENT_PREFIX_PATH", sys.prefix), str(prefix)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths), "AMENT_PREFIX_PATH": os.pathsep.join(ament)}
    return prefix, env


@pytest.mark.timeout(400)
def test_a_task_from_another_package_trains_over_ros_with_pi2_train(tmp_path, overlay, monkeypatch):
    from pi2_ros import tasks

    prefix, env = overlay
    assert (prefix / "share/ament_index/resource_index/packages/pi2_throw").is_file()
    bag = tmp_path / "throw"
    out = subprocess.run([str(PI2), "train", "--task", "throw", "--updates", "4", "--bag", str(bag),
                          "--log-dir", str(tmp_path / "logs")], env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    monkeypatch.syspath_prepend(str(prefix))  # this process reads the bag: it needs the task too
    tasks.rescan()
    try:
        run = load_run(bag)
    finally:
        monkeypatch.undo()
        tasks.rescan()
    assert run.config.task == "throw" and run.run_info.task == "throw"
    assert run.config.exploration.sigma == 100.0  # the example's own recommended settings
    costs = [c for _, c in run.curve()]
    assert len(costs) == 4 and costs[-1] < costs[0]
    assert "landing_x" in run.updates[-1].measurement_names


def test_an_unknown_task_is_refused_with_the_installed_ones(overlay):
    _, env = overlay
    out = subprocess.run([str(PI2), "train", "--task", "nope"], env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode != 0
    assert "unknown task 'nope'; installed tasks: dog, throw, viapoint" in out.stderr


def test_the_throw_scores_a_tracked_roll_out_from_joint_states_as_simulated(monkeypatch):
    """Its Task.cost_from_joint_states hook (what the hardware executor calls) on joint states measured on
    the DMP grid gives the simulated roll-out's cost."""
    import numpy as np

    monkeypatch.syspath_prepend(str(EXAMPLE))
    from pi2_throw.task import ThrowTask

    task = ThrowTask()
    cfg = task.dmp_config
    parameters = np.broadcast_to(task.initial_theta(), (cfg.n_steps, cfg.n_dofs, cfg.n_bases))
    simulated = task.simulate(parameters)
    times = np.arange(cfg.n_steps + 1) * cfg.dt
    positions = np.vstack([simulated.y, simulated.y[-1:] + simulated.yd[-1:] * cfg.dt])
    measured = task.cost_from_joint_states(parameters, times, positions, None)
    expected = task.cost(simulated)
    assert measured.measurements["landing_x"] == pytest.approx(expected.measurements["landing_x"], rel=1e-12)
    assert np.sum(measured.state_costs) == pytest.approx(np.sum(expected.state_costs), rel=1e-6)
