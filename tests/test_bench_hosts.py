"""The arithmetic of ``pi2 bench hosts``: the Amdahl projection and tc rate units."""

from __future__ import annotations

import math

import pytest

from pi2_ros.bench.hosts import _rate_bits, amdahl


def test_amdahl_one_run_is_bounded_by_its_serial_part_and_its_roll_outs_per_update():
    t_r, s = 0.06, 0.01  # a dog roll-out, the learner's serial part
    proj = {p["hosts"]: p for p in amdahl(t_r, s, [1, 2, 3, 6, 12], runs=1)}
    assert proj[1]["update_s"] == pytest.approx(s + 6 * t_r)
    assert proj[2]["update_s"] == pytest.approx(s + 3 * t_r)
    # from 6 hosts on, one update is one roll-out long: more hosts give nothing
    assert proj[6]["update_s"] == proj[12]["update_s"] == pytest.approx(s + t_r)
    assert proj[6]["speedup_over_1_host"] == pytest.approx((s + 6 * t_r) / (s + t_r))


def test_amdahl_concurrent_runs_are_bounded_by_the_hosts():
    t_r, s = 0.06, 0.01
    proj = {p["hosts"]: p for p in amdahl(t_r, s, [1, 10, 60, 120], runs=10)}
    assert proj[1]["rollouts_per_s"] == pytest.approx(1 / t_r, rel=0.01)  # one host, (nearly) always busy
    # 10 hosts for 10 runs: each update of each run waits for 6 roll-outs in a row on its share
    assert proj[10]["rollouts_per_s"] == pytest.approx(60 / (s + 6 * t_r))
    assert proj[60]["rollouts_per_s"] == proj[120]["rollouts_per_s"] == pytest.approx(60 / (s + t_r))
    speedups = [p["speedup_over_1_host"] for p in proj.values()]
    assert speedups == sorted(speedups)


def test_rates_in_tc_units():
    assert _rate_bits("10mbit") == 1e7 and _rate_bits("1mbit") == 1e6 and _rate_bits("500kbit") == 5e5
    with pytest.raises(ValueError, match="tc units"):
        _rate_bits("fast")
    assert not math.isnan(_rate_bits("1gbit"))
