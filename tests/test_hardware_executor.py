"""The hardware executor against the fake robot: standard JointTrajectory out, JointState in, safety first.

Each ROS test starts its own processes (``python -m pi2_ros.fake_robot`` playing a ros2_control
JointTrajectoryController + joint_state_broadcaster, ``python -m pi2_ros.executors.hardware.node``), both
configured by the shipped example pi2_ros/config/hardware_viapoint.yaml, and an in-process "operator" node
that sends requests, watches the trajectory topic (what the fake receives), the joint states and results,
and publishes abort / re-arm / confirm. Readiness is waited for on the graph and on the executor's log
lines ("controller connected", "joint states ok"), never with a fixed sleep.

Tolerance of the end-to-end cost check: the fake tracks the commanded trajectory perfectly (lag 0) and
interpolates it with the controller's cubic Hermite segments, publishing at 250 Hz with exact velocities;
the executor resamples those joint states onto the DMP grid (cubic Hermite), so the measured positions at
the grid points equal the commanded ones up to the resampling error (~1e-6 rad here), and
:func:`measured_derivatives` then gives back the simulated accelerations exactly except at the last sample
(where the robot decelerates into the hold). Offline, on this task, that put the total state cost within
6e-5 relative of the simulated one (the via-point term dominates; the acceleration term within 1.5 %).
The tests allow 1e-3 relative on the total and 5 % on the acceleration term.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rcl_interfaces.msg import Log  # noqa: E402
from rosnodes import SpinningNode  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Empty  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from pi2_msgs.msg import RolloutResult  # noqa: E402
from pi2_ros.contract import RequestContext, request_to_msg  # noqa: E402
from pi2_ros.core.measured import measured_derivatives  # noqa: E402
from pi2_ros.core.task import RolloutRequest as CoreRequest  # noqa: E402
from pi2_ros.core.task import run_rollout  # noqa: E402
from pi2_ros.executors.hardware.node import COMMAND_QOS, JOINT_STATE_QOS, OPERATOR_QOS  # noqa: E402
from pi2_ros.processes import NodeProcess  # noqa: E402
from pi2_ros.signing import load_key  # noqa: E402
from pi2_ros.tasks import make_task  # noqa: E402
from pi2_ros.topics import REQUESTS, RESULTS, WORK_QOS  # noqa: E402

HW = "pi2_ros.executors.hardware.node"
REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "pi2_ros" / "config" / "hardware_viapoint.yaml"
TRAJ = "/joint_trajectory_controller/joint_trajectory"
EXE = "/hardware_executor"
PARAMS_2DOF = {"n_dofs": 2}
ENV = {"RCUTILS_LOGGING_BUFFERED_STREAM": "0", "PYTHONUNBUFFERED": "1"}
OK, FAILED, REFUSED = RolloutResult.STATUS_OK, RolloutResult.STATUS_FAILED, RolloutResult.STATUS_REFUSED
# Requests name this executor and results are matched on it and the run id, so that an executor of a
# concurrent run that happens to share the ROS domain can neither take nor answer them.
EXECUTOR_ID = f"hwtest_{os.getpid()}_{uuid.uuid4().hex[:8]}"
RUN_ID = EXECUTOR_ID


def _node_process(name: str, module: str, tmp_path: Path, *params: str) -> NodeProcess:
    """A node from the shipped parameter file; the hardware executor armed at start (unless ``params`` say
    otherwise: the last value of a parameter wins) and with a pipe as its console's keyboard."""
    argv = [sys.executable, "-m", module, "--ros-args", "--params-file", str(CONFIG)]
    if module == HW:
        # On a test machine whose cores are shared by several suites, a node can be starved of the CPU for
        # longer than the shipped 0.5 s; joint-state freshness itself is tested with its own timeouts.
        params = (f"executor_id:={EXECUTOR_ID}", "joint_state_timeout:=2.0", "armed_on_start:=true", *params)
    for p in params:
        argv += ["-p", p]
    return NodeProcess(name, argv, log_path=tmp_path / f"{name}.log", env=ENV, stdin=module == HW)


def _codes(executor: NodeProcess, command: str) -> list[str]:
    """The one-time codes the executor showed its operator for ``command`` ("arm" or "go"), in order."""
    return re.findall(rf"type:  {command} (\d{{4}})", executor.output())


def _task_params(params: dict) -> str:
    return f"task_params:='{json.dumps(params)}'"  # quoted: YAML would read a mapping


def _request(task_params: dict, rollout: int, theta: np.ndarray | None = None, eps: np.ndarray | None = None,
             return_trajectory: bool = False):
    """(message, core request, task) for a via-point roll-out."""
    task = make_task("viapoint", task_params)
    theta = task.initial_theta() if theta is None else theta
    eps = np.zeros((task.dmp_config.n_steps, *theta.shape)) if eps is None else eps
    core = CoreRequest(run_id=RUN_ID, update=0, index=rollout, theta=theta, eps=eps)
    ctx = RequestContext(task="viapoint", task_params=task_params, dmp=task.dmp(), start=task.start,
                         goal=task.goal, executor_id=EXECUTOR_ID, return_trajectory=return_trajectory)
    return request_to_msg(core, ctx), core, task


class Operator(SpinningNode):
    """The test's node: requests, results, what is sent to the controller, joint states, operator topics."""

    def __init__(self, context) -> None:
        super().__init__("hw_test_operator", context)
        self.results: list[RolloutResult] = []
        self.trajectories: list[JointTrajectory] = []
        self.states: list[tuple[float, np.ndarray]] = []
        self.watched: list[NodeProcess] = []  # executor processes to diagnose when a result is missing
        n = self.node
        self.requests = n.create_publisher(type(_request(PARAMS_2DOF, 0)[0]), REQUESTS, WORK_QOS)
        self.abort_pub = n.create_publisher(Empty, "/pi2/abort", OPERATOR_QOS)
        self.state_pub = n.create_publisher(JointState, "/joint_states", COMMAND_QOS)
        self.result_sub = n.create_subscription(RolloutResult, RESULTS, self._on_result, WORK_QOS)
        self.traj_sub = n.create_subscription(JointTrajectory, TRAJ, self.trajectories.append, COMMAND_QOS)
        self.state_sub = n.create_subscription(JointState, "/joint_states", self._on_state, JOINT_STATE_QOS)

    def _on_result(self, m: RolloutResult) -> None:
        if m.run_id == RUN_ID and m.executor_id == EXECUTOR_ID:
            self.results.append(m)

    def _on_state(self, m: JointState) -> None:
        self.states.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, np.array(m.position)))

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def wait_for_executor(self, executor: NodeProcess, robot: NodeProcess | None = None) -> None:
        """The graph is connected both ways and the executor says it sees the controller and joint states.
        From then on ``executor`` is the one diagnosed when a result is missing."""
        self.watched[:] = [executor]
        pubs = [self.requests, self.abort_pub]
        # Counts alone could be met by another run's nodes sharing the domain: ask for our executor by name.
        n = self.node
        ours = lambda infos: any(i.node_name == "hardware_executor" for i in infos)  # noqa: E731
        ok = self.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs)
                             and self.result_sub.get_publisher_count() >= 1
                             and self.traj_sub.get_publisher_count() >= 1
                             and ours(n.get_subscriptions_info_by_topic(REQUESTS))
                             and ours(n.get_subscriptions_info_by_topic("/pi2/abort"))
                             and ours(n.get_publishers_info_by_topic(RESULTS)), 30)
        assert ok, f"executor never connected\n{executor.output()}"
        if robot is not None:
            for text in ("controller connected", "joint states ok"):
                assert self.spin_until(lambda t=text: t in executor.output(), 30), executor.output()
            # ... and this node hears the robot too (its own discovery can take seconds longer).
            assert self.spin_until(lambda: len(self.states) > 5, 30), robot.output()

    def send(self, message) -> None:
        self.requests.publish(load_key().sign(message))  # as the learner does, holding the run key

    def result(self, rollout: int, timeout: float = 20.0) -> RolloutResult:
        found = lambda: [r for r in self.results if r.rollout == rollout]  # noqa: E731
        if not self.spin_until(lambda: found(), timeout):
            for proc in self.watched:  # the executor prints every thread's stack on SIGUSR1
                proc.signal_group(signal.SIGUSR1)
            time.sleep(1.0)
            logs = "\n".join(p.output() for p in self.watched)
            raise AssertionError(f"no result for roll-out {rollout}\n{logs}")
        return found()[0]


@pytest.fixture
def operator(ros_context):
    op = Operator(ros_context)
    try:
        yield op
    finally:
        op.close()


def _received(robot: NodeProcess) -> int:
    """Trajectories the fake robot logged as received (what the controller got)."""
    return robot.output().count("received trajectory #")


def _stop_all(*procs: NodeProcess) -> None:
    codes = [p.stop() for p in procs]
    assert codes == [0] * len(procs), "\n".join(p.output() for p in procs)


def _duration(m: JointTrajectory) -> float:
    d = m.points[-1].time_from_start
    return d.sec + d.nanosec * 1e-9


# --- unit tests of the pure parts -----------------------------------------------------------------------


def test_fake_robot_samples_like_a_joint_trajectory_controller():
    from pi2_ros.fake_robot import Segmented

    t = np.array([1.0, 2.0, 4.0])
    q = np.array([[0.0], [1.0], [1.0]])
    linear = Segmented(t, q, None)
    assert linear.sample(0.5)[0][0] == 0.0 and linear.sample(5.0)[1][0] == 0.0  # hold before / after
    pos, vel = linear.sample(1.5)
    assert pos[0] == pytest.approx(0.5) and vel[0] == pytest.approx(1.0)
    cubic = Segmented(t, q, np.array([[0.0], [0.0], [0.0]]))
    pos, vel = cubic.sample(1.5)
    assert pos[0] == pytest.approx(0.5) and vel[0] == pytest.approx(1.5)  # smoothstep: peak 1.5 / s
    assert cubic.sample(1.999999)[0][0] == pytest.approx(1.0, abs=1e-5)
    assert cubic.sample(3.0)[0][0] == pytest.approx(1.0) and cubic.sample(3.0)[1][0] == pytest.approx(0.0)


def test_help_and_bad_parameters(tmp_path):
    for module in (HW, "pi2_ros.fake_robot"):
        out = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True,
                             timeout=60)
        assert out.returncode == 0, out.stderr
        assert "joint_names" in out.stdout and "trajectory_topic" in out.stdout
    out = subprocess.run([sys.executable, "-m", HW, "--help"], capture_output=True,
                         text=True, timeout=60).stdout
    for name in ("velocity_max", "joint_state_timeout", "confirm_each_rollout", "abort_topic",
                 "return_velocity", "start_tolerance"):
        assert name in out
    # What `ros2 run pi2_ros hardware_executor` resolves to: <prefix>/lib/pi2_ros/hardware_executor.
    wrapper = Path(sys.prefix) / "lib" / "pi2_ros" / "hardware_executor"
    if wrapper.exists():
        out = subprocess.run([str(wrapper), "--help"], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0 and "abort_topic" in out.stdout, out.stderr
    bad = subprocess.run([sys.executable, "-m", HW, "--ros-args", "--params-file",
                          str(CONFIG), "-p", "velocity_max:=[1.0]"], capture_output=True, text=True,
                         timeout=60, env={**os.environ, **ENV})
    assert bad.returncode == 2, bad.stderr
    assert "velocity_max" in bad.stderr


# --- against the fake robot -----------------------------------------------------------------------------


def test_rollouts_end_to_end_with_return_to_start_limits_and_malformed(tmp_path, operator):
    robot = _node_process("fake_robot", "pi2_ros.fake_robot", tmp_path)
    executor = _node_process("hardware_executor", HW, tmp_path,
                             "return_velocity:=4.0", "return_min_duration:=0.3")
    try:
        operator.wait_for_executor(executor, robot)

        # 1. The noiseless roll-out from the start: one trajectory, measured cost ~ simulated cost.
        msg, core, task = _request(PARAMS_2DOF, 0, return_trajectory=True)
        operator.send(msg)
        r = operator.result(0)
        assert r.status == OK, r.message
        assert len(operator.trajectories) == 1 and _received(robot) == 1  # already at the start: no return
        sent = operator.trajectories[0]
        assert list(sent.joint_names) == ["joint1", "joint2"] and len(sent.points) == 51
        assert sent.header.stamp.sec > 0 and abs(_duration(sent) - 0.5) < 1e-9
        sim = run_rollout(task, core)
        _assert_close_to_simulation(r, sim)
        measured = np.asarray(r.trajectory).reshape(51, 2)
        # Resampling rounds the velocity kink where the controller stops into the hold at the end (~2e-4 rad).
        np.testing.assert_allclose(measured, task.simulate(core.parameters()).y, atol=5e-4)

        # 2. A noisy roll-out: first a slow return to the start, then the roll-out; cost ~ simulated.
        rng = np.random.default_rng(3)
        eps = np.broadcast_to(rng.normal(0.0, 20.0, (2, 10)), (51, 2, 10)).copy()
        msg, core, task = _request(PARAMS_2DOF, 1, eps=eps)
        operator.send(msg)
        r = operator.result(1)
        assert r.status == OK, r.message
        assert len(operator.trajectories) == 3 and _received(robot) == 3
        back = operator.trajectories[1]
        assert np.allclose(back.points[-1].positions, task.start)
        assert np.allclose(back.points[-1].velocities, 0)
        assert np.allclose(back.points[0].positions, operator.trajectories[0].points[-1].positions, atol=1e-2)
        v = np.array([p.velocities for p in back.points])
        assert np.max(np.abs(v)) <= 4.0 + 1e-9 and _duration(back) >= 0.3
        _assert_close_to_simulation(r, run_rollout(task, core))
        values = dict(zip(r.measurement_names, r.measurement_values, strict=True))
        assert values["hw_start_error"] <= 0.01 and values["hw_max_tracking_error"] < 0.2

        # 3. Refused before anything is sent: malformed; position limit; velocity limit; another task's
        #    parameters (10^12 DOFs: refused unbuilt); a DMP of 10^9 DOFs (refused unread).
        n_sent = len(operator.trajectories)
        bad, _, _ = _request(PARAMS_2DOF, 2)
        bad.contract_version = 99
        operator.send(bad)
        assert operator.result(2).status == REFUSED and "contract version" in operator.result(2).message

        theta = make_task("viapoint", PARAMS_2DOF).initial_theta()
        theta[1, 3:] += 1500.0  # pushes joint2 past its 2.2 rad limit
        msg, core, task = _request(PARAMS_2DOF, 3, theta=theta)
        assert task.simulate(core.parameters()).y[:, 1].max() > 2.2
        operator.send(msg)
        r = operator.result(3)
        assert r.status == REFUSED and "joint 'joint2' position" in r.message and "nothing sent" in r.message

        theta = make_task("viapoint", PARAMS_2DOF).initial_theta()
        theta[1, ::2] += 800.0  # joint2 oscillates at up to 12 rad/s within its position limits
        theta[1, 1::2] -= 800.0
        msg, core, task = _request(PARAMS_2DOF, 4, theta=theta)
        states = task.simulate(core.parameters())
        assert states.y.max() < 2.2 and states.y.min() > -0.5 and np.abs(states.yd).max() > 8.0
        operator.send(msg)
        r = operator.result(4)
        assert r.status == REFUSED and "velocity" in r.message and "position" not in r.message, r.message

        huge, _, _ = _request(PARAMS_2DOF, 6)
        huge.task_params = json.dumps({"n_dofs": 10**12})
        operator.send(huge)
        r = operator.result(6)
        assert r.status == REFUSED and "task_params" in r.message and "10000000" in r.message, r.message
        huge, _, _ = _request(PARAMS_2DOF, 7)
        huge.dmp.n_dofs = 10**9
        operator.send(huge)
        r = operator.result(7)
        # refused by the contract's bounds before the executor sees it (docs/security.md)
        assert r.status == REFUSED and "n_dofs = 1000000000 is beyond the bound" in r.message, r.message
        operator.spin_for(0.3)
        assert len(operator.trajectories) == n_sent and _received(robot) == n_sent, "a refused roll-out moved"

        # 4. ... and it keeps serving; a request addressed to any executor (or another) is not its business.
        anyone, _, _ = _request(PARAMS_2DOF, 8)
        anyone.executor_id = ""
        operator.send(anyone)
        msg, core, task = _request(PARAMS_2DOF, 5)
        operator.send(msg)
        r = operator.result(5)
        assert not [m for m in operator.results if m.rollout == 8]  # served in order: 8 would be answered
        assert "ignored roll-out requests addressed to any executor" in executor.output()
        assert r.status == OK, r.message
        _assert_close_to_simulation(r, run_rollout(task, core))
    finally:
        _stop_all(executor, robot)


def _assert_close_to_simulation(r: RolloutResult, sim, acceleration: bool = True) -> None:
    """The measured cost is the simulated one (module docstring); ``acceleration``: its acceleration term
    too (on a slow roll-out the measured stop into the hold is a large part of that small term)."""
    q, q_sim = np.asarray(r.state_costs), sim.state_costs
    assert q.shape == q_sim.shape
    assert abs(q.sum() - q_sim.sum()) <= 1e-3 * q_sim.sum(), (q.sum(), q_sim.sum())
    values = dict(zip(r.measurement_names, r.measurement_values, strict=True))
    if acceleration:
        assert abs(values["acc_cost"] - sim.measurements["acc_cost"]) <= 0.05 * sim.measurements["acc_cost"]
    assert abs(values["via_error"] - sim.measurements["via_error"]) <= 1e-4


SLOW = {"n_dofs": 2, "duration": 3.0}


def test_abort_stops_motion_and_refuses_until_armed_at_the_console(tmp_path, operator):
    robot = _node_process("fake_robot", "pi2_ros.fake_robot", tmp_path)
    executor = _node_process("hardware_executor", HW, tmp_path, _task_params(SLOW),
                             "return_velocity:=4.0", "return_min_duration:=0.3")
    try:
        operator.wait_for_executor(executor, robot)
        msg, _, task = _request(SLOW, 0)
        operator.send(msg)
        # Abort once the robot is well on its way (joint2 past 0.1 rad of the 3 s roll-out's 1.57), judged
        # by the robot's own joint states: on a loaded machine the controller may start late.
        assert operator.spin_until(lambda: len(operator.trajectories) == 1, 10)
        clock = operator.node.get_clock()
        moving = lambda: operator.states and operator.states[-1][1][1] > 0.1  # noqa: E731
        assert operator.spin_until(moving, 10), robot.output()
        operator.abort_pub.publish(Empty())
        t_abort = time.monotonic()
        t_abort_clock = clock.now().nanoseconds * 1e-9
        r = operator.result(0, timeout=5)
        assert r.status == FAILED and "aborted during the roll-out" in r.message, r.message
        assert time.monotonic() - t_abort < 3.0  # (the executor reacts within ms; this is the test's view)
        assert operator.spin_until(lambda: len(operator.trajectories) == 2, 2)
        hold = operator.trajectories[1]
        assert len(hold.points) == 1 and np.allclose(hold.points[0].velocities, 0)
        assert _duration(hold) <= 0.05 + 1e-9
        stopped_at = np.array(hold.points[0].positions)
        assert stopped_at[1] < task.goal[1] - 0.3, stopped_at  # it stopped far from the goal
        # Motion stopped: the joint states stamped 0.2 s to 0.4 s after the abort stay where the hold put it
        # (selected by stamp, so a test process slowed by load still judges the right samples).
        after = lambda a, b: [s[1] for s in operator.states if a <= s[0] - t_abort_clock <= b]  # noqa: E731
        newest = lambda: operator.states[-1][0] - t_abort_clock if operator.states else -1.0  # noqa: E731
        assert operator.spin_until(lambda: newest() > 0.4, 10), (newest(), robot.output())
        later = np.array(after(0.2, 0.4))
        assert len(later) > 10, (len(operator.states), newest(), robot.output())
        assert np.ptp(later, axis=0).max() < 1e-3
        assert np.abs(later[-1] - stopped_at).max() < 0.05

        # Disarmed: refused, nothing sent.
        msg, _, _ = _request(SLOW, 1)
        operator.send(msg)
        r = operator.result(1)
        assert r.status == REFUSED and "disarmed" in r.message, r.message
        assert "arms it at the console" in r.message, r.message
        operator.spin_for(0.2)
        assert len(operator.trajectories) == 2

        # Armed at the console with the code it showed after the abort: served again, starting with a
        # return to the start from where it stopped.
        assert operator.spin_until(lambda: _codes(executor, "arm"), 10), executor.output()
        executor.type_line(f"arm {_codes(executor, 'arm')[-1]}")
        assert operator.spin_until(lambda: "ARMED: roll-outs move the robot" in executor.output(), 10)
        msg, core, task = _request(SLOW, 2)
        operator.send(msg)
        r = operator.result(2)
        assert r.status == OK, r.message
        assert len(operator.trajectories) == 4
        assert np.allclose(operator.trajectories[2].points[-1].positions, task.start)
        _assert_close_to_simulation(r, run_rollout(task, core), acceleration=False)

        # An abort during the return to start fails that roll-out too.
        msg, _, _ = _request(SLOW, 3)
        operator.send(msg)
        assert operator.spin_until(lambda: len(operator.trajectories) == 5, 10)  # the return move
        operator.abort_pub.publish(Empty())
        r = operator.result(3, timeout=5)
        assert r.status == FAILED and "aborted during the return to start" in r.message, r.message
        assert operator.spin_until(lambda: len(operator.trajectories) == 6, 2)
        assert len(operator.trajectories[5].points) == 1  # the hold, and no roll-out trajectory
    finally:
        _stop_all(executor, robot)


def test_stopping_the_executor_mid_rollout_holds_the_robot(tmp_path, operator):
    robot = _node_process("fake_robot", "pi2_ros.fake_robot", tmp_path)
    executor = _node_process("hardware_executor", HW, tmp_path, _task_params(SLOW))
    try:
        operator.wait_for_executor(executor, robot)
        msg, _, _ = _request(SLOW, 0)
        operator.send(msg)
        assert operator.spin_until(lambda: len(operator.trajectories) == 1, 10)
        operator.spin_for(0.3)
        assert executor.stop() == 0, executor.output()  # SIGINT, as Ctrl-C
        assert operator.spin_until(lambda: len(operator.trajectories) == 2, 5), executor.output()
        hold = operator.trajectories[1]
        assert len(hold.points) == 1 and np.allclose(hold.points[0].velocities, 0)
        assert "executor stopped by signal 2" in executor.output()
    finally:
        _stop_all(executor, robot)


class Rogue:
    """Another node on the domain: publishes on every topic that could arm or confirm the executor, and
    reads every log line any node sends to /rosout."""

    def __init__(self, operator: Operator) -> None:
        n = self.node = operator.node
        self.pubs = [n.create_publisher(Empty, f"{EXE}/{topic}", OPERATOR_QOS)
                     for topic in ("arm", "rearm", "confirm")]
        self.rosout: list[str] = []
        n.create_subscription(Log, "/rosout", lambda m: self.rosout.append(m.msg), 100)

    def connected(self) -> bool:
        return all(p.get_subscription_count() >= 1 for p in self.pubs)

    def strike(self, operator: Operator, times: int = 5) -> None:
        for _ in range(times):
            for p in self.pubs:
                p.publish(Empty())
            operator.spin_for(0.02)


def test_only_the_operator_at_the_console_arms_and_gives_the_go_ahead(tmp_path, operator):
    """The shipped default: disarmed at start. A rogue node publishing ~/arm, ~/rearm, ~/confirm (at start,
    while a roll-out waits for its go-ahead, right after an operator's abort) moves nothing; the codes that
    do arm and confirm appear on the executor's terminal only, never on /rosout, and each is good once."""
    robot = _node_process("fake_robot", "pi2_ros.fake_robot", tmp_path)
    executor = _node_process("hardware_executor", HW, tmp_path, "armed_on_start:=false",
                             "confirm_each_rollout:=true", "confirm_timeout:=3.0")
    rogue = Rogue(operator)
    try:
        operator.wait_for_executor(executor, robot)
        assert operator.spin_until(rogue.connected, 30)
        assert len(_codes(executor, "arm")) == 1 and "DISARMED (not armed at start-up" in executor.output()
        rogue.strike(operator)
        msg, _, _ = _request(PARAMS_2DOF, 0)
        operator.send(msg)
        r = operator.result(0)
        assert r.status == REFUSED and "disarmed" in r.message, r.message
        assert operator.spin_until(lambda: f"ignored a message on {EXE}/arm" in executor.output(), 10)
        first_code = _codes(executor, "arm")[0]

        # The operator arms; a roll-out waits for its go-ahead; the rogue's confirmations do nothing.
        executor.type_line("arm 12345")  # wrong code
        assert operator.spin_until(lambda: "wrong or missing code" in executor.output(), 10)
        executor.type_line(f"arm {first_code}")
        assert operator.spin_until(lambda: "ARMED: roll-outs move the robot" in executor.output(), 10)
        msg, _, _ = _request(PARAMS_2DOF, 1)
        operator.send(msg)
        assert operator.spin_until(lambda: len(_codes(executor, "go")) == 1, 10), executor.output()
        rogue.strike(operator, times=20)
        r = operator.result(1, timeout=10)
        assert r.status == REFUSED and "no go-ahead from the operator console" in r.message, r.message
        assert operator.trajectories == [] and _received(robot) == 0

        # The next roll-out: a code typed ahead (the last one) does not count; its own code does.
        msg, core, task = _request(PARAMS_2DOF, 2)
        operator.send(msg)
        assert operator.spin_until(lambda: len(_codes(executor, "go")) == 2, 10), executor.output()
        old, new = _codes(executor, "go")
        if old != new:
            executor.type_line(f"go {old}")
            assert operator.spin_until(lambda: executor.output().count("wrong or missing code") == 2, 10)
        executor.type_line(f"go {new}")
        r = operator.result(2, timeout=10)
        assert r.status == OK, r.message
        assert len(operator.trajectories) == 1
        _assert_close_to_simulation(r, run_rollout(task, core))

        # The operator aborts; the rogue tries to re-arm and confirm at once (the attack that moved a robot
        # 0.3 s after an abort): nothing moves.
        operator.abort_pub.publish(Empty())
        assert operator.spin_until(lambda: len(_codes(executor, "arm")) == 2, 10), executor.output()
        rogue.strike(operator, times=20)
        msg, _, _ = _request(PARAMS_2DOF, 3)
        operator.send(msg)
        rogue.strike(operator, times=20)
        r = operator.result(3)
        assert r.status == REFUSED and "disarmed" in r.message, r.message
        executor.type_line(f"arm {first_code}")  # a used code is void
        assert operator.spin_until(lambda: executor.output().count("wrong or missing code") >= 2, 10)
        msg, _, _ = _request(PARAMS_2DOF, 4)
        operator.send(msg)
        r = operator.result(4)
        assert r.status == REFUSED and "disarmed" in r.message, r.message
        assert operator.spin_until(lambda: len(operator.trajectories) == 2, 5)  # the abort's hold
        assert len(operator.trajectories[1].points) == 1 and _received(robot) == 2
        # ... and the robot stayed where it was.
        assert np.ptp(np.array([s[1] for s in operator.states[-50:]]), axis=0).max() < 1e-9

        shown = [f"arm {c}" for c in _codes(executor, "arm")] + [f"go {c}" for c in _codes(executor, "go")]
        assert len(shown) == 4 and all(text in executor.output() for text in shown)
        leaked = [line for line in rogue.rosout if "type:" in line or any(text in line for text in shown)]
        assert rogue.rosout and not leaked, leaked
    finally:
        _stop_all(executor, robot)


def test_missing_stale_and_incomplete_joint_states_are_refused(tmp_path, operator):
    """Joint states that are missing, stale, incomplete or stamped in the past are waited for up to
    start_timeout (nothing moves meanwhile), then refused with the reason; states that become usable in
    that time let the roll-out go on."""
    executor = _node_process("hardware_executor", HW, tmp_path, "joint_state_timeout:=0.3",
                             "start_timeout:=1.0")
    try:
        operator.wait_for_executor(executor)
        assert operator.spin_until(lambda: operator.state_pub.get_subscription_count() >= 2, 30)

        msg, _, _ = _request(PARAMS_2DOF, 0)
        operator.send(msg)
        r = operator.result(0)
        assert r.status == REFUSED and "no joint states received on /joint_states" in r.message, r.message

        def publish_once(names, stamp_age=0.0):
            m = JointState(name=names, position=[0.0] * len(names), velocity=[0.0] * len(names))
            ns = operator.node.get_clock().now().nanoseconds - round(stamp_age * 1e9)
            m.header.stamp.sec, m.header.stamp.nanosec = ns // 10**9, ns % 10**9
            operator.state_pub.publish(m)

        def publish_until_answered(rollout, names, stamp_age=0.0):
            """Publish these joint states every 10 ms until the roll-out is answered; its answer."""
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                publish_once(names, stamp_age)
                found = [m for m in operator.results if m.rollout == rollout]
                if found:
                    return found[0]
                operator.spin_for(0.01)
            raise AssertionError(f"no result for roll-out {rollout}\n{executor.output()}")

        for _ in range(30):
            publish_once(["joint1", "joint2"])
            operator.spin_for(0.01)
        operator.spin_for(0.5)  # deliberately longer than joint_state_timeout: the states go stale
        msg, _, _ = _request(PARAMS_2DOF, 1)
        operator.send(msg)
        r = operator.result(1)
        assert r.status == REFUSED and "stale" in r.message, r.message

        msg, _, _ = _request(PARAMS_2DOF, 2)
        operator.send(msg)
        r = publish_until_answered(2, ["joint1"])
        assert r.status == REFUSED and "lack configured joint(s) ['joint2']" in r.message, r.message

        # Arriving now, but measured 1 s ago (a lagging driver, or clocks apart): stale too.
        msg, _, _ = _request(PARAMS_2DOF, 3)
        operator.send(msg)
        r = publish_until_answered(3, ["joint1", "joint2"], stamp_age=1.0)
        assert r.status == REFUSED and "s old by its stamp" in r.message, r.message
        assert operator.trajectories == []
    finally:
        _stop_all(executor)


def test_cost_is_measured_and_tracking_error_stops(tmp_path, operator):
    """With a lagging robot the result reports what the robot did, not what was commanded; a lag too large
    for the tracking tolerance stops the roll-out (hold, FAILED)."""
    lag = 0.03
    robot = _node_process("fake_robot", "pi2_ros.fake_robot", tmp_path, f"lag:={lag}")
    executor = _node_process("hardware_executor", HW, tmp_path,
                             "tracking_tolerance:=0.1", "return_velocity:=2.0", "return_min_duration:=0.3")
    try:
        operator.wait_for_executor(executor, robot)
        # The 0.5 s roll-out peaks at ~5.7 rad/s: a 30 ms lag is ~0.17 rad behind, beyond 0.1 rad.
        msg, _, _ = _request(PARAMS_2DOF, 0)
        operator.send(msg)
        r = operator.result(0)
        assert r.status == FAILED and "tracking error of joint 'joint2'" in r.message, r.message
        assert operator.spin_until(lambda: len(operator.trajectories) == 2, 2)
        assert len(operator.trajectories[1].points) == 1  # the hold
        _stop_all(executor)

        # A 2 s roll-out (peak ~1.4 rad/s, ~0.04 rad behind) runs; its cost is the lagging robot's.
        slow = {"n_dofs": 2, "duration": 2.0}
        executor = _node_process("hardware_executor_slow", HW, tmp_path, _task_params(slow),
                                 "tracking_tolerance:=0.1", "return_velocity:=2.0",
                                 "return_min_duration:=0.3")
        operator.wait_for_executor(executor, robot)
        msg, core, task = _request(slow, 1, return_trajectory=True)
        operator.send(msg)
        r = operator.result(1)
        assert r.status == OK, r.message
        values = dict(zip(r.measurement_names, r.measurement_values, strict=True))
        assert 0.02 < values["hw_max_tracking_error"] < 0.1
        commanded = task.simulate(core.parameters())
        measured = np.asarray(r.trajectory).reshape(commanded.y.shape)
        speed = np.abs(commanded.yd).max(axis=0)
        behind = np.abs(measured - commanded.y).max(axis=0)
        assert np.all(behind > 0.5 * speed * lag), (behind, speed * lag)  # about speed * lag behind
        assert np.all(behind < 1.5 * speed * lag), (behind, speed * lag)
        sim = run_rollout(task, core)
        assert abs(values["via_error"] - sim.measurements["via_error"]) > 1e-3
        # ... and it is the cost of the measured trajectory (the task's own cost of those states).
        via = task.via_index
        assert abs(r.state_costs[via] - sim.state_costs[via]) > 1e-3 * sim.state_costs[via]
        # ... and exactly the task's cost of the returned measured positions (q_1 .. q_{N-2} need no more).
        held = np.vstack([measured, measured[-1:]])
        y, yd, ydd = measured_derivatives(held, task.dmp_config.dt, np.zeros(2))
        states = type(commanded)(t=commanded.t, y=y, yd=yd, ydd=ydd, forcing=commanded.forcing, x=commanded.x)
        np.testing.assert_allclose(np.asarray(r.state_costs)[1:-1], task.cost(states).state_costs[1:-1],
                                   rtol=1e-9, atol=1e-9)
    finally:
        _stop_all(executor, robot)


VIAPOINT = REPO / "pi2_ros" / "config" / "viapoint.yaml"
TIMEOUT = 5.0  # the learner's rollout_timeout in the test below [s]


def test_a_learner_trains_through_the_hardware_executor_and_records_its_bag(tmp_path, operator):
    """Learning on a robot, end to end: the fake robot, the executor from the shipped file (armed by its
    operator at the console), the learner from the shipped viapoint.yaml with 2 DOFs and sigma [10, 30],
    recording a bag. The return move is made quick (4 rad/s) so that the test takes seconds (a roll-out
    about 1.8 s), but a batch (5 roll-outs and the noiseless one) still takes about twice the learner's
    rollout_timeout (5 s) on the robot, one roll-out after another: the learner times each roll-out from
    its start there, so none times out."""
    from rosprocs import node_argv

    from pi2_ros.recording.run import load_run

    robot = _node_process("fake_robot", "pi2_ros.fake_robot", tmp_path)
    # (start_delay 0.3 s: under a loaded test machine a trajectory stamped 0.1 s ahead can arrive late,
    # which the controller follows with a jump the tracking check stops.)
    executor = _node_process("hardware_executor", HW, tmp_path, "armed_on_start:=false",
                             "return_velocity:=4.0", "return_min_duration:=0.3", "start_delay:=0.3")
    bag = tmp_path / "bag"
    learner = None
    try:
        operator.wait_for_executor(executor, robot)
        assert operator.spin_until(lambda: _codes(executor, "arm"), 10), executor.output()
        executor.type_line(f"arm {_codes(executor, 'arm')[0]}")
        assert operator.spin_until(lambda: "ARMED: roll-outs move the robot" in executor.output(), 10)
        overrides = tmp_path / "learner.yaml"
        overrides.write_text(json.dumps({"pi2_learner": {"ros__parameters": {
            "task_params": json.dumps(PARAMS_2DOF), "sigma": [10.0, 30.0], "n_updates": 3, "n_rollouts": 5,
            "n_reuse": 2, "rollout_timeout": TIMEOUT, "bag": str(bag), "run_id": f"{RUN_ID}_learn",
        }}}))
        argv = node_argv("learner", ["--params-file", str(VIAPOINT), "--params-file", str(overrides)])
        learner = NodeProcess("learner", argv, log_path=tmp_path / "learner.log", env=ENV)
        operator.watched.append(learner)
        assert learner.wait(timeout=240) == 0, learner.output() + executor.output()
        out = learner.output()
        assert "runs one roll-out at a time" in out, out
        # No roll-out timed out (a roll-out a loaded machine made fail its tracking check is reissued).
        assert "no result within" not in out and "not started on" not in out, out

        run = load_run(bag)
        assert run.config.task_params == PARAMS_2DOF and list(run.config.exploration.sigma) == [10.0, 30.0]
        assert [u.update for u in run.updates] == [0, 1, 2]
        assert all(np.isfinite(u.noiseless_cost) for u in run.updates)
        accepted = run.accepted()
        assert len(accepted) >= 5 + 3 + 3
        for _, result in accepted.values():
            assert result.executor_id == EXECUTOR_ID
            assert "hw_max_tracking_error" in result.measurement_names
        # From its receipt to its result (queue included) a roll-out waited longer than the learner's
        # rollout_timeout from the send would have allowed.
        assert max(result.execution_time for _, result in accepted.values()) > TIMEOUT
        info = subprocess.run([str(Path(sys.executable).parent / "pi2"), "bag", "info", str(bag)],
                              capture_output=True, text=True, timeout=120)
        assert info.returncode == 0 and "viapoint" in info.stdout, info.stdout + info.stderr
    finally:
        if learner is not None:
            learner.stop()
        _stop_all(executor, robot)
