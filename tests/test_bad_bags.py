"""Damaged bags: every pi2 command that reads a bag ends with exactly one line on stderr naming the file and
what is wrong (exit code 1, never a traceback), whatever the damage: single-bit flips anywhere in the MCAP
file, 4 KB overwritten, a cut file, a metadata.yaml that is not UTF-8 or disagrees with the file or names
another file, a configuration whose sizes are absurd, a task that is not registered. `pi2 bag recover`
keeps every intact chunk of a damaged file and says how many messages it lost."""

from __future__ import annotations

import io
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")

from mcap.reader import make_reader
from test_recording import REPO, sample_messages, write_bag

from pi2_ros.cli import main
from pi2_ros.recording.reader import open_bag
from pi2_ros.recording.recover import recover
from pi2_ros.topics import RUN_INFO


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A small bag as the recorder writes it: 3 updates of the 2-DOF arm, one chunk per trial."""
    path = tmp_path_factory.mktemp("good") / "good"
    write_bag(path, sample_messages(3))
    return path


def copy(good: Path, to: Path) -> tuple[Path, Path]:
    """A copy of ``good`` at ``to`` (the folder keeps its name, so the MCAP file keeps its own)."""
    bag = to / good.name
    shutil.copytree(good, bag)
    return bag, bag / f"{good.name}.mcap"


def cli(argv: list[str], capsys) -> tuple[int, str]:
    """Run a pi2 command in process as the `pi2` script would: (exit code, stderr)."""
    try:
        code = main(argv)
    except SystemExit as exc:  # what Python does with SystemExit("text") at the top
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
            code = 1
        else:
            code = int(exc.code or 0)
    return code, capsys.readouterr().err


def commands(bag: Path, tmp: Path) -> list[list[str]]:
    return [["bag", "info", str(bag)], ["report", str(bag), "--out", str(tmp / "report"), "--no-movement"],
            ["replay", str(bag), "--rerun"], ["replay", str(bag)], ["train", "--resume", str(bag)]]


def assert_refused_everywhere(bag: Path, tmp: Path, capsys, what: str, recoverable: bool = True) -> None:
    """Every command refuses ``bag`` with one line naming it; `pi2 bag recover --out` either rebuilds a bag
    that opens, or refuses with one line too."""
    for argv in commands(bag, tmp):
        code, err = cli(argv, capsys)
        lines = err.strip().splitlines()
        assert code == 1, (what, argv, code, err)
        assert len(lines) == 1 and str(bag) in lines[0] and "Traceback" not in err, (what, argv, err)
    if recoverable:
        out = tmp / f"recovered-{bag.parent.name}"
        code, err = cli(["bag", "recover", str(bag), "--out", str(out)], capsys)
        if code == 0:
            open_bag(out, require_run_info=False).close()
            shutil.rmtree(out)
        else:
            lines = err.strip().splitlines()
            assert code == 1 and len(lines) == 1 and str(bag) in lines[0], (what, err)


def _bit_flips(size: int, rng: np.random.Generator) -> list[int]:
    """Byte offsets to flip a bit at: the header, the end, and a spread over the whole file."""
    return sorted({8, 20, size - 9, size - 12, size - 30, *map(int, rng.integers(0, size, 9))})


def test_every_single_bit_flip_in_the_mcap_file_is_refused_by_every_command(good, tmp_path, capsys):
    rng = np.random.default_rng(11)
    data = (good / "good.mcap").read_bytes()
    for i, offset in enumerate(_bit_flips(len(data), rng)):
        bag, mcap = copy(good, tmp_path / f"flip{i}")
        damaged = bytearray(data)
        damaged[offset] ^= 1 << int(rng.integers(8))
        mcap.write_bytes(bytes(damaged))
        assert_refused_everywhere(bag, tmp_path, capsys, f"bit flip at byte {offset} of {len(data)}")


def test_overwritten_and_cut_files_and_bad_metadata_are_refused_by_every_command(good, tmp_path, capsys):
    rng = np.random.default_rng(12)
    data = (good / "good.mcap").read_bytes()
    cases: dict[str, Path] = {}
    for offset in (100, len(data) // 2, len(data) - 4200):  # 4 KB of noise
        bag, mcap = copy(good, tmp_path / f"noise{offset}")
        mcap.write_bytes(data[:offset] + rng.bytes(4096) + data[offset + 4096:])
        cases[f"4 KB overwritten at {offset}"] = bag
    for cut in (9, len(data) // 3, len(data) - 1):
        bag, mcap = copy(good, tmp_path / f"cut{cut}")
        mcap.write_bytes(data[:cut])
        cases[f"cut at {cut}"] = bag
    meta_text = (good / "metadata.yaml").read_text()
    bag, _ = copy(good, tmp_path / "latin1")
    (bag / "metadata.yaml").write_bytes(meta_text.replace("rosbags", "rosb\xe4gs").encode("latin-1"))
    cases["metadata.yaml not UTF-8"] = bag
    bag, _ = copy(good, tmp_path / "count")
    doc = yaml.safe_load(meta_text)
    doc["rosbag2_bagfile_information"]["topics_with_message_count"][0]["message_count"] += 1
    (bag / "metadata.yaml").write_text(yaml.safe_dump(doc))
    cases["metadata.yaml count differs"] = bag
    bag, _ = copy(good, tmp_path / "elsewhere")
    (bag / "metadata.yaml").write_text(meta_text.replace("- good.mcap", "- ../good/good.mcap"))
    cases["metadata.yaml names a file elsewhere"] = bag
    for what, bag in cases.items():
        assert_refused_everywhere(bag, tmp_path, capsys, what)


def _with_run_info(good: Path, to: Path, **changes: object) -> Path:
    """A valid bag (checksums and all) whose RunInfo differs: ``config`` entries and RunInfo fields."""
    messages = sample_messages(3)
    info = messages[0][1]
    config = yaml.safe_load(info.config_yaml)
    for key, value in changes.items():
        if key in ("task", "n_dofs"):
            if key == "task":
                info.task = config["task"] = value
            else:
                config["task_params"]["n_dofs"] = value
    info.config_yaml = yaml.safe_dump(config)
    assert messages[0][0] == RUN_INFO
    bag = to / good.name
    write_bag(bag, messages)
    return bag


def test_absurd_sizes_and_unknown_tasks_from_a_valid_bag_are_refused_by_every_command(good, tmp_path, capsys):
    cases = {
        "n_dofs 10^12": _with_run_info(good, tmp_path / "huge", n_dofs=10**12),
        "task 'os'": _with_run_info(good, tmp_path / "os", task="os"),
        "task '../../etc/passwd'": _with_run_info(good, tmp_path / "path", task="../../etc/passwd"),
    }
    for what, bag in cases.items():
        assert_refused_everywhere(bag, tmp_path, capsys, what, recoverable=False)


def test_a_damaged_bag_as_a_separate_process_prints_one_line_and_no_traceback(good, tmp_path):
    bag, mcap = copy(good, tmp_path / "proc")
    data = bytearray(mcap.read_bytes())
    data[len(data) // 2] ^= 0x10
    mcap.write_bytes(bytes(data))
    for argv in (["bag", "info", str(bag)], ["train", "--resume", str(bag)]):
        out = subprocess.run([sys.executable, "-m", "pi2_ros.cli", *argv], capture_output=True, text=True,
                             timeout=120, cwd=REPO)
        assert out.returncode == 1 and "Traceback" not in out.stderr, out.stderr
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and str(bag) in lines[0] and "CRC" in lines[0], out.stderr


def test_recover_keeps_every_intact_chunk_and_says_how_many_messages_it_lost(good, tmp_path, capsys):
    with open_bag(good) as b:
        recorded = [(m.topic, m.timestamp, m.data) for m in b.raw()]
    data = (good / "good.mcap").read_bytes()
    with (good / "good.mcap").open("rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    victim = chunks[len(chunks) // 2]
    in_victim = {m.log_time for _, _, m in make_reader(io.BytesIO(data)).iter_messages()
                 if victim.message_start_time <= m.log_time <= victim.message_end_time}
    bag, mcap = copy(good, tmp_path / "onechunk")
    start = victim.chunk_start_offset + 60  # inside the chunk's records
    mcap.write_bytes(data[:start] + bytes(b ^ 0xA5 for b in data[start:start + 200]) + data[start + 200:])
    code, err = cli(["bag", "info", str(bag)], capsys)
    assert code == 1 and "CRC" in err
    out = tmp_path / "rebuilt"
    code = main(["bag", "recover", str(bag), "--out", str(out)])
    said = capsys.readouterr().out
    assert code == 0, said
    with open_bag(out) as b:
        kept = [(m.topic, m.timestamp, m.data) for m in b.raw()]
    assert kept == [r for r in recorded if r[1] not in in_victim]  # every other chunk's messages, unchanged
    assert f"lost {len(in_victim)} message" in said and "skipped 1 damaged record" in said, said
    assert mcap.read_bytes()[:start] == data[:start]  # --out leaves the damaged bag as it is


def test_recover_in_place_and_not_into_a_place_that_cannot_be_written(good, tmp_path, capsys):
    bag, mcap = copy(good, tmp_path / "inplace")
    data = bytearray(mcap.read_bytes())
    data[len(data) // 2] ^= 0x01
    mcap.write_bytes(bytes(data))
    other, _ = copy(bag, tmp_path / "other")
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    code = main(["bag", "recover", str(other), "--out", str(blocked / "rebuilt")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and str(blocked) in err[0], err
    report = recover(bag)
    assert report.backup is not None and report.backup.exists() and 0 < report.total
    assert report.lost is not None and report.total + report.lost == len(sample_messages(3))
    with open_bag(bag) as b:
        assert sum(t.count for t in b.topics.values()) == report.total


def test_train_refuses_a_bag_it_cannot_write_before_it_starts_anything(tmp_path, capsys):
    import time

    blocked = tmp_path / "a-file"
    blocked.write_text("")
    (tmp_path / "taken").mkdir()
    for bag, says in ((blocked / "run", "is not a directory"), (tmp_path / "taken", "exists already")):
        t0 = time.monotonic()
        code, err = cli(["train", "--bag", str(bag), "--updates", "1"], capsys)
        lines = err.strip().splitlines()
        assert code == 1 and len(lines) == 1 and str(bag) in lines[0] and says in lines[0], err
        assert time.monotonic() - t0 < 10  # no executor was started (the no_leftovers fixture checks too)


def test_each_chunks_crc_is_checked_as_it_is_read_when_the_file_has_no_other_checksum(good, tmp_path, capsys):
    """A bag from a writer that leaves the data section and summary CRCs at 0 (none): a flipped bit in a
    chunk is still named, by the chunk's own CRC, when the chunk is read."""
    from pi2_ros.recording.integrity import _layout

    bag, mcap = copy(good, tmp_path / "chunkcrc")
    data = bytearray(mcap.read_bytes())
    with mcap.open("rb") as f:
        _, footer_at, _, data_end_at, _ = _layout(f)
        f.seek(0)
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    data[data_end_at + 9:data_end_at + 13] = bytes(4)  # data_section_crc: none
    data[footer_at + 25:footer_at + 29] = bytes(4)  # summary_crc: none
    data[chunks[len(chunks) // 2].chunk_start_offset + 80] ^= 0x08
    mcap.write_bytes(bytes(data))
    code, err = cli(["bag", "info", str(bag)], capsys)
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and str(mcap) in lines[0] and "checksum mismatch" in lines[0], err
