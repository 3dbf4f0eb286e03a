"""Test session set-up: ROS traffic stays on this machine, in a domain of its own, logs in a temp folder.

These variables are set at import time, before any test can create an rclpy context or start a node
process, so that every process the tests start inherits them.
"""

from __future__ import annotations

import os
import random
import sys
import tempfile
from pathlib import Path

import pytest

# A random domain per run isolates concurrent runs; 1..101 (higher ids collide with ephemeral ports).
os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 101))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
_LOG_DIR = tempfile.mkdtemp(prefix="pi2-test-roslog-")
os.environ["ROS_LOG_DIR"] = _LOG_DIR
# rclpy does not need it, ament_index_python and `ros2 run` do: the venv is the ament prefix.
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

REPO = Path(__file__).resolve().parent.parent
SHM = Path("/dev/shm")


def _shm_segments() -> set[str]:
    return {p.name for p in SHM.glob("fastrtps_*")} if SHM.is_dir() else set()


def _children() -> list[int]:
    """Live (non-zombie) processes whose parent is this pytest process."""
    me = os.getpid()
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == me and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


@pytest.fixture(autouse=True)
def no_leftovers():
    """Fail a test that leaves a child process or a new Fast DDS shared-memory segment behind."""
    shm_before = _shm_segments()
    yield
    left = _children()
    new_shm = _shm_segments() - shm_before
    # rclpy contexts of this process are shut down by the fixtures that made them; anything still held
    # by a live process of ours or a stale segment of a killed one is a leak.
    assert not left, f"test left child processes running: {left}"
    assert not new_shm, f"test left Fast DDS shared-memory segments in /dev/shm: {sorted(new_shm)}"


@pytest.fixture
def ros_context():
    """An rclpy context of its own for an in-process test node, shut down afterwards."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()
