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
