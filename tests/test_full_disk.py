"""A full disk: the learner stops with one error line and leaves a bag that is valid up to its last complete
trial; `pi2 bag recover` cannot rebuild a bag in place on a full disk and says so, and `--out` rebuilds it
elsewhere. The disk is a real file system that fills: a small tmpfs, mounted for the test (needs root)."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

pytest.importorskip("rclpy")

from rosprocs import start_executor, start_learner
from test_recording import sample_messages, write_bag
from test_recover import KILLED

from pi2_ros.cli import main
from pi2_ros.recording.reader import open_bag
from pi2_ros.recording.recorder import BagPathError, BagRecorder
from pi2_ros.recording.run import load_run


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MB tmpfs at tmp_path/disk, unmounted afterwards."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    out = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m,mode=0755", "tmpfs", str(mount)],
                         capture_output=True, text=True, timeout=30)
    if out.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {out.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, timeout=30)


def test_a_full_disk_stops_the_run_with_one_line_and_a_valid_bag(after_sigkill, small_disk, procs, tmp_path):
    bag = small_disk / "run"
    procs.append(start_executor(tmp_path, "ex0"))
    ln = start_learner(tmp_path, **KILLED, n_updates=100000, bag=bag)
    procs.append(ln)
    code = ln.wait(240)
    output = ln.output()
    assert code == 1, output
    errors = [line for line in output.splitlines() if "[ERROR]" in line]
    assert len(errors) == 1 and "Traceback" not in output, output[-3000:]
    assert str(bag) in errors[0] and "No space left on device" in errors[0], errors
    assert "closed at the last complete trial" in errors[0], errors
    logged = [line for line in output.splitlines() if "noiseless cost" in line and "update " in line]
    last_logged = int(logged[-1].split("update ")[1].split("/")[0])

    run = load_run(bag)  # valid as it is: every reader opens it, checksums and all
    n = len(run.updates)
    assert 10 < n and n >= last_logged - 1, (n, last_logged)
    assert [u.update for u in run.updates] == list(range(n))
    accepted = run.accepted()
    for u in range(n):  # complete up to its last update
        for k in range(10 if u == 0 else 5):
            assert (u, k) in accepted, (u, k)
    assert not (bag / ".pi2-reserve").exists()
    assert main(["bag", "info", str(bag)]) == 0


def test_recover_on_a_full_disk_says_so_and_rebuilds_the_bag_elsewhere(small_disk, tmp_path, capsys):
    whole = tmp_path / "whole"
    write_bag(whole, sample_messages(3))
    data = (whole / "whole.mcap").read_bytes()
    bag = small_disk / "whole"  # the bag of a killed run (no metadata.yaml, the file cut) on the small disk
    bag.mkdir()
    (bag / "whole.mcap").write_bytes(data[: len(data) * 2 // 3])
    with (small_disk / "filler").open("wb", buffering=0) as f:  # fill the disk up
        try:
            while True:
                f.write(bytes(4096))
        except OSError:
            pass
    with pytest.raises(BagPathError, match="No space left on device"):  # no new bag on a full disk
        BagRecorder(small_disk / "new")
    assert not (small_disk / "new").exists()
    assert main(["bag", "recover", str(bag)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and "--out DIR" in err[0], err
    assert not any(p.name.startswith(".whole.recover-") for p in small_disk.iterdir())  # nothing left behind
    assert main(["bag", "recover", str(bag), "--out", str(tmp_path / "rebuilt")]) == 0
    assert "kept" in capsys.readouterr().out
    with open_bag(tmp_path / "rebuilt") as b:
        assert b.message_count > 0
    shutil.rmtree(tmp_path / "rebuilt")
