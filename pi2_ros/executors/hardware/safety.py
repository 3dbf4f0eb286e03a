"""The executor's safety state: armed or not, aborts, and the operator's go-ahead for a roll-out.

A pure state machine (no ROS, no I/O), shared by the ROS callbacks, the operator console and the roll-out
worker:

- **armed / disarmed.** Roll-outs are served only while armed. :meth:`Safety.abort` disarms; only
  :meth:`Safety.arm` with the current one-time *arm code* arms again. A fresh code is drawn whenever the
  executor is disarmed, and it is shown only on the executor's own console (:mod:`.console`), never on the
  ROS domain: whoever arms has seen that terminal after the abort.
- **abort always wins.** Anyone may abort, at any time, without a code. A roll-out takes a :class:`Ticket`
  when it begins (:meth:`Safety.begin`, refused while disarmed); every wait of the roll-out asks
  :meth:`Safety.aborted` with it, and an abort since the ticket was taken fails the roll-out even if the
  executor was armed again meanwhile.
- **go-ahead.** With confirmation on, a roll-out asks for one (:meth:`Safety.request_confirmation` draws its
  one-time *go code*) and waits (:meth:`Safety.await_confirmation`) until :meth:`Safety.confirm` is called
  with that code. A code is good once, for that roll-out only: nothing typed before the prompt (a stray
  Enter, a line typed ahead) can match it, and it never carries over to a later roll-out.

Codes are 4 decimal digits from :mod:`secrets` (unpredictable, not part of any experiment's random stream).
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Safety", "Ticket", "new_code"]


def new_code() -> str:
    """A fresh one-time code: 4 decimal digits."""
    return f"{secrets.randbelow(10_000):04d}"


@dataclass(frozen=True)
class Ticket:
    """What a roll-out holds while it runs: the number of aborts when it began."""

    aborts: int


class Safety:
    """Arming, aborts and go-aheads (see module docstring).

    Args:
        armed: armed at start-up (else an arm code is drawn at once).
        draw: where codes come from (tests may pass their own).
    """

    def __init__(self, armed: bool, draw: Callable[[], str] = new_code) -> None:
        self._draw = draw
        self._lock = threading.Lock()
        self._armed = armed
        self._reason = "" if armed else "not armed at start-up (armed_on_start: false)"
        self._arm_code = None if armed else draw()
        self._aborts = 0
        self._abort_reason = ""
        self._wake = threading.Event()  # set by an abort: wakes every wait below at once
        self._go_code: str | None = None  # the code of the roll-out waiting for a go-ahead, if any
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

    @property
    def arm_code(self) -> str | None:
        """The code that arms the executor now (None while armed). For the operator's console only."""
        with self._lock:
            return self._arm_code

    def abort(self, why: str) -> str:
        """Disarm and fail the roll-out in flight, whatever state it is in; returns the new arm code."""
        code = self._draw()
        with self._lock:
            self._armed = False
            self._reason = why
            self._arm_code = code
            self._aborts += 1
            self._abort_reason = why
            self._go_code = None
        self._wake.set()
        return code

    def arm(self, code: str) -> bool:
        """Accept roll-outs again if ``code`` is the current arm code (it is then used up); returns whether
        the executor was armed by this call."""
        with self._lock:
            if self._armed or self._arm_code is None or not hmac.compare_digest(code, self._arm_code):
                return False
            self._armed = True
            self._reason = ""
            self._arm_code = None
            self._wake.clear()
        return True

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
            return self._go_code is not None

    def request_confirmation(self) -> str:
        """A roll-out asks for a go-ahead: its one-time go code (show it to the operator, then wait)."""
        code = self._draw()
        with self._lock:
            self._confirmed.clear()
            self._go_code = code
        return code

    def confirm(self, code: str) -> bool:
        """The operator's go-ahead: True if a roll-out waits for it and ``code`` is its go code."""
        with self._lock:
            if self._go_code is None or not hmac.compare_digest(code, self._go_code):
                return False
            self._go_code = None
            self._confirmed.set()
            return True

    def await_confirmation(self, ticket: Ticket, timeout: float) -> str:
        """Wait for :meth:`confirm` after :meth:`request_confirmation`: "confirmed", "aborted" or "timeout"
        (after ``timeout`` s); the go code is void afterwards in every case."""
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
                self._go_code = None
