"""Work that waits until the next roll-outs are out, so that it is done while the executors compute them."""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["AfterSend"]


class AfterSend:
    """Calls made right after the executor pool has sent its next batch of roll-outs.

    Publishing and recording an update, and recording the results just received, need not come before the
    next roll-outs: queued here, they run while the executors compute (time the learner would otherwise
    spend waiting), so they cost the run no time. The pool (:class:`pi2_ros.executor_pool.RosExecutorPool`)
    calls :meth:`run` after every send; whoever ends the run calls it once more, so that nothing queued is
    lost when no roll-outs follow.
    """

    def __init__(self) -> None:
        self._calls: list[Callable[[], None]] = []

    def defer(self, fn: Callable[[], None]) -> None:
        """Call ``fn`` after the next send (or at the next :meth:`run`)."""
        self._calls.append(fn)

    def run(self) -> None:
        """Make every queued call now, in the order they were queued."""
        calls, self._calls = self._calls, []
        for fn in calls:
            fn()

    def __len__(self) -> int:
        return len(self._calls)
