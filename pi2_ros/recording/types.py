"""Message types as a bag sees them: type names, ``ros2msg`` definitions with RIHS01 hashes, QoS.

The bag's schemas must be the definitions rosidl built the messages from, so that ``ros2 bag`` and
Foxglove decode them: they come from the installed ``share/<pkg>/msg/*.msg`` files, registered in a rosbags
typestore (Jazzy's standard types + the project's), which also computes the type hashes (rosidl's RIHS01;
checked against rosidl's own in tests/test_recording.py). Messages are serialized by rclpy, not here.
"""

from __future__ import annotations

import functools
import importlib
import os
import sys
from pathlib import Path
from typing import Any

__all__ = [
    "message_class",
    "msgdef",
    "msgtype_of",
    "qos_from_rosbags",
    "qos_to_rosbags",
    "topic_qos",
]

#: The packages whose .msg files are registered (what the recorded pi2_msgs types need).
CUSTOM_PACKAGES = ("builtin_interfaces", "pi2_msgs")


def msgtype_of(message: Any) -> str:
    """``pkg/msg/Name`` of an rclpy message object (e.g. ``pi2_msgs/msg/RolloutRequest``)."""
    cls = type(message)
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


@functools.cache
def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``; raises ValueError for a type not installed here."""
    parts = msgtype.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ValueError(f"not a ROS 2 message type name: {msgtype!r}")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"message type {msgtype!r} is not installed in this environment") from exc


def _share_dirs(package: str) -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    return [Path(p, "share", package, "msg") for p in prefixes if Path(p, "share", package, "msg").is_dir()]


@functools.cache
def typestore() -> Any:
    """A rosbags typestore of the packages in CUSTOM_PACKAGES, from their installed .msg files."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)  # the full Jazzy store costs ~80 ms to load
    types: dict[str, Any] = {}
    for package in CUSTOM_PACKAGES:
        dirs = _share_dirs(package)
        if not dirs:
            raise RuntimeError(f"message package {package!r} is not installed (no share/{package}/msg)")
        for path in sorted(dirs[0].glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(), f"{package}/msg/{path.stem}"))
    store.register(types)
    return store


@functools.cache
def msgdef(msgtype: str) -> tuple[str, str]:
    """(``ros2msg`` definition text with its dependencies, RIHS01 hash) of ``msgtype``."""
    store = typestore()
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text, store.hash_rihs01(msgtype)


def _time(duration: Any) -> Any:
    from rosbags.interfaces import QosTime

    ns = int(duration.nanoseconds)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def qos_to_rosbags(profile: Any) -> Any:
    """rclpy QoSProfile -> rosbags Qos (what the bag's ``offered_qos_profiles`` say)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability

    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def qos_from_rosbags(qos: Any) -> Any:
    """rosbags Qos -> rclpy QoSProfile (for a player offering what was recorded). UNKNOWN -> default."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    def pick(enum: Any, value: Any, default: Any) -> Any:
        try:
            return enum(int(value.value))
        except ValueError:
            return default

    def dur(t: Any) -> Duration:
        return Duration(seconds=int(t.sec), nanoseconds=int(t.nsec))

    history = pick(HistoryPolicy, qos.history, HistoryPolicy.KEEP_LAST)
    return QoSProfile(
        history=history,
        depth=max(1, int(qos.depth)) if history != HistoryPolicy.KEEP_ALL else int(qos.depth),
        reliability=pick(ReliabilityPolicy, qos.reliability, ReliabilityPolicy.RELIABLE),
        durability=pick(DurabilityPolicy, qos.durability, DurabilityPolicy.VOLATILE),
        deadline=dur(qos.deadline),
        lifespan=dur(qos.lifespan),
        liveliness=pick(LivelinessPolicy, qos.liveliness, LivelinessPolicy.AUTOMATIC),
        liveliness_lease_duration=dur(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
    )


def topic_qos(topic: str) -> Any:
    """The rclpy QoSProfile ``topic`` is offered with by this project (:mod:`pi2_ros.topics`), or None."""
    from pi2_ros import topics as t

    updates = getattr(t, "UPDATES_QOS", t.WORK_QOS)  # policy updates got a QoS of their own (latched)
    return {t.REQUESTS: t.WORK_QOS, t.RESULTS: t.WORK_QOS, t.REQUEST_BATCHES: t.WORK_QOS,
            t.RESULT_BATCHES: t.WORK_QOS, t.UPDATES: updates, t.RUN_INFO: t.LATCHED_QOS,
            t.STATUS: t.STATUS_QOS}.get(topic)
