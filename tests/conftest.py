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
SHM = Path("/dev/shm")


def _shm_segments() -> set[str]:
    """Fast DDS segments in /dev/shm, by base name: a port's lock files (``_el`` exclusive, ``_sl`` shared,
    Fast DDS's RobustSharedLock) count as its segment, so that another domain's are told apart by the port."""
    if not SHM.is_dir():
        return set()
    return {p.name.removesuffix("_el").removesuffix("_sl") for p in SHM.glob("fastrtps_*")}


def _mapped_shm() -> set[str]:
    """Fast DDS segments some live process has mapped (another test run's, or one of ours still alive)."""
    mapped = set()
    for maps in Path("/proc").glob("[0-9]*/maps"):
        try:
            text = maps.read_text()
        except OSError:
            continue
        for line in text.splitlines():
            if "/dev/shm/fastrtps_" in line:
                mapped.add(line.rsplit("/", 1)[1].split()[0])
    return mapped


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


def remove_unmapped_segments(names: set[str]) -> set[str]:
    """Delete the given Fast DDS segments (and their mutexes) that no live process maps; returns them.

    For tests that SIGKILL a process on purpose: ``fastdds shm clean`` removes the dead process's lock
    files but was seen here to leave ``fastrtps_port*`` segments behind.
    """
    removed = names - _mapped_shm()
    for name in removed:
        for path in (SHM / name, SHM / f"{name}_el", SHM / f"sem.{name}_mutex"):
            path.unlink(missing_ok=True)
    return removed


@pytest.fixture
def after_sigkill():
    """Use in a test that SIGKILLs a node: afterwards, clean what the killed process left in /dev/shm."""
    before = _shm_segments()
    yield
    import subprocess

    fastdds = Path(sys.prefix) / "bin" / "fastdds"
    subprocess.run([str(fastdds), "shm", "clean"], capture_output=True, timeout=60)
    remove_unmapped_segments(_shm_segments() - before)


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
    shm_before = _shm_segments()
    yield
    left = _children()
    assert not left, f"test left child processes running: {left}"
    # With no child of ours alive, a new segment that no live process maps is one our processes left
    # behind (a segment mapped by a live process belongs to a concurrent run on this machine).
    new_shm = {name for name in _shm_segments() - shm_before if not _other_domains_port(name)}
    leaked = new_shm - _mapped_shm() if new_shm else set()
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
