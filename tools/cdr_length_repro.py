"""Minimal reproducer: rclpy's serialize_message returns more bytes than the message's CDR encoding.

Needs only rclpy (rmw_fastrtps_cpp), std_msgs and rosbags; runs in a second, without pi2.

An empty ``std_msgs/msg/Float64MultiArray`` is 16 bytes of CDR: the 4-byte encapsulation header, the
empty ``layout.dim`` (length 0), ``layout.data_offset`` and the empty ``data`` (length 0). rmw_fastrtps'
``rmw_serialize`` (behind ``rclpy.serialization.serialize_message``) sizes its buffer with Fast CDR's size
*estimate*, which adds the 8-byte alignment of a float64 element after every sequence length even when the
sequence is empty, and then reports that estimate as the message's length instead of the bytes it wrote:
20 bytes, the last 4 never written. The bytes that are there are right (plain CDR: no padding before the
elements of an empty sequence). rosbags allows at most 3 bytes of trailing padding and raises "CDR message
size mismatch"; mcap-ros2-support and Foxglove's decoder ignore what follows the message.

The same message published as a message object reaches a raw subscriber as 16 bytes (Fast DDS writes the
length it serialized); published as the 20 serialized bytes, it travels as 20.

Usage: ``python tools/cdr_length_repro.py [--wire]`` (prints the lengths and what rosbags says; ``--wire``
also publishes both ways to a raw subscriber in the same process and prints what arrives).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import Float64MultiArray


def main() -> int:
    store = get_typestore(Stores.ROS2_JAZZY)
    name = "std_msgs/msg/Float64MultiArray"
    rclpy_bytes = serialize_message(Float64MultiArray())
    layout = store.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    cdr = bytes(store.serialize_cdr(store.types[name](layout=layout, data=np.zeros(0)), name))
    print(f"rclpy serialize_message: {len(rclpy_bytes)} bytes")
    print(f"CDR (rosbags serialize_cdr): {len(cdr)} bytes")
    print(f"the first {len(cdr)} bytes agree: {rclpy_bytes[:len(cdr)] == cdr}")
    try:
        store.deserialize_cdr(rclpy_bytes, name)
        print("rosbags decodes rclpy's bytes")
    except Exception as exc:  # rosbags' SerdeError
        print(f"rosbags on rclpy's bytes: {exc}")
    store.deserialize_cdr(rclpy_bytes[:len(cdr)], name)
    print(f"rosbags decodes rclpy's first {len(cdr)} bytes")
    if "--wire" in sys.argv[1:]:
        wire(rclpy_bytes)
    return 0


def wire(rclpy_bytes: bytes) -> None:
    import rclpy

    rclpy.init()
    node = rclpy.create_node("cdr_length_repro")
    got: list[bytes] = []
    node.create_subscription(Float64MultiArray, "cdr_length_repro", got.append, 10, raw=True)
    pub = node.create_publisher(Float64MultiArray, "cdr_length_repro", 10)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    pub.publish(Float64MultiArray())
    pub.publish(rclpy_bytes)
    while len(got) < 2 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(f"received: published as an object {len(got[0])} bytes, as serialized bytes {len(got[1])} bytes")
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
