"""``pi2 train --resume PATH``: continue a recorded run from its last recorded update.

Design (replay, no snapshot topic): the core learner is deterministic given its configuration and seed --
the same requests (theta, noise, task seeds) come out of it in the same order as long as it gets the same
results back. So a resumed run rebuilds the learner from the bag's RunInfo (``config_yaml``: task, all
parameters, seed, run id) and gives it a :class:`ResumeExecutor`, which answers every request from the
result the original run accepted for that (update, roll-out), checking on the way that the request is
bit-identical to the recorded one. When the recorded results run out (the trial that was in flight when the
run stopped, or the end of a finished run), the executor hands the remaining requests to the live
executors. The continued curve is then the uninterrupted run's, bit for bit (tests/test_resume.py).

The new bag receives everything again: the replayed requests and results (as recorded) and the updates the
replay recomputes, then the live traffic, so it describes the whole run on its own; its metadata's
``custom_data`` names the bag it was resumed from and how many roll-outs were replayed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pi2_ros.core.task import Executor, RolloutRequest, RolloutResult

__all__ = ["Resume", "ResumeExecutor", "ResumeMismatch", "default_bag", "load_resume"]


class ResumeMismatch(RuntimeError):
    """The resumed learner asked for a roll-out other than the recorded one: it is not the same run."""


class ResumeExecutor:
    """Answers requests from recorded results, then from ``live``.

    Args:
        recorded: (update, roll-out) -> (RolloutRequest msg, RolloutResult msg) the original run accepted.
        n_steps: time steps of a roll-out (to check recorded results).
        live: executor for what was not recorded; None: running out is an error.
        on_message: called as ``on_message(kind, msg)`` with each replayed request and result (recording).
    """

    def __init__(
        self,
        recorded: dict[tuple[int, int], tuple[Any, Any]],
        n_steps: int,
        live: Executor | None = None,
        on_message: Callable[[str, Any], None] | None = None,
    ) -> None:
        self.recorded = recorded
        self.n_steps = n_steps
        self.live = live
        self.on_message = on_message
        self.replayed = 0
        self.live_rollouts = 0
        self.handover: tuple[int, int] | None = None  # first (update, roll-out) run live
        self._definitions: Any = None  # pi2_ros.contract.DmpDefinitions, made when first needed

    def _check(self, request: RolloutRequest, m: Any) -> None:
        from pi2_ros.contract import ContractError, DmpDefinitions, request_from_msg

        where = f"roll-out (update {request.update}, index {request.index})"
        try:
            if self._definitions is None:
                self._definitions = DmpDefinitions()
            recorded, _ = request_from_msg(m, self._definitions)
        except ContractError as exc:
            raise ResumeMismatch(f"{where}: the recorded request is refused by the contract: {exc}") from exc
        for name in ("theta", "eps"):
            a, b = np.asarray(getattr(request, name), float), np.asarray(getattr(recorded, name), float)
            if a.shape != b.shape or not np.array_equal(a, b):
                raise ResumeMismatch(
                    f"{where}: the resumed learner's {name} differs from the recorded request: the code or "
                    f"the configuration is not the recorded run's (see the bag's versions)"
                )
        if request.seed != recorded.seed or request.evaluation != recorded.evaluation:
            raise ResumeMismatch(f"{where}: the resumed learner's task seed or evaluation flag differs from "
                                 f"the recorded request's")

    def execute(self, requests: list[RolloutRequest]) -> list[RolloutResult]:
        from pi2_ros.contract import result_from_msg

        out: list[RolloutResult | None] = [None] * len(requests)
        missing: list[int] = []
        for i, request in enumerate(requests):
            found = self.recorded.get((int(request.update), int(request.index)))
            if found is None:
                missing.append(i)
                continue
            req_msg, res_msg = found
            self._check(request, req_msg)
            out[i] = result_from_msg(res_msg, self.n_steps)
            self.replayed += 1
            if self.on_message is not None:
                self.on_message("request", req_msg)
                self.on_message("result", res_msg)
        if missing:
            first = requests[missing[0]]
            if self.handover is None:
                self.handover = (int(first.update), int(first.index))
            if self.live is None:
                raise ResumeMismatch(f"no recorded result for roll-out (update {first.update}, index "
                                     f"{first.index}) and no live executor")
            batch = [requests[i] for i in missing]
            for i, result in zip(missing, self.live.execute(batch), strict=True):
                out[i] = result
            self.live_rollouts += len(missing)
        return [r for r in out if r is not None]


@dataclass
class Resume:
    """A run to resume: its configuration and the results that answer its replayed roll-outs."""

    path: Path
    config: Any
    run_info: Any
    recorded: dict[tuple[int, int], tuple[Any, Any]]
    recorded_updates: int

    @classmethod
    def from_bag(cls, path: Path | str) -> Resume:
        """Read the run to resume (raises BagError naming the bag and what is wrong)."""
        from pi2_ros.recording.run import load_run

        run = load_run(path)
        return cls(run.path, run.config, run.run_info, run.accepted(), len(run.updates))

    def executor(self, live: Executor | None, on_message: Callable[[str, Any], None] | None = None,
                 n_steps: int | None = None) -> ResumeExecutor:
        if n_steps is None:
            any_request = next(iter(self.recorded.values()))[0] if self.recorded else None
            n_steps = round(any_request.dmp.duration / any_request.dmp.dt) + 1 if any_request else 0
        self._executor = ResumeExecutor(self.recorded, n_steps, live, on_message)
        return self._executor

    def custom_data(self) -> dict[str, str]:
        """What the new bag's metadata says about where it came from."""
        return {"pi2.resumed_from": str(self.path),
                "pi2.resumed_recorded_updates": str(self.recorded_updates)}

    def summary(self) -> str:
        return (f"resuming run {self.run_info.run_id} from {self.path}: {self.recorded_updates} updates and "
                f"{len(self.recorded)} roll-out results recorded")


def default_bag(path: Path) -> Path:
    """Where a resumed run records when no --bag is given: ``<PATH>-resumed``, ``-resumed-2``, ..."""
    path = Path(path)
    candidate = path.with_name(f"{path.name}-resumed")
    n = 2
    while candidate.exists():
        candidate = path.with_name(f"{path.name}-resumed-{n}")
        n += 1
    return candidate


def load_resume(path: Path | str) -> Resume:
    """:meth:`Resume.from_bag` for the learner node: a bad bag is a ParameterError naming 'resume_from'."""
    from pi2_ros.parameters import ParameterError
    from pi2_ros.recording.reader import BagError

    try:
        return Resume.from_bag(path)
    except BagError as exc:
        raise ParameterError(f"parameter 'resume_from': {exc}") from exc
