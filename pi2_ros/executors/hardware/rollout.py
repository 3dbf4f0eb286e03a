"""One roll-out on the robot, step by step: limits, observability, return to start, go-ahead, move, cost.

:class:`RolloutRunner` is the roll-out worker's procedure. It talks to the robot only through a small
:class:`Robot` interface (send a trajectory, hold, is a controller there, the clock) and reads the measured
joint states from a :class:`~.joint_states.JointStateBuffer`, so it holds no ROS object. Every step can
refuse the roll-out (:class:`Refused`: nothing moved for it, or it was stopped before its own movement) or
fail it (:class:`Failed`: it was stopped after something moved); both end as a result with the reason.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from pi2_ros.core.measured import resample
from pi2_ros.core.task import RolloutRequest, RolloutResult, Task
from pi2_ros.executors.hardware.joint_states import JointStateBuffer
from pi2_ros.executors.hardware.motion import JointLimits, integrate_at_rate, return_profile
from pi2_ros.executors.hardware.safety import Safety, Ticket

__all__ = ["Failed", "Job", "Refused", "Robot", "RolloutRunner"]


class Refused(Exception):
    """The roll-out was not executed (status REFUSED); the text says why."""


class Failed(Exception):
    """The roll-out started and was stopped (status FAILED); the text says why."""


class Robot(Protocol):
    """What a roll-out needs from the robot (the node implements it with ROS topics)."""

    def now(self) -> float:
        """The executor's clock [s], the one the joint states are stamped on."""

    def send(self, t: np.ndarray, y: np.ndarray, yd: np.ndarray | None, stamp: float) -> None:
        """Command one trajectory: times from its start (M,) [s], positions and velocities (M, d); ``stamp``
        its start time on :meth:`now`'s clock, 0: start on receipt."""

    def hold(self) -> None:
        """Stop where the robot is."""

    def controller_connected(self) -> bool:
        """Whether a controller subscribes to the commands."""


@dataclass
class Job:
    """One roll-out request as the worker runs it.

    Attributes:
        request: the core request (ids, parameters); task_name, task: what it is scored by.
        dmp, start, goal: the request's DMP; return_trajectory: the result carries the measured positions.
        tag: "update/rollout of run 'id'" for messages; received: ``time.perf_counter()`` at receipt.
    """

    request: RolloutRequest
    task_name: str
    task: Task
    dmp: Any
    start: np.ndarray
    goal: np.ndarray
    return_trajectory: bool
    received: float
    message: Any = None  # the request message, for the node's answer

    @property
    def tag(self) -> str:
        r = self.request
        return f"{r.update}/{r.index} of run {r.run_id!r}"


@dataclass(eq=False)  # a worker, compared by identity
class RolloutRunner:
    """Runs :class:`Job` s one at a time on ``robot`` (the node's worker thread calls :meth:`run`).

    Attributes:
        p: the node's parameters by name (docs/hardware.md).
        limits: joints and their limits; states: the measured joint states.
        robot: the robot interface; safety: arming, aborts, confirmations.
        prompt: shows the operator a line on the executor's console (the go codes go there only).
        log: a logger with info / warning / error.
        where: the executor's fully qualified node name (named in the operator's instructions).
        moving: whether a trajectory of a roll-out (or its return to start) is being executed.
    """

    p: dict[str, Any]
    limits: JointLimits
    states: JointStateBuffer
    robot: Robot
    safety: Safety
    prompt: Callable[[str], None]
    log: Any
    where: str
    moving: bool = field(default=False, init=False)

    # --- checks ------------------------------------------------------------------------------------

    def _joint_state_problem(self) -> str | None:
        return self.states.problem(self.robot.now(), time.monotonic(), self.p["joint_state_timeout"])

    def _await_joint_states(self, ticket: Ticket) -> None:
        """Wait (up to ``start_timeout``, nothing moving) until the joint states are usable; Refused with the
        reason if they do not become so. A driver that drops out for a moment, or a node starved of the CPU
        for a moment, costs a pause, not a refused roll-out."""
        deadline = time.monotonic() + self.p["start_timeout"]
        while (problem := self._joint_state_problem()) is not None:
            self._check_abort(ticket, "while waiting for usable joint states")
            if time.monotonic() > deadline:
                raise Refused(problem)
            time.sleep(0.01)

    def _controller_problem(self) -> None:
        deadline = time.monotonic() + 2.0  # discovery of a controller that just started
        while not self.robot.controller_connected():
            if time.monotonic() > deadline:
                raise Refused(f"no controller subscribes to {self.p['trajectory_topic']}")
            time.sleep(0.02)

    def _check_abort(self, ticket: Ticket, what: str) -> None:
        why = self.safety.aborted(ticket)
        if why is not None:
            raise Failed(f"aborted {what} ({why})")

    # --- movements ---------------------------------------------------------------------------------

    def _move(self, ticket: Ticket, t: np.ndarray, y: np.ndarray, yd: np.ndarray, what: str,
              tail: float = 0.0) -> tuple[float, float]:
        """Send one trajectory and watch it until its end plus ``max(settle_time, tail)``.

        Returns (start time, max tracking error). Raises Failed (after sending a hold) on abort, joint states
        lost, tracking error beyond tolerance.
        """
        p = self.p
        delay = p["start_delay"]
        stamp = self.robot.now() + delay if delay > 0 else 0.0
        t0 = stamp if stamp > 0 else self.robot.now()
        self.moving = True
        self.robot.send(t, y, yd, stamp)
        end = t0 + t[-1] + max(p["settle_time"], tail)
        worst = 0.0
        try:
            while True:
                self.safety.sleep(0.004)
                self._check_abort(ticket, f"during {what}")
                now = self.robot.now()
                latest = self.states.latest()
                silence = self.states.silence(time.monotonic())
                if silence > p["joint_state_timeout"]:
                    self.robot.hold()
                    raise Failed(f"joint states stopped arriving during {what} ({silence:.3f} s without "
                                 "one)")
                if latest is not None and p["tracking_tolerance"] > 0:
                    tq = min(max(latest[0] - t0, 0.0), t[-1])
                    ref = np.array([np.interp(tq, t, y[:, j]) for j in range(y.shape[1])])
                    err = np.abs(latest[1] - ref)
                    worst = max(worst, float(err.max()))
                    if err.max() > p["tracking_tolerance"]:
                        self.robot.hold()
                        j = int(np.argmax(err))
                        raise Failed(f"tracking error of joint '{self.limits.joints[j]}' reached "
                                     f"{err[j]:.4f} rad during {what} (tracking_tolerance "
                                     f"{p['tracking_tolerance']} rad)")
                if now >= end and latest is not None and latest[0] >= end:
                    return t0, worst
                if now > end + p["joint_state_timeout"]:
                    self.robot.hold()
                    raise Failed(f"no joint state stamped after the end of {what}")
        finally:
            self.moving = False

    def _wait_at_rest(self, ticket: Ticket) -> None:
        """Wait until the robot has stopped (e.g. after a hold) before planning a move from where it is."""
        p = self.p
        deadline = time.monotonic() + p["start_timeout"]
        while (speed := self.states.speed()) > p["start_velocity_tolerance"]:
            self._check_abort(ticket, "while waiting for the robot to stop")
            self._await_joint_states(ticket)
            if time.monotonic() > deadline:
                raise Refused(f"the robot did not come to rest within start_timeout {p['start_timeout']} s "
                              f"(speed {speed:.4f} rad/s > start_velocity_tolerance "
                              f"{p['start_velocity_tolerance']} rad/s)")
            time.sleep(0.01)

    def _return_to_start(self, ticket: Ticket, start: np.ndarray) -> bool:
        """Bring the robot to ``start`` (True if it had to move); Refused if too far or not reached."""
        p = self.p
        joints = self.limits.joints
        self._wait_at_rest(ticket)
        latest = self.states.latest()
        assert latest is not None
        distance = np.abs(latest[1] - start)
        if np.any(distance > p["return_max_distance"]):
            j = int(np.argmax(distance))
            raise Refused(f"joint '{joints[j]}' is {distance[j]:.3f} rad from the roll-out's start "
                          f"(return_max_distance {p['return_max_distance']} rad): move the robot closer "
                          "first")
        moved = False
        if np.any(distance > p["start_tolerance"] * 0.5):
            peak = np.minimum(p["return_velocity"], self.limits.velocity_max)
            t, y, yd = return_profile(latest[1], start, peak, p["return_min_duration"], p["control_rate"])
            self.log.info(f"return to start: {t[-1]:.2f} s move to {np.round(start, 4).tolist()}")
            self._move(ticket, t, y, yd, "the return to start")
            moved = True
        deadline = time.monotonic() + p["start_timeout"]
        while True:
            self._check_abort(ticket, "while settling at the start")
            self._await_joint_states(ticket)
            err = np.abs(self.states.latest()[1] - start)
            speed = self.states.speed()
            if err.max() <= p["start_tolerance"] and speed <= p["start_velocity_tolerance"]:
                return moved
            if time.monotonic() > deadline:
                j = int(np.argmax(err))
                raise Refused(f"the robot did not reach the start within start_timeout "
                              f"{p['start_timeout']} s: joint '{joints[j]}' is {err[j]:.4f} rad off "
                              f"(start_tolerance {p['start_tolerance']} rad), speed {speed:.4f} rad/s")
            time.sleep(0.01)

    def _await_confirmation(self, ticket: Ticket, job: Job) -> None:
        timeout = self.p["confirm_timeout"]
        r = job.request
        code = self.safety.request_confirmation()
        self.log.warning(f"roll-out {job.tag} waits for the operator's go-ahead at the executor's console "
                         f"(confirm_timeout {timeout} s)")
        self.prompt(f"roll-out {r.update}/{r.index} of run {r.run_id!r} (task {job.task_name}) is ready at "
                    f"its start. Watch the robot, then type:  go {code}   (within {timeout:g} s; 'abort' "
                    "stops)")
        outcome = self.safety.await_confirmation(ticket, timeout)
        if outcome == "aborted":
            self._check_abort(ticket, "while waiting for confirmation")
        if outcome == "timeout":
            self.prompt(f"no go-ahead within {timeout:g} s: roll-out {r.update}/{r.index} refused")
            raise Refused(f"no go-ahead from the operator console within confirm_timeout {timeout} s")

    # --- one roll-out ------------------------------------------------------------------------------

    def run(self, job: Job) -> RolloutResult:
        """Execute ``job``; the result is OK with the measured cost, REFUSED or FAILED with the reason."""
        r = job.request
        ids = {"run_id": r.run_id, "update": int(r.update), "index": int(r.index)}
        ticket = self.safety.begin()
        if ticket is None:
            return RolloutResult(**ids, status="refused", message=(
                f"executor is disarmed ({self.safety.disarm_reason}): the operator arms it at the "
                f"console of {self.where}"))
        try:
            fine, k, t0, worst, start_error = self._execute(ticket, job)
        except Refused as exc:
            return RolloutResult(**ids, status="refused", message=str(exc))
        except Failed as exc:
            return RolloutResult(**ids, status="failed", message=str(exc))
        return self._score(job, ids, fine, k, t0, worst, start_error)

    def _execute(self, ticket: Ticket, job: Job) -> tuple[Any, int, float, float, float]:
        p = self.p
        # 1. The whole commanded trajectory, checked before anything moves.
        parameters = job.request.parameters()
        fine, k = integrate_at_rate(job.dmp, parameters, job.start, job.goal, p["control_rate"])
        violations = self.limits.check(fine.t, fine.y, fine.yd)
        if violations:
            raise Refused("trajectory outside the joint limits, nothing sent: "
                          + "; ".join(str(v) for v in violations))
        # 2. The robot must be observable and commandable.
        self._await_joint_states(ticket)
        self._controller_problem()
        # 3. Return to start, 4. operator, 5. fresh states once more right before the roll-out.
        self._return_to_start(ticket, job.start)
        if p["confirm_each_rollout"]:
            self._await_confirmation(ticket, job)
            self._return_to_start(ticket, job.start)
        self._await_joint_states(ticket)
        self._check_abort(ticket, "before the roll-out started")
        start_error = float(np.max(np.abs(self.states.latest()[1] - job.start)))
        # Record at least 1.5 DMP steps past the end: the cost needs the sample at t_N = T + dt.
        # The last point's velocity is sent as 0: a JointTrajectoryController with
        # allow_nonzero_velocity_at_trajectory_end: false (Jazzy's default) rejects anything else, and
        # the robot stops there anyway. The knots (hence the sampled positions) are unchanged.
        sent_v = fine.yd.copy()
        sent_v[-1] = 0.0
        t0, worst = self._move(ticket, fine.t, fine.y, sent_v, "the roll-out", tail=1.5 * job.dmp.config.dt)
        return fine, k, t0, worst, start_error

    def _score(self, job: Job, ids: dict[str, Any], fine: Any, k: int, t0: float, worst: float,
               start_error: float) -> RolloutResult:
        """6. The task's cost of what the robot did (its measured joint states)."""
        cfg = job.dmp.config
        n, dt = cfg.n_steps, cfg.dt
        try:
            times, positions, velocities = self.states.window(t0 - 0.5, t0 + n * dt + 0.5)
            terms = job.task.cost_from_joint_states(job.request.parameters(), times - t0, positions,
                                                    velocities)
            measured, _ = resample(times - t0, positions, velocities, np.arange(n) * dt)
        except Exception as exc:  # the task's own code on measured data: a failed roll-out, not a crash
            self.log.error(f"roll-out {job.tag}: cost from measured states: {exc}")
            return RolloutResult(**ids, status="failed", message=f"cost from measured states: {exc}")
        measurements = {name: float(v) for name, v in terms.measurements.items()}
        measurements["hw_max_tracking_error"] = worst
        measurements["hw_start_error"] = start_error
        measurements["hw_rms_position_error"] = float(np.sqrt(np.mean((measured - fine.y[::k]) ** 2)))
        return RolloutResult(
            **ids, status="ok", state_costs=np.asarray(terms.state_costs, float).reshape(-1),
            terminal_cost=float(terms.terminal_cost), measurements=measurements,
            trajectory=measured if job.return_trajectory else None,
        )
