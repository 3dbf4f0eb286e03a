"""The robot dog's world (paper section IV.B) in pybullet, DIRECT mode only: scene, physics, cost.

The paper's dog is LittleDog (about 2.5 kg). pybullet_data ships no LittleDog; the closest 12-DOF,
3-joints-per-leg model is Unitree's A1 (12.46 kg). Scaling (geometric similarity, lengths ~ mass^(1/3)):
(12.46 / 2.5)^(1/3) = 1.71, so the paper's 14 cm gap becomes 14 * 1.71 = 24 cm. See docs/dog.md.

- `DogSim`: the pybullet scene (two platforms and a gap), one roll-out of a joint-position plan (N, 12)
  -> recorded states. Deterministic: the scene is built once, `saveState()`, and every roll-out starts with
  `restoreState()`; `deterministicOverlappingPairs=1`.
- `state_costs`, `terminal_cost`: the paper's cost on recorded states (roll, yaw, squared accelerations,
  terminal nose term).

The designed jump is in `pi2_sim.dog_demonstration`, the task that learns it in `pi2_sim.dog`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# ---------------------------------------------------------------------------------------------------------
# Scene constants

LITTLEDOG_MASS_KG = 2.5
LITTLEDOG_GAP_M = 0.14
A1_MASS_KG = 12.458  # sum of the URDF's link masses
SCALE = (A1_MASS_KG / LITTLEDOG_MASS_KG) ** (1.0 / 3.0)  # 1.708
GAP_M = round(LITTLEDOG_GAP_M * SCALE, 2)  # 0.24 m
NEAR_EDGE_X = 0.26  # near platform ends here; the front feet stand at x = 0.17, the nose at 0.12
FAR_EDGE_X = NEAR_EDGE_X + GAP_M  # far platform starts here
# nose goal: 1 m past the far edge, beyond any jump seen, so the cost falls with every bit of progress
GOAL_X = FAR_EDGE_X + 1.0
PLATFORM_DEPTH = 0.40  # the platforms are boxes 0.40 m tall standing on a plane at z = -0.40
PLATFORM_FRICTION = 1.0

SIM_HZ = 240.0  # physics and control rate: one position command per physics step
DT = 1.0 / SIM_HZ
DURATION_S = 2.0
N_STEPS = round(DURATION_S * SIM_HZ)  # 480

# Joint position control (pybullet POSITION_CONTROL terms: torque = kp * (q_des - q) * ... see pybullet docs;
# these are its normalised gains). Soft gains: the A1 at full stiffness is over-powered (note).
KP = 0.2
KD = 1.0
MAX_TORQUE = (20.0, 55.0, 55.0)  # hip, thigh, calf: the URDF's effort limits

LEGS = ("FR", "FL", "RR", "RL")
JOINT_NAMES = tuple(f"{leg}_{j}_joint" for leg in LEGS for j in ("hip", "upper", "lower"))
N_DOFS = 12
# Left-right mirror of the legs: FL copies FR, RL copies RR; every joint axis is the same in the URDF, so the
# mirrored hip abduction has the opposite sign (core ``CoupledExploration``, docs/dog.md).
MIRROR_SOURCE = (0, 1, 2, 0, 1, 2, 6, 7, 8, 6, 7, 8)
MIRROR_SIGN = (1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0, 1.0, 1.0)
STAND_Q = np.tile([0.0, 0.8, -1.6], 4)
START_Z = 0.30

# The nose: front face centre of the trunk's collision box, in the base (inertial) frame.
# Box 0.267 x 0.194 x 0.114 centred at (-0.012731, -0.002186, -0.000515).
NOSE_LOCAL = (-0.012731 + 0.267 / 2.0, -0.002186, -0.000515)

# ---------------------------------------------------------------------------------------------------------
# Cost (paper IV.B)

A1_ACC = 1e-6  # a1 on squared joint accelerations
A2_THETA = 1e-8  # a2 on the parameter length (added by the learner, via control-cost weights R = a2)
ROLL_THRESHOLD = 0.3
YAW_THRESHOLD = 0.1
ANGLE_WEIGHT = 100.0
TERMINAL_WEIGHT = 50000.0
# "the whole body beyond the gap" also asks that the dog ends on its feet: final |roll|, |pitch| below this
UPRIGHT_LIMIT = 0.5
# ... and that it stays upright through the whole roll-out: the trunk's up axis never tilts more than this
# from the vertical (a somersault or a landing on the side or back passes through larger tilts)
MAX_TILT_RAD = math.radians(60.0)


def _check_plan(q_des: np.ndarray) -> np.ndarray:
    q = np.asarray(q_des, dtype=float)
    if q.ndim != 2 or q.shape[1] != N_DOFS or q.shape[0] < 2:
        raise ValueError(f"joint plan must have shape (N >= 2, {N_DOFS}), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("joint plan contains NaN or inf")
    return q


@dataclass
class DogStates:
    """What one roll-out recorded, one row per control step (N rows)."""

    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, 12) measured joint positions
    q_des: np.ndarray  # (N, 12) commanded joint positions
    base_pos: np.ndarray  # (N, 3)
    rpy: np.ndarray  # (N, 3) roll, pitch, yaw of the trunk
    nose: np.ndarray  # (N, 3) world position of the nose
    min_x: float  # final rearmost x of any link (the whole body is beyond the gap if > FAR_EDGE_X)
    min_z: float  # lowest z of any link during the roll-out (a fall into the gap goes below 0)
    final_feet: np.ndarray  # (4, 3) final toe positions, FR FL RR RL
    landing: Landing | None = None  # the landing, judged over the whole roll-out (None: not recorded)


@dataclass
class Landing:
    """How a roll-out landed, from the contacts of every control step.

    Attributes:
        touchdown_step: first control step with a contact on the far platform (-1: never).
        touchdown_x: x of the furthest contact point of that step [m] (where the dog lands; -1 if never:
            every point of the far platform has x > 0).
        touchdown_nose_x: the nose's x at that step [m] (-1 if never).
        touchdown_links: names of the links touching the far platform at that step.
        hind_touchdown_x: x of the first rear-foot contact on the far platform [m] (-1 if never).
        min_up_z: lowest world z component of the trunk's up axis over the roll-out (1 = level, < 0 upside
            down).
        trunk_contact: the trunk touched anything at some step.
        floor_contact: some link touched the floor of the gap.
    """

    touchdown_step: int
    touchdown_x: float
    touchdown_nose_x: float
    touchdown_links: tuple[str, ...]
    hind_touchdown_x: float
    min_up_z: float
    trunk_contact: bool
    floor_contact: bool

    @property
    def feet_first(self) -> bool:
        """The first touchdown beyond the gap is by feet (toe links) only."""
        return bool(self.touchdown_links) and all(n.endswith("_toe") for n in self.touchdown_links)

    @property
    def upright_throughout(self) -> bool:
        """The trunk never tilted more than MAX_TILT_RAD from upright."""
        return self.min_up_z > math.cos(MAX_TILT_RAD)


class DogSim:
    """The pybullet scene: A1 on a near platform, a gap of GAP_M, a far platform. DIRECT mode only."""

    def __init__(self) -> None:
        import pybullet as p
        import pybullet_data

        self._p = p
        self.cid = p.connect(p.DIRECT)
        if self.cid < 0:
            raise RuntimeError("could not connect pybullet in DIRECT mode")
        c = self.cid
        p.resetSimulation(physicsClientId=c)
        p.setPhysicsEngineParameter(
            fixedTimeStep=DT, numSolverIterations=50, deterministicOverlappingPairs=1, physicsClientId=c
        )
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        self.plane = p.loadURDF("plane.urdf", [0, 0, -PLATFORM_DEPTH], physicsClientId=c)
        self.near = self._box(x0=-2.0, x1=NEAR_EDGE_X, rgba=(0.55, 0.55, 0.6, 1))
        self.far = self._box(x0=FAR_EDGE_X, x1=FAR_EDGE_X + 2.5, rgba=(0.5, 0.6, 0.5, 1))
        self.robot = p.loadURDF("a1/a1.urdf", [0, 0, START_Z], useFixedBase=False, physicsClientId=c)
        names = {
            p.getJointInfo(self.robot, j, physicsClientId=c)[1].decode(): j
            for j in range(p.getNumJoints(self.robot, physicsClientId=c))
        }
        self.joints = [names[n] for n in JOINT_NAMES]
        self.toes = [names[f"{leg}_toe_fixed"] for leg in LEGS]
        self.link_names = {
            j: p.getJointInfo(self.robot, j, physicsClientId=c)[12].decode()
            for j in range(p.getNumJoints(self.robot, physicsClientId=c))
        }
        self.link_names[-1] = "trunk"
        self.links = list(range(-1, p.getNumJoints(self.robot, physicsClientId=c)))
        for j in self.joints:  # disable the default velocity motors
            p.setJointMotorControl2(self.robot, j, p.VELOCITY_CONTROL, force=0, physicsClientId=c)
        for j, q in zip(self.joints, STAND_Q, strict=True):
            p.resetJointState(self.robot, j, q, physicsClientId=c)
        # settle into the standing pose, then keep that state as every roll-out's start
        for _ in range(int(0.5 * SIM_HZ)):
            self._command(STAND_Q)
            p.stepSimulation(physicsClientId=c)
        self.start_state = p.saveState(physicsClientId=c)
        self.start_q = np.array([s[0] for s in p.getJointStates(self.robot, self.joints, physicsClientId=c)])

    def _box(self, x0: float, x1: float, rgba) -> int:
        p, c = self._p, self.cid
        half = [(x1 - x0) / 2.0, 1.0, PLATFORM_DEPTH / 2.0]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=c)
        body = p.createMultiBody(0, col, vis, [(x0 + x1) / 2.0, 0, -PLATFORM_DEPTH / 2.0], physicsClientId=c)
        p.changeDynamics(body, -1, lateralFriction=PLATFORM_FRICTION, physicsClientId=c)
        return body

    def _command(self, q: np.ndarray) -> None:
        p = self._p
        p.setJointMotorControlArray(
            self.robot,
            self.joints,
            p.POSITION_CONTROL,
            targetPositions=list(q),
            positionGains=[KP] * N_DOFS,
            velocityGains=[KD] * N_DOFS,
            forces=list(MAX_TORQUE) * 4,
            physicsClientId=self.cid,
        )

    def reset(self) -> None:
        self._p.restoreState(self.start_state, physicsClientId=self.cid)

    def rollout(self, q_des: np.ndarray, frame_callback=None, record_joints: bool = False) -> DogStates:
        """Run the joint plan q_des (N, 12), one row per control step of DT, from the saved start.

        ``record_joints`` also reads the measured joint positions every step (not needed for the cost; NaN
        otherwise). ``frame_callback(i, sim)`` is called after every step (rendering)."""
        q_des = _check_plan(q_des)
        p, c, r = self._p, self.cid, self.robot
        n = q_des.shape[0]
        self.reset()
        q = np.full((n, N_DOFS), np.nan)
        base = np.empty((n, 3))
        rpy = np.empty((n, 3))
        nose = np.empty((n, 3))
        min_z = math.inf
        touchdown: tuple[int, float, float, tuple[str, ...]] | None = None
        hind_x = -1.0
        min_up_z = math.inf
        trunk_contact = floor_contact = False
        hind_toes = {self.toes[2], self.toes[3]}
        for i in range(n):
            self._command(q_des[i])
            p.stepSimulation(physicsClientId=c)
            pos, orn = p.getBasePositionAndOrientation(r, physicsClientId=c)
            base[i] = pos
            rpy[i] = p.getEulerFromQuaternion(orn)
            m = p.getMatrixFromQuaternion(orn)
            min_up_z = min(min_up_z, m[8])
            far = p.getContactPoints(bodyA=r, bodyB=self.far, physicsClientId=c)
            if far and touchdown is None:
                links = tuple(sorted({self.link_names[ct[3]] for ct in far}))
                nose_x = pos[0] + m[0] * NOSE_LOCAL[0] + m[1] * NOSE_LOCAL[1] + m[2] * NOSE_LOCAL[2]
                touchdown = (i, max(ct[6][0] for ct in far), nose_x, links)
            if far and hind_x < 0:
                hind = [ct[6][0] for ct in far if ct[3] in hind_toes]
                hind_x = max(hind) if hind else -1.0
            if not trunk_contact and p.getContactPoints(bodyA=r, linkIndexA=-1, physicsClientId=c):
                trunk_contact = True
            if not floor_contact and p.getContactPoints(bodyA=r, bodyB=self.plane, physicsClientId=c):
                floor_contact = True
            nose[i, 0] = pos[0] + m[0] * NOSE_LOCAL[0] + m[1] * NOSE_LOCAL[1] + m[2] * NOSE_LOCAL[2]
            nose[i, 1] = pos[1] + m[3] * NOSE_LOCAL[0] + m[4] * NOSE_LOCAL[1] + m[5] * NOSE_LOCAL[2]
            nose[i, 2] = pos[2] + m[6] * NOSE_LOCAL[0] + m[7] * NOSE_LOCAL[1] + m[8] * NOSE_LOCAL[2]
            if record_joints:
                q[i] = [s[0] for s in p.getJointStates(r, self.joints, physicsClientId=c)]
            if i % 8 == 0 or i == n - 1:
                for link in self.toes:
                    min_z = min(min_z, p.getLinkState(r, link, physicsClientId=c)[0][2])
            if frame_callback is not None:
                frame_callback(i, self)
        min_x = min(p.getAABB(r, link, physicsClientId=c)[0][0] for link in self.links)
        feet = np.array([p.getLinkState(r, link, physicsClientId=c)[0] for link in self.toes])
        step, x, nose_x, links = touchdown if touchdown is not None else (-1, -1.0, -1.0, ())
        landing = Landing(step, float(x), float(nose_x), links, float(hind_x), float(min_up_z), trunk_contact,
                          floor_contact)
        return DogStates(
            t=(np.arange(n) + 1) * DT,
            q=q,
            q_des=q_des.copy(),
            base_pos=base,
            rpy=rpy,
            nose=nose,
            min_x=float(min_x),
            min_z=float(min_z),
            final_feet=feet,
            landing=landing,
        )

    def close(self) -> None:
        try:
            self._p.disconnect(physicsClientId=self.cid)
        except Exception:  # already disconnected
            pass


def angle_penalty(angle: np.ndarray, threshold: float) -> np.ndarray:
    """100 (|angle| - threshold)^2 where |angle| > threshold, else 0 (paper's r_roll / r_yaw)."""
    excess = np.maximum(np.abs(np.asarray(angle, dtype=float)) - threshold, 0.0)
    return ANGLE_WEIGHT * excess**2


def terminal_cost(nose_x: float, goal_x: float = GOAL_X) -> float:
    """phi_N = 50000 (goal - x_nose)^2."""
    return TERMINAL_WEIGHT * (goal_x - float(nose_x)) ** 2


def state_costs(
    roll: np.ndarray, yaw: np.ndarray, acc: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-sample state cost q_t = r_roll + r_yaw + a1 sum_i f_i,t^2, summed per control step (no dt factor).

    Args:
        roll, yaw: (N,) trunk angles [rad] at the DMP samples; acc: (N, 12) DMP accelerations [rad/s^2].
    Returns:
        (q, angle_part, acc_part), each (N,).
    """
    roll = np.asarray(roll, dtype=float)
    yaw = np.asarray(yaw, dtype=float)
    acc = np.asarray(acc, dtype=float)
    if roll.ndim != 1 or yaw.shape != roll.shape or acc.ndim != 2 or acc.shape[0] != roll.shape[0]:
        raise ValueError(f"state_costs: roll {roll.shape}, yaw {yaw.shape}, acc {acc.shape} do not match")
    angles = angle_penalty(roll, ROLL_THRESHOLD) + angle_penalty(yaw, YAW_THRESHOLD)
    accs = A1_ACC * np.sum(acc**2, axis=1)
    return angles + accs, angles, accs
