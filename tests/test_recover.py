"""Nothing lost: a learner killed with SIGKILL loses at most the trial in flight, and `pi2 bag recover`
turns its bag into a complete valid one, saying how many messages it kept."""

from __future__ import annotations

import shutil

import pytest

pytest.importorskip("rclpy")

from mcap.records import Message
from mcap.stream_reader import StreamReader
from rosprocs import start_executor, start_learner
from test_recording import record_trials, sample_messages

from pi2_ros.cli import main
from pi2_ros.recording.reader import BagError, open_bag
from pi2_ros.recording.recorder import BagRecorder
from pi2_ros.recording.recover import recover
from pi2_ros.recording.run import load_run
from pi2_ros.topics import RESULT_BATCHES, RESULTS, UPDATES

# the learner of every run here: the 2-DOF arm, run id "killed"
KILLED = {"task_params": '{"n_dofs": 2}', "run_id": "killed", "seed": 5}


def test_killed_learner_loses_at_most_the_trial_in_flight(after_sigkill, procs, tmp_path, capsys):
    bag = tmp_path / "killed"
    procs.append(start_executor(tmp_path, "ex0"))
    ln = start_learner(tmp_path, **KILLED, n_updates=100000, bag=bag)
    procs.append(ln)
    assert ln.wait_for_output("update 4/", 60), ln.output()
    ln.kill()
    logged = [line for line in ln.output().splitlines() if "noiseless cost" in line and "update " in line]
    last_logged = int(logged[-1].split("update ")[1].split("/")[0])  # updates done, as the learner said

    with pytest.raises(BagError, match=r"unfinished bag.*pi2 bag recover"):
        open_bag(bag)
    assert main(["bag", "recover", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "kept" in out and "messages" in out, out
    assert (bag / "killed.mcap.damaged").exists()

    run = load_run(bag)
    n = len(run.updates)
    assert n >= last_logged, (n, last_logged)  # every update the learner reported is in the bag
    assert [u.update for u in run.updates] == list(range(n))
    accepted = run.accepted()
    assert (0, -1) in accepted
    for u in range(n):  # complete up to the last update: every roll-out it used is there
        for k in range(10 if u == 0 else 5):
            assert (u, k) in accepted, (u, k)
    # nothing recorded is missing in between: results can be ahead of the last recorded update only by
    # what was in flight (the next update's batch; the learner may run an update's evaluation with the
    # following batch), never by a later update -- a lost update message would show up here
    assert max(u for u, _ in accepted) <= n + 1, (n, sorted(k for k in accepted if k[0] >= n))
    with open_bag(bag) as b:
        last_topic = list(b.raw())[-1].topic
    # the bag ends at a trial boundary (end_trial after a result / result batch / update)
    assert last_topic in (RESULTS, RESULT_BATCHES, UPDATES), last_topic
    kept = int(out.split("kept ")[1].split(" ")[0])
    assert kept == sum(t.count for t in run.topics.values())

    # recovering again changes nothing
    assert main(["bag", "recover", str(bag)]) == 0
    assert "complete already" in capsys.readouterr().out


def _complete_messages_before(data: bytes) -> int:
    n = 0
    try:
        for record in StreamReader(__import__("io").BytesIO(data)).records:
            n += isinstance(record, Message)
    except Exception:
        pass
    return n


def test_recover_keeps_every_complete_trial_wherever_the_file_was_cut(tmp_path):
    sent = sample_messages(3)
    rec = record_trials(BagRecorder(tmp_path / "src"), sent)
    data = rec.mcap_path.read_bytes()  # as left by a killed process (no close)
    rec.close()
    for fraction in (0.2, 0.45, 0.7, 0.99, 1.0):
        cut = data[: int(len(data) * fraction)]
        want = _complete_messages_before(cut)
        bag = tmp_path / f"cut{int(fraction * 100)}"
        bag.mkdir()
        (bag / f"{bag.name}.mcap").write_bytes(cut)
        if want == 0:
            with pytest.raises(BagError, match="nothing to recover"):
                recover(bag)
            continue
        report = recover(bag, backup=False)
        assert report.total == want, fraction
        with open_bag(bag, require_run_info=False) as b:
            got = list(b.messages())
        assert len(got) == want
        assert [m for _, _, m in got] == [m for _, m in sent[:want]]
        assert not (bag / f"{bag.name}.mcap.damaged").exists()


def test_recover_refuses_what_is_not_mcap(tmp_path):
    bag = tmp_path / "junk"
    bag.mkdir()
    (bag / "junk.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        recover(bag)
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "empty.mcap").write_bytes(b"")
    with pytest.raises(BagError, match="empty"):
        recover(empty)
    shutil.rmtree(bag)
