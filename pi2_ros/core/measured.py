"""Measured joint states on a DMP's time grid: what a task needs to score a roll-out a robot executed.

A robot reports joint states at its own rate and times; a task's cost is defined on the DMP grid
t_i = i dt. :func:`resample` interpolates the measurements at the grid's times and
:func:`measured_derivatives` takes velocities and accelerations in the discretisation of
:meth:`~pi2_ros.core.dmp.DMP.integrate`, so that a perfectly tracked roll-out gives back the simulated
states. Used by tasks' :meth:`~pi2_ros.core.task.Task.cost_from_joint_states`. Numpy only.
"""

from __future__ import annotations

import numpy as np

from pi2_ros.core.dmp import DMP, DMPTrajectory

__all__ = ["measured_derivatives", "measured_trajectory", "resample"]


def resample(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None,
             query: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Measured joint states at ``query`` times: cubic Hermite with measured velocities, else linear.

    Args:
        times: (M,) increasing stamps [s], M >= 2; positions, velocities: (M, d).
        query: (Q,) increasing times within [times[0], times[-1]].

    Returns:
        (positions (Q, d), velocities (Q, d) or None).

    Raises:
        ValueError: the measurements do not cover the query times.
    """
    times = np.asarray(times, float)
    positions = np.asarray(positions, float)
    if len(times) < 2 or query[0] < times[0] or query[-1] > times[-1]:
        span = f"[{times[0]:.3f}, {times[-1]:.3f}] s" if len(times) else "nothing"
        raise ValueError(f"joint states cover {span} but the roll-out needs "
                         f"[{query[0]:.3f}, {query[-1]:.3f}] s")
    i = np.clip(np.searchsorted(times, query, side="right") - 1, 0, len(times) - 2)
    h = (times[i + 1] - times[i])[:, None]
    s = (query - times[i])[:, None]
    p0, p1 = positions[i], positions[i + 1]
    if velocities is None:
        slope = (p1 - p0) / h
        return p0 + slope * s, None
    velocities = np.asarray(velocities, float)
    v0, v1 = velocities[i], velocities[i + 1]
    c2 = (-3.0 * p0 + 3.0 * p1 - 2.0 * v0 * h - v1 * h) / h**2
    c3 = (2.0 * p0 - 2.0 * p1 + v0 * h + v1 * h) / h**3
    return p0 + v0 * s + c2 * s**2 + c3 * s**3, v0 + 2.0 * c2 * s + 3.0 * c3 * s**2


def measured_derivatives(y: np.ndarray, dt: float, v0: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocities and accelerations of measured positions, in the discretisation of :meth:`DMP.integrate`.

    The DMP steps semi-implicitly: ``yd[i+1] = (y[i+1] - y[i]) / dt`` and ``ydd[i] = (yd[i+1] - yd[i]) / dt``.
    Given N + 1 measured positions (t_0 .. t_N, one sample past the roll-out's end) this returns the N
    positions, velocities (``yd[0] = v0``, the measured start velocity, else 0) and accelerations that
    the DMP would report for them; a perfectly tracked roll-out gives back the simulated values (all but
    ``ydd[N-1]``, which on a robot is the measured deceleration into the hold after the last point).

    Args:
        y: (N + 1, d) positions on the grid; dt: its step [s]; v0: (d,) measured start velocity.

    Returns:
        (y, yd, ydd), each (N, d).
    """
    y = np.asarray(y, float)
    yd = np.empty_like(y)
    yd[0] = 0.0 if v0 is None else v0
    yd[1:] = np.diff(y, axis=0) / dt
    ydd = np.diff(yd, axis=0) / dt
    return y[:-1], yd[:-1], ydd


def measured_trajectory(dmp: DMP, start: np.ndarray, goal: np.ndarray, parameters: np.ndarray,
                        times: np.ndarray, positions: np.ndarray,
                        velocities: np.ndarray | None) -> DMPTrajectory:
    """A roll-out a robot executed as the :class:`DMPTrajectory` its task scores: the measured joint states
    resampled onto the DMP grid t_0 .. t_N (:func:`resample`), their derivatives as the DMP integrator takes
    them (:func:`measured_derivatives`); the forcing term and the phase are policy quantities, not measured
    ones: the commanded ones (``dmp.integrate(parameters, start, goal)``).

    Args:
        parameters: (N, d, B) the executed theta + eps_t; times, positions, velocities: as in
            :meth:`~pi2_ros.core.task.Task.cost_from_joint_states`.
    """
    cfg = dmp.config
    y, yd = resample(times, positions, velocities, np.arange(cfg.n_steps + 1) * cfg.dt)
    commanded = dmp.integrate(parameters, start, goal)
    y, yd, ydd = measured_derivatives(y, cfg.dt, None if yd is None else yd[0])
    return DMPTrajectory(t=commanded.t, y=y, yd=yd, ydd=ydd, forcing=commanded.forcing, x=commanded.x)
