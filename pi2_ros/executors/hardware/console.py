"""The operator's console: the executor's own terminal, the only place from which it is armed or told to go.

Why not a topic or a service: every node on the ROS domain can publish on any topic and call any service,
and Jazzy's rclpy does not say who sent a message, so ``~/arm`` over DDS would arm the robot for anyone
(a moment after its operator aborted it). A secret sent over the domain is no better: every
node may subscribe to the same topic (or the service's request topic) and read it. So the executor draws a
one-time code and shows it only on its terminal, never through the ROS logger (whose lines go out on
``/rosout``); the operator types it back into the executor's standard input. Only someone at that
terminal, after the event that asked for the code, can arm the executor or let a roll-out move.

Commands (one per line): ``arm CODE``, ``go CODE``, ``abort`` (no code: abort always wins), ``status``,
``help``. Everything is answered on the terminal.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from typing import TextIO

from pi2_ros.executors.hardware.safety import Safety

__all__ = ["OperatorConsole"]

HELP = ("commands: 'arm CODE' (arm with the code shown after an abort or at start-up), 'go CODE' (run the "
        "roll-out waiting for a go-ahead), 'abort' (stop at once), 'status'")


class OperatorConsole:
    """Reads operator commands from ``inp`` on a thread of its own and writes to ``out``.

    Args:
        safety: the state machine the commands act on.
        abort: what 'abort' does (the node's abort: hold, disarm).
        status: a one-line description of the executor for 'status'.
        name: prefix of every line (the node's name).
        inp, out: the terminal (default: this process's standard input and error).
        on_closed: called once when ``inp`` ends (nothing can be armed from then on).
    """

    def __init__(self, safety: Safety, abort: Callable[[str], None], status: Callable[[], str], name: str,
                 inp: TextIO | None = None, out: TextIO | None = None,
                 on_closed: Callable[[], None] | None = None) -> None:
        self.safety = safety
        self._abort = abort
        self._status = status
        self.name = name
        self._inp = sys.stdin if inp is None else inp
        self._out = sys.stderr if out is None else out
        self._on_closed = on_closed
        self._write_lock = threading.Lock()
        self.open = self._inp is not None and not self._inp.closed
        self._thread = threading.Thread(target=self._read, name="operator_console", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def show(self, text: str) -> None:
        """Write ``text`` on the operator's terminal (and nowhere else)."""
        with self._write_lock:
            try:
                self._out.write(f"[{self.name}] {text}\n")
                self._out.flush()
            except (OSError, ValueError):  # the terminal is gone: nobody to tell
                pass

    def arm_prompt(self) -> None:
        """Tell the operator how to arm (the current arm code), if disarmed."""
        code = self.safety.arm_code
        if code is not None:
            self.show(f"DISARMED ({self.safety.disarm_reason}). When the robot and its surroundings are "
                      f"safe, type:  arm {code}")

    def handle(self, line: str) -> str:
        """Act on one typed line; returns the answer shown on the terminal ("" for an empty line)."""
        words = line.split()
        if not words:
            return ""
        command, args = words[0].lower(), words[1:]
        if command == "abort":
            self._abort("abort typed at the operator console")
            return "aborted"
        if command == "arm":
            if self.safety.armed:
                return "already armed"
            if args and self.safety.arm(args[0]):
                return "ARMED: roll-outs move the robot now. Type 'abort' (or press Ctrl-C) to stop at once."
            return f"wrong or missing code: type  arm {self.safety.arm_code}  exactly as shown"
        if command == "go":
            if not self.safety.waiting_for_confirmation:
                return "no roll-out is waiting for a go-ahead"
            if args and self.safety.confirm(args[0]):
                return "go"
            return "wrong or missing code: type 'go' and the code shown with the roll-out"
        if command == "status":
            return self._status()
        return HELP

    def _read(self) -> None:
        if not self.open:
            self._closed()
            return
        try:
            for line in self._inp:
                answer = self.handle(line)
                if answer:
                    self.show(answer)
        except (OSError, ValueError):
            pass
        self._closed()

    def _closed(self) -> None:
        self.open = False
        if self._on_closed is not None:
            self._on_closed()
