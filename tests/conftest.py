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
import shm


def _claim_domain() -> int:
    """A random ROS domain id in 1..101 that no other test run on this machine holds (higher ids collide
    with ephemeral ports). The claim is an flock held for the life of this pytest process, so two suites run
    side by side never share a domain; the lock is released by the kernel however the process ends."""
    import fcntl

    ids = list(range(1, 102))
    random.SystemRandom().shuffle(ids)
    for domain in ids:
        handle = open(Path(tempfile.gettempdir()) / f"pi2-test-domain-{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _DOMAIN_LOCKS.append(handle)  # kept open: closing it would release the claim
        return domain
    raise RuntimeError("every ROS domain id 1..101 is held by another test run on this machine")


_DOMAIN_LOCKS: list = []
os.environ["ROS_DOMAIN_ID"] = str(_claim_domain())
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
_LOG_DIR = tempfile.mkdtemp(prefix="pi2-test-roslog-")
os.environ["ROS_LOG_DIR"] = _LOG_DIR
# The default run key ($ROS_HOME/pi2/run.key) of this test run: every node the tests start and the tests'
# own in-process nodes share it, as the nodes of one user on one host do.
os.environ["ROS_HOME"] = tempfile.mkdtemp(prefix="pi2-test-roshome-")
# rclpy does not need it, ament_index_python and `ros2 run` do: the venv is the ament prefix.
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

REPO = Path(__file__).resolve().parent.parent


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


@pytest.fixture
def after_sigkill():
    """Use in a test that SIGKILLs a node, before the fixtures that start it: afterwards, clean what the
    killed process left in /dev/shm."""
    with shm.cleaned_after():
        yield


def _other_domains_port(name: str) -> bool:
    """Whether ``name`` is the segment of a port of another ROS domain (another test run's): Fast DDS names
    a port's segment fastrtps_port<port>, and the ports of domain d are 7400 + 250 d + [0, 250)."""
    port = name.removeprefix("fastrtps_port")
    if port == name or not port.isdigit():
        return False
    return (int(port) - 7400) // 250 != int(os.environ["ROS_DOMAIN_ID"])


@pytest.fixture(autouse=True)
def no_leftovers():
    """Fail a test that leaves a child process or a new Fast DDS shared-memory segment behind."""
    shm_before = shm.segments()
    yield
    left = _children()
    assert not left, f"test left child processes running: {left}"
    # With no child of ours alive, a new segment that no live process maps is one our processes left
    # behind (a segment mapped by a live process belongs to a concurrent run on this machine).
    new_shm = {name for name in shm.segments() - shm_before if not _other_domains_port(name)}
    leaked = new_shm - shm.mapped() if new_shm else set()
    assert not leaked, f"test left Fast DDS shared-memory segments in /dev/shm: {sorted(leaked)}"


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


@pytest.fixture
def watcher(ros_context):
    """A :class:`rosnodes.Watcher` of the run's topics on the test's own context, closed afterwards."""
    from rosnodes import Watcher

    w = Watcher(ros_context)
    yield w
    w.close()


@pytest.fixture
def procs():
    """The node processes a test starts (it appends them): every one is stopped afterwards."""
    started: list = []
    yield started
    for p in started:
        p.stop()


@pytest.fixture(scope="module")
def dog_task():
    """One pybullet dog task (pi2_sim.dog.DogTask) for a test module's tests, closed after them."""
    pytest.importorskip("pybullet")
    from pi2_sim.dog import DogTask

    task = DogTask()
    yield task
    task.close()
