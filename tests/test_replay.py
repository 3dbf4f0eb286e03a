"""`pi2 replay`: a bag goes out again on its topics like `ros2 bag play`, and `--rerun` reproduces every
recorded roll-out cost bit for bit."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

import shm
from rosprocs import start_executor, start_learner
from test_recover import KILLED

from pi2_ros.processes import NodeProcess
from pi2_ros.recording.reader import open_bag
from pi2_ros.recording.recorder import BagRecorder
from pi2_ros.topics import RESULT_BATCHES, RESULTS, UPDATES

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def ros_bag(tmp_path_factory):
    """A bag recorded by a real training over ROS (2-DOF arm, 4 updates)."""
    tmp = tmp_path_factory.mktemp("replay")
    with shm.cleaned_after():
        ex = start_executor(tmp, "ex0")
        try:
            ln = start_learner(tmp, **KILLED, n_updates=4, bag=tmp / "run")
            assert ln.wait(60) == 0, ln.output()
        finally:
            ex.stop()
    return tmp / "run"


def test_every_common_reader_decodes_every_message_of_a_real_run(ros_bag):
    """rosbags (AnyReader), mcap with mcap-ros2-support, and mcap with rclpy each decode every message of
    every topic, and all three read the same values."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from test_message_bytes import _plain

    from pi2_ros.recording.types import message_class

    with open_bag(ros_bag) as bag:
        counts = {t: s.count for t, s in bag.topics.items()}
    assert {"/pi2/run_info", "/pi2/rollout_request_batches", RESULT_BATCHES, UPDATES} <= set(counts)
    by_rclpy: dict[str, list] = {t: [] for t in counts}
    by_mcap_ros2: dict[str, list] = {t: [] for t in counts}
    with (ros_bag / "run.mcap").open("rb") as f:
        for schema, channel, message, decoded in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(log_time_order=True):
            by_mcap_ros2[channel.topic].append(_plain(decoded))
            by_rclpy[channel.topic].append(_plain(deserialize_message(message.data,
                                                                      message_class(schema.name))))
    by_rosbags: dict[str, list] = {t: [] for t in counts}
    with AnyReader([ros_bag]) as reader:
        for connection, _, raw in reader.messages():
            by_rosbags[connection.topic].append(_plain(reader.deserialize(raw, connection.msgtype)))
    for topic, n in counts.items():
        assert len(by_rclpy[topic]) == len(by_mcap_ros2[topic]) == len(by_rosbags[topic]) == n > 0, topic
        assert by_mcap_ros2[topic] == by_rclpy[topic], topic
        assert by_rosbags[topic] == by_rclpy[topic], topic


FOXGLOVE = ("@mcap/core@2.2.2", "@foxglove/rosmsg@5.0.5", "@foxglove/rosmsg2-serialization@3.1.0")


def _json_like(value: object) -> object:
    """A decoded value as Foxglove's decoder prints it as JSON: numbers as floats (NaN as null), integers
    beyond 2^53 as their digits."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return str(value) if abs(value) > 2**53 - 1 else float(value)
    if isinstance(value, float):
        return None if math.isnan(value) else value
    if isinstance(value, list):
        return [_json_like(v) for v in value]
    return {k: _json_like(v) for k, v in value.items()}


def test_foxglove_decodes_every_message_of_a_real_run(ros_bag):
    """Foxglove's TypeScript decoder (@foxglove/rosmsg2-serialization, with node from the npm registry)
    reads every message with no byte left over, and the values rclpy reads."""
    from rclpy.serialization import deserialize_message
    from test_message_bytes import _plain

    from pi2_ros.recording.types import message_class

    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node and npm are not installed")
    modules = REPO / "build" / "foxglove"
    if not (modules / "node_modules" / "@foxglove" / "rosmsg2-serialization").exists():
        got = subprocess.run([npm, "install", "--prefix", str(modules), "--no-audit", "--no-fund", "--silent",
                              *FOXGLOVE], capture_output=True, text=True, timeout=600)
        if got.returncode != 0:
            pytest.skip(f"npm could not install Foxglove's decoder: {got.stderr.strip()[-300:]}")
    out = subprocess.run([node, str(REPO / "tests" / "foxglove_decode.js"), str(ros_bag / "run.mcap")],
                         capture_output=True, text=True, timeout=120,
                         env={**os.environ, "NODE_PATH": str(modules / "node_modules")})
    assert out.returncode == 0, out.stderr
    decoded = json.loads(out.stdout)
    with open_bag(ros_bag) as bag:
        want: dict[str, list] = {t: [] for t in bag.topics}
        for m in bag.raw():
            want[m.topic].append(_json_like(_plain(deserialize_message(m.data, message_class(m.msgtype)))))
    assert set(decoded["topics"]) == set(want)
    for topic, messages in want.items():
        assert decoded["trailing"][topic] == 0, topic
        assert [_json_like(m) for m in decoded["topics"][topic]] == messages, topic


def test_rerun_reproduces_every_recorded_cost(ros_bag, capsys):
    from pi2_ros.cli import main

    assert main(["replay", str(ros_bag), "--rerun"]) == 0
    out = capsys.readouterr().out
    assert "30/30 roll-outs reproduce their recorded costs: all match bit for bit" in out, out
    assert out.count(": match") == 30


def test_rerun_reports_a_cost_that_does_not_match(ros_bag, tmp_path, capsys):
    from pi2_ros.cli import main

    with open_bag(ros_bag) as bag:
        messages = [(t, m) for t, _, m in bag.messages()]
    # the learner receives results in batches (one per executor and update): change one roll-out in one
    changed = next(r for t, m in messages if t == RESULT_BATCHES for r in m.results
                   if r.rollout == 2 and r.update == 1)
    changed.state_costs[7] += 1e-9
    with BagRecorder(tmp_path / "tampered") as rec:
        for t, m in messages:
            rec.record(t, m)
    assert main(["replay", str(tmp_path / "tampered"), "--rerun", "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "update    1   roll-out 2: MISMATCH" in out and "1 DIFFER" in out, out
    assert out.count("MISMATCH") == 1


def _replay(args: list[str], tmp_path: Path, name: str) -> NodeProcess:
    argv = [sys.executable, "-m", "pi2_ros.cli", "replay", *args]
    return NodeProcess(name, argv, log_path=tmp_path / f"{name}.log", env={"PYTHONPATH": str(REPO)})


def _subscriber(context, topics: dict[str, type]):
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    node = rclpy.create_node("replay_listener", context=context)
    got: dict[str, list[tuple[float, bytes]]] = {t: [] for t in topics}
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    for topic, cls in topics.items():
        node.create_subscription(cls, topic, lambda data, t=topic: got[t].append((time.monotonic(), data)),
                                 qos, raw=True)
    return node, got


def _spin_until(context, node, done, proc: NodeProcess, timeout: float = 60.0) -> None:
    from rclpy.executors import SingleThreadedExecutor

    executor_ = SingleThreadedExecutor(context=context)
    executor_.add_node(node)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not done():
        executor_.spin_once(timeout_sec=0.05)
    executor_.shutdown()


def test_replay_publishes_every_recorded_message_as_recorded(ros_bag, tmp_path, ros_context):
    from rclpy.serialization import deserialize_message

    from pi2_ros.recording.types import message_class

    with open_bag(ros_bag) as bag:
        want = {t: [m.data for m in bag.raw([t])] for t in bag.topics}
        classes = {t: message_class(s.msgtype) for t, s in bag.topics.items()}
        span = (bag.end_ns - bag.start_ns) / 1e9
    node, got = _subscriber(ros_context, classes)
    proc = _replay([str(ros_bag), "--rate", "4", "--wait-for-subscribers", "30"], tmp_path, "replay")
    try:
        _spin_until(ros_context, node, lambda: all(len(got[t]) >= len(want[t]) for t in want), proc)
        assert proc.wait(30) == 0, proc.output()
    finally:
        proc.stop()
        node.destroy_node()
    for topic in want:  # every message, in order (as values: padding bytes differ)
        received = [deserialize_message(d, classes[topic]) for _, d in got[topic]]
        assert received == [deserialize_message(d, classes[topic]) for d in want[topic]], topic
    stamps = sorted(s for v in got.values() for s, _ in v)
    assert stamps[-1] - stamps[0] >= 0.7 * span / 4  # recorded pace / rate
    assert f"published {sum(map(len, want.values()))} messages" in proc.output()


def test_replay_selects_topics_and_loops(ros_bag, tmp_path, ros_context):
    from rclpy.serialization import deserialize_message

    from pi2_msgs.msg import PolicyUpdate

    node, got = _subscriber(ros_context, {UPDATES: PolicyUpdate, RESULTS: message_class_results()})
    args = [str(ros_bag), "--topics", UPDATES, "--loop", "--rate", "20", "--wait-for-subscribers", "30"]
    proc = _replay(args, tmp_path, "loop")
    try:
        _spin_until(ros_context, node, lambda: len(got[UPDATES]) >= 9, proc)
        assert proc.alive()
    finally:
        proc.stop()
        node.destroy_node()
    assert len(got[UPDATES]) >= 9 and not got[RESULTS]  # 4 updates per pass, looped; no other topic
    assert deserialize_message(got[UPDATES][0][1], PolicyUpdate) == deserialize_message(got[UPDATES][4][1],
                                                                                          PolicyUpdate)


def message_class_results():
    from pi2_msgs.msg import RolloutResult

    return RolloutResult


def test_replay_names_an_unknown_topic(ros_bag, capsys):
    from pi2_ros.cli import main

    assert main(["replay", str(ros_bag), "--topics", "/nope"]) == 2
    assert "has no topic /nope" in capsys.readouterr().err
    assert os.environ["ROS_DOMAIN_ID"]
