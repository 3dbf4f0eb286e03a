"""A fake robot for tests: a joint trajectory controller and a joint state broadcaster in one small node.

It speaks exactly what a ros2_control stack speaks, nothing else, so the hardware executor cannot tell it
from a real robot:

* subscribes ``trajectory_msgs/JointTrajectory`` on ``trajectory_topic`` (default
  ``/joint_trajectory_controller/joint_trajectory``, the topic interface of ros2_controllers'
  JointTrajectoryController) and follows it the way that controller samples a trajectory: start at
  ``header.stamp`` (zero: on receipt), interpolate from the state before the message to the first point,
  between points linearly (positions only) or with cubic Hermite segments (positions and velocities),
  hold the last point afterwards; a new message replaces the old one; an empty one holds where it is; a
  message that does not name every joint of the robot is rejected (``allow_partial_joints_goal: false``),
  and so is one whose last point has a nonzero velocity (``allow_nonzero_velocity_at_trajectory_end``);
* publishes ``sensor_msgs/JointState`` on ``joint_states_topic`` (default ``/joint_states``) at ``rate`` Hz,
  stamped with the node's clock, like ``joint_state_broadcaster``.

The "robot" is the commanded reference passed through an optional first-order lag (time constant ``lag``)
plus an optional deterministic tracking error (a sinusoid of amplitude ``tracking_error``); both default to
zero, i.e. perfect tracking. Nothing here is random: the same trajectory gives the same joint states.
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from pi2_ros.node_main import run_node
from pi2_ros.parameters import Param, ParameterError, declare_all

__all__ = ["PARAMS", "FakeRobotNode", "Segmented", "main"]

PARAMS = [
    Param("joint_names", ["joint1", "joint2"], "the robot's joints"),
    Param("initial_positions", [0.0, 0.0], "joint positions at start-up [rad], one per joint"),
    Param("rate", 250.0, "joint state publishing and control rate [Hz]", low=1.0, high=2000.0),
    Param("lag", 0.0, "time constant of a first-order lag between command and motion [s]; 0: none",
          low=0.0, high=10.0),
    Param("tracking_error", 0.0, "amplitude of a deterministic sinusoidal tracking error [rad]",
          low=0.0, high=1.0),
    Param("tracking_error_frequency", 1.0, "frequency of that sinusoid [Hz]", low=0.0, high=100.0),
    Param("trajectory_topic", "/joint_trajectory_controller/joint_trajectory",
          "JointTrajectory command topic (a JointTrajectoryController's ~/joint_trajectory)"),
    Param("joint_states_topic", "/joint_states", "JointState topic (joint_state_broadcaster's)"),
    Param("publish_velocities", True, "fill JointState.velocity"),
    Param("allow_nonzero_velocity_at_trajectory_end", False,
          "as the JointTrajectoryController parameter (false in Jazzy): reject a trajectory whose last point "
          "has a nonzero velocity"),
]

#: joint_state_broadcaster and the JointTrajectoryController subscribe/publish with the system default QoS.
DEFAULT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)


class Segmented:
    """A trajectory sampled like JointTrajectoryController's spline interpolation.

    Args:
        t: (M,) absolute times of the knots [s] (the first is the state before the message).
        q: (M, d) positions; v: (M, d) velocities or None (linear interpolation).
    """

    def __init__(self, t: np.ndarray, q: np.ndarray, v: np.ndarray | None) -> None:
        self.t, self.q, self.v = np.asarray(t, float), np.asarray(q, float), v

    def sample(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) at ``time``; before the first knot its position, after the last the last."""
        t, q = self.t, self.q
        if time <= t[0]:
            return q[0].copy(), np.zeros(q.shape[1])
        if time >= t[-1]:
            return q[-1].copy(), np.zeros(q.shape[1])
        i = int(np.searchsorted(t, time, side="right")) - 1
        h = t[i + 1] - t[i]
        s = time - t[i]
        if self.v is None or h <= 0:
            slope = (q[i + 1] - q[i]) / h if h > 0 else np.zeros(q.shape[1])
            return q[i] + slope * s, slope
        p0, p1, v0, v1 = q[i], q[i + 1], self.v[i], self.v[i + 1]
        c2 = (-3.0 * p0 + 3.0 * p1 - 2.0 * v0 * h - v1 * h) / h**2
        c3 = (2.0 * p0 - 2.0 * p1 + v0 * h + v1 * h) / h**3
        return p0 + v0 * s + c2 * s**2 + c3 * s**3, v0 + 2.0 * c2 * s + 3.0 * c3 * s**2


class FakeRobotNode(Node):
    """Follows JointTrajectory commands and publishes JointState, deterministic (see module docstring)."""

    def __init__(self, node_name: str = "fake_robot") -> None:
        super().__init__(node_name)
        p = declare_all(self, PARAMS)
        self.joints = list(p["joint_names"])
        if not self.joints or len(set(self.joints)) != len(self.joints):
            raise ParameterError(f"parameter 'joint_names' must be unique non-empty names, got {self.joints}")
        q0 = np.asarray(p["initial_positions"], dtype=float)
        if q0.shape != (len(self.joints),):
            raise ParameterError(
                f"parameter 'initial_positions' has {q0.size} values, expected one per joint "
                f"({len(self.joints)})"
            )
        self.lag = p["lag"]
        self.error_amplitude = p["tracking_error"]
        self.error_frequency = p["tracking_error_frequency"]
        self.publish_velocities = p["publish_velocities"]
        self.allow_moving_end = p["allow_nonzero_velocity_at_trajectory_end"]
        self._actual = q0.copy()
        self._measured_prev: np.ndarray | None = None
        now = self._now()
        self._t_prev = now
        self._t_start = now
        self._trajectory = Segmented(np.array([now]), q0[None, :], None)
        self.received = 0
        self._pub = self.create_publisher(JointState, p["joint_states_topic"], DEFAULT_QOS)
        self.create_subscription(JointTrajectory, p["trajectory_topic"], self._on_trajectory, DEFAULT_QOS)
        self.create_timer(1.0 / p["rate"], self._tick)
        self.get_logger().info(
            f"fake robot ready: joints {self.joints} at {q0.tolist()}, {p['rate']} Hz on "
            f"{p['joint_states_topic']},"
            f" commands on {p['trajectory_topic']}"
        )

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _reference(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        return self._trajectory.sample(time)

    def _on_trajectory(self, m: JointTrajectory) -> None:
        now = self._now()
        self.received += 1
        q_now, v_now = self._reference(now)
        if not m.points:
            self.get_logger().info(f"received trajectory #{self.received}: empty, holding position")
            self._trajectory = Segmented(np.array([now]), q_now[None, :], None)
            return
        names = list(m.joint_names)
        missing = [j for j in self.joints if j not in names]
        if missing:
            self.get_logger().error(f"rejected trajectory #{self.received}: it lacks joints {missing}")
            return
        order = [names.index(j) for j in self.joints]
        try:
            q = np.array([[pt.positions[k] for k in order] for pt in m.points], dtype=float)
            has_v = all(len(pt.velocities) == len(names) for pt in m.points)
            v = np.array([[pt.velocities[k] for k in order] for pt in m.points], float) if has_v else None
        except IndexError:
            self.get_logger().error(f"rejected trajectory #{self.received}: a point has too few positions")
            return
        tfs = np.array([pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9 for pt in m.points])
        if np.any(np.diff(tfs) <= 0) or tfs[0] < 0 or not np.all(np.isfinite(q)):
            self.get_logger().error(f"rejected trajectory #{self.received}: bad times or values")
            return
        if v is not None and not self.allow_moving_end and np.any(v[-1] != 0.0):
            self.get_logger().error(f"rejected trajectory #{self.received}: the velocity of its last point "
                                    f"is not zero ({v[-1].tolist()})")
            return
        stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        start = stamp if stamp > 0 else now
        times = start + tfs
        if times[-1] <= now:
            self.get_logger().error(f"rejected trajectory #{self.received}: every point lies in the past")
            return
        # JTC: the state before the message is the first knot, unless the first point is due already.
        if times[0] > now:
            times = np.concatenate([[now], times])
            q = np.vstack([q_now, q])
            if v is not None:
                v = np.vstack([v_now, v])
        self._trajectory = Segmented(times, q, v)
        self.get_logger().info(
            f"received trajectory #{self.received}: {len(m.points)} points over {tfs[-1]:.3f} s,"
            f" starting in {times[0] - now:+.3f} s, ending at {np.round(q[-1], 4).tolist()}"
        )

    def _tick(self) -> None:
        now = self._now()
        dt = max(now - self._t_prev, 0.0)
        self._t_prev = now
        ref, ref_v = self._reference(now)
        if self.lag > 0:
            self._actual = self._actual + (ref - self._actual) * (1.0 - math.exp(-dt / self.lag))
        else:
            self._actual = ref
        measured = self._actual.copy()
        if self.error_amplitude > 0:
            phase = 2 * math.pi * self.error_frequency * (now - self._t_start)
            measured += self.error_amplitude * math.sin(phase)
        if self.lag == 0 and self.error_amplitude == 0:
            velocity = ref_v
        elif self._measured_prev is not None and dt > 0:
            velocity = (measured - self._measured_prev) / dt
        else:
            velocity = np.zeros(len(self.joints))
        self._measured_prev = measured
        msg = JointState()
        msg.header.stamp = _stamp(now)  # the time the positions are for
        msg.name = self.joints
        msg.position = measured.tolist()
        if self.publish_velocities:
            msg.velocity = np.asarray(velocity, dtype=float).tolist()
        self._pub.publish(msg)


def _stamp(seconds: float):
    from builtin_interfaces.msg import Time

    ns = round(seconds * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


DESCRIPTION = (
    "Fake robot for tests: follows trajectory_msgs/JointTrajectory like a ros2_control "
    "JointTrajectoryController and publishes sensor_msgs/JointState like joint_state_broadcaster."
)


def main() -> int:
    return run_node(FakeRobotNode, "pi2_ros fake_robot", DESCRIPTION, PARAMS)


if __name__ == "__main__":
    raise SystemExit(main())
