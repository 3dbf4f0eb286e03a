"""The designed gap jump: spline nodes per joint, as the paper's "manual adjustment of spline nodes".

All four legs share one timing (independent front/rear timing made outcomes chaotic, see the note). Each
leg is described at every node by a leg angle ``a`` (foot direction from the vertical, positive = forward)
and a knee bend ``k``; the joints follow as

    hip = 0,   thigh = k / 2 - a,   calf = -k

(the A1's thigh and calf are both 0.2 m, so a = 0 puts the foot under the hip; standing is a = 0, k = 1.6,
i.e. q = [0, 0.8, -1.6]). Between nodes every joint follows a quintic (minimum-jerk) segment with zero
velocity and acceleration at the nodes, so the plan is C2 and a DMP can fit it.

Nodes (times in s; front legs / rear legs as (a, k)):

    node   t      phase          front          rear
    0      0.00   stand          (0.0, 1.6)     (0.0, 1.6)
    1      0.30   crouch         (0.0, 2.2)     (0.0, 2.2)
    2      0.42   push           (-0.5, 1.2)    (-0.5, 1.2)
    3      0.57   reach / tuck   (0.6, 1.4)     (-0.3, 1.8)
    4      1.00   landing stance (0.6, 1.4)     (-0.3, 1.8)

after which the roll-out holds the last DMP position until 2.0 s so the landing settles before the terminal
cost reads the nose. How robust the landing is to these numbers: docs/dog.md (measured by
``node_sensitivity``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pi2_sim import dog_scene as D

MOVEMENT_S = 1.0  # the DMP's duration; the roll-out holds the end pose for the rest of D.DURATION_S


@dataclass(frozen=True)
class JumpNodes:
    """The designed jump's node parameters (see module docstring)."""

    t_crouch: float = 0.30
    t_push: float = 0.12  # push duration after the crouch
    t_reach: float = 0.15  # reach / tuck duration after the push
    k_crouch: float = 2.2
    k_push: float = 1.2
    a_push: float = -0.5
    a_front: float = 0.6
    k_front: float = 1.4
    a_rear: float = -0.3
    k_rear: float = 1.8

    def times(self) -> np.ndarray:
        t1 = self.t_crouch
        t2 = t1 + self.t_push
        t3 = t2 + self.t_reach
        return np.array([0.0, t1, t2, t3, MOVEMENT_S])

    def leg_nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """(front, rear) node values, each (5, 2) of (a, k): the legs stand, crouch and push alike and differ
        only in the reach / tuck pose, which they keep as the landing stance."""

        def leg(a_reach: float, k_reach: float) -> np.ndarray:
            return np.array([(0.0, 1.6), (0.0, self.k_crouch), (self.a_push, self.k_push),
                             (a_reach, k_reach), (a_reach, k_reach)], dtype=float)

        return leg(self.a_front, self.k_front), leg(self.a_rear, self.k_rear)

    def joint_nodes(self) -> np.ndarray:
        """Node values per joint, (5, 12), joints in D.JOINT_NAMES order."""
        front, rear = self.leg_nodes()
        out = np.zeros((5, D.N_DOFS))
        for leg_i, leg in enumerate(D.LEGS):
            ak = front if leg in ("FR", "FL") else rear
            out[:, 3 * leg_i + 0] = 0.0
            out[:, 3 * leg_i + 1] = ak[:, 1] / 2.0 - ak[:, 0]
            out[:, 3 * leg_i + 2] = -ak[:, 1]
        return out


DEMO_NODES = JumpNodes()


def spline(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Piecewise quintic through the nodes with zero velocity and acceleration at each node.

    Args:
        times: (M,) increasing node times; values: (M, n) node values; t: (N,) sample times.
    Returns:
        (y, yd, ydd), each (N, n). Before the first / after the last node the value is held.
    """
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    t = np.asarray(t, dtype=float)
    if np.any(np.diff(times) <= 0):
        raise ValueError("spline: node times must be strictly increasing")
    y = np.repeat(values[:1], len(t), axis=0)
    yd = np.zeros_like(y)
    ydd = np.zeros_like(y)
    for i in range(1, len(times)):
        t0, t1 = times[i - 1], times[i]
        m = t >= t0
        h = t1 - t0
        s = np.clip((t[m] - t0) / h, 0.0, 1.0)[:, None]
        inside = ((t[m] >= t0) & (t[m] <= t1))[:, None]
        amp = (values[i] - values[i - 1])[None, :]
        y[m] = values[i - 1] + amp * (10 * s**3 - 15 * s**4 + 6 * s**5)
        yd[m] = np.where(inside, amp * (30 * s**2 - 60 * s**3 + 30 * s**4) / h, 0.0)
        ydd[m] = np.where(inside, amp * (60 * s - 180 * s**2 + 120 * s**3) / h**2, 0.0)
    return y, yd, ydd


def demo_trajectory(nodes: JumpNodes = DEMO_NODES, dt: float = D.DT) -> tuple[np.ndarray, ...]:
    """The demonstration sampled on the DMP grid t_i = i dt, i = 0 .. MOVEMENT_S / dt: (y, yd, ydd)."""
    n = round(MOVEMENT_S / dt) + 1
    t = np.arange(n) * dt
    return spline(nodes.times(), nodes.joint_nodes(), t)


def hold_to_duration(y: np.ndarray) -> np.ndarray:
    """A movement plan (n, 12) sampled at t_i = i DT, extended by holding its last row to D.N_STEPS rows.

    Row i of the result is the command for control step i + 1 (the plan's t = 0 row is the start pose, which
    the robot is already in, so it is dropped)."""
    plan = y[1:]
    extra = D.N_STEPS - plan.shape[0]
    if extra > 0:
        plan = np.vstack([plan, np.repeat(plan[-1:], extra, axis=0)])
    return plan[: D.N_STEPS]


def node_sensitivity(sim: D.DogSim, delta: float = 0.05, nodes: JumpNodes = DEMO_NODES) -> list[dict]:
    """Landing of the designed jump with each node parameter moved by +-delta (times by +-delta / 5).

    Returns one dict per (parameter, sign): the nose's final x and the rearmost body x."""
    out = []
    for name in nodes.__dataclass_fields__:
        base = getattr(nodes, name)
        step = delta / 5.0 if name.startswith("t_") else delta
        for sign in (-1.0, 1.0):
            moved = replace(nodes, **{name: base + sign * step})
            y, _, _ = demo_trajectory(moved)
            st = sim.rollout(hold_to_duration(y))
            out.append(
                {
                    "param": name,
                    "value": base + sign * step,
                    "nose_x": float(st.nose[-1, 0]),
                    "min_x": st.min_x,
                    "hind_x": float(st.final_feet[2:, 0].mean()),
                }
            )
    return out


def fit_dmp_to_positions(dmp, y: np.ndarray, yd=None, ydd=None, ridge: float = 1e-12) -> np.ndarray:
    """Fit theta so that the *integrated* DMP reproduces the demonstration's positions (least squares).

    ``DMP.fit`` regresses the forcing term the demonstration needs at its own states; integrating the fitted
    DMP then drifts from the demonstration (max 0.015 rad with "lstsq", 0.04 rad with "lwr" here), and the
    jump's landing is sensitive to that (2-7 cm of nose travel). The DMP is linear in theta, so the positions
    are y = y_free + B theta per DOF, with B (N, n_bases) the response to unit weights; solving
    min ||B theta - (y_demo - y_free)||^2 + ridge ||theta||^2 fits the trajectory itself.

    Calls ``dmp.fit`` first (for the fit amplitude that fixes theta's units) and returns (n_dofs, n_bases).
    """
    theta_forcing = dmp.fit(y, yd, ydd, method="lstsq")
    cfg = dmp.config
    y0, goal = y[0], y[-1]
    free = dmp.integrate(np.zeros((cfg.n_dofs, cfg.n_bases)), y0, goal).y
    s = dmp.amplitude_factor(y0, goal)  # 1 at fit time for every DOF (or 1 where undefined)
    b = np.empty((cfg.n_steps, cfg.n_bases))
    for m in range(cfg.n_bases):
        unit = np.zeros((cfg.n_dofs, cfg.n_bases))
        unit[0, m] = 1.0
        # the response of DOF 0 to a unit weight; the same for every DOF up to its amplitude factor s
        b[:, m] = (dmp.integrate(unit, y0, goal).y[:, 0] - free[:, 0]) / s[0]
    theta = np.empty_like(theta_forcing)
    scale = np.linalg.norm(b, axis=0).max()
    lhs = b.T @ b + ridge * scale**2 * np.eye(cfg.n_bases)
    for d in range(cfg.n_dofs):
        theta[d] = np.linalg.solve(lhs, b.T @ (y[:, d] - free[:, d])) / s[d]
    return theta
