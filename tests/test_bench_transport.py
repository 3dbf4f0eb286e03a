"""``pi2 bench transport`` end to end on a small case: the floor, in-process and over ROS, written as JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest


@pytest.mark.timeout(300)
def test_transport_bench_measures_floor_in_process_and_ros_and_writes_json(tmp_path, capsys):
    from pi2_ros.cli import main

    out = tmp_path / "transport.json"
    code = main(["bench", "transport", "--cases", "viapoint10", "--updates", "6", "--round-trips", "20",
                 "--repeats", "2", "--json", str(out)])
    assert code == 0
    (row,) = json.loads(out.read_text())["results"]
    assert row["case"] == "viapoint10" and len(row["repeats"]) == 2
    for r in row["repeats"]:
        assert r["floor"]["request_bytes"] > 1000 and r["floor"]["round_trip_ms_median"] > 0
        assert r["in_process_s_per_update"] > 0 and r["ros_1_executors_s_per_update"] > 0
        assert r["ros_2_executors_s_per_update"] > 0
    for key in ("ros_cost_over_floor", "ros_1_over_in_process", "ros_2_over_1_rollouts_per_s"):
        values = [r[key] for r in row["repeats"]]
        assert row[key] == pytest.approx(sum(values) / 2)  # the median of two repeats
    assert [r["ros_first"] for r in row["repeats"]] == [False, True]  # repeats alternate the order
    for r in row["repeats"]:
        # every update after the first
        assert len(r["update_s"]["in_process"]) == len(r["update_s"]["ros_1_executors"]) == 5
    pooled = row["pooled_ros_1_over_in_process"]
    ros = np.concatenate([r["update_s"]["ros_1_executors"] for r in row["repeats"]])
    local = np.concatenate([r["update_s"]["in_process"] for r in row["repeats"]])
    assert pooled["ratio"] == pytest.approx(np.median(ros) / np.median(local))
    assert pooled["low_90"] <= pooled["ratio"] <= pooled["high_90"]
    assert row["ros_cost_over_floor_interval"]["median"] == pytest.approx(row["ros_cost_over_floor"])
    ratios = [r["ros_1_over_in_process"] for r in row["repeats"]]
    assert row["paired_ros_1_over_in_process"]["ratio"] == pytest.approx(np.sqrt(ratios[0] * ratios[1]))
    assert "median over repeats" in capsys.readouterr().out


def test_block_medians_leave_out_the_update_that_spans_the_other_sides_turn():
    from pi2_ros.bench.transport import block_medians

    # blocks of 3 updates; between blocks the other side had its turn (a 100-s gap)
    stamps = [0.0, 1.0, 2.0, 102.0, 104.0, 106.0]
    assert block_medians(stamps, 3) == [1.0, 2.0]


@pytest.mark.timeout(300)
def test_interleaved_transport_bench_takes_turns_block_by_block(tmp_path):
    from pi2_ros.cli import main

    out = tmp_path / "interleaved.json"
    code = main(["bench", "transport", "--cases", "viapoint10", "--interleave", "3", "--repeats", "2",
                 "--json", str(out)])
    assert code == 0
    (row,) = json.loads(out.read_text())["results"]
    assert row["rounds"] == 2 and len(row["pairs"]) == 8  # 4 blocks a side per round: 4 pairs
    ratios = np.array([a / b for a, b in row["pairs"]])
    geo = [np.exp(np.log(ratios[:4]).mean()), np.exp(np.log(ratios[4:]).mean())]
    assert row["round_ratios"] == pytest.approx(geo)
    assert row["ratio"]["ratio"] == pytest.approx(np.sqrt(geo[0] * geo[1]))
    assert row["compare"] == "in-process" and row["sides_executors"] == [1, 0]
    assert row["executors_used"] == [[1, 0], [1, 0]]


@pytest.mark.timeout(300)
def test_interleaved_executor_comparison_runs_two_ros_groups_apart(tmp_path):
    from pi2_ros.cli import main

    out = tmp_path / "executors.json"
    code = main(["bench", "transport", "--cases", "viapoint10", "--interleave", "3", "--repeats", "1",
                 "--compare", "executors", "--json", str(out)])
    assert code == 0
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
