"""Fast DDS shared-memory segments in /dev/shm: which there are, which a live process maps, and cleaning up
what a SIGKILLed process left behind."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

SHM = Path("/dev/shm")


def segments() -> set[str]:
    """Fast DDS segments in /dev/shm, by base name: a port's lock files (``_el`` exclusive, ``_sl`` shared,
    Fast DDS's RobustSharedLock) count as its segment, so that another domain's are told apart by the port."""
    if not SHM.is_dir():
        return set()
    return {p.name.removesuffix("_el").removesuffix("_sl") for p in SHM.glob("fastrtps_*")}


def mapped() -> set[str]:
    """Fast DDS segments some live process has mapped (another test run's, or one of ours still alive)."""
    found = set()
    for maps in Path("/proc").glob("[0-9]*/maps"):
        try:
            text = maps.read_text()
        except OSError:
            continue
        for line in text.splitlines():
            if "/dev/shm/fastrtps_" in line:
                found.add(line.rsplit("/", 1)[1].split()[0])
    return found


def remove_unmapped(names: set[str]) -> set[str]:
    """Delete the given Fast DDS segments (and their mutexes) that no live process maps; returns them."""
    removed = names - mapped()
    for name in removed:
        for path in (SHM / name, SHM / f"{name}_el", SHM / f"{name}_sl", SHM / f"sem.{name}_mutex"):
            path.unlink(missing_ok=True)
    return removed


@contextmanager
def cleaned_after() -> Iterator[None]:
    """On leaving, clean what processes killed within left in /dev/shm: ``fastdds shm clean`` removes a dead
    process's lock files but was seen here to leave ``fastrtps_port*`` segments behind, so every segment new
    since entering that no live process maps goes too."""
    before = segments()
    try:
        yield
    finally:
        fastdds = Path(sys.prefix) / "bin" / "fastdds"
        subprocess.run([str(fastdds), "shm", "clean"], capture_output=True, timeout=60)
        remove_unmapped(segments() - before)
