"""What the robot is told to do: the commanded trajectory, the joint limits it must keep, the return move.

Pure functions on numpy arrays (no ROS): the node checks every trajectory here before anything is sent.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pi2_ros.core.dmp import DMP, DMPConfig, DMPTrajectory

__all__ = ["JointLimits", "LimitViolation", "check_limits", "integrate_at_rate", "return_profile"]


def integrate_at_rate(dmp: DMP, parameters: np.ndarray, start: np.ndarray, goal: np.ndarray,
                      control_rate: float) -> tuple[DMPTrajectory, int]:
    """Integrate the DMP with ``k = ceil(dt * control_rate)`` sub-steps per step of its time grid.

    The per-step parameters (N, n_dofs, n_bases) are held over the sub-steps. Returns the fine trajectory
    (k (N - 1) + 1 samples, sample k i at the DMP's t_i) and k; k = 1 is exactly ``dmp.integrate``.
    """
    cfg = dmp.config
    k = max(1, math.ceil(cfg.dt * control_rate - 1e-9))
    if k == 1:
        return dmp.integrate(parameters, start, goal), 1
    fine_cfg = DMPConfig(cfg.n_dofs, cfg.n_bases, cfg.duration, cfg.dt / k, alpha_z=cfg.alpha_z,
                         beta_z=cfg.beta, alpha_x=cfg.alpha_phase, tau=cfg.time_constant,
                         amplitude_scaling=cfg.amplitude_scaling)
    fine = DMP(fine_cfg, fit_amplitude=dmp.fit_amplitude)
    n_fine = fine_cfg.n_steps
    held = np.asarray(parameters, float)[np.minimum(np.arange(n_fine) // k, cfg.n_steps - 1)]
    return fine.integrate(held, start, goal), k


@dataclass(frozen=True)
class LimitViolation:
    """The first sample at which a joint leaves its limits: kind is "position" or "velocity"."""

    kind: str
    joint: str
    time: float
    value: float
    limit: float

    def __str__(self) -> str:
        side = "above" if self.value > self.limit else "below"
        unit = "rad" if self.kind == "position" else "rad/s"
        return (f"joint '{self.joint}' {self.kind} {self.value:.4f} {unit} at t = {self.time:.3f} s "
                f"is {side} its limit {self.limit:.4f} {unit}")


def check_limits(t: np.ndarray, y: np.ndarray, yd: np.ndarray, joints: Sequence[str],
                 position_min: np.ndarray, position_max: np.ndarray,
                 velocity_max: np.ndarray) -> list[LimitViolation]:
    """Every joint's first position and first velocity violation along a trajectory (empty: all within).

    Args:
        t: (M,) times [s]; y: (M, d) positions [rad]; yd: (M, d) velocities [rad/s].
        joints: d names; position_min, position_max, velocity_max: (d,) limits [rad], [rad/s].

    Velocity is checked on both the trajectory's own velocity ``yd`` and the finite differences of ``y``
    between samples (what a controller interpolating the positions would do).
    """
    found = []
    dt = np.diff(t)
    fd = np.abs(np.diff(y, axis=0)) / dt[:, None] if len(t) > 1 else np.zeros((0, y.shape[1]))
    for j, name in enumerate(joints):
        above, below = y[:, j] > position_max[j], y[:, j] < position_min[j]
        for bound, bad in ((position_max[j], above), (position_min[j], below)):
            if np.any(bad):
                i = int(np.argmax(bad))
                found.append(LimitViolation("position", name, float(t[i]), float(y[i, j]), float(bound)))
        own_bad = np.abs(yd[:, j]) > velocity_max[j]
        fd_bad = fd[:, j] > velocity_max[j]
        if np.any(own_bad) or np.any(fd_bad):
            i_own = int(np.argmax(own_bad)) if np.any(own_bad) else len(t)
            i_fd = int(np.argmax(fd_bad)) + 1 if np.any(fd_bad) else len(t)
            if i_own <= i_fd:
                value = float(yd[i_own, j])
            else:
                value = float((y[i_fd, j] - y[i_fd - 1, j]) / dt[i_fd - 1])
            i = min(i_own, i_fd)
            limit = float(velocity_max[j]) * (1.0 if value > 0 else -1.0)
            found.append(LimitViolation("velocity", name, float(t[i]), value, limit))
    return found


@dataclass(frozen=True)
class JointLimits:
    """The robot's joints in DMP DOF order and the limits every commanded trajectory must keep.

    Attributes:
        joints: d unique names (DOF i drives joints[i]).
        position_min, position_max: (d,) [rad], min < max; velocity_max: (d,) [rad/s] on |velocity|, > 0.
    """

    joints: tuple[str, ...]
    position_min: np.ndarray
    position_max: np.ndarray
    velocity_max: np.ndarray

    @classmethod
    def from_lists(cls, joints: Sequence[str], position_min: Sequence[float], position_max: Sequence[float],
                   velocity_max: Sequence[float]) -> JointLimits:
        """Checked limits; ValueError names the list that is wrong ("parameter" names as the node's)."""
        joints = tuple(joints)
        n = len(joints)
        if n == 0 or len(set(joints)) != n:
            raise ValueError(f"parameter 'joint_names' must be unique non-empty names, got {list(joints)}")
        arrays = {}
        for name, values in (("position_min", position_min), ("position_max", position_max),
                             ("velocity_max", velocity_max)):
            values = list(values)
            if len(values) != n or not all(isinstance(v, float) and math.isfinite(v) for v in values):
                raise ValueError(f"parameter '{name}' must hold {n} finite numbers (one per joint of "
                                 f"joint_names), got {values}")
            arrays[name] = np.asarray(values, float)
        if np.any(arrays["position_min"] >= arrays["position_max"]):
            raise ValueError("parameters 'position_min' must be below 'position_max' for every joint")
        if np.any(arrays["velocity_max"] <= 0):
            raise ValueError("parameter 'velocity_max' must be > 0 for every joint")
        return cls(joints, **arrays)

    def check(self, t: np.ndarray, y: np.ndarray, yd: np.ndarray) -> list[LimitViolation]:
        """:func:`check_limits` of a trajectory against these limits."""
        return check_limits(t, y, yd, self.joints, self.position_min, self.position_max, self.velocity_max)


def return_profile(q_from: np.ndarray, q_to: np.ndarray, peak_velocity: np.ndarray, min_duration: float,
                   rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A minimum-jerk move from rest to rest whose peak joint speed (1.875 |dq| / T) stays within
    ``peak_velocity`` [rad/s] and which lasts at least ``min_duration`` [s]; returns (t (M,), positions
    (M, d), velocities (M, d)) sampled at ``rate`` [Hz] (at least 2 samples)."""
    dq = np.asarray(q_to, float) - np.asarray(q_from, float)
    duration = max(min_duration, float(np.max(1.875 * np.abs(dq) / peak_velocity)), 1.0 / rate)
    n = max(2, math.ceil(duration * rate) + 1)
    t = np.linspace(0.0, duration, n)
    s = (t / duration)[:, None]
    y = q_from + dq * (10 * s**3 - 15 * s**4 + 6 * s**5)
    yd = dq * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    return t, y, yd
