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
def test_a_task_from_another_package_trains_over_ros_with_pi2_train(tmp_path, overlay):
    prefix, env = overlay
    assert (prefix / "share/ament_index/resource_index/packages/pi2_throw").is_file()
    bag = tmp_path / "throw"
    out = subprocess.run([str(PI2), "train", "--task", "throw", "--updates", "4", "--bag", str(bag),
                          "--log-dir", str(tmp_path / "logs")], env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    run = load_run(bag)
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
