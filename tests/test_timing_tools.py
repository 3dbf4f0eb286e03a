"""tools/timing/side_by_side.py, the side-by-side timing designs (lab tooling outside the package), on small
cases: the turns, the pairs and the ratios they give."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "timing" / "side_by_side.py"


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("side_by_side", TOOL)
    module = importlib.util.module_from_spec(spec)
    sys.modules["side_by_side"] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("side_by_side", None)


def test_block_medians_leave_out_the_update_that_spans_the_other_sides_turn(tool):
    # blocks of 3 updates; between blocks the other side had its turn (a 100-s gap)
    stamps = [0.0, 1.0, 2.0, 102.0, 104.0, 106.0]
    assert tool.block_medians(stamps, 3) == [1.0, 2.0]


@pytest.mark.parametrize("phase", [0, 1])
def test_interleaved_pairs_compare_neighbouring_blocks_without_their_first_updates(tool, phase):
    block = 5
    # update_s[i] is update i + 1; blocks of 5 updates (0-4, 5-9, ...); recorded blocks are 10 % slower, and
    # the first 2 updates of every block are outliers that must not count
    times = []
    for update in range(1, 4 * block):
        b = update // block
        t = 1.1 if (b + phase) % 2 == 0 else 1.0
        times.append(50.0 if update % block < 2 else t)
    pairs = tool.interleaved_pairs(times, block, phase)
    assert pairs == [(1.1, 1.0), (1.1, 1.0)]  # (on, off) for blocks 0-1 and 2-3, whichever came first


@pytest.mark.timeout(300)
def test_interleaved_transport_takes_turns_block_by_block(tool, tmp_path):
    out = tmp_path / "interleaved.json"
    assert tool.main(["transport", "--case", "viapoint10", "--block", "3", "--rounds", "2",
                      "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())["results"]
    assert row["rounds"] == 2 and len(row["pairs"]) == 8  # 4 blocks a side per round: 4 pairs
    ratios = np.array([a / b for a, b in row["pairs"]])
    geo = [np.exp(np.log(ratios[:4]).mean()), np.exp(np.log(ratios[4:]).mean())]
    assert row["round_ratios"] == pytest.approx(geo)
    assert row["ratio"]["ratio"] == pytest.approx(np.sqrt(geo[0] * geo[1]))
    assert row["compare"] == "in-process" and row["sides_executors"] == [1, 0]
    assert row["executors_used"] == [[1, 0], [1, 0]]


@pytest.mark.timeout(300)
def test_interleaved_executor_comparison_runs_two_ros_groups_apart(tool, tmp_path):
    out = tmp_path / "executors.json"
    assert tool.main(["transport", "--case", "viapoint10", "--block", "3", "--rounds", "1",
                      "--compare", "executors", "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())["results"]
    assert row["sides_executors"] == [1, 2] and len(row["pairs"]) == 4
    assert row["executors_used"] == [[1, 2]]  # each learner saw only its own executors (separate domains)
    assert row["ratio"]["ratio"] > 0
    # the machine's own ceiling, measured in the same round: plain processes, no learner, no ROS
    (ceiling,) = row["ceilings"]
    assert len(ceiling["single_s"]) == len(ceiling["parallel_s"]) == 4
    assert all(t > 0 for t in ceiling["single_s"] + ceiling["parallel_s"])
    single, parallel = np.array(ceiling["single_s"]), np.array(ceiling["parallel_s"])
    assert ceiling["ratio"]["ratio"] == pytest.approx(np.exp(np.log(single / parallel).mean()))
    assert row["of_ceiling"]["ratio"] == pytest.approx(row["ratio"]["ratio"] / ceiling["ratio"]["ratio"])


@pytest.mark.timeout(300)
def test_recorder_in_blocks_pairs_neighbouring_blocks_of_one_recorded_run(tool, tmp_path):
    out, keep = tmp_path / "recording.json", tmp_path / "work"
    assert tool.main(["recording", "--case", "viapoint50", "--block", "3", "--repeats", "2",
                      "--updates", "13", "--keep", str(keep), "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())["results"]
    assert [r["phase"] for r in row["runs"]] == [0, 1]  # which block records first alternates
    for r in row["runs"]:
        assert len(r["update_s"]) == 12 and len(r["pairs"]) == 2  # blocks 0-1 and 2-3 (update 12 is alone)
    pairs = [p for r in row["runs"] for p in r["pairs"]]
    geo = np.exp(np.mean([np.log(a / b) for a, b in pairs]))
    assert row["block_ratio"]["ratio"] == pytest.approx(geo)
    assert row["meets_target"] == (geo < 1.03)
    assert (keep / "viapoint50_0_interleaved").is_dir()  # the (half-)recorded bag


def test_the_tool_is_not_part_of_the_installed_package():
    import pi2_ros.bench.recording
    import pi2_ros.bench.transport

    for module in (pi2_ros.bench.transport, pi2_ros.bench.recording):
        text = Path(module.__file__).read_text()
        assert "interleave" not in text and "go_" not in text and "PI2_BENCH" not in text
