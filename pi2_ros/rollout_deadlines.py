"""When the learner stops waiting for a roll-out: deadlines that follow what each executor reports.

A simulated executor answers a whole batch within moments of its send. A robot works through a batch one
roll-out after another, each taking seconds (a return to the start, then the movement), and may wait for
its operator's go-ahead; a deadline counted from the send expires for every roll-out queued behind the
first. So an executor that announces itself *serial* (``ExecutorStatus.serial``: one roll-out at a time, in
the order received, each start announced in ``active_*``) has its roll-outs timed from what it reports:

- the roll-out it runs has ``rollout_timeout`` from its start there; while the executor waits for its
  operator's go-ahead for it, that clock starts again (a person's pace is not a fault);
- a roll-out still queued there has ``rollout_timeout`` for itself and for each roll-out of this learner
  queued ahead of it, counted from the executor's latest sign of progress (a start, a result, an operator
  wait) or from its send, whichever is later: an executor that stops making progress is left after that
  bound, one that works through a long queue is not. That deadline only ever moves later: a roll-out
  ahead of it that is reissued (and so leaves the queue, while the robot may still be running it) does
  not bring it forward.

Every other executor's roll-outs have ``rollout_timeout`` from their send. Plain Python, no ROS: the pool
feeds it what arrives (:meth:`RolloutDeadlines.status`, :meth:`sent`, :meth:`progress`, :meth:`done`) and
asks :meth:`expired`.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field

__all__ = ["RolloutDeadlines"]


@dataclass
class _Executor:
    serial: bool = False
    expected_duration: float = 0.0   # seconds per roll-out, as the executor measures it (0: unknown)
    active: Hashable | None = None   # the key of the roll-out it runs now
    progress: float = float("-inf")  # the latest sign of progress [monotonic s]
    queue: list[Hashable] = field(default_factory=list)  # this learner's pending keys there, in send order


@dataclass
class _Rollout:
    executor: str
    sent: float
    started: float | None = None
    queued_until: float = float("-inf")  # the latest queue deadline given (it never moves earlier)


class RolloutDeadlines:
    """Deadlines of the pending roll-outs (see module docstring).

    Args:
        rollout_timeout: seconds a roll-out may take, from its start on a serial executor, else from its
            send.

    Keys are any hashable naming one roll-out (the pool uses (run id, update, index)).
    """

    def __init__(self, rollout_timeout: float) -> None:
        self.rollout_timeout = rollout_timeout
        self._executors: dict[str, _Executor] = {}
        self._rollouts: dict[Hashable, _Rollout] = {}

    def _executor(self, executor_id: str) -> _Executor:
        return self._executors.setdefault(executor_id, _Executor())

    def status(self, executor_id: str, now: float, serial: bool, expected_duration: float = 0.0,
               active: Hashable | None = None, awaiting_operator: bool = False) -> None:
        """An ExecutorStatus of ``executor_id`` arrived at ``now`` (monotonic s): whether it is serial, its
        roll-out duration [s], the key of the roll-out it runs (None: idle) and whether that one waits for
        the operator."""
        e = self._executor(executor_id)
        e.serial, e.expected_duration = serial, max(0.0, expected_duration)
        if active != e.active and active is not None:
            e.progress = now
        e.active = active
        r = self._rollouts.get(active) if active is not None else None
        if r is not None and r.executor == executor_id:
            if r.started is None or awaiting_operator:
                r.started = now
        if awaiting_operator:
            e.progress = now

    def serial(self, executor_id: str) -> bool:
        """Whether ``executor_id`` announced itself serial."""
        return self._executor(executor_id).serial

    def expected_duration(self, executor_id: str) -> float:
        """Its announced roll-out duration [s] (0: unknown)."""
        return self._executor(executor_id).expected_duration

    def sent(self, key: Hashable, executor_id: str, now: float) -> None:
        """Roll-out ``key`` was sent to ``executor_id`` at ``now`` (a reissue replaces the earlier send)."""
        self.done(key)
        self._rollouts[key] = _Rollout(executor_id, now)
        self._executor(executor_id).queue.append(key)
        self.deadline(key)  # its queue deadline as of now

    def progress(self, executor_id: str, now: float) -> None:
        """A result from ``executor_id`` arrived at ``now``."""
        self._executor(executor_id).progress = now

    def done(self, key: Hashable) -> None:
        """Roll-out ``key`` is no longer pending (answered, or reissued elsewhere)."""
        r = self._rollouts.pop(key, None)
        if r is not None:
            queue = self._executor(r.executor).queue
            if key in queue:
                queue.remove(key)

    def deadline(self, key: Hashable) -> float:
        """When pending roll-out ``key`` times out [monotonic s]."""
        r = self._rollouts[key]
        e = self._executor(r.executor)
        if not e.serial:
            return r.sent + self.rollout_timeout
        if r.started is not None:
            return r.started + self.rollout_timeout
        ahead = e.queue.index(key)
        r.queued_until = max(r.queued_until, max(r.sent, e.progress) + (ahead + 1) * self.rollout_timeout)
        return r.queued_until

    def expired(self, now: float) -> list[tuple[Hashable, str]]:
        """The pending roll-outs past their deadline at ``now``, each with the reason to give."""
        out = []
        for key, r in self._rollouts.items():
            if now <= self.deadline(key):
                continue
            e = self._executor(r.executor)
            if not e.serial:
                why = f"no result within {self.rollout_timeout:.1f} s"
            elif r.started is not None:
                why = f"no result within {self.rollout_timeout:.1f} s of its start on {r.executor}"
            else:
                why = (f"not started on {r.executor} by its queue deadline ({self.rollout_timeout:.1f} s for "
                       "each roll-out queued up to it, from the executor's latest progress)")
            out.append((key, why))
        return out
