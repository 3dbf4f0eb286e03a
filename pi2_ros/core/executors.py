"""In-process roll-out executors (serial, vectorised, a process pool), :func:`batch_executor` (how an executor
node runs a batch) and :func:`submit`, how the learner starts a batch.

All return results in request order.  Determinism: a roll-out's outcome depends only on its request
(theta, eps, seed -- the learner draws the seed from its own generator) and on the task, never on which
worker ran it, so results do not depend on the number of workers.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

import numpy as np

from pi2_ros.core.task import RolloutRequest, RolloutResult, Task, run_rollout

__all__ = ["PoolExecutor", "SerialExecutor", "VectorisedExecutor", "batch_executor", "submit", "vectorises"]


def submit(executor: Any, requests: list[RolloutRequest]) -> Callable[[], list[RolloutResult]]:
    """Start ``requests`` and return the call that waits for their results (in request order).

    An executor with a ``submit(requests)`` method of its own (the process pool, the ROS pool) starts the
    roll-outs at once, so that the caller can compute while they run; for any other executor the batch runs
    in ``execute`` when the returned call is made.
    """
    own = getattr(executor, "submit", None)
    if own is not None:
        return own(requests)
    return lambda: executor.execute(requests)


class SerialExecutor(AbstractContextManager):
    """Runs roll-outs one after the other in this process.

    Args:
        task: a task implementing :meth:`Task.simulate`.
        keep_trajectory: attach each roll-out's joint trajectory to its result.
    """

    def __init__(self, task: Task, keep_trajectory: bool = False) -> None:
        self.task = task
        self.keep_trajectory = keep_trajectory

    def execute(self, requests: list[RolloutRequest]) -> list[RolloutResult]:
        return [run_rollout(self.task, r, self.keep_trajectory) for r in requests]

    def close(self) -> None:
        """Nothing to release; present so executors can be used interchangeably."""

    def __exit__(self, *exc: object) -> None:
        self.close()


def vectorises(task: Task) -> bool:
    """Whether ``task`` can run a batch in one pass: it has ``simulate_batch`` and ``cost_batch`` and is
    deterministic (it keeps :meth:`Task.reset`, the no-op: a task with randomness of its own is reset with
    each request's seed before its roll-out, which one pass over the batch cannot do)."""
    return (callable(getattr(task, "simulate_batch", None)) and callable(getattr(task, "cost_batch", None))
            and getattr(type(task), "reset", Task.reset) is Task.reset)


def batch_executor(task: Task, keep_trajectory: bool = False) -> SerialExecutor | VectorisedExecutor:
    """How a batch of ``task`` is run in one process, by an executor node and by the benchmarks that
    compare against one: in one pass (:class:`VectorisedExecutor`) when the task :func:`vectorises` and no
    trajectory is asked for, else one roll-out after the other (:class:`SerialExecutor`). Both give the
    same results."""
    if vectorises(task) and not keep_trajectory:
        return VectorisedExecutor(task)
    return SerialExecutor(task, keep_trajectory)


class VectorisedExecutor(AbstractContextManager):
    """Runs a whole batch in one call of the task's vectorised ``simulate_batch(parameters (K, N, D, B))``
    and ``cost_batch(states) -> [CostTerms]`` (a deterministic task: request seeds are not used). The
    via-point arm's benchmarks and executor nodes (:func:`batch_executor`) use it: one numpy pass over K
    roll-outs instead of K passes, the same results bit for bit.

    If the batch raises, every roll-out of it is run alone (:func:`run_rollout`), so one bad roll-out fails
    alone, as with :class:`SerialExecutor`.
    """

    def __init__(self, task: Task) -> None:
        if not (hasattr(task, "simulate_batch") and hasattr(task, "cost_batch")):
            raise TypeError(f"{type(task).__name__} has no simulate_batch / cost_batch")
        self.task = task

    def execute(self, requests: list[RolloutRequest]) -> list[RolloutResult]:
        if not requests:
            return []
        try:
            theta = np.stack([np.asarray(r.theta, dtype=float) for r in requests])
            params = np.stack([np.asarray(r.eps, dtype=float) for r in requests]) + theta[:, None]
            terms = self.task.cost_batch(self.task.simulate_batch(params))  # type: ignore[attr-defined]
        except Exception:
            return [run_rollout(self.task, r) for r in requests]
        return [
            RolloutResult(
                run_id=r.run_id, update=r.update, index=r.index, status="ok",
                state_costs=np.asarray(t.state_costs, dtype=float).reshape(-1),
                terminal_cost=float(t.terminal_cost), measurements=dict(t.measurements),
            )
            for r, t in zip(requests, terms, strict=True)
        ]

    def close(self) -> None:
        """Nothing to release."""

    def __exit__(self, *exc: object) -> None:
        self.close()


_WORKER_TASK: Task | None = None


def _init_worker(task_factory: Callable[[], Task]) -> None:
    # One task per worker process: simulators (pybullet) are expensive to create and not picklable.
    global _WORKER_TASK
    _WORKER_TASK = task_factory()


def _run_in_worker(args: tuple[RolloutRequest, bool]) -> RolloutResult:
    request, keep = args
    assert _WORKER_TASK is not None, "worker task not initialised"
    return run_rollout(_WORKER_TASK, request, keep)


class PoolExecutor(AbstractContextManager):
    """Spreads a batch of roll-outs over ``n_workers`` processes, each holding its own task.

    Args:
        task_factory: picklable callable (module-level function, class, or functools.partial) that builds
            the task inside each worker.
        n_workers: number of processes (>= 1).
        keep_trajectory: attach trajectories to results.
        start_method: multiprocessing start method; "spawn" (default) is safe with simulators that keep
            threads or GPU/GL contexts, "fork" starts faster on Linux.

    Use as a context manager or call :meth:`close`.
    """

    def __init__(
        self,
        task_factory: Callable[[], Task],
        n_workers: int = 2,
        keep_trajectory: bool = False,
        start_method: str = "spawn",
    ) -> None:
        if int(n_workers) != n_workers or n_workers < 1:
            raise ValueError(f"PoolExecutor.n_workers must be a positive integer, got {n_workers!r}")
        self.n_workers = int(n_workers)
        self.keep_trajectory = keep_trajectory
        ctx = mp.get_context(start_method)
        self._pool: Any = ctx.Pool(self.n_workers, initializer=_init_worker, initargs=(task_factory,))

    def execute(self, requests: list[RolloutRequest]) -> list[RolloutResult]:
        return self.submit(requests)()

    def submit(self, requests: list[RolloutRequest]) -> Callable[[], list[RolloutResult]]:
        """Start the batch in the workers; the returned call waits for its results."""
        if self._pool is None:
            raise RuntimeError("PoolExecutor is closed")
        # chunksize 1: roll-outs can take very different times (a falling robot ends early).
        job = self._pool.map_async(_run_in_worker, [(r, self.keep_trajectory) for r in requests], chunksize=1)
        return job.get

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None

    def __exit__(self, *exc: object) -> None:
        self.close()
