"""A throw to a target: a planar two-link arm swings and lets go of a ball that must land at a target.

The arm's shoulder stands ``shoulder_height`` above the ground; both links are ``link_length`` long. Two
DMPs (shoulder and elbow angle, rad) swing the arm; at ``release_time`` the ball leaves the hand with the
hand's velocity and flies without drag. The cost is the squared miss distance at the release sample,
``miss_weight`` x (x_landing - target_x)^2, plus a small penalty on the joint accelerations; the learner
adds the control cost 0.5 theta^T R theta. Numpy kinematics only: a roll-out takes well under a millisecond.
"""

from __future__ import annotations

import numpy as np

from pi2_ros.core.dmp import DMP, DMPConfig, DMPTrajectory, min_jerk
from pi2_ros.core.measured import measured_trajectory
from pi2_ros.core.task import CostTerms, Task

GRAVITY = 9.81  # m/s^2


class ThrowTask(Task):
    """Throw a ball to ``target_x`` metres from the shoulder (keyword parameters: the class's arguments)."""

    def __init__(self, target_x: float = 5.0, n_bases: int = 8, duration: float = 0.5, dt: float = 0.01,
                 release_time: float = 0.2, link_length: float = 0.5, shoulder_height: float = 1.0,
                 miss_weight: float = 1000.0, acc_weight: float = 1e-4, theta_weight: float = 1e-6) -> None:
        if not 0.0 < release_time < duration:
            raise ValueError(f"ThrowTask: release_time must lie in (0, {duration}), got {release_time}")
        self.target_x = float(target_x)
        self.link_length = float(link_length)
        self.shoulder_height = float(shoulder_height)
        self.miss_weight = float(miss_weight)
        self.acc_weight = float(acc_weight)
        self.theta_weight = float(theta_weight)
        self.dmp_config = DMPConfig(n_dofs=2, n_bases=int(n_bases), duration=float(duration), dt=float(dt))
        self.release_index = round(release_time / dt)
        # the demonstration: from the arm hanging back to pointing up, a minimum-jerk swing (throws short)
        self.start = np.array([-2.0, 0.0])
        self.goal = np.array([1.2, 0.3])
        self._dmp = DMP(self.dmp_config)
        y, yd, ydd = min_jerk(self.start, self.goal, duration, dt)
        self._theta0 = self._dmp.fit(y, yd, ydd)

    def dmp(self) -> DMP:
        return self._dmp

    def initial_theta(self) -> np.ndarray:
        return self._theta0.copy()

    def control_weights(self) -> np.ndarray:
        return np.full(2, self.theta_weight)

    def simulate(self, parameters: np.ndarray) -> DMPTrajectory:
        """Integrate the DMPs with per-sample parameters (N, 2, n_bases): the joint trajectory."""
        return self._dmp.integrate(parameters, self.start, self.goal)

    def trajectory(self, states: DMPTrajectory) -> np.ndarray:
        return states.y

    def landing_x(self, states: DMPTrajectory) -> float:
        """Where the ball lands [m from the shoulder], released at the release sample."""
        i, a = self.release_index, self.link_length
        q, qd = states.y[i], states.yd[i]
        q12 = q[0] + q[1]
        hand = np.array([a * (np.cos(q[0]) + np.cos(q12)),
                         self.shoulder_height + a * (np.sin(q[0]) + np.sin(q12))])
        vel = a * np.array([-np.sin(q[0]) * qd[0] - np.sin(q12) * (qd[0] + qd[1]),
                            np.cos(q[0]) * qd[0] + np.cos(q12) * (qd[0] + qd[1])])
        height = max(hand[1], 0.0)
        t = (vel[1] + np.sqrt(vel[1] ** 2 + 2.0 * GRAVITY * height)) / GRAVITY  # time to reach the ground
        return float(hand[0] + vel[0] * t)

    def cost(self, states: DMPTrajectory) -> CostTerms:
        q = self.acc_weight * np.sum(states.ydd**2, axis=1) * self.dmp_config.dt
        landing = self.landing_x(states)
        q[self.release_index] += self.miss_weight * (landing - self.target_x) ** 2
        return CostTerms(state_costs=q, terminal_cost=0.0,
                         measurements={"landing_x": landing, "miss": abs(landing - self.target_x)})

    def cost_from_joint_states(self, parameters: np.ndarray, times: np.ndarray, positions: np.ndarray,
                               velocities: np.ndarray | None) -> CostTerms:
        """:meth:`cost` of what a robot measured (the hardware executor calls this): the joint angles on
        the DMP grid, their derivatives as the DMP integrator takes them."""
        return self.cost(measured_trajectory(self._dmp, self.start, self.goal, parameters, times, positions,
                                             velocities))
