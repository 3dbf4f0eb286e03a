"""The multi-DOF via-point task of the PI2 paper (section IV.A): a planar arm of d links of length 1/d.

Kinematics (eq. 23): end effector x = (1/d) sum_i cos(sum_{j<=i} xi_j), y = (1/d) sum_i sin(sum_{j<=i} xi_j).
Start: all joint angles 0.  Goal: the inscribed semicircle xi_1 = pi/(2d), xi_i = pi/d (tip on the y axis).
Initial policy: DMPs fitted to a minimum-jerk spline from start to goal.

Cost (eq. 24), with a_i = d + 1 - i (proximal joints cost more):
    r_t = sum_i a_i (0.1 xi''_i,t^2 + 0.5 theta_i^T theta_i) / sum_i a_i,
    plus 1e8 ((0.5 - x_t)^2 + (0.5 - y_t)^2) at t = 300 ms; phi_N = 0.
The acceleration term uses the joint acceleration xi'' (the paper: "penalizes each DOF for using high
accelerations"); ``acc_term="forcing"`` uses the DMP forcing term instead.  Table I absorbs dt as a constant
multiplier in the cost terms; with ``scale_by_dt`` (default) every term is multiplied by dt, which is the
scale of the paper's numbers (summing per step instead is 1/dt = 100 times larger; PI2's update is the same
either way).
So the task reports q_t = dt (sum_i a_i 0.1 xi''^2 / sum a + via term at t_via) and R_i = dt a_i / sum a.

Numpy only; no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pi2_ros.core.dmp import DMP, DMPConfig, DMPTrajectory, min_jerk
from pi2_ros.core.measured import measured_trajectory
from pi2_ros.core.task import CostTerms, Task

__all__ = [
    "ViaPointConfig",
    "ViaPointTask",
    "end_effector",
    "goal_angles",
    "joint_positions",
]


def joint_positions(angles: np.ndarray) -> np.ndarray:
    """Positions of the base, every joint and the tip of the planar arm (links of length 1/d).

    Args:
        angles: joint angles xi [rad], (..., d).

    Returns:
        (..., d + 1, 2): point 0 is the base (0, 0), point d the end effector (eq. 23).
    """
    angles = np.asarray(angles, dtype=float)
    d = angles.shape[-1]
    absolute = np.cumsum(angles, axis=-1)
    steps = np.stack([np.cos(absolute), np.sin(absolute)], axis=-1) / d
    zero = np.zeros((*angles.shape[:-1], 1, 2))
    return np.concatenate([zero, np.cumsum(steps, axis=-2)], axis=-2)


def end_effector(angles: np.ndarray) -> np.ndarray:
    """End-effector position (x, y) of eq. (23), (..., 2), for joint angles (..., d)."""
    angles = np.asarray(angles, dtype=float)
    d = angles.shape[-1]
    absolute = np.cumsum(angles, axis=-1)
    return np.stack([np.cos(absolute).sum(axis=-1), np.sin(absolute).sum(axis=-1)], axis=-1) / d


def goal_angles(n_dofs: int) -> np.ndarray:
    """The semicircle goal: xi_1 = pi/(2d), xi_i = pi/d for i > 1, (d,)."""
    goal = np.full(n_dofs, np.pi / n_dofs)
    goal[0] = np.pi / (2 * n_dofs)
    return goal


@dataclass(frozen=True)
class ViaPointConfig:
    """Settings of the via-point task (defaults: see docs/core.md for why).

    Attributes:
        n_dofs: links d; n_bases: basis functions per DOF.
        duration: movement duration [s]; dt: time step [s].
        via_time: when the via-point is scored [s]; via_point: G (x, y); via_weight: 1e8 in eq. (24).
        acc_weight: 0.1 in eq. (24); theta_weight: 0.5 in eq. (24).
        acc_term: "acceleration" (xi'') or "forcing" (the DMP forcing term) in the 0.1 f^2 cost.
        scale_by_dt: multiply every cost term by dt (Table I caption; the paper's scale).
        fit_method: DMP fit ("lwr" as Schaal's dcp.m, or "lstsq").
        theta_units: "forcing" (dcp.m, s = 1 at fit time; the paper's scale) or "normalised" (raw g - y0 in
            g_t, theta amplitude-free; the cost then no longer falls with d).
        tau: DMP time constant [s]; None = 2 * duration (dcp.m).
    """

    n_dofs: int = 10
    n_bases: int = 10
    duration: float = 0.5
    dt: float = 0.01
    via_time: float = 0.3
    via_point: tuple[float, float] = (0.5, 0.5)
    via_weight: float = 1e8
    acc_weight: float = 0.1
    theta_weight: float = 0.5
    acc_term: str = "acceleration"
    scale_by_dt: bool = True
    fit_method: str = "lwr"
    theta_units: str = "forcing"
    tau: float | None = None

    def __post_init__(self) -> None:
        if self.acc_term not in ("acceleration", "forcing"):
            raise ValueError(
                f"ViaPointConfig.acc_term must be 'acceleration' or 'forcing', got {self.acc_term!r}"
            )
        if not 0.0 <= self.via_time <= self.duration:
            raise ValueError(
                f"ViaPointConfig.via_time {self.via_time} must lie in [0, duration={self.duration}]"
            )


class ViaPointTask(Task):
    """Planar d-link arm passing through a via-point; deterministic (``reset`` is a no-op)."""

    def __init__(self, config: ViaPointConfig | None = None, **overrides: object) -> None:
        cfg = config or ViaPointConfig()
        if overrides:
            cfg = ViaPointConfig(**{**cfg.__dict__, **overrides})  # type: ignore[arg-type]
        self.config = cfg
        self.dmp_config = DMPConfig(cfg.n_dofs, cfg.n_bases, cfg.duration, cfg.dt, tau=cfg.tau)
        self.start = np.zeros(cfg.n_dofs)
        self.goal = goal_angles(cfg.n_dofs)
        self._dmp = DMP(self.dmp_config)
        y, yd, ydd = min_jerk(self.start, self.goal, cfg.duration, cfg.dt)
        self.demonstration = y
        self._theta0 = self._dmp.fit(y, yd, ydd, method=cfg.fit_method, theta_units=cfg.theta_units)
        a = np.arange(cfg.n_dofs, 0, -1, dtype=float)
        self.joint_weights = a / a.sum()
        self.time_scale = cfg.dt if cfg.scale_by_dt else 1.0
        self.via_index = round(cfg.via_time / cfg.dt)

    #: the arm's kinematics (eq. 23), for drawing: joint angles (..., d) -> points / end effector
    joint_positions = staticmethod(joint_positions)
    end_effector = staticmethod(end_effector)

    def dmp(self) -> DMP:
        return self._dmp

    def initial_theta(self) -> np.ndarray:
        return self._theta0.copy()

    def control_weights(self) -> np.ndarray:
        """R_i = 2 * theta_weight * a_i / sum a * dt (so 0.5 theta^T R theta is eq. 24's theta term), (d,)."""
        return 2.0 * self.config.theta_weight * self.joint_weights * self.time_scale

    def simulate(self, parameters: np.ndarray) -> DMPTrajectory:
        """Integrate the DMPs with per-step parameters (N, d, B); returns the joint trajectory."""
        return self._dmp.integrate(parameters, self.start, self.goal)

    def trajectory(self, states: DMPTrajectory) -> np.ndarray:
        return states.y

    def cost_terms(self, states: DMPTrajectory) -> dict[str, np.ndarray | float]:
        """The state-cost terms separately (same units as :meth:`cost`): "acceleration" (N,), "via"."""
        cfg = self.config
        f = states.ydd if cfg.acc_term == "acceleration" else states.forcing
        acc = cfg.acc_weight * (f**2) @ self.joint_weights * self.time_scale
        tip = end_effector(states.y[..., self.via_index, :])
        err2 = np.sum((np.asarray(cfg.via_point) - tip) ** 2, axis=-1)
        via = cfg.via_weight * err2 * self.time_scale
        return {"acceleration": acc, "via": via, "via_error": np.sqrt(err2)}

    def simulate_batch(self, parameters: np.ndarray) -> DMPTrajectory:
        """:meth:`simulate` for K roll-outs at once, parameters (K, N, d, B); arrays of the result are
        (K, N, d) (:meth:`~pi2_ros.core.dmp.DMP.integrate_batch`)."""
        return self._dmp.integrate_batch(parameters, self.start, self.goal)

    def cost_batch(self, states: DMPTrajectory) -> list[CostTerms]:
        """:meth:`cost` of every roll-out of a :meth:`simulate_batch` result."""
        terms = self.cost_terms(states)
        q = np.array(terms["acceleration"], dtype=float)
        q[:, self.via_index] += terms["via"]
        acc = np.sum(terms["acceleration"], axis=1)
        return [
            CostTerms(
                state_costs=q[k],
                terminal_cost=0.0,
                measurements={
                    "via_error": float(terms["via_error"][k]),
                    "via_cost": float(terms["via"][k]),
                    "acc_cost": float(acc[k]),
                },
            )
            for k in range(len(q))
        ]

    def cost(self, states: DMPTrajectory) -> CostTerms:
        terms = self.cost_terms(states)
        q = np.array(terms["acceleration"], dtype=float)
        q[self.via_index] += terms["via"]
        return CostTerms(
            state_costs=q,
            terminal_cost=0.0,
            measurements={
                "via_error": float(terms["via_error"]),
                "via_cost": float(terms["via"]),
                "acc_cost": float(np.sum(terms["acceleration"])),
            },
        )

    def cost_from_joint_states(self, parameters: np.ndarray, times: np.ndarray, positions: np.ndarray,
                               velocities: np.ndarray | None) -> CostTerms:
        """:meth:`cost` of the measured joint angles on the DMP grid (:func:`measured_trajectory`; the
        forcing term, which enters the cost only with ``acc_term="forcing"``, is the commanded one)."""
        return self.cost(measured_trajectory(self._dmp, self.start, self.goal, parameters, times, positions,
                                             velocities))

    def cost_breakdown(self, theta: np.ndarray) -> dict[str, float]:
        """Noiseless cost of ``theta`` split into via-point, acceleration and control (theta) terms."""
        theta = np.asarray(theta, dtype=float)
        states = self.simulate(np.broadcast_to(theta, (self.dmp_config.n_steps, *theta.shape)))
        terms = self.cost_terms(states)
        r = self.control_weights()
        control = 0.5 * float(np.sum(r[:, None] * theta**2)) * self.dmp_config.n_steps
        out = {
            "via": float(terms["via"]),
            "acceleration": float(np.sum(terms["acceleration"])),
            "control": control,
            "via_error": float(terms["via_error"]),
        }
        out["total"] = out["via"] + out["acceleration"] + out["control"]
        return out
