"""Each `ros2 run` target resolves on the venv's ament prefix and answers --help in a clean environment."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from pi2_ros.processes import ros2_run_path

TARGETS = [
    ("pi2_ros", "learner"),
    ("pi2_ros", "hardware_executor"),
    ("pi2_ros", "fake_robot"),
    ("pi2_sim", "arm_sim"),
    ("pi2_sim", "dog_sim"),
]


@pytest.mark.parametrize(("package", "executable"), TARGETS)
def test_ros2_run_target_resolves_and_answers_help(package, executable):
    prefix = Path(sys.prefix)
    # What `ros2 run` does: find the package in the ament index of a prefix, run <prefix>/lib/<pkg>/<exe>.
    assert (prefix / "share/ament_index/resource_index/packages" / package).is_file()
    assert (prefix / "share" / package / "package.xml").is_file()
    exe = ros2_run_path(package, executable)
    assert exe == prefix / "lib" / package / executable
    out = subprocess.run(
        [str(exe), "--help"], env={"AMENT_PREFIX_PATH": str(prefix)}, capture_output=True, text=True,
        timeout=60, cwd="/",
    )
    assert out.returncode == 0, out.stderr
    assert f"ros2 run {package} {executable}" in out.stdout
    assert "parameters:" in out.stdout


def test_pi2_msgs_is_an_installed_interface_package():
    prefix = Path(sys.prefix)
    assert (prefix / "share/ament_index/resource_index/packages/pi2_msgs").is_file()
    assert (prefix / "share/pi2_msgs/msg/RolloutRequest.msg").is_file()


def test_unknown_package_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    with pytest.raises(FileNotFoundError, match="package 'no_such_pkg' not found"):
        ros2_run_path("no_such_pkg", "x")
    with pytest.raises(FileNotFoundError, match="has no executable 'nope'"):
        ros2_run_path("pi2_ros", "nope")


def test_pi2_command_help():
    out = subprocess.run([str(Path(sys.prefix) / "bin" / "pi2"), "--help"], capture_output=True, text=True,
                         timeout=60, env={**os.environ})
    assert out.returncode == 0, out.stderr
    assert "bench" in out.stdout
