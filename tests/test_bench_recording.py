"""``pi2 bench recording`` end to end on a short case: paired runs with and without a bag, written as JSON."""

from __future__ import annotations

import json
import math

import pytest


@pytest.mark.timeout(300)
def test_recording_bench_pairs_runs_with_and_without_a_bag_and_writes_json(tmp_path, capsys):
    from pi2_ros.cli import main

    out = tmp_path / "recording.json"
    code = main(["bench", "recording", "--cases", "viapoint50", "--updates", "4", "--repeats", "2",
                 "--json", str(out)])
    (row,) = json.loads(out.read_text())["results"]
    assert code == (0 if row["meets_target"] else 1)
    runs = row["runs"]
    # ABBA: the order alternates between repeats; both runs of a repeat train with the same seed
    assert [(r["repeat"], r["bag"]) for r in runs] == [(0, False), (0, True), (1, True), (1, False)]
    for r in runs:
        assert len(r["update_s"]) == 3 and r["train_s"] > 0  # the updates after the first
        if r["bag"]:
            assert r["bag_bytes"] > 10_000 and r["messages"] >= 1 + 4 * 3 and r["recorder_s"] > 0
    with_ = {r["repeat"]: r["train_s"] for r in runs if r["bag"]}
    without = {r["repeat"]: r["train_s"] for r in runs if not r["bag"]}
    geo = math.sqrt(with_[0] / without[0] * with_[1] / without[1])
    assert row["train_ratio"]["ratio"] == pytest.approx(geo)
    assert row["train_ratio"]["low_90"] <= geo <= row["train_ratio"]["high_90"]
    assert row["meets_target"] == (geo < 1.03)
    assert row["established"] == (row["train_ratio"]["high_90"] < 1.03)
    assert "training time, paired" in capsys.readouterr().out
