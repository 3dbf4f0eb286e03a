"""Every pi2_msgs message type crosses a process boundary over DDS with every field intact."""

from __future__ import annotations

import importlib
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosprocs import start_test_node  # noqa: E402

from pi2_msgs import msg  # noqa: E402

TYPES = ["DmpDefinition", "RolloutRequest", "RolloutResult", "ExecutorStatus", "PolicyUpdate", "RunInfo"]
QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)

_INT_RANGES = {
    "octet": (0, 255), "uint8": (0, 255), "int8": (-128, 127), "uint16": (0, 65535),
    "int16": (-32768, 32767), "uint32": (0, 2**32 - 1), "int32": (-(2**31), 2**31 - 1),
    "uint64": (0, 2**63), "int64": (-(2**63), 2**63 - 1),
}


def _value(type_name: str, rng: np.random.Generator):
    """A random value of a rosidl field type, e.g. 'double', 'sequence<string>', 'pi2_msgs/DmpDefinition'."""
    if type_name.startswith("sequence<"):
        inner = type_name[len("sequence<"):-1].split(",")[0]
        return [_value(inner, rng) for _ in range(int(rng.integers(1, 5)))]
    if type_name in ("double", "float"):
        return float(rng.normal() * 1e3) if type_name == "double" else float(np.float32(rng.normal()))
    if type_name == "boolean":
        return bool(rng.integers(0, 2))
    if type_name == "string":
        return "".join(rng.choice(list("abcxyz_019 {}\":,"), size=int(rng.integers(0, 20))))
    if type_name in _INT_RANGES:
        lo, hi = _INT_RANGES[type_name]
        return int(rng.integers(lo, hi, endpoint=True, dtype=np.int64 if lo < 0 else np.uint64))
    package, name = type_name.split("/")
    return _filled(getattr(importlib.import_module(f"{package}.msg"), name)(), rng)


def _filled(message, rng: np.random.Generator):
    for field, type_name in message.get_fields_and_field_types().items():
        setattr(message, field, _value(type_name, rng))
    return message


def _assert_same(sent, got, path: str) -> None:
    fields = sent.get_fields_and_field_types()
    assert fields, f"{path}: no fields"
    for field, type_name in fields.items():
        a, b = getattr(sent, field), getattr(got, field)
        where = f"{path}.{field}"
        if "/" in type_name and not type_name.startswith("sequence<"):
            _assert_same(a, b, where)
        elif type_name.startswith("sequence<") and "/" in type_name:
            assert len(a) == len(b), where
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                _assert_same(x, y, f"{where}[{i}]")
        else:
            assert list(a) == list(b) if type_name.startswith("sequence<") else a == b, (
                f"{where}: sent {a!r}, got {b!r}"
            )


@pytest.fixture
def echo_process(tmp_path):
    proc = start_test_node(tmp_path, "echo", "echo.py")
    try:
        assert proc.wait_for_output("echo ready", 30), proc.output()
        yield proc
    finally:
        assert proc.stop() == 0, proc.output()


def test_every_message_type_round_trips_between_processes(ros_context, echo_process):
    node = Node("pi2_test_sender", context=ros_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received: dict[str, object] = {}
    publishers = {}
    try:
        for name in TYPES:
            cls = getattr(msg, name)
            publishers[name] = node.create_publisher(cls, f"/pi2_test/{name}", QOS)
            node.create_subscription(
                cls, f"/pi2_test/{name}/echo", lambda m, n=name: received.__setitem__(n, m), QOS
            )
        # Wait on the graph, never a fixed sleep: both directions of every topic matched.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not all(
            publishers[n].get_subscription_count() >= 1 and node.count_publishers(f"/pi2_test/{n}/echo") >= 1
            for n in TYPES
        ):
            executor.spin_once(timeout_sec=0.05)
        assert all(publishers[n].get_subscription_count() >= 1 for n in TYPES), "echo never subscribed"
        rng = np.random.default_rng(7)
        sent = {name: _filled(getattr(msg, name)(), rng) for name in TYPES}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(received) < len(TYPES):
            for name in TYPES:
                if name not in received:
                    publishers[name].publish(sent[name])
            end = time.monotonic() + 0.5
            while time.monotonic() < end and len(received) < len(TYPES):
                executor.spin_once(timeout_sec=0.05)
        assert set(received) == set(TYPES), f"no echo for {set(TYPES) - set(received)}"
        for name in TYPES:
            _assert_same(sent[name], received[name], name)
    finally:
        executor.shutdown()
        node.destroy_node()


def test_contract_version_constant_is_shared_by_every_versioned_message():
    versions = {name: getattr(msg, name).CONTRACT_VERSION for name in TYPES if name != "DmpDefinition"}
    assert len(set(versions.values())) == 1, versions
