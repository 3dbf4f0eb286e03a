"""The task interface: what a roll-out costs, separated from what executes it.

A :class:`Task` (Gymnasium-like, but episodic) knows its DMP configuration, start and goal, the initial
theta from its demonstration, the control-cost weights R and how to score the states of a roll-out.  Tasks
that can run in-process also implement :meth:`Task.simulate`; tasks whose roll-outs run elsewhere (a ROS
executor node, a robot) may leave it unimplemented and are executed by an :class:`Executor` that knows how.
Tasks that can be scored from what a robot measures implement :meth:`Task.cost_from_joint_states`: the
hardware executor runs only those.

Cost convention (Table I): the immediate cost is r_t = q_t + 0.5 theta_t^T R theta_t.  A task reports only the
state part -- ``state_costs`` (q_t per sample, N values) and ``terminal_cost`` (phi_N); the learner adds the
control cost 0.5 (theta + M_t eps_t)^T R (theta + M_t eps_t) itself, because that term depends on the
projection M_t and, for reused roll-outs, on the *current* theta.  Any constant factor such as dt (Table I:
"dt absorbed as a constant multiplier in the cost terms") must be applied by the task consistently to q_t,
phi_N and R.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pi2_ros.core.dmp import DMP, DMPConfig

__all__ = [
    "CostTerms",
    "Executor",
    "RolloutRequest",
    "RolloutResult",
    "Task",
    "run_rollout",
    "scores_joint_states",
]


@dataclass
class CostTerms:
    """Output of :meth:`Task.cost`.

    Attributes:
        state_costs: q_t for every sample, (N,).
        terminal_cost: phi_N.
        measurements: named scalars worth logging (e.g. via-point error); not used by the update.
    """

    state_costs: np.ndarray
    terminal_cost: float
    measurements: dict[str, float] = field(default_factory=dict)


@dataclass
class RolloutRequest:
    """One roll-out to execute: parameters theta + eps_t at every sample.

    Attributes:
        run_id: learning run this belongs to.
        update: update index (0 = before the first update).
        index: roll-out index within the update (-1 for the noiseless evaluation roll-out).
        theta: (n_dofs, n_bases) policy parameters.
        eps: (N, n_dofs, n_bases) exploration noise (zeros for an evaluation).
        seed: seed for a task's own randomness (``Task.reset``), None if the task is deterministic.
        evaluation: True for the noiseless roll-out of Table I step 6.
    """

    run_id: str
    update: int
    index: int
    theta: np.ndarray
    eps: np.ndarray
    seed: int | None = None
    evaluation: bool = False

    def parameters(self) -> np.ndarray:
        """Executed per-sample parameters theta + eps_t, (N, n_dofs, n_bases)."""
        return np.asarray(self.theta, dtype=float)[None] + np.asarray(self.eps, dtype=float)


@dataclass
class RolloutResult:
    """What an executor returns for one :class:`RolloutRequest` (same ids).

    Attributes:
        status: "ok" or "failed"; ``message`` says why a roll-out failed.
        state_costs: q_t, (N,) (empty if failed); terminal_cost: phi_N.
        measurements: task-specific named scalars.
        trajectory: optional (N, n_dofs) joint trajectory for plotting / recording.
    """

    run_id: str
    update: int
    index: int
    status: str
    message: str = ""
    state_costs: np.ndarray = field(default_factory=lambda: np.zeros(0))
    terminal_cost: float = 0.0
    measurements: dict[str, float] = field(default_factory=dict)
    trajectory: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class Task(ABC):
    """An episodic DMP task.  Subclasses set the fields in ``__init__`` and implement :meth:`cost`."""

    #: DMP shape and time grid.
    dmp_config: DMPConfig
    #: (n_dofs,) start and goal of the DMPs.
    start: np.ndarray
    goal: np.ndarray

    @abstractmethod
    def initial_theta(self) -> np.ndarray:
        """Initial policy parameters (n_dofs, n_bases), usually fitted to the task's demonstration."""

    @abstractmethod
    def dmp(self) -> DMP:
        """The DMP (with its fit amplitude) that maps theta to trajectories for this task."""

    @abstractmethod
    def control_weights(self) -> np.ndarray:
        """Diagonal of R, shape (n_dofs,) (same weight for all bases of a DOF) or (n_dofs, n_bases)."""

    @abstractmethod
    def cost(self, states: Any) -> CostTerms:
        """State costs of a roll-out's states (whatever :meth:`simulate` returns)."""

    def simulate(self, parameters: np.ndarray) -> Any:
        """Run one roll-out with per-sample parameters (N, n_dofs, n_bases); returns the task's states.

        Tasks executed out of process need not implement this.
        """
        raise NotImplementedError(f"{type(self).__name__} cannot execute roll-outs in process")

    def cost_from_joint_states(self, parameters: np.ndarray, times: np.ndarray, positions: np.ndarray,
                               velocities: np.ndarray | None) -> CostTerms:
        """State costs of a roll-out a robot executed, from its measured joint states.

        Args:
            parameters: (N, n_dofs, n_bases) the executed parameters theta + eps_t (what was commanded).
            times: (M,) increasing [s] since the roll-out's start (t_0 of the DMP grid); they cover at least
                [0, N dt], one step past the last sample, so that the last step's velocity is measured.
            positions: (M, n_dofs) measured joint positions [rad], DOF i = the DMP's DOF i.
            velocities: (M, n_dofs) measured joint velocities [rad/s], or None if the robot reports none.

        Tasks whose cost needs more than joint states (a body's pose, contacts) leave this unimplemented
        (:func:`scores_joint_states` is then False) and cannot run on the hardware executor.
        """
        raise NotImplementedError(f"{type(self).__name__} cannot be scored from measured joint states")

    def trajectory(self, states: Any) -> np.ndarray | None:
        """Optional (N, n_dofs) joint trajectory extracted from ``states`` for recording."""
        return None

    def reset(self, seed: int | None = None) -> None:  # noqa: B027 -- optional hook, deterministic default
        """Re-seed the task's own randomness (noise in a simulator, randomised start); no-op by default."""

    def exploration_couplings(self) -> dict[str, tuple[list[int], list[float]]]:
        """Named ways to tie DOFs' exploration together: name -> (source per DOF, sign per DOF), the
        arguments of :class:`~pi2_ros.core.exploration.CoupledExploration`. None by default."""
        return {}

    # Convenience derived from the fields above -------------------------------------------------------

    def basis_vectors(self) -> np.ndarray:
        """g_t of eq. (21), (N, n_dofs, n_bases), for this task's start and goal."""
        return self.dmp().basis_vectors(self.start, self.goal)

    def activations(self) -> np.ndarray:
        """Basis activations psi_m(x_t), (N, n_bases)."""
        return self.dmp().activations()


def run_rollout(task: Task, request: RolloutRequest, keep_trajectory: bool = False) -> RolloutResult:
    """Execute one request in process: reset (if seeded), simulate, score.  Exceptions become "failed"."""
    ids = {"run_id": request.run_id, "update": request.update, "index": request.index}
    try:
        if request.seed is not None:
            task.reset(request.seed)
        states = task.simulate(request.parameters())
        terms = task.cost(states)
        q = np.asarray(terms.state_costs, dtype=float).reshape(-1)
        traj = task.trajectory(states) if keep_trajectory else None
    except Exception as exc:  # a failed roll-out is data for the learner, not a crash of the batch
        return RolloutResult(**ids, status="failed", message=f"{type(exc).__name__}: {exc}")
    return RolloutResult(
        **ids,
        status="ok",
        state_costs=q,
        terminal_cost=float(terms.terminal_cost),
        measurements={k: float(v) for k, v in terms.measurements.items()},
        trajectory=traj,
    )


def scores_joint_states(task: Task | type[Task]) -> bool:
    """Whether ``task`` (an instance or a class) implements :meth:`Task.cost_from_joint_states`."""
    cls = task if isinstance(task, type) else type(task)
    return cls.cost_from_joint_states is not Task.cost_from_joint_states


@runtime_checkable
class Executor(Protocol):
    """Anything that runs a batch of roll-outs and returns one result per request, in request order.

    It may also have ``submit(requests)``, which starts the batch and returns a call that waits for the
    results (:func:`pi2_ros.core.executors.submit`): the learner then computes while the roll-outs run.
    """

    def execute(self, requests: list[RolloutRequest]) -> list[RolloutResult]: ...
