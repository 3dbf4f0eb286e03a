"""``pi2 bench hosts`` in process: the Amdahl projection, tc rate units, and the lockstep run of its targets'
comparison (with a serial executor on the "ROS" side; over hosts it runs in tests/test_multihost.py's
namespaces only through the bench itself)."""

from __future__ import annotations

import argparse
import math

import pytest

from pi2_ros.bench import viapoint
from pi2_ros.bench.hosts import _rate_bits, amdahl, lockstep_run
from pi2_ros.core.executors import SerialExecutor
from pi2_ros.tasks import make_task


def test_a_lockstep_run_times_every_update_on_both_sides_and_has_the_run_s_own_curve():
    parser = argparse.ArgumentParser()
    viapoint.add_arguments(parser)
    options = parser.parse_args(["--dofs", "2", "--seeds", "1", "--updates", "5"])
    spec = viapoint.make_jobs(options, ["pi2"])[0]
    alone = viapoint.run_one(spec)
    task = make_task("viapoint", spec["config"]["task_params"])
    calls = []

    class Counting(SerialExecutor):
        def execute(self, requests):
            calls.append(len(requests))
            return super().execute(requests)

    for block, ros_first in ((1, True), (1, False), (2, True)):
        out = lockstep_run(spec, block, 0, 0, ros_first, Counting(task), task)
        assert out["curve"] == alone["curve"]
        assert len(out["ros_update_s"]) == len(out["local_update_s"]) == 5
        assert min(out["ros_update_s"] + out["local_update_s"]) > 0
        assert out["floor_ms"] == [] and out["warm_floor_ms"] is None
    assert sum(calls) == 3 * alone["rollouts"] + 3 * len(alone["curve"])  # every roll-out, evaluations too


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
