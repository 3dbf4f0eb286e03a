"""The executor's safety state: armed or not, aborts, and the operator's go-ahead for a roll-out.

A pure state machine (no ROS, no I/O), shared by the ROS callbacks and the roll-out worker:

- **armed / disarmed.** Roll-outs are served only while armed. :meth:`Safety.abort` disarms; only
  :meth:`Safety.arm` arms again.
- **abort always wins.** A roll-out takes a :class:`Ticket` when it begins (:meth:`Safety.begin`, refused
  while disarmed); every wait of the roll-out asks :meth:`Safety.aborted` with it, and an abort since the
  ticket was taken fails the roll-out even if the executor was re-armed meanwhile.
- **confirmation.** With confirmation on, a roll-out waits (:meth:`Safety.await_confirmation`) until
  :meth:`Safety.confirm` is called while it waits; a go-ahead given while nothing waits is dropped, so it
  never carries over to a later roll-out.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

__all__ = ["Safety", "Ticket"]


@dataclass(frozen=True)
class Ticket:
    """What a roll-out holds while it runs: the number of aborts when it began."""

    aborts: int


class Safety:
    """Arming, aborts and confirmations (see module docstring).

    Args:
        armed: armed at start-up.
    """

    def __init__(self, armed: bool) -> None:
        self._lock = threading.Lock()
        self._armed = armed
        self._reason = "" if armed else "not armed at start-up (armed_on_start: false)"
        self._aborts = 0
        self._abort_reason = ""
        self._wake = threading.Event()  # set by an abort: wakes every wait below at once
        self._waiting = False
        self._confirmed = threading.Event()

    @property
    def armed(self) -> bool:
        with self._lock:
            return self._armed

    @property
    def disarm_reason(self) -> str:
        """Why the executor is disarmed ("" while armed)."""
        with self._lock:
            return self._reason

    def abort(self, why: str) -> None:
        """Disarm and fail the roll-out in flight, whatever state it is in."""
        with self._lock:
            self._armed = False
            self._reason = why
            self._aborts += 1
            self._abort_reason = why
        self._wake.set()

    def arm(self) -> bool:
        """Accept roll-outs again; returns whether it was disarmed."""
        with self._lock:
            was = self._armed
            self._armed = True
            self._reason = ""
            self._wake.clear()
        return not was

    def begin(self) -> Ticket | None:
        """A roll-out begins: its ticket, or None while disarmed (refuse it: :attr:`disarm_reason`)."""
        with self._lock:
            return Ticket(self._aborts) if self._armed else None

    def aborted(self, ticket: Ticket) -> str | None:
        """The reason of the latest abort if one came since ``ticket`` was taken, else None."""
        with self._lock:
            return self._abort_reason if self._aborts != ticket.aborts else None

    def sleep(self, seconds: float) -> None:
        """Wait ``seconds``, or less if an abort comes."""
        self._wake.wait(seconds)

    @property
    def waiting_for_confirmation(self) -> bool:
        with self._lock:
            return self._waiting

    def confirm(self) -> bool:
        """The operator's go-ahead: True if a roll-out was waiting for it, else it is dropped (False)."""
        with self._lock:
            if not self._waiting:
                return False
            self._confirmed.set()
            return True

    def await_confirmation(self, ticket: Ticket, timeout: float) -> str:
        """Wait for :meth:`confirm`: "confirmed", "aborted" or "timeout" (after ``timeout`` s)."""
        with self._lock:
            self._confirmed.clear()
            self._waiting = True
        try:
            deadline = time.monotonic() + timeout
            while not self._confirmed.wait(0.01):
                if self.aborted(ticket) is not None:
                    return "aborted"
                if time.monotonic() > deadline:
                    return "timeout"
            return "aborted" if self.aborted(ticket) is not None else "confirmed"
        finally:
            with self._lock:
                self._waiting = False
