"""The hardware executor's parts, each alone and without ROS: motion and limits, the joint-state buffer,
the safety state machine, and the via-point task's cost from measured joint states."""

from __future__ import annotations

import io
import threading

import numpy as np
import pytest

from pi2_ros.core.measured import measured_derivatives, resample
from pi2_ros.core.task import Task, scores_joint_states
from pi2_ros.executors.hardware.joint_states import JointStateBuffer
from pi2_ros.executors.hardware.motion import JointLimits, check_limits, integrate_at_rate, return_profile
from pi2_ros.executors.hardware.safety import Safety
from pi2_ros.tasks import make_task

PARAMS_2DOF = {"n_dofs": 2}


def test_measured_derivatives_give_back_the_simulated_states():
    task = make_task("viapoint", PARAMS_2DOF)
    traj = task.simulate(np.broadcast_to(task.initial_theta(), (task.dmp_config.n_steps, 2, 10)))
    held = np.vstack([traj.y, traj.y[-1:]])  # the robot holds the last point
    y, yd, ydd = measured_derivatives(held, task.dmp_config.dt, np.zeros(2))
    np.testing.assert_allclose(y, traj.y)
    np.testing.assert_allclose(yd, traj.yd, atol=1e-9)
    np.testing.assert_allclose(ydd[:-1], traj.ydd[:-1], atol=1e-7)


def test_viapoint_cost_from_perfectly_tracked_joint_states_is_the_simulated_cost():
    task = make_task("viapoint", PARAMS_2DOF)
    assert scores_joint_states(task) and not scores_joint_states(Task)
    rng = np.random.default_rng(5)
    params = task.initial_theta()[None] + rng.normal(0, 5, (task.dmp_config.n_steps, 2, 10))
    sim = task.simulate(params)
    dt, n = task.dmp_config.dt, task.dmp_config.n_steps
    # A robot sampling at 4x the DMP rate, exactly on the commanded positions, holding after the end.
    t = np.arange(4 * (n + 2)) * dt / 4
    y = np.array([np.interp(t, sim.t, sim.y[:, j]) for j in range(2)]).T
    terms = task.cost_from_joint_states(params, t, y, None)
    expected = task.cost(sim)
    # The via-point term matches exactly; the acceleration term differs at the last step (the stop).
    np.testing.assert_allclose(terms.state_costs[:-2], expected.state_costs[:-2], rtol=1e-9, atol=1e-9)
    assert terms.measurements["via_error"] == pytest.approx(expected.measurements["via_error"], abs=1e-12)
    with pytest.raises(ValueError, match="joint states cover"):
        task.cost_from_joint_states(params, t[: 2 * n], y[: 2 * n], None)
    assert not scores_joint_states(type("BodyPoseTask", (Task,), {}))


def test_limit_check_names_joint_time_and_limit():
    task = make_task("viapoint", PARAMS_2DOF)
    fine, k = integrate_at_rate(task.dmp(), np.broadcast_to(task.initial_theta(), (51, 2, 10)), task.start,
                                task.goal, 100.0)
    assert k == 1
    names = ["a", "b"]
    lo, hi, vmax = np.full(2, -1.0), np.full(2, 2.0), np.full(2, 8.0)
    assert check_limits(fine.t, fine.y, fine.yd, names, lo, hi, vmax) == []
    found = check_limits(fine.t, fine.y, fine.yd, names, np.full(2, -1.0), np.array([2.0, 1.0]),
                         np.array([8.0, 3.0]))
    kinds = {(v.kind, v.joint) for v in found}
    assert kinds == {("position", "b"), ("velocity", "b")}, found
    text = "; ".join(map(str, found))
    assert "joint 'b' position" in text and "above its limit 1.0000 rad" in text and "rad/s" in text
    limits = JointLimits.from_lists(names, [-1.0, -1.0], [2.0, 1.0], [8.0, 3.0])
    assert limits.check(fine.t, fine.y, fine.yd) == found


def test_joint_limits_refuse_bad_lists():
    cases = [(([], [], [], []), "joint_names"),
             ((["a", "a"], [0.0] * 2, [1.0] * 2, [1.0] * 2), "joint_names"),
             ((["a"], [0.0, 0.0], [1.0], [1.0]), "position_min"),
             ((["a"], [0.0], [float("nan")], [1.0]), "position_max"),
             ((["a"], [1.0], [0.0], [1.0]), "below"), ((["a"], [0.0], [1.0], [0.0]), "velocity_max")]
    for args, what in cases:
        with pytest.raises(ValueError, match=what):
            JointLimits.from_lists(*args)


def test_control_rate_substeps_and_resampling():
    task = make_task("viapoint", PARAMS_2DOF)
    params = np.broadcast_to(task.initial_theta(), (51, 2, 10))
    coarse = task.simulate(params)
    fine, k = integrate_at_rate(task.dmp(), params, task.start, task.goal, 500.0)
    assert k == 5 and len(fine.t) == 5 * 50 + 1
    np.testing.assert_allclose(fine.t[::k], coarse.t, atol=1e-12)
    assert np.max(np.abs(fine.y[::k] - coarse.y)) < 0.02  # a finer Euler step, same movement
    # Hermite resampling is exact on a cubic.
    t = np.linspace(0, 1, 11)
    p = (t**3 - t)[:, None]
    v = (3 * t**2 - 1)[:, None]
    q = np.linspace(0, 1, 37)
    got, got_v = resample(t, p, v, q)
    np.testing.assert_allclose(got[:, 0], q**3 - q, atol=1e-12)
    np.testing.assert_allclose(got_v[:, 0], 3 * q**2 - 1, atol=1e-12)
    with pytest.raises(ValueError, match="joint states cover"):
        resample(t, p, v, np.array([0.5, 1.5]))
    _, yr, ydr = return_profile(np.array([1.0, 0.0]), np.zeros(2), np.array([0.5, 0.5]), 0.2, 100.0)
    assert np.max(np.abs(ydr)) <= 0.5 + 1e-9 and np.allclose(yr[-1], 0) and np.allclose(ydr[[0, -1]], 0)
    t, _, _ = return_profile(np.array([1.0, 0.0]), np.zeros(2), np.array([0.5, 0.5]), 5.0, 100.0)
    assert t[-1] == pytest.approx(5.0)  # the shortest move wins over a faster one


def test_joint_state_buffer_orders_checks_and_windows():
    buf = JointStateBuffer(["j1", "j2"], "/joint_states")
    assert "no joint states received on /joint_states" in buf.problem(10.0, 100.0, 0.5)
    buf.add(["j2", "j1"], [2.0, 1.0], [0.2, 0.1], 10.0, 100.0, 10.0)  # reordered into j1, j2
    assert buf.problem(10.1, 100.1, 0.5) is None
    np.testing.assert_allclose(buf.latest()[1], [1.0, 2.0])
    assert buf.speed() == pytest.approx(0.2)
    assert "arrived 0.600 s ago" in buf.problem(10.1, 100.6, 0.5)
    assert "s old by its stamp" in buf.problem(10.7, 100.1, 0.5)
    assert "in the future" in buf.problem(9.0, 100.1, 0.5)
    buf.add(["j1"], [1.0], [], 10.2, 100.2, 10.2)
    assert "lack configured joint(s) ['j2']" in buf.problem(10.2, 100.2, 0.5)
    buf.add(["j1", "j2"], [float("nan"), 0.0], [], 10.3, 100.3, 10.3)
    assert "non-finite" in buf.problem(10.3, 100.3, 0.5)
    buf.add(["j1", "j2"], [1.5, 2.5], [], 10.4, 100.4, 10.4)      # no velocities: speed from positions
    buf.add(["j1", "j2"], [9.0, 9.0], [], 10.35, 100.45, 10.45)   # stamped before the newest: dropped
    assert buf.speed() == pytest.approx(0.5 / 0.4)
    t, y, v = buf.window(10.0, 10.4)
    np.testing.assert_allclose(t, [10.0, 10.4])
    assert y.shape == (2, 2) and v is None
    buf.add(["j1", "j2"], [1.5, 2.5], [0.0, 0.0], 0.0, 100.5, 10.5)  # stamp zero: taken as now
    assert buf.latest()[0] == 10.5


def test_safety_abort_always_wins_and_codes_are_good_once():
    codes = iter(["1111", "2222", "3333", "4444", "5555", "6666"])
    s = Safety(armed=False, draw=lambda: next(codes))
    assert s.begin() is None and "armed_on_start" in s.disarm_reason and s.arm_code == "1111"
    assert not s.arm("") and not s.arm("2222") and not s.armed  # only the code shown arms
    assert s.arm("1111") and s.arm_code is None
    assert not s.arm("1111")  # already armed; and the code is used up
    ticket = s.begin()
    assert ticket is not None and s.aborted(ticket) is None
    assert s.abort("abort on /pi2/abort") == "2222" and s.arm_code == "2222"
    assert not s.arm("1111")  # an earlier code is void
    assert s.arm("2222")  # armed again at once: the roll-out that was in flight stays aborted
    assert s.aborted(ticket) == "abort on /pi2/abort"
    assert s.aborted(s.begin()) is None


def test_safety_go_ahead_needs_the_roll_outs_own_code_and_never_carries_over():
    codes = iter(["1111", "2222", "3333", "4444"])
    s = Safety(armed=True, draw=lambda: next(codes))
    assert not s.confirm("1111") and not s.waiting_for_confirmation  # nothing waits: dropped
    ticket = s.begin()
    assert s.request_confirmation() == "1111" and s.waiting_for_confirmation
    assert s.await_confirmation(ticket, 0.05) == "timeout" and not s.waiting_for_confirmation
    assert s.request_confirmation() == "2222"
    assert not s.confirm("1111")  # the last roll-out's code, typed ahead
    threading.Timer(0.05, s.confirm, args=("2222",)).start()
    assert s.await_confirmation(ticket, 10.0) == "confirmed"
    assert not s.confirm("2222")  # used
    s.request_confirmation()
    threading.Timer(0.05, s.abort, args=("stop",)).start()
    assert s.await_confirmation(ticket, 10.0) == "aborted" and s.begin() is None


def test_console_commands():
    from pi2_ros.executors.hardware.console import OperatorConsole

    s = Safety(armed=False, draw=iter(["1234", "5678", "9012"]).__next__)
    aborted = []
    console = OperatorConsole(s, lambda why: (aborted.append(why), s.abort(why)), lambda: "idle", "hw",
                              inp=io.StringIO("status\narm 1234\n"), out=io.StringIO())
    assert console.handle("") == ""
    assert "wrong or missing code" in console.handle("arm") and "arm 1234" in console.handle("arm 9")
    assert console.handle("arm 1234").startswith("ARMED") and console.handle("arm 1234") == "already armed"
    assert console.handle("go 1") == "no roll-out is waiting for a go-ahead"
    assert console.handle("abort") == "aborted" and aborted == ["abort typed at the operator console"]
    assert not s.armed and s.arm_code == "5678"
    assert console.handle("status") == "idle" and "commands:" in console.handle("hello")
    out = io.StringIO()
    closed = threading.Event()
    console = OperatorConsole(Safety(armed=False, draw=lambda: "4321"), lambda why: None, lambda: "idle",
                              "hw", inp=io.StringIO("arm 4321\n"), out=out, on_closed=closed.set)
    console.start()
    assert closed.wait(10) and "[hw] ARMED" in out.getvalue() and console.safety.armed
