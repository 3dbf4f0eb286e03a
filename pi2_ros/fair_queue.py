"""A queue that takes turns across runs: how an executor shared by several learners shares itself.

Items are kept first in, first out per run; :meth:`FairQueue.get` serves the runs in turn (round-robin in
the order they first queued something), so a run with a backlog -- reissues, or requests that piled up
behind a partition -- delays each other run by at most one item, not by its whole backlog.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from typing import Generic, TypeVar

__all__ = ["FairQueue"]

T = TypeVar("T")


class FairQueue(Generic[T]):
    """Round-robin over runs, FIFO within a run. Not thread-safe (an executor's callbacks run in turn)."""

    def __init__(self) -> None:
        self._runs: OrderedDict[str, deque[T]] = OrderedDict()

    def put(self, run: str, item: T) -> None:
        """Queue ``item`` behind the items of the same ``run``."""
        self._runs.setdefault(run, deque()).append(item)

    def get(self) -> T | None:
        """The next item of the run whose turn it is (None: empty); that run goes to the back."""
        if not self._runs:
            return None
        run, items = next(iter(self._runs.items()))
        item = items.popleft()
        del self._runs[run]
        if items:
            self._runs[run] = items  # to the back: every other run with work goes first
        return item

    def __len__(self) -> int:
        return sum(len(items) for items in self._runs.values())
