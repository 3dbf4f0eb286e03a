"""What the executor knows of the robot: the measured joint states, and whether they can be trusted.

A :class:`JointStateBuffer` takes every ``sensor_msgs/JointState`` as plain values (names, positions,
velocities, stamp), keeps those that name every configured joint with finite positions, in stamp order,
and answers the questions a roll-out asks: is the robot observable right now (:meth:`problem`), where is it
(:meth:`latest`), how fast does it move (:meth:`speed`), what was measured during a movement
(:meth:`window`). Thread-safe (the ROS callback adds, the roll-out worker reads); no ROS.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Sequence

import numpy as np

__all__ = ["JointStateBuffer", "Sample"]

#: (stamp [s], positions (d,) [rad], velocities (d,) [rad/s] or None), in the configured joint order.
Sample = tuple[float, np.ndarray, np.ndarray | None]


class JointStateBuffer:
    """Measured joint states of ``joints``, newest last.

    Args:
        joints: the configured joint names, in DMP DOF order.
        topic: the joint-state topic (named in the reasons :meth:`problem` gives).
        capacity: samples kept (at 1 kHz, 50000 are 50 s: longer than any roll-out).
    """

    def __init__(self, joints: Sequence[str], topic: str, capacity: int = 50_000) -> None:
        self.joints = list(joints)
        self.topic = topic
        self._lock = threading.Lock()
        self._samples: deque[Sample] = deque(maxlen=capacity)
        self._last_receipt: float | None = None  # monotonic time of the latest message, usable or not
        self._last_missing: list[str] = []       # what the latest message lacked
        self._orders: dict[tuple[str, ...], tuple[int, ...] | None] = {}  # message names -> our order

    def add(self, names: Sequence[str], positions: Sequence[float], velocities: Sequence[float],
            stamp: float, receipt: float, now: float) -> None:
        """Take one JointState: ``stamp`` its header stamp [s] (<= 0: taken as ``now``, the executor's
        clock), ``receipt`` the monotonic time it arrived."""
        # Called at the robot's rate (hundreds of Hz) on the node's only callback thread: per-element
        # Python on a handful of joints costs a third of numpy's array round trips here.
        key = tuple(names)
        order = self._orders.get(key)
        if order is None:
            missing = [j for j in self.joints if j not in key]
            order = None if missing else tuple(key.index(j) for j in self.joints)
            if len(self._orders) < 64:
                self._orders[key] = order
        missing = [] if order is not None else [j for j in self.joints if j not in key]
        if stamp <= 0:
            stamp = now
        entry = None
        if order is not None and len(positions) == len(key):
            pos = [positions[k] for k in order]
            vel = [velocities[k] for k in order] if len(velocities) == len(key) else None
            if all(math.isfinite(v) for v in pos):
                finite_v = vel is not None and all(math.isfinite(v) for v in vel)
                entry = (stamp, np.array(pos), np.array(vel) if finite_v else None)
            else:
                missing = ["(non-finite positions)"]
        elif order is not None:
            missing = ["(position array shorter than name array)"]
        with self._lock:
            self._last_receipt = receipt
            self._last_missing = missing
            if entry is not None and (not self._samples or entry[0] > self._samples[-1][0]):
                self._samples.append(entry)

    def latest(self) -> Sample | None:
        """The newest usable sample, or None."""
        with self._lock:
            return self._samples[-1] if self._samples else None

    def silence(self, monotonic_now: float) -> float:
        """Seconds since the latest JointState arrived (inf if none ever did)."""
        with self._lock:
            receipt = self._last_receipt
        return float("inf") if receipt is None else monotonic_now - receipt

    def problem(self, now: float, monotonic_now: float, timeout: float) -> str | None:
        """Why the joint states cannot be used right now (missing, stale, incomplete, stamped off this
        clock), or None. ``now``: the executor's clock [s]; ``timeout``: joint_state_timeout [s]."""
        topic = self.topic
        with self._lock:
            receipt, missing = self._last_receipt, list(self._last_missing)
            latest = self._samples[-1] if self._samples else None
        if receipt is None:
            return (f"no joint states received on {topic}: is the robot driver / joint_state_broadcaster "
                    "running?")
        # Stale: nothing has arrived for a while, or the newest usable measurement is old by its stamp
        # (which also covers a driver or a transport that lags).
        silence = monotonic_now - receipt
        if silence > timeout:
            return (f"joint states on {topic} are stale: the latest arrived {silence:.3f} s ago "
                    f"(joint_state_timeout {timeout} s)")
        if missing:
            return f"joint states on {topic} lack configured joint(s) {missing}"
        if latest is None:
            return f"joint states on {topic} hold no usable positions"
        age = now - latest[0]
        if age > timeout:
            return (f"joint states on {topic} are stale: the latest is {age:.3f} s old by its stamp "
                    f"(joint_state_timeout {timeout} s; if they keep arriving, the driver lags or the clocks "
                    "are not synchronised)")
        if age < -timeout:
            return (f"joint states on {topic} are stamped {-age:.3f} s in the future of this node's clock: "
                    "clocks not synchronised?")
        return None

    def speed(self) -> float:
        """Largest measured joint speed [rad/s]: JointState.velocity, else the last two positions'
        difference (0 with fewer than two samples)."""
        with self._lock:
            last = [self._samples[i] for i in range(-min(2, len(self._samples)), 0)]
        if not last:
            return 0.0
        if last[-1][2] is not None:
            return float(np.max(np.abs(last[-1][2])))
        if len(last) < 2 or last[1][0] <= last[0][0]:
            return 0.0
        return float(np.max(np.abs(last[1][1] - last[0][1])) / (last[1][0] - last[0][0]))

    def window(self, t_from: float, t_to: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The samples stamped within [t_from, t_to]: (times (M,), positions (M, d), velocities (M, d) or
        None when any of them lacks velocities)."""
        with self._lock:
            chosen = [s for s in self._samples if t_from <= s[0] <= t_to]
        d = len(self.joints)
        times = np.array([s[0] for s in chosen], float)
        positions = np.array([s[1] for s in chosen], float).reshape(len(chosen), d)
        has_v = bool(chosen) and all(s[2] is not None for s in chosen)
        velocities = np.array([s[2] for s in chosen], float) if has_v else None
        return times, positions, velocities
