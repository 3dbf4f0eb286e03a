"""The hardware-facing executor: runs roll-out requests on a real robot through standard ros2_control topics.

``ros2 run pi2_ros hardware_executor`` serves roll-out requests like the simulated executors
(:mod:`pi2_sim.executor_node`: same request/result/heartbeat contract, ``kind="hardware"``), but a roll-out
moves a robot:

1. the request is validated (:mod:`pi2_ros.contract`), its DMP must be the one of the named task;
2. the DMP is integrated at the control rate and the whole commanded trajectory is checked against the
   joint position and velocity limits -- a violation refuses the roll-out before anything is sent;
3. the latest ``sensor_msgs/JointState`` must be fresh (younger than ``joint_state_timeout``) and name
   every configured joint, and a controller must subscribe to the trajectory topic, else: refused;
4. return to start: if the measured state is not at the DMP start, a slow minimum-jerk trajectory (peak
   speed ``return_velocity``, within the velocity limits) takes it there, then the executor waits until
   the measured state is within ``start_tolerance`` (a robot further than ``return_max_distance`` from the
   start is refused instead: no large unexpected moves);
5. optional operator confirmation (``confirm_each_rollout``): a prompt on ``~/confirm_prompt``, the
   go-ahead is a ``std_msgs/Empty`` on ``~/confirm`` within ``confirm_timeout``, else: refused;
6. the trajectory goes out as one ``trajectory_msgs/JointTrajectory`` (positions, and velocities unless
   ``send_velocities`` is false) on ``trajectory_topic``, stamped ``start_delay`` in the future so that the
   start time is known; joint states are recorded while it runs; tracking error beyond
   ``tracking_tolerance`` or joint states that stop arriving stop the robot (hold) and fail the roll-out;
7. the task cost is computed from the MEASURED joint positions, resampled onto the DMP time grid
   (:data:`STATE_BUILDERS`), and returned.

Abort: a ``std_msgs/Empty`` on ``~/abort`` or on ``abort_topic`` (default ``/pi2/abort``, shared by every
hardware executor) sends a hold-position trajectory at once, fails the roll-out in flight (status FAILED,
"aborted"), and refuses every further roll-out until a ``std_msgs/Empty`` on ``~/rearm``.

Threading, deliberately: every ROS callback (requests, joint states, abort, confirm, re-arm, heartbeat) runs
on the node's single-threaded executor and returns at once; the roll-outs run one at a time on a worker
thread fed by a queue, which only waits on events and the state buffer. So an abort is handled while a
roll-out runs, and the hold is published from the abort callback itself, not by the worker.

Wiring to a real robot, the parameters and a checklist: docs/hardware.md.
"""

from __future__ import annotations

import faulthandler
import math
import os
import queue
import signal
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration, Time
from rclpy.duration import Duration as RclpyDuration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pi2_msgs.msg import ExecutorStatus, RolloutRequest
from pi2_ros.contract import CONTRACT_VERSION, ContractError, accept_request, refused_result, result_to_msg
from pi2_ros.core.dmp import DMP, DMPConfig, DMPTrajectory
from pi2_ros.core.task import RolloutResult as CoreResult
from pi2_ros.core.task import Task
from pi2_ros.node_main import run_node
from pi2_ros.parameters import Param, ParameterError, declare_all
from pi2_ros.rollout_endpoint import RolloutEndpoint
from pi2_ros.topics import STATUS, STATUS_QOS
from pi2_sim.tasks import TASKS, TaskCache

__all__ = [
    "PARAMS",
    "STATE_BUILDERS",
    "HardwareExecutorNode",
    "LimitViolation",
    "check_limits",
    "integrate_at_rate",
    "main",
    "measured_derivatives",
    "resample",
    "return_profile",
]

PARAMS = [
    Param("executor_id", "", "unique id of this executor; empty: <node name>_<host>_<pid>"),
    Param("heartbeat_period", 0.5, "seconds between two ExecutorStatus messages", low=0.01, high=60.0),
    Param("tasks", ["viapoint"], "task names this executor runs (each needs a builder in STATE_BUILDERS)"),
    Param("joint_names", ["joint1", "joint2"], "controller joints in DMP order: DOF i drives joint_names[i]"),
    Param("position_min", [-3.1, -3.1], "lower position limit per joint [rad]"),
    Param("position_max", [3.1, 3.1], "upper position limit per joint [rad]"),
    Param("velocity_max", [2.0, 2.0], "velocity limit per joint [rad/s], applied to |velocity|"),
    Param("trajectory_topic", "/joint_trajectory_controller/joint_trajectory",
          "JointTrajectory command topic: /<controller_name>/joint_trajectory"),
    Param("joint_states_topic", "/joint_states", "sensor_msgs/JointState topic (joint_state_broadcaster)"),
    Param("control_rate", 100.0, "rate of the trajectory points [Hz]; the DMP is integrated at "
          "dt / ceil(dt * control_rate)", low=1.0, high=2000.0),
    Param("send_velocities", True, "send point velocities (the controller then interpolates cubic splines)"),
    Param("start_delay", 0.1, "trajectory header.stamp = now + start_delay [s]; 0: stamp zero (start on "
          "receipt, start time then taken as the publish time)", low=0.0, high=5.0),
    Param("settle_time", 0.1, "joint states are recorded this long after the last point [s] (>= dt)",
          low=0.0, high=10.0),
    Param("joint_state_timeout", 0.5, "joint states older than this [s] are stale: refuse, or stop a motion",
          low=0.001, high=60.0),
    Param("tracking_tolerance", 0.2, "stop and fail when |measured - commanded| exceeds this [rad]; 0: off",
          low=0.0, high=10.0),
    Param("return_velocity", 0.5, "peak joint speed of the return-to-start move [rad/s] (capped by "
          "velocity_max)", low=1e-3, high=100.0),
    Param("return_min_duration", 0.5, "shortest return-to-start move [s]", low=0.0, high=600.0),
    Param("return_max_distance", 1.0, "refuse (no motion) when a joint is further than this from the DMP "
          "start [rad]", low=0.0, high=100.0),
    Param("start_tolerance", 0.01, "the measured position must be this close to the DMP start [rad]",
          low=1e-6, high=1.0),
    Param("start_velocity_tolerance", 0.05, "... and the measured speed below this [rad/s]",
          low=1e-6, high=10.0),
    Param("start_timeout", 5.0, "how long to wait after the return move for the start to be reached [s]",
          low=0.0, high=600.0),
    Param("confirm_each_rollout", False, "wait for an operator's std_msgs/Empty on ~/confirm before each "
          "roll-out"),
    Param("confirm_timeout", 30.0, "refuse the roll-out when no confirmation arrives within this [s]",
          low=0.0, high=86400.0),
    Param("abort_topic", "/pi2/abort", "std_msgs/Empty that aborts (besides ~/abort); empty: ~/abort only"),
    Param("armed_on_start", True, "accept roll-outs at start-up; false: publish on ~/rearm first"),
    Param("hold_time", 0.05, "time_from_start of the hold-position point sent on abort or stop [s]",
          low=0.0, high=5.0),
]

#: Commands: like a JointTrajectoryController's subscription (system default QoS: reliable, volatile).
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Joint states: best effort matches both reliable (joint_state_broadcaster) and best-effort publishers.
JOINT_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.BEST_EFFORT)
OPERATOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
PROMPT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


# --- pure functions (no ROS), unit-tested -----------------------------------------------------------------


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


def check_limits(t: np.ndarray, y: np.ndarray, yd: np.ndarray, joints: list[str], position_min: np.ndarray,
                 position_max: np.ndarray, velocity_max: np.ndarray) -> list[LimitViolation]:
    """Every joint's first position and first velocity violation along a trajectory (empty: all within).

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
        speed = np.abs(yd[:, j])
        fd_bad = fd[:, j] > velocity_max[j]
        own_bad = speed > velocity_max[j]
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


def resample(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None,
             query: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Measured joint states at ``query`` times: cubic Hermite with measured velocities, else linear.

    Args:
        times: (M,) increasing stamps; positions, velocities: (M, d).
        query: (Q,) increasing times within [times[0], times[-1]].

    Returns:
        (positions (Q, d), velocities (Q, d) or None).
    """
    if query[0] < times[0] or query[-1] > times[-1]:
        raise ValueError(f"joint states cover [{times[0]:.3f}, {times[-1]:.3f}] s but the roll-out needs "
                         f"[{query[0]:.3f}, {query[-1]:.3f}] s")
    i = np.clip(np.searchsorted(times, query, side="right") - 1, 0, len(times) - 2)
    h = (times[i + 1] - times[i])[:, None]
    s = (query - times[i])[:, None]
    p0, p1 = positions[i], positions[i + 1]
    if velocities is None:
        slope = (p1 - p0) / h
        return p0 + slope * s, None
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
    ``ydd[N-1]``, which here is the measured deceleration into the hold after the last point).
    """
    y = np.asarray(y, float)
    yd = np.empty_like(y)
    yd[0] = 0.0 if v0 is None else v0
    yd[1:] = np.diff(y, axis=0) / dt
    ydd = np.diff(yd, axis=0) / dt
    return y[:-1], yd[:-1], ydd


def _viapoint_states(commanded: DMPTrajectory, measured: np.ndarray, dt: float,
                     v0: np.ndarray | None) -> DMPTrajectory:
    """The via-point task scores a DMPTrajectory: joint angles, their derivatives (and the forcing term,
    which is a policy quantity, not a measured one: the commanded forcing is kept)."""
    y, yd, ydd = measured_derivatives(measured, dt, v0)
    return DMPTrajectory(t=commanded.t.copy(), y=y, yd=yd, ydd=ydd, forcing=commanded.forcing.copy(),
                         x=commanded.x.copy())


#: task name -> builder(commanded (coarse DMPTrajectory), measured positions (N + 1, d), dt, v0) -> the
#: states :meth:`Task.cost` of that task expects. A ``Task.states_from_joints`` hook would be cleaner.
STATE_BUILDERS: dict[str, Callable[[DMPTrajectory, np.ndarray, float, np.ndarray | None], object]] = {
    "viapoint": _viapoint_states,
}


def return_profile(q_from: np.ndarray, q_to: np.ndarray, peak_velocity: np.ndarray, min_duration: float,
                   rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A minimum-jerk move from rest to rest whose peak joint speed (1.875 |dq| / T) stays within
    ``peak_velocity``; returns (t, positions, velocities) sampled at ``rate`` (at least 2 samples)."""
    dq = np.asarray(q_to, float) - np.asarray(q_from, float)
    duration = max(min_duration, float(np.max(1.875 * np.abs(dq) / peak_velocity)), 1.0 / rate)
    n = max(2, math.ceil(duration * rate) + 1)
    t = np.linspace(0.0, duration, n)
    s = (t / duration)[:, None]
    y = q_from + dq * (10 * s**3 - 15 * s**4 + 6 * s**5)
    yd = dq * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    return t, y, yd


def _duration(seconds: float) -> Duration:
    ns = round(seconds * 1e9)
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _time(seconds: float) -> Time:
    ns = round(seconds * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class Refused(Exception):
    """The roll-out was not executed (status REFUSED); the text says why."""


class Failed(Exception):
    """The roll-out started and was stopped (status FAILED); the text says why."""


@dataclass
class _Job:
    msg: RolloutRequest
    request: object
    context: object
    task: Task
    received: float


class HardwareExecutorNode(Node):
    """Executes roll-outs on a robot behind a JointTrajectoryController (see module docstring)."""

    def __init__(self, node_name: str = "hardware_executor") -> None:
        super().__init__(node_name)
        p = declare_all(self, PARAMS)
        self.p = p
        self.joints = list(p["joint_names"])
        n = len(self.joints)
        if n == 0 or len(set(self.joints)) != n:
            raise ParameterError(f"parameter 'joint_names' must be unique non-empty names, got {self.joints}")
        for name in ("position_min", "position_max", "velocity_max"):
            values = p[name]
            if len(values) != n or not all(isinstance(v, float) and math.isfinite(v) for v in values):
                raise ParameterError(
                    f"parameter '{name}' must hold {n} finite numbers (one per joint of joint_names), "
                    f"got {values}")
        self.position_min = np.asarray(p["position_min"], float)
        self.position_max = np.asarray(p["position_max"], float)
        self.velocity_max = np.asarray(p["velocity_max"], float)
        if np.any(self.position_min >= self.position_max):
            raise ParameterError("parameters 'position_min' must be below 'position_max' for every joint")
        if np.any(self.velocity_max <= 0):
            raise ParameterError("parameter 'velocity_max' must be > 0 for every joint")
        self.tasks = list(p["tasks"])
        for task in self.tasks:
            if task not in TASKS or task not in STATE_BUILDERS:
                raise ParameterError(
                    f"parameter 'tasks': {task!r} cannot run on hardware; tasks with a measured-state "
                    "builder: "
                    f"{sorted(STATE_BUILDERS)}")
        self.executor_id = p["executor_id"] or f"{node_name}_{socket.gethostname()}_{os.getpid()}"
        self.heartbeat_period = p["heartbeat_period"]

        self._lock = threading.Lock()
        self._samples: deque[tuple[float, np.ndarray, np.ndarray | None]] = deque(maxlen=50000)
        self._last_receipt: float | None = None  # time.monotonic() of the latest JointState
        self._last_missing: list[str] = []       # configured joints the latest JointState lacked
        self._armed = bool(p["armed_on_start"])
        self._disarm_reason = "" if self._armed else "not armed at start-up (armed_on_start: false)"
        self._abort = threading.Event()  # wakes the worker; whether it applies is decided by the counter
        self._aborts = 0                   # aborts so far; a job fails if it changed since the job began
        self._job_aborts = 0
        self._abort_reason = ""
        self._confirm = threading.Event()
        self._waiting_confirm = False
        self._moving = False
        self._stop = threading.Event()
        self._jobs: queue.Queue[_Job] = queue.Queue()
        self._busy = False
        self._done = 0
        self._task_for = TaskCache()
        self._seen = {"states": None, "controller": None}
        self._stopping = False

        self._status = self.create_publisher(ExecutorStatus, STATUS, STATUS_QOS)
        self._command = self.create_publisher(JointTrajectory, p["trajectory_topic"], COMMAND_QOS)
        self._prompt = self.create_publisher(String, "~/confirm_prompt", PROMPT_QOS)
        # Requests arrive single or batched; each result goes out alone when its movement is done.
        self._results = RolloutEndpoint(self, self._on_request)
        self.create_subscription(JointState, p["joint_states_topic"], self._on_joint_state, JOINT_STATE_QOS)
        self.create_subscription(Empty, "~/abort", lambda _m: self.abort("abort on ~/abort"), OPERATOR_QOS)
        if p["abort_topic"]:
            self.create_subscription(Empty, p["abort_topic"],
                                     lambda _m: self.abort(f"abort on {p['abort_topic']}"), OPERATOR_QOS)
        self.create_subscription(Empty, "~/rearm", self._on_rearm, OPERATOR_QOS)
        self.create_subscription(Empty, "~/confirm", self._on_confirm, OPERATOR_QOS)
        self.create_timer(self.heartbeat_period, self._announce)
        self._worker = threading.Thread(target=self._work, name="hardware_executor_worker", daemon=True)
        self._worker.start()
        self._announce()
        self.get_logger().info(
            f"executor {self.executor_id} ready for tasks {self.tasks}: joints {self.joints}, commands on "
            f"{p['trajectory_topic']}, states from {p['joint_states_topic']}, "
            f"{'armed' if self._armed else 'NOT armed (publish on ~/rearm)'}")

    # --- callbacks (all return at once) ---------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _announce(self) -> None:
        self._log_connections()
        state = ExecutorStatus.STATE_BUSY if self._busy else ExecutorStatus.STATE_IDLE
        self._status.publish(ExecutorStatus(
            contract_version=CONTRACT_VERSION, executor_id=self.executor_id, tasks=self.tasks,
            kind="hardware", host=socket.gethostname(), pid=os.getpid(), state=state,
            queued=self._jobs.qsize(), rollouts_done=self._done, heartbeat_period=self.heartbeat_period,
            stamp=self.get_clock().now().to_msg(),
        ))

    def _log_connections(self) -> None:
        """Log when the controller and the joint states come and go (an operator's, and the tests', cue)."""
        controller = self._command.get_subscription_count() > 0
        try:
            self._joint_state_problem()
            states = True
        except Refused:
            states = False
        log = self.get_logger()
        # (rclpy: one call site, one severity -- hence the separate calls)
        if controller != self._seen["controller"]:
            if controller:
                log.info(f"controller connected on {self.p['trajectory_topic']}")
            else:
                log.warning(f"no controller subscribed to {self.p['trajectory_topic']}")
        if states != self._seen["states"]:
            if states:
                log.info(f"joint states ok on {self.p['joint_states_topic']}")
            else:
                log.warning(f"joint states not usable on {self.p['joint_states_topic']}")
        self._seen = {"states": states, "controller": controller}

    def _on_joint_state(self, m: JointState) -> None:
        receipt_mono = time.monotonic()
        receipt = self._now()
        names = list(m.name)
        missing = [j for j in self.joints if j not in names]
        stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        if stamp <= 0:
            stamp = receipt
        entry = None
        if not missing and len(m.position) == len(names):
            order = [names.index(j) for j in self.joints]
            pos = np.asarray(m.position, float)[order]
            vel = np.asarray(m.velocity, float)[order] if len(m.velocity) == len(names) else None
            if np.all(np.isfinite(pos)):
                entry = (stamp, pos, vel if vel is not None and np.all(np.isfinite(vel)) else None)
            else:
                missing = ["(non-finite positions)"]
        elif not missing:
            missing = ["(position array shorter than name array)"]
        with self._lock:
            self._last_receipt = receipt_mono
            self._last_missing = missing
            if entry is not None and (not self._samples or entry[0] > self._samples[-1][0]):
                self._samples.append(entry)

    def abort(self, why: str) -> None:
        """Stop at once: hold where the robot is, disarm, fail the roll-out in flight."""
        with self._lock:
            self._armed = False
            self._disarm_reason = why
            self._aborts += 1
            self._abort_reason = why
        self._abort.set()
        self._send_hold()
        self.get_logger().error(f"ABORT ({why}): holding position; roll-outs refused until ~/rearm")

    def _on_rearm(self, _m: Empty) -> None:
        with self._lock:
            was = self._armed
            self._armed = True
            self._disarm_reason = ""
        self._abort.clear()
        self.get_logger().warning("re-arm: already armed" if was else "re-armed: roll-outs accepted again")

    def _on_confirm(self, _m: Empty) -> None:
        if self._waiting_confirm:
            self._confirm.set()
        else:
            self.get_logger().warning("confirmation ignored: no roll-out is waiting for one")

    def _on_request(self, m: RolloutRequest) -> None:
        """Queue a request meant for this executor (its result is published when it has run)."""
        if m.executor_id and m.executor_id != self.executor_id:
            return
        try:
            request, context, task = accept_request(m, self.tasks, self._task_for)
            if context.dmp.config.n_dofs != len(self.joints):
                raise ContractError(f"the DMP has {context.dmp.config.n_dofs} DOFs but this executor drives "
                                    f"{len(self.joints)} joints {self.joints}")
        except ContractError as exc:
            self._refuse(m, str(exc))
            return
        self._jobs.put(_Job(m, request, context, task, time.perf_counter()))

    def _refuse(self, m: RolloutRequest, reason: str) -> None:
        self.get_logger().warning(f"refused roll-out {m.update}/{m.rollout} of run {m.run_id!r}: {reason}")
        self._results.publish(refused_result(m, self.executor_id, reason))

    # --- robot I/O ------------------------------------------------------------------------------------

    def _latest(self) -> tuple[float, np.ndarray, np.ndarray | None] | None:
        with self._lock:
            return self._samples[-1] if self._samples else None

    def _joint_state_problem(self) -> None:
        """Raise Refused when the joint states are missing, stale, incomplete or stamped off this clock."""
        topic = self.p["joint_states_topic"]
        timeout = self.p["joint_state_timeout"]
        with self._lock:
            receipt, missing = self._last_receipt, list(self._last_missing)
            latest = self._samples[-1] if self._samples else None
        if receipt is None:
            raise Refused(f"no joint states received on {topic}: is the robot driver / "
                          "joint_state_broadcaster running?")
        # Stale: nothing has arrived for a while, or the newest usable measurement is old by its stamp
        # (which also covers a driver or a transport that lags).
        silence = time.monotonic() - receipt
        if silence > timeout:
            raise Refused(f"joint states on {topic} are stale: the latest arrived {silence:.3f} s ago "
                          f"(joint_state_timeout {timeout} s)")
        if missing:
            raise Refused(f"joint states on {topic} lack configured joint(s) {missing}")
        if latest is None:
            raise Refused(f"joint states on {topic} hold no usable positions")
        age = self._now() - latest[0]
        if age > timeout:
            raise Refused(f"joint states on {topic} are stale: the latest is {age:.3f} s old by its stamp "
                          f"(joint_state_timeout {timeout} s; if they keep arriving, the driver lags or the "
                          "clocks are not synchronised)")
        if age < -timeout:
            raise Refused(f"joint states on {topic} are stamped {-age:.3f} s in the future of this node's "
                          "clock: clocks not synchronised?")

    def _controller_problem(self) -> None:
        deadline = time.monotonic() + 2.0  # discovery of a controller that just started
        while self._command.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                raise Refused(f"no controller subscribes to {self.p['trajectory_topic']}")
            time.sleep(0.02)

    def _trajectory_msg(self, t: np.ndarray, y: np.ndarray, yd: np.ndarray | None,
                        stamp: float) -> JointTrajectory:
        m = JointTrajectory()
        m.header.stamp = _time(stamp) if stamp > 0 else Time()
        m.joint_names = self.joints
        send_v = yd is not None and self.p["send_velocities"]
        for i in range(len(t)):
            point = JointTrajectoryPoint(positions=y[i].tolist(), time_from_start=_duration(float(t[i])))
            if send_v:
                point.velocities = yd[i].tolist()
            m.points.append(point)
        return m

    def _send_hold(self) -> None:
        """Hold at the latest measured position: one point, zero velocity, ``hold_time`` from now."""
        latest = self._latest()
        try:
            if latest is None:
                # Nothing measured: an empty trajectory makes a JointTrajectoryController hold where it is.
                self._command.publish(JointTrajectory(joint_names=self.joints))
                return
            hold = latest[1][None, :]
            self._command.publish(self._trajectory_msg(np.array([self.p["hold_time"]]), hold,
                                                       np.zeros_like(hold), 0.0))
        except Exception as exc:  # e.g. the context is already shut down (Ctrl-C): say so, do not crash
            self.get_logger().error(f"could not send the hold trajectory: {exc!r}")

    def _move(self, t: np.ndarray, y: np.ndarray, yd: np.ndarray, what: str,
              tail: float = 0.0) -> tuple[float, float]:
        """Send one trajectory and watch it until its end plus ``max(settle_time, tail)``.

        Returns (start time, max tracking error). Raises Failed (after sending a hold) on abort, joint states
        lost, tracking error beyond tolerance.
        """
        p = self.p
        delay = p["start_delay"]
        stamp = self._now() + delay if delay > 0 else 0.0
        msg = self._trajectory_msg(t, y, yd, stamp)
        t0 = stamp if stamp > 0 else self._now()
        self._moving = True
        self._command.publish(msg)
        end = t0 + t[-1] + max(p["settle_time"], tail)
        worst = 0.0
        try:
            while True:
                self._abort.wait(0.004)
                if self._aborted():
                    raise Failed(f"aborted during {what} ({self._abort_reason})")
                now = self._now()
                with self._lock:
                    receipt = self._last_receipt
                    latest = self._samples[-1] if self._samples else None
                age = time.monotonic() - (receipt or 0.0)
                if age > p["joint_state_timeout"]:
                    self._send_hold()
                    raise Failed(f"joint states stopped arriving during {what} ({age:.3f} s without one)")
                if latest is not None and p["tracking_tolerance"] > 0:
                    tq = min(max(latest[0] - t0, 0.0), t[-1])
                    ref = np.array([np.interp(tq, t, y[:, j]) for j in range(y.shape[1])])
                    err = np.abs(latest[1] - ref)
                    worst = max(worst, float(err.max()))
                    if err.max() > p["tracking_tolerance"]:
                        self._send_hold()
                        j = int(np.argmax(err))
                        raise Failed(f"tracking error of joint '{self.joints[j]}' reached {err[j]:.4f} rad "
                                     "during "
                                     f"{what} (tracking_tolerance {p['tracking_tolerance']} rad)")
                if now >= end and latest is not None and latest[0] >= end:
                    return t0, worst
                if now > end + p["joint_state_timeout"]:
                    self._send_hold()
                    raise Failed(f"no joint state stamped after the end of the {what}")
        finally:
            self._moving = False

    def _return_to_start(self, start: np.ndarray) -> bool:
        """Bring the robot to ``start`` (True if it had to move); Refused if too far or not reached."""
        p = self.p
        self._wait_at_rest()
        latest = self._latest()
        assert latest is not None
        q = latest[1]
        distance = np.abs(q - start)
        if np.any(distance > p["return_max_distance"]):
            j = int(np.argmax(distance))
            raise Refused(f"joint '{self.joints[j]}' is {distance[j]:.3f} rad from the roll-out's start "
                          f"(return_max_distance {p['return_max_distance']} rad): move the robot closer "
                          "first")
        moved = False
        if np.any(distance > p["start_tolerance"] * 0.5):
            peak = np.minimum(p["return_velocity"], self.velocity_max)
            t, y, yd = return_profile(q, start, peak, p["return_min_duration"], p["control_rate"])
            self.get_logger().info(f"return to start: {t[-1]:.2f} s move to {np.round(start, 4).tolist()}")
            self._move(t, y, yd, "the return to start")
            moved = True
        deadline = time.monotonic() + p["start_timeout"]
        while True:
            if self._aborted():
                raise Failed(f"aborted while settling at the start ({self._abort_reason})")
            self._joint_state_problem()
            latest = self._latest()
            err = np.abs(latest[1] - start)
            speed = self._speed()
            if err.max() <= p["start_tolerance"] and speed <= p["start_velocity_tolerance"]:
                return moved
            if time.monotonic() > deadline:
                j = int(np.argmax(err))
                raise Refused(f"the robot did not reach the start within start_timeout "
                              f"{p['start_timeout']} s: "
                              f"joint '{self.joints[j]}' is {err[j]:.4f} rad off (start_tolerance "
                              f"{p['start_tolerance']} rad), speed {speed:.4f} rad/s")
            time.sleep(0.01)

    def _speed(self) -> float:
        """Largest measured joint speed: JointState.velocity, else the last two positions' difference."""
        with self._lock:
            last = list(self._samples)[-2:]
        if not last:
            return 0.0
        if last[-1][2] is not None:
            return float(np.max(np.abs(last[-1][2])))
        if len(last) < 2 or last[1][0] <= last[0][0]:
            return 0.0
        return float(np.max(np.abs(last[1][1] - last[0][1])) / (last[1][0] - last[0][0]))

    def _wait_at_rest(self) -> None:
        """Wait until the robot has stopped (e.g. after a hold) before planning a move from where it is."""
        deadline = time.monotonic() + self.p["start_timeout"]
        while (speed := self._speed()) > self.p["start_velocity_tolerance"]:
            if self._aborted():
                raise Failed(f"aborted while waiting for the robot to stop ({self._abort_reason})")
            self._joint_state_problem()
            if time.monotonic() > deadline:
                raise Refused(f"the robot did not come to rest within start_timeout "
                              f"{self.p['start_timeout']} s "
                              f"(speed {speed:.4f} rad/s > start_velocity_tolerance "
                              f"{self.p['start_velocity_tolerance']} rad/s)")
            time.sleep(0.01)

    def _await_confirmation(self, job: _Job) -> None:
        timeout = self.p["confirm_timeout"]
        m = job.msg
        text = (f"confirm roll-out {m.update}/{m.rollout} of run {m.run_id!r} (task {m.task}): publish "
                f"std_msgs/Empty on {self.get_fully_qualified_name()}/confirm within {timeout} s")
        self._confirm.clear()
        self._waiting_confirm = True
        self._prompt.publish(String(data=text))
        self.get_logger().warning(text)
        try:
            deadline = time.monotonic() + timeout
            while not self._confirm.wait(0.01):
                if self._aborted():
                    raise Failed(f"aborted while waiting for confirmation ({self._abort_reason})")
                if time.monotonic() > deadline:
                    raise Refused(f"no operator confirmation on {self.get_fully_qualified_name()}/confirm "
                                  f"within confirm_timeout {timeout} s")
        finally:
            self._waiting_confirm = False
            self._prompt.publish(String(data=""))

    # --- the worker -----------------------------------------------------------------------------------

    def _work(self) -> None:
        while not self._stop.is_set():
            try:
                job = self._jobs.get(timeout=0.1)
            except queue.Empty:
                continue
            self._busy = True
            try:
                self._execute(job)
            except Exception as exc:  # never let the worker die: report and carry on
                self.get_logger().error(f"roll-out {job.msg.update}/{job.msg.rollout} crashed: {exc!r}")
                self._send_hold()
                self._publish(CoreResult(job.msg.run_id, job.msg.update, job.msg.rollout, "failed",
                                         f"executor error: {type(exc).__name__}: {exc}"), job)
            finally:
                self._busy = False

    def _publish(self, result: CoreResult, job: _Job) -> None:
        try:
            self._results.publish(result_to_msg(result, self.executor_id, job.context.attempt,
                                                time.perf_counter() - job.received))
        except Exception as exc:  # the context is shut down (Ctrl-C during a roll-out): nobody to tell
            self.get_logger().error(f"could not publish the result of roll-out {job.msg.update}/"
                                    f"{job.msg.rollout}: {exc!r}")

    def _aborted(self) -> bool:
        """Whether an abort arrived since the current job began (a re-arm since then does not undo it)."""
        with self._lock:
            return self._aborts != self._job_aborts

    def _execute(self, job: _Job) -> None:
        m, request, context, task = job.msg, job.request, job.context, job.task
        ids = {"run_id": m.run_id, "update": int(m.update), "index": int(m.rollout)}
        with self._lock:
            armed, why = self._armed, self._disarm_reason
            self._job_aborts = self._aborts
        if not armed:
            self._refuse(m, f"executor is disarmed ({why}): publish std_msgs/Empty on "
                            f"{self.get_fully_qualified_name()}/rearm to accept roll-outs again")
            return
        try:
            # 1. The whole commanded trajectory, checked before anything moves.
            parameters = request.parameters()
            fine, k = integrate_at_rate(context.dmp, parameters, context.start, context.goal,
                                        self.p["control_rate"])
            violations = check_limits(fine.t, fine.y, fine.yd, self.joints, self.position_min,
                                      self.position_max, self.velocity_max)
            if violations:
                raise Refused("trajectory outside the joint limits, nothing sent: "
                              + "; ".join(str(v) for v in violations))
            # 2. The robot must be observable and commandable.
            self._joint_state_problem()
            self._controller_problem()
            # 3. Return to start, 4. operator, 5. fresh states once more right before the roll-out.
            self._return_to_start(context.start)
            if self.p["confirm_each_rollout"]:
                self._await_confirmation(job)
                self._return_to_start(context.start)
            self._joint_state_problem()
            if self._aborted():
                raise Failed(f"aborted before the roll-out started ({self._abort_reason})")
            latest = self._latest()
            start_error = float(np.max(np.abs(latest[1] - context.start)))
            # Record at least 1.5 DMP steps past the end: the cost needs the sample at t_N = T + dt.
            # The last point's velocity is sent as 0: a JointTrajectoryController with
            # allow_nonzero_velocity_at_trajectory_end: false (Jazzy's default) rejects anything else, and
            # the robot stops there anyway. The knots (hence the sampled positions) are unchanged.
            sent_v = fine.yd.copy()
            sent_v[-1] = 0.0
            t0, worst = self._move(fine.t, fine.y, sent_v, "the roll-out", tail=1.5 * context.dmp.config.dt)
        except Refused as exc:
            self._refuse(m, str(exc))
            return
        except Failed as exc:
            self.get_logger().error(f"roll-out {m.update}/{m.rollout} of run {m.run_id!r} FAILED: {exc}")
            self._publish(CoreResult(**ids, status="failed", message=str(exc)), job)
            return
        # 6. The cost of what the robot did.
        dt = context.dmp.config.dt
        n = context.dmp.config.n_steps
        query = t0 + np.arange(n + 1) * dt
        with self._lock:
            samples = list(self._samples)
        times = np.array([s[0] for s in samples])
        keep = (times >= query[0] - 0.5) & (times <= query[-1] + 0.5)
        chosen = [s for s, ok in zip(samples, keep, strict=True) if ok]
        try:
            positions = np.array([s[1] for s in chosen])
            has_v = all(s[2] is not None for s in chosen)
            velocities = np.array([s[2] for s in chosen]) if has_v else None
            measured, measured_v = resample(times[keep], positions, velocities, query)
            commanded = DMPTrajectory(t=fine.t[::k], y=fine.y[::k], yd=fine.yd[::k], ydd=fine.ydd[::k],
                                      forcing=fine.forcing[::k], x=fine.x[::k])
            states = STATE_BUILDERS[context.task](commanded, measured, dt,
                                                  None if measured_v is None else measured_v[0])
            terms = task.cost(states)
        except Exception as exc:
            self.get_logger().error(f"roll-out {m.update}/{m.rollout}: cost from measured states: {exc}")
            self._publish(CoreResult(**ids, status="failed", message=f"cost from measured states: {exc}"),
                          job)
            return
        measurements = {k_: float(v) for k_, v in terms.measurements.items()}
        measurements["hw_max_tracking_error"] = worst
        measurements["hw_start_error"] = start_error
        measurements["hw_rms_position_error"] = float(np.sqrt(np.mean((measured[:n] - commanded.y) ** 2)))
        result = CoreResult(
            **ids, status="ok", state_costs=np.asarray(terms.state_costs, float).reshape(-1),
            terminal_cost=float(terms.terminal_cost), measurements=measurements,
            trajectory=measured[:n] if context.return_trajectory else None,
        )
        self._done += 1
        self._publish(result, job)
        self.get_logger().info(
            f"roll-out {m.update}/{m.rollout} of run {m.run_id!r} done: cost "
            f"{float(np.sum(result.state_costs)) + result.terminal_cost:.4f}, max tracking error "
            f"{worst:.4f} rad")

    def install_stop_handlers(self) -> None:
        """Ctrl-C / SIGTERM while a roll-out runs: hold first, then stop as usual.

        rclpy's own handler shuts the context down at once, after which nothing can be published, so the
        controller would play the trajectory to its end. This handler (main thread only) sends the hold
        while the context is still valid, then shuts the context down itself, so that ``rclpy.spin`` returns
        (run_node's clean stop). It does not raise: Python runs a signal handler between any two bytecodes,
        also inside rclpy's conversion of a message being taken, where an exception becomes a pybind11
        error instead of a stop. A second signal while stopping is only logged.
        """
        def handler(signum: int, _frame: object) -> None:
            if self._stopping:
                self.get_logger().warning(f"signal {signum} while stopping: ignored")
                return
            self._stopping = True
            if self._busy:
                self.abort(f"executor stopped by signal {signum}")
                # The process ends right after this: its DDS writer must not go before the controller has
                # the hold (reliable QoS: wait until every subscriber acknowledged it, at most 1 s).
                if not self._command.wait_for_all_acked(RclpyDuration(seconds=1.0)):
                    self.get_logger().error("the hold trajectory was not acknowledged within 1 s")
            self.get_logger().info(f"stopping on signal {signum}")
            self.context.try_shutdown()

        self._stopping = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, handler)

    def close(self) -> None:
        """Stop the worker; a roll-out in progress is aborted (hold) first (called by run_node)."""
        if self._busy:
            self.abort("executor shutting down")
        self._stop.set()
        self._worker.join(timeout=5.0)


DESCRIPTION = (
    "Executor node for a real robot: integrates each roll-out's DMP, checks the joint limits, streams it as "
    "trajectory_msgs/JointTrajectory to a ros2_control JointTrajectoryController, scores the measured "
    "sensor_msgs/JointState. Operator topics: ~/abort, ~/rearm, ~/confirm (std_msgs/Empty), ~/confirm_prompt "
    "(std_msgs/String). See docs/hardware.md."
)


def main() -> int:
    # Diagnostics: `kill -USR1 <pid>` prints every thread's stack (worker and ROS callbacks) to stderr.
    faulthandler.register(signal.SIGUSR1, all_threads=True)

    def make() -> HardwareExecutorNode:
        node = HardwareExecutorNode()
        node.install_stop_handlers()
        return node

    return run_node(make, "pi2_ros hardware_executor", DESCRIPTION, PARAMS)


if __name__ == "__main__":
    raise SystemExit(main())
