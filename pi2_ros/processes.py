"""Starting and stopping node processes: each in its own process group, stopped by that group only.

Used by ``pi2 train`` (the project's launcher, since ``ros2 launch`` is not installable from PyPI) and by
the tests. A process is stopped the way a terminal's Ctrl-C stops a ROS node: SIGINT to its group (rclpy
turns it into a clean shutdown), then SIGTERM, then SIGKILL if it still does not exit.

A child also ends with its parent, however the parent ends (SIGKILL included, which leaves no chance to
stop anything): the kernel sends it SIGTERM when the parent dies (Linux ``PR_SET_PDEATHSIG``, set between
fork and exec, kept across the exec of the ``ros2 run`` wrapper and the Python bootstrap), and a node
started with :data:`PARENT_ENV` set also watches its parent itself (:func:`watch_parent`), for a parent
that died before the signal was armed.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager
from pathlib import Path

__all__ = ["PARENT_ENV", "NodeProcess", "python_command", "ros2_run_path", "watch_parent"]

#: Environment variable holding the pid of the process that started a node and that the node ends with.
PARENT_ENV = "PI2_PARENT_PID"
_PR_SET_PDEATHSIG = 1
# Resolved before any fork: the child between fork and exec only calls it (no dlopen, no lock there).
try:
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (AttributeError, OSError):  # not Linux: the node's own watch remains
    _prctl = None


def _end_with(parent: int) -> Callable[[], None]:
    """The child's last step before exec: SIGTERM when ``parent`` dies; exit at once if it has already."""
    def arm() -> None:
        if _prctl is not None:
            _prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != parent:
            os._exit(1)
    return arm


def watch_parent(period: float = 0.5) -> None:
    """If :data:`PARENT_ENV` names a pid, end this process (SIGTERM to itself: the node stops cleanly) once
    its parent is gone: at once if that process no longer exists, else when this process's parent changes
    (checked every ``period`` s from a daemon thread). The parent watched is the one this process has now:
    the starter itself, or a wrapper between them (a shell, another interpreter) that ends with it."""
    try:
        starter = int(os.environ.get(PARENT_ENV, "0"))
    except ValueError:
        return
    if starter <= 0:
        return
    parent = os.getppid()
    try:
        os.kill(starter, 0)
    except ProcessLookupError:  # the starter died before this process could watch it
        parent = -1
    except PermissionError:
        pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(period)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="watch_parent", daemon=True).start()


class NodeProcess(AbstractContextManager):
    """A child process in a new session (its own process group), with its output going to a log file.

    Args:
        name: a label for messages.
        argv: the command, e.g. ``["ros2-style-executable", "--ros-args", "-p", "x:=1"]``.
        log_path: where stdout and stderr go (None: inherit the parent's).
        env: environment additions.
        stdin: give the process a pipe as its standard input (:meth:`type_line` writes to it), as a
            terminal gives a node its operator's keystrokes; else it reads nothing (/dev/null).
        end_with_parent: the child gets SIGTERM when this process dies, and watches it (module docstring).
    """

    def __init__(
        self,
        name: str,
        argv: Sequence[str],
        log_path: Path | None = None,
        env: Mapping[str, str] | None = None,
        stdin: bool = False,
        end_with_parent: bool = True,
    ) -> None:
        self.name = name
        self.argv = list(argv)
        self.log_path = log_path
        full_env = dict(os.environ)
        full_env.pop(PARENT_ENV, None)
        if end_with_parent:
            full_env[PARENT_ENV] = str(os.getpid())
        full_env.update(env or {})
        self._log = open(log_path, "ab") if log_path is not None else None
        self.popen = subprocess.Popen(
            self.argv,
            stdout=self._log,
            stderr=subprocess.STDOUT if self._log else None,
            stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            env=full_env,
            start_new_session=True,
            preexec_fn=_end_with(os.getpid()) if end_with_parent else None,
        )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def type_line(self, text: str) -> None:
        """Write ``text`` and a newline to the process's standard input (needs ``stdin=True``)."""
        assert self.popen.stdin is not None, "started without stdin=True"
        self.popen.stdin.write(text.encode() + b"\n")
        self.popen.stdin.flush()

    def signal_group(self, sig: int) -> None:
        """Send ``sig`` to this process's own group (and nothing else)."""
        if self.alive():
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        """SIGKILL the group at once (as a crash would), and reap it."""
        self.signal_group(signal.SIGKILL)
        self.wait(5.0)

    def stop(self, timeout: float = 30.0) -> int:
        """Stop cleanly: SIGINT, then SIGTERM, then SIGKILL, each given ``timeout / 3`` seconds."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if not self.alive():
                break
            self.signal_group(sig)
            try:
                self.popen.wait(timeout / 3)
            except subprocess.TimeoutExpired:
                continue
        return self.wait(timeout)

    def wait(self, timeout: float | None = None) -> int:
        """Wait for exit; returns the exit code (negative: killed by that signal)."""
        code = self.popen.wait(timeout)
        if self.popen.stdin is not None and not self.popen.stdin.closed:
            self.popen.stdin.close()
        if self._log is not None:
            self._log.close()
            self._log = None
        return code

    def output(self) -> str:
        """The log so far (empty if output was not redirected)."""
        if self.log_path is None or not Path(self.log_path).exists():
            return ""
        return Path(self.log_path).read_text(errors="replace")

    def wait_for_output(self, text: str, timeout: float) -> bool:
        """Poll the log until ``text`` appears, the process exits, or ``timeout`` s pass."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if not self.alive():
                return text in self.output()
            time.sleep(0.02)
        return False

    def __exit__(self, *exc: object) -> None:
        self.stop()


def python_command(code: str, *args: str) -> list[str]:
    """The command line that runs ``code`` with this interpreter, ``args`` as its ``sys.argv[1:]``.

    ``-P``: the working directory is not put first on ``sys.path``, so a child imports the package this
    interpreter has installed, as the nodes started through ``ros2 run`` do, and not a checkout (of
    another version, say) that the command happens to run in."""
    return [sys.executable, "-P", "-c", code, *args]


def ros2_run_path(package: str, executable: str) -> Path:
    """What ``ros2 run package executable`` would run: ``<prefix>/lib/<package>/<executable>`` of the first
    prefix on AMENT_PREFIX_PATH (default: this interpreter's prefix) whose ament index lists ``package``.

    Raises:
        FileNotFoundError: the package is not in any prefix's index, or has no such executable.
    """
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", sys.prefix).split(os.pathsep) if p]
    for prefix in prefixes:
        marker = Path(prefix, "share", "ament_index", "resource_index", "packages", package)
        if marker.is_file():
            exe = Path(prefix, "lib", package, executable)
            if exe.is_file() and os.access(exe, os.X_OK):
                return exe
            raise FileNotFoundError(f"package {package!r} (in {prefix}) has no executable {executable!r}")
    raise FileNotFoundError(f"package {package!r} not found on AMENT_PREFIX_PATH={os.pathsep.join(prefixes)}")
