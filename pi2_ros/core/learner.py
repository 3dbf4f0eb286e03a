"""The learning loop: sample -> execute -> update -> noiseless evaluation, with roll-out reuse and callbacks.

One update (index u, parameters theta_u):

1. noise for the new roll-outs: the updater's ``propose`` hook, else the exploration model (annealed by u);
2. the executor runs them (any :class:`~pi2_ros.core.task.Executor`: serial, process pool, ROS nodes);
3. the batch = new roll-outs + the roll-outs kept from earlier updates; the updater computes theta_{u+1};
4. reuse: every roll-out of the batch executed the per-step parameters theta_u + eps_t.  Relative to the new
   parameters that is eps'_t = theta_u + eps_t - theta_{u+1}; its state costs q_t and phi_N are unchanged (the
   executed movement is the same) while its control cost 0.5 (theta + M eps')^T R (theta + M eps') is
   recomputed.  The ``n_reuse`` roll-outs with the lowest recomputed total cost are kept for the next update;
5. one noiseless roll-out with theta_{u+1} gives the learning-curve cost (Table I step 6):
   R = phi_N + sum_i q_i + sum_i 0.5 theta^T R theta over all N samples.

"Importance sampling" (the paper's phrase for the reuse) means here exactly step 4: reused roll-outs re-enter
the update with their noise re-expressed relative to the current theta and their costs recomputed with the
current theta; their importance weight is 1 -- no likelihood ratio p_new(tau) / p_old(tau) is applied, as
in the public implementations (usc-clmc ROS1 PI2, STOMP).  Keeping only the best roll-outs biases the batch
towards low cost, which is the intent.

Callbacks (Stable-Baselines3 style) observe the loop without touching it: ``on_start``, ``on_rollouts``
(after every executed batch, including evaluations), ``on_update`` (return False to stop), ``on_end``.

The loop is resumable: :meth:`Learner.state` returns a :class:`LearnerState` (theta, update index, reuse
buffer, generator state, updater/exploration state, curve) that :meth:`LearnerState.to_dict` makes JSON-able;
a learner built with ``state=`` continues bit-identically to an uninterrupted run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pi2_ros.core.executors import submit
from pi2_ros.core.exploration import Exploration
from pi2_ros.core.pi2 import Projection, rollout_control_costs, validate_costs
from pi2_ros.core.prefetch import Prefetch
from pi2_ros.core.task import Executor, RolloutRequest, RolloutResult, Task
from pi2_ros.core.updaters import RolloutBatch, Updater, UpdateResult

__all__ = [
    "Callback",
    "Learner",
    "LearnerConfig",
    "LearnerState",
    "UpdateInfo",
    "rollout_total_costs",
]


@dataclass
class LearnerConfig:
    """Roll-out budget of the loop.

    Attributes:
        n_updates: updates run by :meth:`Learner.learn`.
        n_rollouts: roll-outs of the first update (and of every update when n_reuse == 0).
        n_reuse: best roll-outs carried to the next update (0 = no reuse).
        n_new: new roll-outs per later update; default n_rollouts - n_reuse (paper: 10, then 5 + 5).
        evaluate: run the noiseless roll-out after every update (and one before the first).
        run_id: written into every request.
        keep_trajectories: ask executors to return trajectories (kept on the results passed to callbacks).
        pipeline_evaluation: run the noiseless roll-out of theta_{u+1} in one batch with the new roll-outs of
            update u+1 (both need only theta_{u+1}). Results are bit-identical either way (the generator is
            drawn in the same order); executors spread over more machines get one batch per update instead
            of two, which halves the round trips and lets 2 executors share 6 roll-outs instead of 5 + 1.
    """

    n_updates: int = 100
    n_rollouts: int = 10
    n_reuse: int = 5
    n_new: int | None = None
    evaluate: bool = True
    run_id: str = "run"
    keep_trajectories: bool = False
    pipeline_evaluation: bool = True

    def __post_init__(self) -> None:
        if self.n_rollouts < 1:
            raise ValueError(f"LearnerConfig.n_rollouts must be >= 1, got {self.n_rollouts}")
        if self.n_reuse < 0 or self.n_reuse > self.n_rollouts:
            raise ValueError(f"LearnerConfig.n_reuse must be in [0, n_rollouts], got {self.n_reuse}")
        if self.new_per_update < 1:
            raise ValueError(f"LearnerConfig.n_new must be >= 1, got {self.new_per_update}")
        if self.n_updates < 0:
            raise ValueError(f"LearnerConfig.n_updates must be >= 0, got {self.n_updates}")

    @property
    def new_per_update(self) -> int:
        return self.n_rollouts - self.n_reuse if self.n_new is None else int(self.n_new)


@dataclass
class UpdateInfo:
    """What one update did (passed to ``on_update``).

    Attributes:
        update: index u of the update (theta_u -> theta_{u+1}); theta_old / theta: theta_u, theta_{u+1}.
        eval_cost: noiseless cost with theta_{u+1} (None if evaluation is off); eval_result: its result.
        batch_costs: (K,) total cost of each roll-out of the batch with theta_u; reused: (K,) bool.
        n_rollouts: roll-outs executed so far (evaluations not counted); n_failed: failed in this update.
        update_time_s: wall time of the updater call; updater_info: its diagnostics.
    """

    update: int
    theta_old: np.ndarray
    theta: np.ndarray
    eval_cost: float | None
    eval_result: RolloutResult | None
    batch_costs: np.ndarray
    reused: np.ndarray
    n_rollouts: int
    n_failed: int
    update_time_s: float
    updater_info: dict[str, Any] = field(default_factory=dict)


class Callback:
    """Base class of loop observers; override what you need."""

    def on_start(self, learner: Learner) -> None:
        """Before the first update of :meth:`Learner.learn` (after the initial evaluation)."""

    def on_rollouts(
        self, learner: Learner, requests: list[RolloutRequest], results: list[RolloutResult]
    ) -> None:
        """After every executed batch (exploration roll-outs or an evaluation)."""

    def on_update(self, learner: Learner, info: UpdateInfo) -> bool | None:
        """After every update; returning False stops :meth:`Learner.learn`."""
        return None

    def on_end(self, learner: Learner) -> None:
        """When :meth:`Learner.learn` returns."""


@dataclass
class LearnerState:
    """Everything needed to resume a run.  Arrays are numpy here, lists in :meth:`to_dict`.

    Attributes:
        theta: (D, B); update: updates done; n_rollouts: roll-outs executed so far.
        reuse_eps: (R, N, D, B) kept roll-outs' noise relative to theta; reuse_state_costs: (R, N);
            reuse_terminal_costs: (R,).
        rng_state: ``Generator.bit_generator.state``; updater_state / exploration_state: their state dicts.
        curve: noiseless costs, curve[0] before the first update, curve[u] after update u.
        curve_rollouts: roll-outs executed when each curve entry was measured.
        prefetched: the next update's roll-outs already executed with the last evaluation (pipelining):
            {"eps": (K, N, D, B) as shape/data, "seeds": [...], "results": [{status, message, state_costs,
            terminal_cost, measurements}]}, or None.
    """

    theta: np.ndarray
    update: int
    n_rollouts: int
    reuse_eps: np.ndarray
    reuse_state_costs: np.ndarray
    reuse_terminal_costs: np.ndarray
    rng_state: dict[str, Any]
    updater_state: dict[str, Any] = field(default_factory=dict)
    exploration_state: dict[str, Any] = field(default_factory=dict)
    curve: list[float] = field(default_factory=list)
    curve_rollouts: list[int] = field(default_factory=list)
    prefetched: dict[str, Any] | None = None

    _ARRAYS = ("theta", "reuse_eps", "reuse_state_costs", "reuse_terminal_costs")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (floats round-trip exactly through JSON's repr)."""
        out: dict[str, Any] = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if name in self._ARRAYS:
                value = {"shape": list(np.shape(value)), "data": np.asarray(value, float).ravel().tolist()}
            out[name] = value
        out["rng_state"] = _jsonable(self.rng_state)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearnerState:
        """Inverse of :meth:`to_dict`."""
        kwargs = dict(data)
        for name in cls._ARRAYS:
            arr = kwargs[name]
            kwargs[name] = np.asarray(arr["data"], dtype=float).reshape(arr["shape"])
        kwargs["update"] = int(kwargs["update"])
        kwargs["n_rollouts"] = int(kwargs["n_rollouts"])
        return cls(**kwargs)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def rollout_total_costs(
    theta: np.ndarray,
    eps: np.ndarray,
    state_costs: np.ndarray,
    terminal_costs: np.ndarray,
    basis: np.ndarray,
    control_weights: np.ndarray,
    coefficients: np.ndarray | None = None,
) -> np.ndarray:
    """Total cost phi_N + sum_t q_t + sum_t 0.5 (theta + M eps_t)^T R (theta + M eps_t) per roll-out, (K,).

    ``coefficients``: eps's :func:`~pi2_ros.core.pi2.projection_coefficients` (K, N, D), if known."""
    q, phi = validate_costs(state_costs, terminal_costs)
    ctrl = rollout_control_costs(theta, eps, basis, control_weights, coefficients=coefficients)
    return phi + q.sum(axis=1) + ctrl.sum(axis=1)


class Learner:
    """PI2-style episodic learning loop over any task, executor and updater.

    Args:
        task: supplies the DMP config, initial theta, basis g_t, activations and R.
        executor: runs batches of :class:`RolloutRequest`.
        updater: the update rule (see :mod:`pi2_ros.core.updaters`).
        exploration: noise model (used unless the updater's ``propose`` returns noise).
        config: roll-out budget.
        rng: the only source of randomness (noise and per-roll-out task seeds); an int seeds a PCG64.
        callbacks: observers.
        state: resume from this state instead of the task's initial theta.
    """

    def __init__(
        self,
        task: Task,
        executor: Executor,
        updater: Updater,
        exploration: Exploration,
        config: LearnerConfig | None = None,
        rng: np.random.Generator | int = 0,
        callbacks: Sequence[Callback] = (),
        state: LearnerState | None = None,
    ) -> None:
        self.task = task
        self.executor = executor
        self.updater = updater
        self.exploration = exploration
        if exploration.coupling is not None:
            updater.couple(*exploration.coupling)
        self.config = config or LearnerConfig()
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.callbacks = list(callbacks)
        cfg = task.dmp_config
        self._shape = (cfg.n_steps, cfg.n_dofs, cfg.n_bases)
        self.basis = task.basis_vectors()
        self.activations = task.activations()
        self.control_weights = np.asarray(task.control_weights(), dtype=float)
        self._projection = Projection(self.basis, self.control_weights)
        self._next: Prefetch | None = None  # the next update's new roll-outs, run with the evaluation
        n, d, b = self._shape
        if state is None:
            self.theta = np.array(task.initial_theta(), dtype=float)
            if self.theta.shape != (d, b):
                raise ValueError(f"task.initial_theta() must be ({d}, {b}), got {self.theta.shape}")
            self.update = 0
            self.n_rollouts = 0
            self._reuse_eps = np.zeros((0, n, d, b))
            self._reuse_coef = np.zeros((0, n, d))  # projection_coefficients of _reuse_eps, row by row
            self._reuse_q = np.zeros((0, n))
            self._reuse_phi = np.zeros(0)
            self.curve: list[float] = []
            self.curve_rollouts: list[int] = []
        else:
            self.load_state(state)

    # --- state ----------------------------------------------------------------------------------------

    def state(self) -> LearnerState:
        """Snapshot for resuming (copies)."""
        return LearnerState(
            theta=self.theta.copy(),
            update=self.update,
            n_rollouts=self.n_rollouts,
            reuse_eps=self._reuse_eps.copy(),
            reuse_state_costs=self._reuse_q.copy(),
            reuse_terminal_costs=self._reuse_phi.copy(),
            rng_state=_jsonable(self.rng.bit_generator.state),
            updater_state=self.updater.state_dict(),
            exploration_state=self.exploration.state_dict(),
            curve=list(self.curve),
            curve_rollouts=list(self.curve_rollouts),
            prefetched=self._next.to_dict() if self._next is not None and self._next.results is not None
            else None,
        )

    def load_state(self, state: LearnerState) -> None:
        """Restore a snapshot taken by :meth:`state` (possibly after a JSON round trip)."""
        n, d, b = self._shape
        theta = np.array(state.theta, dtype=float)
        if theta.shape != (d, b):
            raise ValueError(f"LearnerState.theta must be ({d}, {b}), got {theta.shape}")
        r_eps = np.array(state.reuse_eps, dtype=float).reshape(-1, n, d, b)
        r_q = np.array(state.reuse_state_costs, dtype=float).reshape(-1, n)
        r_phi = np.array(state.reuse_terminal_costs, dtype=float).reshape(-1)
        if not (len(r_eps) == len(r_q) == len(r_phi)):
            raise ValueError("LearnerState: reuse buffer arrays disagree in length")
        rng_state = dict(state.rng_state)
        if rng_state.get("bit_generator") != type(self.rng.bit_generator).__name__:
            raise ValueError(
                f"LearnerState.rng_state is for {rng_state.get('bit_generator')!r}, the learner's generator"
                f" is {type(self.rng.bit_generator).__name__}"
            )
        self.rng.bit_generator.state = rng_state
        self.theta = theta
        self.update = int(state.update)
        self.n_rollouts = int(state.n_rollouts)
        self._reuse_eps, self._reuse_q, self._reuse_phi = r_eps, r_q, r_phi
        self._reuse_coef = self._projection.coefficients(r_eps)
        self.updater.load_state_dict(state.updater_state)
        self.exploration.load_state_dict(state.exploration_state)
        self.curve = [float(c) for c in state.curve]
        self.curve_rollouts = [int(c) for c in state.curve_rollouts]
        self._next = (None if state.prefetched is None
                      else Prefetch.from_dict(state.prefetched, self.config.run_id, self.theta))

    # --- loop -----------------------------------------------------------------------------------------

    def _execute(self, requests: list[RolloutRequest]) -> list[RolloutResult]:
        return self._submit(requests)()

    def _submit(self, requests: list[RolloutRequest]) -> Callable[[], list[RolloutResult]]:
        """Start ``requests`` on the executor; the returned call waits for, checks and reports the results.

        Between the two the learner does its bookkeeping while the roll-outs run (:func:`submit`)."""
        collect = submit(self.executor, requests)
        return lambda: self._checked(requests, list(collect()))

    def _checked(self, requests: list[RolloutRequest], results: list[RolloutResult]) -> list[RolloutResult]:
        if len(results) != len(requests):
            raise RuntimeError(f"executor returned {len(results)} results for {len(requests)} requests")
        for req, res in zip(requests, results, strict=True):
            if (res.update, res.index) != (req.update, req.index):
                raise RuntimeError(
                    f"executor returned result ({res.update}, {res.index}) for request"
                    f" ({req.update}, {req.index})"
                )
        for cb in self.callbacks:
            cb.on_rollouts(self, requests, results)
        return results

    def evaluate(self, prefetch: bool = False) -> tuple[float, RolloutResult]:
        """Noiseless roll-out with the current theta; returns (cost R of Table I step 6, result).

        With ``prefetch`` the new roll-outs of the next update (which need only the current theta) run in the
        same batch and are kept for :meth:`step` (see ``LearnerConfig.pipeline_evaluation``).
        """
        return self._begin_evaluation(prefetch)()

    def _begin_evaluation(
        self, prefetch: bool, n_new: int | None = None
    ) -> Callable[[], tuple[float, RolloutResult]]:
        """Submit the evaluation (and with ``prefetch`` the next update's ``n_new`` new roll-outs); the
        returned call finishes :meth:`evaluate`."""
        n = self._shape[0]
        req = RolloutRequest(
            run_id=self.config.run_id,
            update=self.update,
            index=-1,
            theta=self.theta.copy(),
            eps=np.zeros(self._shape),
            seed=int(self.rng.integers(0, 2**63 - 1)),
            evaluation=True,
        )
        new, new_eps = self._sample(n_new) if prefetch else ([], None)
        collect = self._submit([req, *new])
        self._next = Prefetch(new, new_eps) if prefetch else None
        theta, update, ahead = self.theta.copy(), self.update, self._next

        def finish() -> tuple[float, RolloutResult]:
            res, *rest = collect()
            if ahead is not None:
                ahead.collected(rest)
            if not res.ok:
                raise RuntimeError(f"evaluation roll-out after update {update} failed: {res.message}")
            q, phi = validate_costs(
                np.asarray(res.state_costs, dtype=float).reshape(1, -1), np.array([res.terminal_cost])
            )
            if q.shape[1] != n:
                raise ValueError(f"evaluation roll-out returned {q.shape[1]} state costs, expected {n}")
            # the noiseless roll-out's coefficients are 0: no (N, D, B) projection of zeros needed
            ctrl = self._projection.control_costs(theta, np.zeros((1, *self._shape[:2])))
            return float((phi + q.sum(axis=1) + ctrl.sum(axis=1))[0]), res

        return finish

    def _sample(self, n_new: int | None = None) -> tuple[list[RolloutRequest], np.ndarray]:
        """The new roll-outs of update ``self.update``: noise from the updater's ``propose`` hook, else the
        exploration model, and a task seed each; and their noise stacked, (n_new, N, D, B) (each request's
        eps is a view of it). ``n_new``: how many (default: K for a first update, else the configured new
        roll-outs per update)."""
        cfg = self.config
        n, d, b = self._shape
        u = self.update
        if n_new is None:
            n_new = cfg.n_rollouts if len(self._reuse_eps) == 0 else cfg.new_per_update
        eps_new = self.updater.propose(self.theta, self.rng, n_new, u)
        if eps_new is None:
            eps_new = self.exploration.sample(self.rng, n_new, u)
        else:
            eps_new = self.exploration.couple(eps_new)
        eps_new = np.asarray(eps_new, dtype=float)
        if eps_new.shape != (n_new, n, d, b):
            raise ValueError(f"exploration noise must be {(n_new, n, d, b)}, got {eps_new.shape}")
        seeds = self.rng.integers(0, 2**63 - 1, size=n_new)
        return [
            RolloutRequest(cfg.run_id, u, k, self.theta.copy(), eps_new[k], seed=int(seeds[k]))
            for k in range(n_new)
        ], eps_new

    def _total_costs(self, theta: np.ndarray, coef: np.ndarray, q: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """:func:`rollout_total_costs` from the batch's coefficients, (K,)."""
        return phi + q.sum(axis=1) + self._projection.control_costs(theta, coef).sum(axis=1)

    def step(self, prefetch_next: bool = False) -> UpdateInfo:
        """Run one update (Table I): new roll-outs + kept ones -> the updater's theta_{u+1} -> the reuse
        buffer re-expressed relative to it -> the noiseless evaluation.

        ``prefetch_next``: run the next update's new roll-outs with this update's evaluation (pipelining,
        :mod:`pi2_ros.core.prefetch`).
        """
        u = self.update
        fresh = self._new_rollouts()
        batch, new_eps = self._batch(fresh)
        t0 = time.perf_counter()
        result: UpdateResult = self.updater.update(batch)
        update_time = time.perf_counter() - t0
        self.updater.tell(batch, result)
        theta_old, theta_new = self.theta, np.asarray(result.theta, dtype=float)
        if theta_new.shape != self.theta.shape or not np.all(np.isfinite(theta_new)):
            raise RuntimeError(f"updater {self.updater.name!r} returned invalid theta at update {u}")
        self.theta, self.update = theta_new, u + 1

        # The next roll-outs need only theta_new: start them now, and do the rest of this update's
        # bookkeeping while they run (it draws nothing from the generator, so the order does not matter).
        finish = self._begin_evaluation(prefetch_next, self._new_count()) if self.config.evaluate else None
        batch_costs = self._total_costs(theta_old, batch.coefficients, batch.state_costs,
                                        batch.terminal_costs)
        if self.config.n_reuse > 0:
            self._keep_best(theta_old, new_eps, batch)
        if self._next is not None:
            self._next.precompute(self._projection)
        eval_cost, eval_res = finish() if finish is not None else (None, None)
        if finish is not None:
            self.curve.append(eval_cost)
            self.curve_rollouts.append(self.n_rollouts)
        return UpdateInfo(
            update=u, theta_old=theta_old, theta=theta_new.copy(), eval_cost=eval_cost, eval_result=eval_res,
            batch_costs=batch_costs, reused=batch.reused, n_rollouts=self.n_rollouts,
            n_failed=len(fresh.requests) - len(new_eps), update_time_s=update_time, updater_info=result.info,
        )

    def _new_count(self) -> int:
        """New roll-outs of every update after the first (the reuse buffer is full from then on)."""
        return self.config.new_per_update if self.config.n_reuse > 0 else self.config.n_rollouts

    def _new_rollouts(self) -> Prefetch:
        """This update's new roll-outs with their results: the prefetched ones, else sampled and run now."""
        fresh, self._next = self._next, None
        if fresh is None or not fresh.ready_for(self.update):
            requests, eps = self._sample()
            fresh = Prefetch(requests, eps, results=self._execute(requests))
        self.n_rollouts += len(fresh.requests)
        n = self._shape[0]
        for k, r in enumerate(fresh.results):
            if r.ok and np.asarray(r.state_costs).shape != (n,):
                raise ValueError(f"roll-out {k} of update {self.update} returned {np.shape(r.state_costs)} "
                                 f"state costs, expected ({n},)")
        return fresh

    def _batch(self, fresh: Prefetch) -> tuple[RolloutBatch, np.ndarray]:
        """The update's batch: the new roll-outs that succeeded, then the reuse buffer; and the new ones'
        noise (K_ok, N, D, B). The noise stays in two parts: PI2 needs only the coefficients, and an updater
        that reads batch.eps gets the two concatenated."""
        n = self._shape[0]
        ok = [r for r in fresh.results if r.ok]
        new_eps, new_coef = fresh.noise_of_successes(self._projection)
        coef = np.concatenate([new_coef, self._reuse_coef])
        if len(coef) == 0:
            raise RuntimeError(f"update {self.update}: every roll-out failed: {fresh.results[0].message}")
        q = np.concatenate([np.array([r.state_costs for r in ok]).reshape(-1, n), self._reuse_q])
        phi = np.concatenate([np.array([r.terminal_cost for r in ok], dtype=float), self._reuse_phi])
        return RolloutBatch(
            theta=self.theta.copy(), eps=(new_eps, self._reuse_eps), state_costs=q, terminal_costs=phi,
            basis=self.basis, activations=self.activations, control_weights=self.control_weights,
            update=self.update, coefficients=coef, noise_std=self.exploration.std(self.update),
            reused=np.concatenate([np.zeros(len(ok), bool), np.ones(len(self._reuse_eps), bool)]),
        ), new_eps

    def _keep_best(self, theta_old: np.ndarray, new_eps: np.ndarray, batch: RolloutBatch) -> None:
        """Refill the reuse buffer: every roll-out of ``batch`` executed theta_old + eps, re-expressed
        relative to the new theta (module docstring); the ``n_reuse`` cheapest under it are kept.

        One roll-out at a time: its (N, D, B) sum stays in the cache, and its coefficients are the same bit
        for bit as the whole batch's (each row depends on its own noise only)."""
        shift = theta_old - self.theta
        n_new = len(new_eps)

        def row(k: int) -> np.ndarray:
            return new_eps[k] if k < n_new else self._reuse_eps[k - n_new]

        q, phi = batch.state_costs, batch.terminal_costs
        coef_rel = np.stack([self._projection.coefficients((row(k) + shift)[None])[0] for k in range(len(q))])
        cost = self._total_costs(self.theta, coef_rel, q, phi)
        keep = np.argsort(cost, kind="stable")[: self.config.n_reuse]
        self._reuse_eps = np.stack([row(k) + shift for k in keep])
        self._reuse_coef, self._reuse_q, self._reuse_phi = coef_rel[keep], q[keep], phi[keep]

    def learn(self, n_updates: int | None = None) -> list[float]:
        """Run ``n_updates`` (default config.n_updates) updates; returns the learning curve (noiseless costs,
        the first entry before any update when the run starts fresh)."""
        for _ in self.updates(n_updates):
            pass
        return list(self.curve)

    def updates(self, n_updates: int | None = None) -> Iterator[UpdateInfo]:
        """:meth:`learn` one update at a time: yields each update's info once its callbacks have seen it,
        and ends after ``n_updates`` (default config.n_updates) or after the update a callback stopped the
        run at; the callbacks' ``on_end`` runs when the iteration ends. The first update's work includes the
        evaluation before it (a fresh run's first curve entry)."""
        n_updates = self.config.n_updates if n_updates is None else n_updates
        pipeline = self.config.pipeline_evaluation and self.config.evaluate
        if self.config.evaluate and not self.curve:
            cost, _ = self.evaluate(prefetch=pipeline and n_updates > 0)
            self.curve.append(cost)
            self.curve_rollouts.append(self.n_rollouts)
        for cb in self.callbacks:
            cb.on_start(self)
        for i in range(n_updates):
            info = self.step(prefetch_next=pipeline and i < n_updates - 1)
            stop = False
            for cb in self.callbacks:
                if cb.on_update(self, info) is False:
                    stop = True
            yield info
            if stop:
                break
        for cb in self.callbacks:
            cb.on_end(self)
