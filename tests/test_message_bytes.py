"""The bytes rclpy serializes for every pi2_msgs message are exactly its CDR encoding, so every common reader
decodes them: rosbags (which refuses trailing bytes), mcap-ros2-support and rclpy itself.

rclpy's serialize_message reports Fast CDR's size estimate as the length, and the estimate adds an 8-byte
alignment after the length of every empty float64 sequence that the encoding does not have
(tools/cdr_length_repro.py; docs/recording.md, "Readers"). The messages' field order puts every float64[]
length 4 bytes past an 8-byte boundary, where that alignment is zero; these tests hold every message type to
it with sequences and strings of random lengths, empty ones included."""

from __future__ import annotations

import array
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message, serialize_message

import pi2_msgs.msg as pi2_msgs
from pi2_ros.recording.types import msgdef, typestore

REPO = Path(__file__).resolve().parent.parent
TYPES = ["DmpDefinition", "RolloutRequest", "RolloutRequestBatch", "RolloutResult", "RolloutResultBatch",
         "PolicyUpdate", "RunInfo", "ExecutorStatus"]
INTS = {"uint8": (0, 255), "uint16": (0, 65535), "uint32": (0, 2**32 - 1), "int32": (-2**31, 2**31 - 1),
        "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1), "int8": (-128, 127),
        "int16": (-2**15, 2**15 - 1)}
TYPECODES = {"double": "d", "float": "f", "uint32": "I", "int32": "i", "int64": "q", "uint64": "Q",
             "uint16": "H", "int16": "h"}


def _message_class(name: str) -> type:
    pkg, _, short = name.partition("/")
    return getattr(__import__(f"{pkg}.msg", fromlist=[short]), short)


def _value(kind: str, rng: np.random.Generator, depth: int) -> object:
    if kind.startswith("sequence<"):
        inner = kind[len("sequence<"):-1]
        n = int(rng.integers(0, 4)) if depth < 2 else int(rng.integers(0, 2))
        items = [_value(inner, rng, depth + 1) for _ in range(n)]
        return array.array(TYPECODES[inner], items) if inner in TYPECODES else items
    if kind in ("double", "float"):
        return float(rng.normal())
    if kind in INTS:
        lo, hi = INTS[kind]
        return int(rng.integers(lo, hi, endpoint=True, dtype=np.uint64 if lo == 0 else np.int64))
    if kind == "boolean":
        return bool(rng.integers(2))
    if kind == "string":
        return "".join(rng.choice(list("abcxyz_/é"), size=int(rng.integers(0, 8))))
    return random_message(_message_class(kind), rng, depth + 1)


def random_message(cls: type, rng: np.random.Generator, depth: int = 0) -> object:
    """A ``cls`` with every field set: numbers random, sequences and strings of random lengths (0-3, 0-7)."""
    return cls(**{name: _value(kind, rng, depth) for name, kind in cls.get_fields_and_field_types().items()})


def _plain(value: object) -> object:
    """A decoded message (rclpy, rosbags or mcap-ros2-support) as nested dicts and lists of Python values."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    if isinstance(value, (list, tuple, array.array, np.ndarray)):
        return [_plain(v) for v in value]
    if hasattr(value, "get_fields_and_field_types"):
        return {k: _plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    names = getattr(value, "__slots__", None) or list(vars(value))
    # fields only: neither private attributes nor the constants (upper case)
    return {k: _plain(getattr(value, k)) for k in names if not k.startswith("_") and not k.isupper()}


@pytest.mark.parametrize("short", TYPES)
def test_every_message_is_exactly_its_cdr_bytes_and_every_reader_decodes_it(short):
    from mcap_ros2._dynamic import generate_dynamic

    cls = getattr(pi2_msgs, short)
    name = f"pi2_msgs/msg/{short}"
    store = typestore()
    mcap_decode = generate_dynamic(name, msgdef(name)[0])[name]
    rng = np.random.default_rng(sum(map(ord, short)))
    for _ in range(60):
        m = random_message(cls, rng)
        data = serialize_message(m)
        want = _plain(m)
        decoded = store.deserialize_cdr(data, name)  # raises "CDR message size mismatch" on extra bytes
        assert len(store.serialize_cdr(decoded, name)) == len(data), "rclpy's length is not the CDR length"
        assert _plain(decoded) == want
        assert _plain(mcap_decode(data)) == want
        assert _plain(deserialize_message(data, cls)) == want


def test_the_cause_rclpy_reports_fast_cdrs_size_estimate_for_empty_float64_sequences():
    """The reproducer: a standard message shows it (and shows that the check above can fail)."""
    out = subprocess.run([sys.executable, str(REPO / "tools" / "cdr_length_repro.py"), "--wire"],
                         capture_output=True, text=True, timeout=120, env=os.environ.copy())
    assert out.returncode == 0, out.stderr
    assert "rclpy serialize_message: 20 bytes" in out.stdout
    assert "CDR (rosbags serialize_cdr): 16 bytes" in out.stdout
    assert "the first 16 bytes agree: True" in out.stdout
    assert "CDR message size mismatch" in out.stdout
    assert "as an object 16 bytes, as serialized bytes 20 bytes" in out.stdout
