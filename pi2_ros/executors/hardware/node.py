"""``ros2 run pi2_ros hardware_executor``: roll-outs on a robot, through the standard ros2_control topics.

It serves roll-out requests like the simulated executors (same request/result/heartbeat contract,
``kind="hardware"``), but each roll-out moves a robot: ``trajectory_msgs/JointTrajectory`` out to a
JointTrajectoryController, ``sensor_msgs/JointState`` in; the roll-out's steps are in :mod:`.rollout`, the
limits in :mod:`.motion`, arming and aborts in :mod:`.safety`.

It obeys only its operator: it serves only requests addressed to its own executor id, for the one task
(and task parameters) it was started with; it is armed, and a roll-out is given its go-ahead, only from its
own terminal (:mod:`.console`); anyone may abort it.

Threading, deliberately: every ROS callback (requests, joint states, abort, heartbeat) runs on the node's
single-threaded executor and returns at once; the roll-outs run one at a time on a worker thread fed by a
queue, which only waits on events and the joint-state buffer; the console reads the terminal on a thread of
its own. So an abort is handled while a roll-out runs, and the hold is published from the abort callback
itself, not by the worker.

Wiring to a real robot, the parameters and a checklist: docs/hardware.md.
"""

from __future__ import annotations

import faulthandler
import json
import os
import queue
import signal
import socket
import threading
import time

import numpy as np
from builtin_interfaces.msg import Duration, Time
from rclpy.duration import Duration as RclpyDuration
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pi2_msgs.msg import ExecutorStatus, RolloutRequest
from pi2_ros import contract
from pi2_ros.contract import CONTRACT_VERSION, ContractError
from pi2_ros.core.task import RolloutResult, scores_joint_states
from pi2_ros.executors.hardware.console import OperatorConsole
from pi2_ros.executors.hardware.joint_states import JointStateBuffer
from pi2_ros.executors.hardware.motion import JointLimits
from pi2_ros.executors.hardware.rollout import Job, RolloutRunner
from pi2_ros.executors.hardware.safety import Safety
from pi2_ros.node_main import run_node
from pi2_ros.parameters import Param, ParameterError, declare_all
from pi2_ros.rollout_endpoint import RolloutEndpoint
from pi2_ros.signing import KEY_FILE_PARAM, KeyFileError, load_key
from pi2_ros.tasks import make_task
from pi2_ros.topics import STATUS, STATUS_QOS

__all__ = ["PARAMS", "HardwareExecutorNode", "main"]

PARAMS = [
    Param("executor_id", "", "unique id of this executor; empty: <node name>_<host>_<pid>"),
    Param("heartbeat_period", 0.5, "seconds between two ExecutorStatus messages", low=0.01, high=60.0),
    KEY_FILE_PARAM,
    Param("task", "viapoint", "the task this executor runs (it must score measured joint states)"),
    Param("task_params", '{"n_dofs": 2}', "the task's parameters (JSON object): requests for other "
          "parameters are refused before anything is built for them"),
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
    Param("confirm_each_rollout", False, "before each roll-out, wait at its start for the operator to type "
          "'go CODE' at the executor's console"),
    Param("confirm_timeout", 30.0, "refuse the roll-out when no go-ahead comes within this [s]",
          low=0.0, high=86400.0),
    Param("abort_topic", "/pi2/abort", "std_msgs/Empty that aborts (besides ~/abort); empty: ~/abort only"),
    Param("armed_on_start", False, "true: roll-outs move the robot as soon as the node runs; false: the "
          "operator arms it at its console ('arm CODE')"),
    Param("hold_time", 0.05, "time_from_start of the hold-position point sent on abort or stop [s]",
          low=0.0, high=5.0),
]

#: Commands: like a JointTrajectoryController's subscription (system default QoS: reliable, volatile).
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Joint states: best effort matches both reliable (joint_state_broadcaster) and best-effort publishers.
JOINT_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.BEST_EFFORT)
OPERATOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Topics that arm or confirm a robot for whoever publishes on them; they are listened to only to say so.
REFUSED_OPERATOR_TOPICS = ("~/arm", "~/rearm", "~/confirm")
#: A request's task_params longer than this is refused unread.
MAX_TASK_PARAMS = 4096


def _ros_time(seconds: float) -> tuple[int, int]:
    ns = round(seconds * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


class HardwareExecutorNode(Node):
    """Executes roll-outs on a robot behind a JointTrajectoryController (see module docstring)."""

    def __init__(self, node_name: str = "hardware_executor") -> None:
        super().__init__(node_name)
        p = self.p = declare_all(self, PARAMS)
        try:
            self.limits = JointLimits.from_lists(p["joint_names"], p["position_min"], p["position_max"],
                                                 p["velocity_max"])
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc
        self.joints = list(self.limits.joints)
        self.task_name, self.task_params, self.task = self._task(p["task"], p["task_params"])
        self.executor_id = p["executor_id"] or f"{node_name}_{socket.gethostname()}_{os.getpid()}"
        self.heartbeat_period = p["heartbeat_period"]
        try:
            self._key = load_key(p["key_file"])
        except KeyFileError as exc:
            raise ParameterError(f"parameter 'key_file': {exc}") from exc
        self.safety = Safety(armed=bool(p["armed_on_start"]))
        self.states = JointStateBuffer(self.joints, p["joint_states_topic"])
        self._jobs: queue.Queue[Job] = queue.Queue()
        self._stop = threading.Event()
        self._busy = False
        self._active: Job | None = None  # the roll-out the worker runs
        self._duration = 0.0  # measured seconds per roll-out (exponential average of the OK ones)
        self._done = 0
        self._ignored = {"not addressed to this executor": 0, "operator topic": 0}  # counts, for the log
        self._seen: dict[str, bool | None] = {"states": None, "controller": None}
        self._stopping = False
        self._definitions = contract.DmpDefinitions()

        self._status = self.create_publisher(ExecutorStatus, STATUS, STATUS_QOS)
        self._announcing = threading.Lock()
        self._command = self.create_publisher(JointTrajectory, p["trajectory_topic"], COMMAND_QOS)
        # Requests arrive single or batched; each result goes out alone when its movement is done.
        self._results = RolloutEndpoint(self, self._on_request, self.executor_id, self._key)
        self.create_subscription(JointState, p["joint_states_topic"], self._on_joint_state, JOINT_STATE_QOS)
        self.create_subscription(Empty, "~/abort", lambda _m: self.abort("abort on ~/abort"), OPERATOR_QOS)
        if p["abort_topic"]:
            self.create_subscription(Empty, p["abort_topic"],
                                     lambda _m: self.abort(f"abort on {p['abort_topic']}"), OPERATOR_QOS)
        for topic in map(self.resolve_topic_name, REFUSED_OPERATOR_TOPICS):
            self.create_subscription(Empty, topic, lambda _m, t=topic: self._refuse_operator_topic(t),
                                     OPERATOR_QOS)
        self.console = OperatorConsole(self.safety, self.abort, self._describe, node_name,
                                       on_closed=self._console_closed)
        self.runner = RolloutRunner(p, self.limits, self.states, self, self.safety, self.console.show,
                                    self.get_logger(), self.get_fully_qualified_name())
        self.create_timer(self.heartbeat_period, self._heartbeat)
        self._worker = threading.Thread(target=self._work, name="hardware_executor_worker", daemon=True)
        self._worker.start()
        self._announce()
        self.get_logger().info(
            f"executor {self.executor_id} ready for task {self.task_name} {self.task_params}: joints "
            f"{self.joints}, commands on {p['trajectory_topic']}, states from {p['joint_states_topic']}, "
            f"{'ARMED' if self.safety.armed else 'not armed (arm it at this console)'}")
        self.console.start()
        self.console.arm_prompt()

    @staticmethod
    def _task(name: str, params_text: str) -> tuple[str, dict, object]:
        """The one task this executor runs, built once from its own parameters."""
        try:
            params = json.loads(params_text)
            if not isinstance(params, dict):
                raise ValueError("not a JSON object")
        except ValueError as exc:
            raise ParameterError(f"parameter 'task_params' = {params_text!r}: {exc}") from exc
        try:
            task = make_task(name, params)
        except ValueError as exc:
            raise ParameterError(f"parameter 'task' / 'task_params': {exc}") from exc
        if not scores_joint_states(task):
            raise ParameterError(f"parameter 'task': {name!r} cannot run on hardware: only tasks that score "
                                 "measured joint states (Task.cost_from_joint_states) can")
        return name, params, task

    # --- the robot, as the roll-out runner sees it (rollout.Robot) ------------------------------------

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def send(self, t: np.ndarray, y: np.ndarray, yd: np.ndarray | None, stamp: float) -> None:
        m = JointTrajectory(joint_names=self.joints)
        if stamp > 0:
            m.header.stamp = Time(sec=_ros_time(stamp)[0], nanosec=_ros_time(stamp)[1])
        send_v = yd is not None and self.p["send_velocities"]
        for i in range(len(t)):
            sec, nanosec = _ros_time(float(t[i]))
            point = JointTrajectoryPoint(positions=y[i].tolist(),
                                         time_from_start=Duration(sec=sec, nanosec=nanosec))
            if send_v:
                point.velocities = yd[i].tolist()
            m.points.append(point)
        self._command.publish(m)

    def hold(self) -> None:
        """Hold at the latest measured position: one point, zero velocity, ``hold_time`` from now."""
        latest = self.states.latest()
        try:
            if latest is None:
                # Nothing measured: an empty trajectory makes a JointTrajectoryController hold where it is.
                self._command.publish(JointTrajectory(joint_names=self.joints))
                return
            at = latest[1][None, :]
            self.send(np.array([self.p["hold_time"]]), at, np.zeros_like(at), 0.0)
        except Exception as exc:  # e.g. the context is already shut down (Ctrl-C): say so, do not crash
            self.get_logger().error(f"could not send the hold trajectory: {exc!r}")

    def controller_connected(self) -> bool:
        return self._command.get_subscription_count() > 0

    # --- callbacks (all return at once) ---------------------------------------------------------------

    def _heartbeat(self) -> None:
        self._log_connections()
        self._announce()

    def _announce(self) -> None:
        """Publish the ExecutorStatus: periodically, and at once when a roll-out starts (from the worker)."""
        active = self._active
        m = ExecutorStatus(
            contract_version=CONTRACT_VERSION, executor_id=self.executor_id, tasks=[self.task_name],
            kind="hardware", host=socket.gethostname(), pid=os.getpid(),
            state=ExecutorStatus.STATE_BUSY if self._busy else ExecutorStatus.STATE_IDLE,
            queued=self._jobs.qsize(), rollouts_done=self._done, heartbeat_period=self.heartbeat_period,
            serial=True, expected_rollout_duration=self._duration,
            awaiting_operator=self.safety.waiting_for_confirmation, armed=self.safety.armed,
            key_id=self._key.key_id,
        )
        if active is not None:
            m.active_run_id = active.request.run_id
            m.active_update, m.active_rollout = int(active.request.update), int(active.request.index)
        try:
            with self._announcing:  # timer and worker: stamps leave in order (the learner drops an older one)
                m.stamp = self.get_clock().now().to_msg()
                self._status.publish(self._key.sign(m))
        except Exception as exc:  # the context is shut down (Ctrl-C): nobody to tell
            self.get_logger().error(f"could not publish the executor status: {exc!r}")

    def _log_connections(self) -> None:
        """Log when the controller and the joint states come and go (an operator's, and the tests', cue)."""
        problem = self.states.problem(self.now(), time.monotonic(), self.p["joint_state_timeout"])
        seen = {"controller": self.controller_connected(), "states": problem is None}
        log = self.get_logger()
        # (rclpy: one call site, one severity -- hence the separate calls)
        if seen["controller"] != self._seen["controller"]:
            if seen["controller"]:
                log.info(f"controller connected on {self.p['trajectory_topic']}")
            else:
                log.warning(f"no controller subscribed to {self.p['trajectory_topic']}")
        if seen["states"] != self._seen["states"]:
            if seen["states"]:
                log.info(f"joint states ok on {self.p['joint_states_topic']}")
            else:
                log.warning(f"joint states not usable on {self.p['joint_states_topic']}")
        self._seen = seen

    def _on_joint_state(self, m: JointState) -> None:
        self.states.add(m.name, m.position, m.velocity, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                        time.monotonic(), self.now())

    def abort(self, why: str) -> None:
        """Stop at once: hold where the robot is, disarm, fail the roll-out in flight."""
        self.safety.abort(why)
        self.hold()
        self.get_logger().error(f"ABORT ({why}): holding position; roll-outs refused until the operator "
                                "arms the executor at its console")
        self.console.arm_prompt()

    def _describe(self) -> str:
        armed = "ARMED" if self.safety.armed else f"DISARMED ({self.safety.disarm_reason})"
        states = self.states.problem(self.now(), time.monotonic(), self.p["joint_state_timeout"]) or "ok"
        return (f"{armed}; {'busy' if self._busy else 'idle'}, {self._jobs.qsize()} queued, {self._done} "
                f"done; joint states: {states}")

    def _console_closed(self) -> None:
        self.get_logger().warning("the operator console (standard input) is closed: this executor can no "
                                  "longer be armed or given a go-ahead; run it in a terminal")

    def _count_ignored(self, what: str, text: str) -> None:
        """Log the first ignored message of a kind, then every 100th (a flood must not flood the log)."""
        n = self._ignored[what] = self._ignored[what] + 1
        if n == 1 or n % 100 == 0:
            self.get_logger().warning(f"{text} ({n} so far)")

    def _refuse_operator_topic(self, topic: str) -> None:
        self._count_ignored("operator topic", f"ignored a message on {topic}: anyone on the ROS domain can "
                            "publish there; this executor is armed and confirmed only at its own console")

    def _precheck(self, m: RolloutRequest) -> str | None:
        """Why a request addressed here cannot be this executor's task, judged on the message's own small
        fields before anything is decoded or built for it (None: go on)."""
        if m.task != self.task_name:
            return f"this executor runs task {self.task_name!r}, not {m.task[:64]!r}"
        if len(m.task_params) > MAX_TASK_PARAMS:
            return f"task_params of {len(m.task_params)} characters (this executor takes {MAX_TASK_PARAMS})"
        try:
            params = json.loads(m.task_params or "{}")
        except ValueError:
            params = None
        if params != self.task_params:
            return (f"this executor runs {self.task_name} with task_params {json.dumps(self.task_params)}, "
                    f"not {m.task_params[:200]}")
        cfg = self.task.dmp_config
        if (m.dmp.n_dofs, m.dmp.n_bases) != (cfg.n_dofs, cfg.n_bases) or cfg.n_dofs != len(self.joints):
            return (f"the DMP has {m.dmp.n_dofs} DOFs x {m.dmp.n_bases} bases; this executor drives "
                    f"{len(self.joints)} joints {self.joints} with the task's {cfg.n_dofs} x {cfg.n_bases}")
        return None

    def _on_request(self, m: RolloutRequest) -> None:
        """Queue a request meant for this executor (its result is published when it has run)."""
        if m.executor_id != self.executor_id:
            if not m.executor_id:  # "any executor": never a robot
                self._count_ignored("not addressed to this executor", "ignored roll-out requests addressed "
                                    "to any executor: a robot serves only requests addressed to "
                                    f"{self.executor_id!r}")
            return
        problem = self._precheck(m)
        if problem is not None:
            self._refuse(m, problem)
            return
        try:
            request, context, task = contract.accept_request(
                m, [self.task_name], lambda _name, _params: self.task, self._definitions)
        except ContractError as exc:
            self._refuse(m, str(exc))
            return
        self._jobs.put(Job(request, context.task, task, context.dmp, context.start, context.goal,
                           context.return_trajectory, time.perf_counter(), m))

    def _refuse(self, m: RolloutRequest, reason: str) -> None:
        self.get_logger().warning(f"refused roll-out {m.update}/{m.rollout} of run {m.run_id!r}: {reason}")
        self._results.publish(contract.refused_result(m, self.executor_id, reason))

    # --- the worker -----------------------------------------------------------------------------------

    def _work(self) -> None:
        while not self._stop.is_set():
            try:
                job = self._jobs.get(timeout=0.1)
            except queue.Empty:
                continue
            self._busy = True
            self._active = job
            self._announce()  # "started": the learner times this roll-out from now
            started = time.monotonic()
            try:
                result = self.runner.run(job)
            except Exception as exc:  # never let the worker die: report and carry on
                self.get_logger().error(f"roll-out {job.tag} crashed: {exc!r}")
                self.hold()
                r = job.request
                result = RolloutResult(r.run_id, r.update, r.index, "failed",
                                       f"executor error: {type(exc).__name__}: {exc}")
            finally:
                self._busy = False
                self._active = None
            if result.ok:
                took = time.monotonic() - started
                self._duration = took if self._duration == 0.0 else 0.7 * self._duration + 0.3 * took
            self._finish(job, result)

    def _finish(self, job: Job, result: RolloutResult) -> None:
        log = self.get_logger()
        if result.status == "refused":
            self._refuse(job.message, result.message)
            return
        if result.ok:
            self._done += 1
            log.info(f"roll-out {job.tag} done: cost "
                     f"{float(np.sum(result.state_costs)) + result.terminal_cost:.4f}, max tracking error "
                     f"{result.measurements['hw_max_tracking_error']:.4f} rad")
        elif not result.message.startswith("cost from measured states"):
            log.error(f"roll-out {job.tag} FAILED: {result.message}")
        try:
            self._results.publish(contract.result_to_msg(result, self.executor_id, job.message.attempt,
                                                time.perf_counter() - job.received))
        except Exception as exc:  # the context is shut down (Ctrl-C during a roll-out): nobody to tell
            log.error(f"could not publish the result of roll-out {job.tag}: {exc!r}")

    def install_stop_handlers(self) -> None:
        """Ctrl-C / SIGTERM while a roll-out runs: hold first, then stop as usual.

        rclpy's own handler shuts the context down at once, after which nothing can be published, so the
        controller would play the trajectory to its end. This handler (main thread only) starts a thread that
        sends the hold while the context is still valid, then shuts the context down, so that ``rclpy.spin``
        returns (run_node's clean stop). The work is not done in the handler's frame: Python runs a handler
        between any two bytecodes of the main thread, which spins the node, so it may have interrupted code
        holding a lock the stop needs (the joint-state buffer's in a state callback, the non-reentrant lock of
        ``Context.ok()`` in the spin loop): taken there, it deadlocks. Nor does it raise: inside rclpy's
        conversion of a message being taken an exception becomes a pybind11 error instead of a stop. A
        second signal while stopping is only logged.
        """
        def stop(signum: int) -> None:
            if self._busy:
                self.abort(f"executor stopped by signal {signum}")
                # The process ends right after this: its DDS writer must not go before the controller has
                # the hold (reliable QoS: wait until every subscriber acknowledged it, at most 1 s).
                if not self._command.wait_for_all_acked(RclpyDuration(seconds=1.0)):
                    self.get_logger().error("the hold trajectory was not acknowledged within 1 s")
            self.get_logger().info(f"stopping on signal {signum}")
            self.context.try_shutdown()

        def handler(signum: int, _frame: object) -> None:
            if self._stopping:
                threading.Thread(target=lambda: self.get_logger().warning(
                    f"signal {signum} while stopping: ignored"), daemon=True).start()
                return
            self._stopping = True
            threading.Thread(target=stop, args=(signum,), name="stop_on_signal", daemon=True).start()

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
    "sensor_msgs/JointState. Abort: std_msgs/Empty on ~/abort or abort_topic, or 'abort' at this console; "
    "armed ('arm CODE') and given go-aheads ('go CODE') only at this console. See docs/hardware.md."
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
