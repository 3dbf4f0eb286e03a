"""Robot-dog gap jump (paper section IV.B) as a core Task: `DogTask`.

12 DMPs (one per joint) with 50 basis functions seeded from the designed demonstration
(`pi2_sim.dog_demonstration`), rolled out in the pybullet scene of `pi2_sim.dog_scene`. See docs/dog.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pi2_ros.core.dmp import DMP, DMPConfig
from pi2_ros.core.task import CostTerms, Task
from pi2_sim import dog_demonstration as demo
from pi2_sim.dog_scene import (
    A2_THETA,
    DT,
    DURATION_S,
    FAR_EDGE_X,
    GOAL_X,
    MIRROR_SIGN,
    MIRROR_SOURCE,
    N_DOFS,
    ROLL_THRESHOLD,
    UPRIGHT_LIMIT,
    YAW_THRESHOLD,
    DogSim,
    DogStates,
    angle_penalty,
    state_costs,
    terminal_cost,
)

__all__ = ["DogRollout", "DogTask"]


@dataclass
class DogRollout:
    """States of one DogTask roll-out: the DMP trajectory and what the simulator recorded."""

    y: np.ndarray  # (N, 12) DMP positions at the DMP samples
    ydd: np.ndarray  # (N, 12) DMP accelerations
    sim: DogStates  # the whole 2 s roll-out, dog_scene.N_STEPS control steps


class DogTask(Task):
    """The gap jump as a core Task: 12 DMPs (one per joint) with 50 basis functions, seeded from the demo.

    Args:
        n_bases: basis functions per DOF (paper: 50).
        fit_method: "positions" (least squares on the integrated positions, see
            ``dog_demonstration.fit_dmp_to_positions``), or "lwr" / "lstsq" (DMP.fit on the forcing term).
        goal_x: x of the nose goal in the terminal cost.
        nodes: the demonstration's ``JumpNodes`` or a dict of its fields (default:
            ``dog_demonstration.DEMO_NODES``).

    The DMPs run for ``MOVEMENT_S`` = 1 s at the control step DT = 1/240 s (N = 241 samples); the roll-out
    then holds the last DMP position until 2 s so that the landing has settled when the nose is read.
    Per-roll-out call: ``simulate(parameters (N, 12, n_bases)) -> DogRollout`` then ``cost(rollout)``
    (or ``pi2_ros.core.task.run_rollout(task, request)``, which does both).
    """

    #: seconds of simulated time one roll-out covers (the DMP's 1 s, then the held landing)
    rollout_duration: float = DURATION_S

    def __init__(
        self, n_bases: int = 50, fit_method: str = "positions", goal_x: float = GOAL_X, nodes=None
    ) -> None:
        self.goal_x = float(goal_x)
        self.dmp_config = DMPConfig(n_dofs=N_DOFS, n_bases=int(n_bases), duration=demo.MOVEMENT_S, dt=DT)
        if isinstance(nodes, dict):  # task parameters travel as JSON
            nodes = demo.JumpNodes(**nodes)
        self.nodes = demo.DEMO_NODES if nodes is None else nodes
        y, yd, ydd = demo.demo_trajectory(self.nodes, DT)
        self._dmp = DMP(self.dmp_config)
        if fit_method == "positions":
            self._theta0 = demo.fit_dmp_to_positions(self._dmp, y, yd, ydd)
        else:
            self._theta0 = self._dmp.fit(y, yd, ydd, method=fit_method)
        self.start = y[0].copy()
        self.goal = y[-1].copy()
        self.demo_y = y
        self._sim: DogSim | None = None

    # --- Task interface -----------------------------------------------------------------------------

    def exploration_couplings(self) -> dict[str, tuple[list[int], list[float]]]:
        """"mirror": the left legs explore as the right ones, mirrored (docs/dog.md)."""
        return {"mirror": (list(MIRROR_SOURCE), list(MIRROR_SIGN))}

    def initial_theta(self) -> np.ndarray:
        return self._theta0.copy()

    def dmp(self):
        return self._dmp

    def control_weights(self) -> np.ndarray:
        """R = a2 per DOF: the learner adds 0.5 a2 theta^T theta per sample (same time scale as q_t)."""
        return np.full(N_DOFS, A2_THETA)

    @property
    def sim(self) -> DogSim:
        if self._sim is None:
            self._sim = DogSim()
        return self._sim

    def check_parameters(self, parameters: np.ndarray) -> np.ndarray:
        cfg = self.dmp_config
        par = np.asarray(parameters, dtype=float)
        want = (cfg.n_steps, cfg.n_dofs, cfg.n_bases)
        if par.shape == want[1:]:
            par = np.broadcast_to(par, want)
        if par.shape != want:
            raise ValueError(f"DogTask: parameters must have shape {want} or {want[1:]}, got {par.shape}")
        if not np.all(np.isfinite(par)):
            raise ValueError("DogTask: parameters contain NaN or inf")
        return par

    def plan(self, parameters: np.ndarray):
        """DMP trajectory for per-sample parameters, and the 2 s joint plan (N_STEPS, 12) it commands."""
        traj = self._dmp.integrate(self.check_parameters(parameters), self.start, self.goal)
        return traj, demo.hold_to_duration(traj.y)

    def simulate(self, parameters: np.ndarray, frame_callback=None) -> DogRollout:
        traj, q_des = self.plan(parameters)
        st = self.sim.rollout(q_des, frame_callback=frame_callback)
        return DogRollout(y=traj.y, ydd=traj.ydd, sim=st)

    def cost(self, states: DogRollout):
        n = states.y.shape[0]
        st = states.sim
        # DMP sample i (t = i DT) is the state after control step i, i.e. recorded row i - 1; t = 0 is
        # the saved start (level, roll = yaw = 0 up to settling).
        roll = np.concatenate([[0.0], st.rpy[: n - 1, 0]])
        yaw = np.concatenate([[0.0], st.rpy[: n - 1, 2]])
        q, angles, accs = state_costs(roll, yaw, states.ydd)
        # the hold phase after the DMP ends: its roll / yaw penalties count at the last sample
        rest = st.rpy[n - 1 :]
        hold = angle_penalty(rest[:, 0], ROLL_THRESHOLD) + angle_penalty(rest[:, 2], YAW_THRESHOLD)
        q = q.copy()
        q[-1] += hold.sum()
        nose_x = float(st.nose[-1, 0])
        phi = terminal_cost(nose_x, self.goal_x)
        # landed on its feet: not on its side or back, not standing on its nose or tail
        upright = abs(st.rpy[-1, 0]) < UPRIGHT_LIMIT and abs(st.rpy[-1, 1]) < UPRIGHT_LIMIT
        land = st.landing
        # across: the whole body ends beyond the gap, and the landing was clean throughout: upright at every
        # step (no somersault, no landing on the side), feet first on the far platform, the trunk never
        # touching anything, nothing in the gap
        clean = land is not None and (land.upright_throughout and land.feet_first and not land.trunk_contact
                                      and not land.floor_contact)
        meas = {
            "nose_x": nose_x,
            "min_x": st.min_x,
            "hind_x": float(st.final_feet[2:, 0].min()),
            "front_x": float(st.final_feet[:2, 0].min()),
            "beyond": float(st.min_x > FAR_EDGE_X),
            "upright": float(upright),
            "across": float(st.min_x > FAR_EDGE_X and upright and clean),
            "max_abs_roll": float(np.abs(st.rpy[:, 0]).max()),
            "max_abs_yaw": float(np.abs(st.rpy[:, 2]).max()),
            "roll_yaw_cost": float(angles.sum() + hold.sum()),
            "acc_cost": float(accs.sum()),
            "terminal_cost": phi,
        }
        if land is not None:
            meas.update({
                "touchdown_x": land.touchdown_x,
                "touchdown_nose_x": land.touchdown_nose_x,
                "touchdown_t": (land.touchdown_step + 1) * DT if land.touchdown_step >= 0 else -1.0,
                "feet_first": float(land.feet_first),
                "hind_touchdown_x": land.hind_touchdown_x,
                "min_up_z": land.min_up_z,
                "trunk_contact": float(land.trunk_contact),
                "floor_contact": float(land.floor_contact),
            })
        return CostTerms(state_costs=q, terminal_cost=phi, measurements=meas)

    def trajectory(self, states: DogRollout) -> np.ndarray:
        return states.y

    def reset(self, seed: int | None = None) -> None:
        """The simulation is deterministic; every roll-out restores the saved start state anyway."""

    def close(self) -> None:
        if self._sim is not None:
            self._sim.close()
            self._sim = None
