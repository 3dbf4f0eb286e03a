"""Counting what a node refuses or ignores, and saying so without flooding its log.

A node on an open ROS domain may receive any number of messages it must not act on (forged results, requests
for other executors' keys, heartbeats of another version). Each is counted by reason; the first of a reason
is logged at once, later ones at most once per ``interval`` seconds as a count, so that a flood of 10^6
forged messages costs 10^6 increments and a few log lines.
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["CountedLog"]


class CountedLog:
    """Counts by reason, logged rate-limited.

    Args:
        log: where a line goes, e.g. ``node.get_logger().warning``.
        interval: seconds between two lines of the same reason.
    """

    def __init__(self, log: Callable[[str], object], interval: float = 5.0) -> None:
        self._log = log
        self.interval = interval
        self.counts: dict[str, int] = {}
        self._logged: dict[str, tuple[float, int]] = {}  # reason -> (when, count) of its last line

    def add(self, reason: str, detail: str = "") -> None:
        """Count one message ignored for ``reason`` (a fixed text: the key of the count); ``detail`` (who
        sent it, what it claimed) goes into the line when one is logged."""
        count = self.counts[reason] = self.counts.get(reason, 0) + 1
        now = time.monotonic()
        last = self._logged.get(reason)
        if last is None or now - last[0] >= self.interval:
            since = count - (last[1] if last else 0)
            more = f" ({since} since the last report, {count} in all)" if last else ""
            self._log(f"{reason}{': ' + detail if detail else ''}{more}")
            self._logged[reason] = (now, count)

    def total(self) -> int:
        return sum(self.counts.values())

    def summary(self) -> str:
        """'N reason; M reason' over every reason, or '' when nothing was counted."""
        return "; ".join(f"{n} {reason}" for reason, n in sorted(self.counts.items()))
