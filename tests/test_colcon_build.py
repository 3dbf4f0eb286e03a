"""The colcon build a user with a full ROS 2 install would run works here too (colcon from PyPI)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
COLCON = Path(sys.prefix) / "bin" / "colcon"
SKIP = shutil.ignore_patterns(
    ".git", ".venv", "build", "install", "log", ".stamps", "__pycache__", "*.egg-info", ".pytest_cache",
    ".ruff_cache", ".hypothesis", "out",
)


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.skipif(not COLCON.exists(), reason="colcon is not installed in this environment")
def test_colcon_builds_both_packages_and_the_nodes_run_from_its_install(tmp_path):
    src = tmp_path / "src" / "pi2"
    shutil.copytree(REPO, src, ignore=SKIP)
    env = {**os.environ, "AMENT_PREFIX_PATH": sys.prefix, "CMAKE_PREFIX_PATH": sys.prefix}
    build = subprocess.run(
        [str(COLCON), "build", "--base-paths", "src/pi2/msg_defs", "src/pi2", "--cmake-args",
         f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=580,
    )
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    assert "2 packages finished" in build.stdout
    install = tmp_path / "install"
    for package, exe in (("pi2_ros", "learner"), ("pi2_ros", "hardware_executor"), ("pi2_sim", "arm_sim"),
                         ("pi2_sim", "dog_sim")):
        assert (install / "pi2" / "share/ament_index/resource_index/packages" / package).is_file()
        assert (install / "pi2" / "lib" / package / exe).is_file()
    script = (
        f"source {install}/setup.bash && "
        f"{sys.executable} -c 'import pi2_ros, pi2_msgs; print(pi2_ros.__file__); print(pi2_msgs.__file__)'"
        " && "
        f"{install}/pi2/lib/pi2_sim/arm_sim --help"
    )
    run = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].startswith(str(install / "pi2")), "pi2_ros must come from colcon's install space"
    assert lines[1].startswith(str(install / "pi2_msgs")), "pi2_msgs must come from colcon's install space"
    assert "ros2 run pi2_sim arm_sim" in run.stdout
