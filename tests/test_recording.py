"""Recording: the bag is a rosbag2 MCAP bag others can read, every message comes back as sent, and a bag
that cannot be read gives a clear error naming the file (never a traceback)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")

from pi2_msgs.msg import (
    PolicyUpdate,
    RolloutRequest,
    RolloutRequestBatch,
    RolloutResult,
    RolloutResultBatch,
    RunInfo,
)
from pi2_ros.config import RunConfig
from pi2_ros.contract import CONTRACT_VERSION, RequestContext, request_to_msg, result_to_msg
from pi2_ros.core.task import RolloutRequest as CoreRequest
from pi2_ros.core.task import run_rollout
from pi2_ros.recording.reader import BagError, open_bag
from pi2_ros.recording.recorder import BagExistsError, BagRecorder
from pi2_ros.tasks import make_task
from pi2_ros.topics import REQUEST_BATCHES, REQUESTS, RESULT_BATCHES, RESULTS, RUN_INFO, UPDATES

REPO = Path(__file__).resolve().parent.parent


def sample_messages(n_updates: int = 3) -> list[tuple[str, object]]:
    """A small run's traffic, built by the contract from real roll-outs of the 2-DOF arm."""
    task = make_task("viapoint", {"n_dofs": 2})
    cfg = task.dmp_config
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 2}, dmp=task.dmp(), start=task.start,
                         goal=task.goal, executor_id="ex0")
    rng = np.random.default_rng(0)
    config = RunConfig(task="viapoint", task_params={"n_dofs": 2}, seed=7)
    config.learner.run_id = "rec-test"
    out: list[tuple[str, object]] = [(RUN_INFO, RunInfo(
        contract_version=CONTRACT_VERSION, run_id="rec-test", task="viapoint", algorithm="pi2", seed=7,
        config_yaml=config.to_yaml(), versions_yaml="contract: 1\n"))]
    theta = task.initial_theta()
    for u in range(n_updates):
        for k in (-1, 0, 1):
            eps = np.zeros((cfg.n_steps, cfg.n_dofs, cfg.n_bases)) if k < 0 else \
                np.repeat(rng.normal(size=(1, cfg.n_dofs, cfg.n_bases)), cfg.n_steps, axis=0)
            req = CoreRequest("rec-test", u, k, theta, eps, seed=int(rng.integers(1 << 62)), evaluation=k < 0)
            out.append((REQUESTS, request_to_msg(req, ctx)))
            out.append((RESULTS, result_to_msg(run_rollout(task, req), "ex0", 0, 0.001)))
        out.append((UPDATES, PolicyUpdate(
            contract_version=CONTRACT_VERSION, run_id="rec-test", update=u, algorithm="pi2", n_dofs=2,
            n_bases=cfg.n_bases, theta=theta.reshape(-1), rollout_costs=[1.0, 2.0], noiseless_cost=10.0 - u)))
    # the learner's own traffic: one batch per executor and update, answered by one result batch
    batch = [m for t, m in out if t == REQUESTS][-2:]
    out.append((REQUEST_BATCHES, RolloutRequestBatch(requests=batch)))
    out.append((RESULT_BATCHES, RolloutResultBatch(results=[m for t, m in out if t == RESULTS][-2:])))
    return out


def record_trials(rec: BagRecorder, messages: list[tuple[str, object]]) -> BagRecorder:
    """Record ``messages`` as the learner does: a trial ends after every message but a request."""
    for topic, m in messages:
        rec.record(topic, m)
        if topic != REQUESTS:
            rec.end_trial()
    return rec


def write_bag(path: Path, messages: list[tuple[str, object]]) -> None:
    with BagRecorder(path) as rec:
        record_trials(rec, messages)


def test_bag_is_rosbag2_mcap_and_an_independent_reader_gets_every_message_back(tmp_path):
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    sent = sample_messages()
    bag = tmp_path / "run1"
    write_bag(bag, sent)

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run1.mcap"] and meta["message_count"] == len(sent)
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics[REQUESTS]["message_count"] == 9 and topics[UPDATES]["message_count"] == 3
    assert topics[RUN_INFO]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert topics[REQUESTS]["topic_metadata"]["offered_qos_profiles"][0]["history"] == "keep_all"
    for name, t in topics.items():
        tm = t["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        # the type hash is rosidl's own (share/pi2_msgs/msg/*.json, generated at build time)
        stem = tm["type"].rsplit("/", 1)[1]
        rosidl = json.loads((Path(sys.prefix) / "share/pi2_msgs/msg" / f"{stem}.json").read_text())
        assert tm["type_description_hash"] == rosidl["type_hashes"][0]["hash_string"], name

    classes = {"pi2_msgs/msg/RunInfo": RunInfo, "pi2_msgs/msg/RolloutRequest": RolloutRequest,
               "pi2_msgs/msg/RolloutResult": RolloutResult, "pi2_msgs/msg/PolicyUpdate": PolicyUpdate,
               "pi2_msgs/msg/RolloutRequestBatch": RolloutRequestBatch,
               "pi2_msgs/msg/RolloutResultBatch": RolloutResultBatch}
    with (bag / "run1.mcap").open("rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        # a batch's schema carries the definitions it nests, as ros2msg readers (Foxglove) expect
        nested = next(s.data.decode() for s in summary.schemas.values() if s.name.endswith("RequestBatch"))
        assert "MSG: pi2_msgs/RolloutRequest" in nested and "MSG: pi2_msgs/DmpDefinition" in nested
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())
        got = [(channel.topic, deserialize_message(message.data, classes[schema.name]))
               for schema, channel, message in reader.iter_messages(log_time_order=True)]
    assert len(got) == len(sent)
    for (t1, m1), (t2, m2) in zip(sent, got, strict=True):
        assert t1 == t2
        assert type(m1) is type(m2)
        assert m1 == m2  # (not the bytes: rclpy leaves CDR alignment padding uninitialised)

    # and the project's own reader agrees
    with open_bag(bag) as b:
        assert [(t, type(m)) for t, _, m in b.messages()] == [(t, type(m)) for t, m in sent]
        assert b.run_info.run_id == "rec-test"
        assert b.custom_data["pi2.recording_seconds"]


def test_recorder_never_overwrites(tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(BagExistsError, match="taken exists already"):
        BagRecorder(tmp_path / "taken")


def test_end_trial_makes_everything_recorded_so_far_durable(tmp_path):
    """Without close (as after a SIGKILL) every message up to the last end_trial is in the file."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    sent = sample_messages(2)
    rec = record_trials(BagRecorder(tmp_path / "open"), sent)
    copy = tmp_path / "copy.mcap"
    shutil.copy(rec.mcap_path, copy)  # the file as a killed process would leave it
    n = 0
    try:
        for record in StreamReader(copy.open("rb")).records:
            n += isinstance(record, Message)
    except Exception:
        pass  # no footer: the stream ends in the middle of nowhere
    assert n == len(sent)
    rec.close()


def _metadata(folder: Path, storage: str = "mcap", files: tuple[str, ...] = ()) -> None:
    doc = {"rosbag2_bagfile_information": {"version": 9, "storage_identifier": storage,
                                           "relative_file_paths": list(files), "message_count": 0,
                                           "topics_with_message_count": [], "duration": {"nanoseconds": 0},
                                           "starting_time": {"nanoseconds_since_epoch": 0}}}
    (folder / "metadata.yaml").write_text(yaml.safe_dump(doc))


def broken_bags(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """name -> (path, text the error must contain)."""
    cases: dict[str, tuple[Path, str]] = {}
    cases["missing"] = (tmp_path / "nope", "no such bag")
    empty_dir = tmp_path / "emptydir"
    empty_dir.mkdir()
    cases["empty folder"] = (empty_dir, "not a rosbag2 bag")
    # truncated: a complete bag whose MCAP lost its tail
    whole = tmp_path / "whole"
    write_bag(whole, sample_messages(1))
    trunc = tmp_path / "trunc"
    shutil.copytree(whole, trunc)
    data = (whole / "whole.mcap").read_bytes()
    (trunc / "whole.mcap").write_bytes(data[: len(data) // 2])
    cases["truncated"] = (trunc, "truncated")
    # unfinished: the writer was killed (no metadata.yaml)
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "unfinished.mcap").write_bytes(data[: len(data) // 2])
    cases["unfinished"] = (unfinished, "pi2 bag recover")
    zero = tmp_path / "zero"
    zero.mkdir()
    (zero / "zero.mcap").write_bytes(b"")
    _metadata(zero, files=("zero.mcap",))
    cases["zero bytes"] = (zero, "empty (0 bytes)")
    notmcap = tmp_path / "notmcap"
    notmcap.mkdir()
    (notmcap / "notmcap.mcap").write_bytes(b"SQLite format 3\x00" + b"\x00" * 100)
    _metadata(notmcap, files=("notmcap.mcap",))
    cases["not MCAP"] = (notmcap, "not an MCAP file")
    sqlite = tmp_path / "sqlite"
    sqlite.mkdir()
    (sqlite / "sqlite_0.db3").write_bytes(b"SQLite format 3\x00")
    _metadata(sqlite, storage="sqlite3", files=("sqlite_0.db3",))
    cases["sqlite"] = (sqlite, "MCAP bags only")
    nomsg = tmp_path / "nomsg"
    BagRecorder(nomsg).close()
    cases["no messages"] = (nomsg, "empty (no messages")
    norun = tmp_path / "norun"
    write_bag(norun, [m for m in sample_messages(1) if m[0] != RUN_INFO])
    cases["not a pi2 bag"] = (norun, "not a pi2 training bag")
    other = tmp_path / "otherversion"
    msgs = sample_messages(1)
    msgs[0][1].contract_version = CONTRACT_VERSION + 1
    write_bag(other, msgs)
    cases["other contract"] = (other, f"contract version {CONTRACT_VERSION + 1}")
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "metadata.yaml").write_text(": : [not yaml")
    cases["bad metadata"] = (garbage, "metadata.yaml")
    return cases


def test_unreadable_bags_give_clear_errors_naming_the_file(tmp_path):
    for name, (path, text) in broken_bags(tmp_path).items():
        with pytest.raises(BagError) as err:
            open_bag(path).close()
        assert text in str(err.value), (name, str(err.value))
        assert str(path) in str(err.value), (name, str(err.value))


def test_cli_reports_a_bad_bag_without_a_traceback(tmp_path, capsys):
    from pi2_ros.cli import main

    cases = broken_bags(tmp_path)
    for name in ("truncated", "not MCAP", "other contract", "unfinished", "missing"):
        path, text = cases[name]
        for argv in (["bag", "info", str(path)], ["replay", str(path), "--rerun"],
                     ["report", str(path), "--out", str(tmp_path / "rep")], ["bag", "recover", str(path)]):
            if argv[1] == "recover" and name != "not MCAP":
                continue
            code = main(argv)
            err = capsys.readouterr().err
            assert code == 1, (name, argv, err)
            assert text in err and str(path) in err, (name, argv, err)
    # and as a separate process: an error line, no traceback
    path, text = cases["truncated"]
    out = subprocess.run([sys.executable, "-m", "pi2_ros.cli", "bag", "info", str(path)], capture_output=True,
                         text=True, timeout=60, env={**os.environ, "PYTHONPATH": str(REPO)}, cwd=REPO)
    assert out.returncode == 1 and "Traceback" not in out.stderr and text in out.stderr, out.stderr


def test_bag_info_prints_topics_counts_config_and_final_cost(tmp_path, capsys):
    from pi2_ros.recording.info import format_text, summarize

    write_bag(tmp_path / "b", sample_messages(3))
    s = summarize(str(tmp_path / "b"))
    assert s["topics"][REQUESTS]["count"] == 9 and s["topics"][UPDATES]["count"] == 3
    assert s["final_cost"] == 8.0 and s["updates"] == 3 and s["seed"] == 7
    assert s["config"]["task_params"] == {"n_dofs": 2}
    text = format_text(s)
    for want in ("/pi2/rollout_requests", "final cost: 8", "config:", "task: viapoint", "versions:"):
        assert want in text
    from pi2_ros.cli import main

    assert main(["bag", "info", str(tmp_path / "b"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["final_cost"] == 8.0
