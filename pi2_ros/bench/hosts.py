"""``pi2 bench hosts``: training across emulated hosts -- roll-outs/s against the number of executor hosts,
for one run and for several concurrent runs, the learner's serial time, what N hosts would give (Amdahl),
and training behind slow links.

Hosts are network namespaces on a bridge (:mod:`pi2_ros.bench.netns`: UDP only, discovery range SUBNET):
the learners on a learner host, one executor per executor host; concurrent runs are concurrent learner
processes sharing the executors (:mod:`pi2_ros.bench.farm`). The runs are the benchmarks' own (``pi2 bench
viapoint`` at 50 DOF, ``pi2 bench dog``), each checked against the same run in-process: every curve must be
identical, or the bench fails.

Measured per case:

- in-process, alone (one process, serial executor): per roll-out time t_r and the learner's serial time
  per update s_learner = (run wall time - time inside the executor) / updates;
- over hosts, for every N in ``--hosts`` and R in ``--runs``: roll-outs/s of all runs together (roll-outs,
  evaluations included, over the longest run's wall time);
- the targets' comparison, ``--pairs`` pairs of the same run in-process and over ROS with one executor
  host (alternating which goes first): the update time T_1 over ROS against in-process, and for the arm the
  ROS cost per roll-out, (T_1 - in-process update time) / k, against a bare round trip of one roll-out's
  request/result between the learner host and an executor host (``pi2 bench transport``'s yardstick,
  across hosts); from T_1 the serial part of an update over ROS, s = T_1 - k t_r (learner + transport; k
  roll-outs per update);
- the Amdahl projection with those numbers: an update over N hosts takes s + ceil(k / N) t_r, so one run's
  speed-up is T_1 / (s + ceil(k / N) t_r), bounded by T_1 / (s + t_r) from N = k on; R concurrent runs
  reach R k / (s + ceil(k R / N) t_r) roll-outs/s, bounded by the hosts' N / t_r;
- behind a rate-limited link (``--rates``, tc units; one executor host): the bytes per update each way on
  the executor host's link and the update time, against the time the link's rate needs for those bytes;

On a 2-core machine every host shares the same two cores: the measured part says the design is correct
and what it costs across a network, not how it speeds up; the projection says what hosts with cores of
their own would give.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

CASES = ("viapoint50", "dog")
ROLLOUTS_PER_UPDATE = 6  # 5 new + the noiseless evaluation, after the first update


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    parser.add_argument("--hosts", type=int, nargs="+", default=[1, 2, 3], help="executor host counts")
    parser.add_argument("--runs", type=int, nargs="+", default=[1, 10], help="concurrent runs")
    parser.add_argument("--updates", type=int, default=40, help="updates per via-point run")
    parser.add_argument("--trials", type=int, default=30, help="roll-outs per dog run (the dog bench's)")
    parser.add_argument("--rates", nargs="*", default=["10mbit", "1mbit"], help="link rates to train behind")
    parser.add_argument("--round-trips", type=int, default=200, help="bare round trips for the yardstick")
    parser.add_argument("--repeats", type=int, default=1, help="repeats of every scaling measurement")
    parser.add_argument("--pairs", type=int, default=4,
                        help="pairs of the targets' comparison (in-process / over 1 executor host)")
    parser.add_argument("--json", type=Path, help="write the figures here")


class _Timed:
    """An executor that times its inner executor's work (the roll-outs) and counts them."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.busy_s, self.rollouts = inner, 0.0, 0

    def execute(self, requests: list[Any]) -> list[Any]:
        t0 = time.perf_counter()
        out = self.inner.execute(requests)
        self.busy_s += time.perf_counter() - t0
        self.rollouts += len(requests)
        return out


def _case_runs(
    case: str, args: argparse.Namespace, n_runs: int
) -> tuple[str, str, list[list[Any]], list[dict[str, Any]]]:
    """(task, farm function, per run its arguments, per run its task parameters) for ``n_runs`` seeds."""
    if case == "dog":
        from pi2_ros.bench import dog

        parser = argparse.ArgumentParser()
        dog.add_arguments(parser)
        opts = parser.parse_args(["--trials", str(args.trials), "--seeds", str(max(n_runs, 2)), "--quiet"])
        options = json.loads(json.dumps(vars(opts), default=str))
        return "dog", "pi2_ros.bench.dog:run_one_of", [[options, s] for s in range(n_runs)], [{}] * n_runs
    from pi2_ros.bench import viapoint

    parser = argparse.ArgumentParser()
    viapoint.add_arguments(parser)
    opts = parser.parse_args(["--dofs", "50", "--seeds", str(n_runs), "--updates", str(args.updates)])
    jobs = viapoint.make_jobs(opts, ["pi2"])
    return (
        "viapoint",
        "pi2_ros.bench.viapoint:run_one",
        [[j] for j in jobs],
        [j["config"]["task_params"] for j in jobs],
    )


def _call(fn: str, run_args: list[Any], executor: Any, task: Any) -> dict[str, Any]:
    import importlib

    module, name = fn.split(":")
    return getattr(importlib.import_module(module), name)(*run_args, executor, task)


def _counts(out: dict[str, Any]) -> tuple[int, int]:
    """(updates, roll-outs with evaluations) of one run's result."""
    curve = out["curve"]
    executed = out["rollouts"] if "rollouts" in out else out["trials"][-1]
    return len(curve) - 1, int(executed) + len(curve)


def in_process(case: str, args: argparse.Namespace, n_runs: int) -> dict[str, Any]:
    """Every seed's run in this process, serially, timed: the reference curves and t_r, s_learner."""
    from pi2_ros.core.executors import SerialExecutor
    from pi2_ros.tasks import make_task

    task_name, fn, runs, params = _case_runs(case, args, n_runs)
    curves, per_run = [], []
    for run_args, p in zip(runs, params, strict=True):
        task = make_task(task_name, p)
        timed = _Timed(SerialExecutor(task))
        t0 = time.perf_counter()
        out = _call(fn, run_args, timed, task)
        wall = time.perf_counter() - t0
        updates, _ = _counts(out)
        curves.append(out["curve"])
        per_run.append(
            {
                "wall_s": wall,
                "executor_s": timed.busy_s,
                "rollouts": timed.rollouts,
                "updates": updates,
                "update_s": _update_s(out, wall),
            }
        )
        close = getattr(task, "close", None)
        if close:
            close()
    rollout_s = float(np.median([r["executor_s"] / r["rollouts"] for r in per_run]))
    serial_s = float(np.median([(r["wall_s"] - r["executor_s"]) / r["updates"] for r in per_run]))
    return {
        "curves": curves,
        "per_run": per_run,
        "rollout_s": rollout_s,
        "learner_serial_s_per_update": serial_s,
    }


def over_hosts(
    case: str,
    args: argparse.Namespace,
    n_hosts: int,
    n_runs: int,
    reference: list[list[float]],
    rate: str | None = None,
) -> dict[str, Any]:
    """``n_runs`` concurrent runs over ``n_hosts`` executor hosts (``rate``: every executor host's link
    limited to it); checks every curve against ``reference``."""
    from pi2_ros.bench.farm import Farm

    task_name, fn, runs, params = _case_runs(case, args, n_runs)
    load = os.getloadavg()[0]
    with Farm(task_name, n_hosts, hosts=True) as farm:
        net = farm.network
        if rate:
            for i in range(n_hosts):
                net.rate_limit(f"exec{i}", rate)
        before = [net.traffic(f"exec{i}") for i in range(n_hosts)]
        outs = farm.run(fn, runs, params)
        after = [net.traffic(f"exec{i}") for i in range(n_hosts)]
    curves = [o["curve"] for o in outs]
    if curves != reference[:n_runs]:
        raise RuntimeError(f"{case}: a run's curve over {n_hosts} hosts differs from the same run in-process")
    counts = [_counts(o) for o in outs]
    wall = max(o["farm"]["wall_s"] for o in outs)
    rollouts = sum(c[1] for c in counts)
    updates = sum(c[0] for c in counts)
    row = {
        "hosts": n_hosts,
        "runs": n_runs,
        "rate": rate,
        "load_before": load,
        "load_after": os.getloadavg()[0],
        "wall_s": wall,
        "rollouts": rollouts,
        "rollouts_per_s": rollouts / wall,
        "run_wall_s": [o["farm"]["wall_s"] for o in outs],
        "reissues": sum(o["farm"]["reissues"] for o in outs),
        "served": [o["farm"]["served"] for o in outs],
        "curves_identical": True,
        # received by the executor hosts = requests; sent = results (and heartbeats, discovery)
        "request_bytes_per_update": sum(
            a["rx_bytes"] - b["rx_bytes"] for a, b in zip(after, before, strict=True)
        )
        / updates,
        "result_bytes_per_update": sum(
            a["tx_bytes"] - b["tx_bytes"] for a, b in zip(after, before, strict=True)
        )
        / updates,
        "update_s": float(np.median([_update_s(o, o["farm"]["wall_s"]) for o in outs])),
    }
    if rate:
        bits_per_s = _rate_bits(rate)
        row["link_s_per_update"] = {
            "requests": 8 * row["request_bytes_per_update"] / bits_per_s,
            "results": 8 * row["result_bytes_per_update"] / bits_per_s,
        }
    return row


def _update_s(out: dict[str, Any], wall_s: float) -> float:
    """A run's wall time per update [s] (its first update, of 10 roll-outs, included: alike on both sides)."""
    return wall_s / _counts(out)[0]


def yardstick(case: str, args: argparse.Namespace, reference: list[list[float]]) -> dict[str, Any]:
    """The targets' comparison, pair by pair: the same run (seed 0) in-process and over ROS with one
    executor host, which goes first alternating; for the arm also a bare cross-host round trip in every
    pair. Ratios are geometric means over pairs with 90 % bootstrap intervals."""
    from pi2_ros.bench.paired import median_interval, paired_ratio

    local, ros, floors, loads = [], [], [], []
    for p in range(args.pairs):
        loads.append(os.getloadavg()[0])
        for side in ("local", "ros") if p % 2 == 0 else ("ros", "local"):
            if side == "local":
                ref = in_process(case, args, 1)
                local.append(ref["per_run"][0]["update_s"])
            else:
                ros.append(over_hosts(case, args, 1, 1, reference)["update_s"])
        if case == "viapoint50":
            floors.append(cross_host_floor(case, args.round_trips)["round_trip_ms_median"])
    out: dict[str, Any] = {"in_process_update_s": local, "ros_1_host_update_s": ros, "load": loads,
                           "ros_1_host_over_in_process": paired_ratio(ros, local)}
    if floors:
        cost = [1e3 * (r - i) / ROLLOUTS_PER_UPDATE for r, i in zip(ros, local, strict=True)]
        out["floor_round_trip_ms"] = floors
        out["ros_cost_ms_per_rollout"] = cost
        out["ros_cost_over_floor"] = median_interval([c / f for c, f in zip(cost, floors, strict=True)])
    return out


def _rate_bits(rate: str) -> float:
    """tc rate units ("10mbit", "1mbit", "500kbit") -> bits per second."""
    units = {"gbit": 1e9, "mbit": 1e6, "kbit": 1e3, "bit": 1.0}
    for unit, scale in units.items():
        if rate.lower().endswith(unit):
            return float(rate[: -len(unit)]) * scale
    raise ValueError(f"rate {rate!r}: use tc units, e.g. 10mbit")


def floor_main() -> int:
    """The cross-host yardstick, run on the learner host: ``pi2 bench transport``'s bare round trip with its
    echo on an executor host (argv: case JSON, round trips, the executor host's namespace); prints JSON."""
    from pi2_ros.bench.transport import floor

    name, params = json.loads(sys.argv[1])
    print(json.dumps(floor((name, params), int(sys.argv[2]), far_side=["ip", "netns", "exec", sys.argv[3]])))
    return 0


def cross_host_floor(case: str, round_trips: int) -> dict[str, Any]:
    """A bare rclpy round trip of one roll-out's request/result sizes between two emulated hosts."""
    from pi2_ros.bench.netns import Network

    spec = ("viapoint", {"n_dofs": 50}) if case == "viapoint50" else ("dog", {})
    with Network(["learner", "exec0"]) as net:
        argv = [
            sys.executable,
            "-c",
            "import sys; from pi2_ros.bench.hosts import floor_main; sys.exit(floor_main())",
            json.dumps(list(spec)),
            str(round_trips),
            net.hosts["exec0"].netns,
        ]
        log = Path(tempfile.mkdtemp(prefix="pi2-bench-hosts-")) / "floor.log"
        proc = net.start("learner", "floor", argv, log_path=log)
        if proc.wait(600) != 0:
            raise RuntimeError(f"cross-host floor failed: {proc.output()[-2000:]}")
        return json.loads(proc.output().strip().splitlines()[-1])


def amdahl(
    rollout_s: float, serial_s: float, hosts: list[int], runs: int, k: int = ROLLOUTS_PER_UPDATE
) -> list[dict[str, float]]:
    """The projection of the module docstring for ``runs`` concurrent runs on each host count."""

    def rate(n: int) -> tuple[float, float]:
        per_update = serial_s + math.ceil(k * runs / n) * rollout_s
        return per_update, min(runs * k / per_update, n / rollout_s)

    base = rate(1)[1]
    return [
        {
            "hosts": n,
            "update_s": rate(n)[0],
            "rollouts_per_s": rate(n)[1],
            "speedup_over_1_host": rate(n)[1] / base,
        }
        for n in hosts
    ]


def projections(rollout_s: float, learner_serial_s: float, ros_serial_s: float, hosts: list[int],
                runs: list[int]) -> dict[str, Any]:
    """:func:`amdahl` for every run count with two serial parts: the learner's own work per update
    measured in-process (what a learner host with a core of its own pays), and T_1 - k t_r over ROS (what
    this machine paid, transport and contention for its cores included)."""
    return {
        "learner_serial": {str(r): amdahl(rollout_s, learner_serial_s, hosts, r) for r in runs},
        "ros_serial": {str(r): amdahl(rollout_s, ros_serial_s, hosts, r) for r in runs},
        "serial_s": {"learner_serial": learner_serial_s, "ros_serial": ros_serial_s},
        "rollout_s": rollout_s,
    }


def run(args: argparse.Namespace) -> int:
    from pi2_ros.bench.netns import unavailable

    why = unavailable()
    if why:
        print(f"pi2 bench hosts: cannot emulate hosts here: {why}", file=sys.stderr)
        return 2
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    # a long bench stopped with SIGTERM still stops its processes and removes its hosts (the finally blocks)
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    results: dict[str, Any] = {
        "cpus": os.cpu_count(),
        "load_at_start": os.getloadavg()[0],
        "settings": {k: v for k, v in vars(args).items() if not k.startswith("_") and k != "json"},
    }
    for case in args.cases:
        print(f"{case}: in-process reference ({max(args.runs)} runs)", flush=True)
        ref = in_process(case, args, max(args.runs))
        row: dict[str, Any] = {"in_process": {k: v for k, v in ref.items() if k != "curves"}}
        t_r, s_learner = ref["rollout_s"], ref["learner_serial_s_per_update"]
        print(
            f"  roll-out {1e3 * t_r:.2f} ms, learner's serial work {1e3 * s_learner:.2f} ms per update",
            flush=True,
        )
        scaling = []
        for _ in range(args.repeats):
            for n_runs in args.runs:
                for n_hosts in args.hosts:
                    got = over_hosts(case, args, n_hosts, n_runs, ref["curves"])
                    scaling.append(got)
                    print(
                        f"  {n_runs} run(s) over {n_hosts} host(s): {got['rollouts_per_s']:.1f} roll-outs/s, "
                        f"update {1e3 * got['update_s']:.1f} ms, curves identical, load "
                        f"{got['load_before']:.1f}-{got['load_after']:.1f}",
                        flush=True,
                    )
        row["scaling"] = scaling
        print(f"  targets: {args.pairs} pairs, in-process / over 1 executor host", flush=True)
        ys = row["targets"] = yardstick(case, args, ref["curves"])
        t1 = float(np.median(ys["ros_1_host_update_s"]))
        serial = max(0.0, t1 - ROLLOUTS_PER_UPDATE * t_r)
        row["ros_update_s_1_host"] = t1
        row["serial_s_per_update_over_ros"] = serial
        hosts = sorted({1, 2, 3, 4, 6, 8, 16, 32, 64, *args.hosts})
        row["amdahl"] = projections(t_r, s_learner, serial, hosts, args.runs)
        g = ys["ros_1_host_over_in_process"]
        print(
            f"  over ROS, 1 host: update {1e3 * t1:.1f} ms; / in-process {g['ratio']:.3f} (90 % interval "
            f"{g['low_90']:.3f}-{g['high_90']:.3f}); serial part {1e3 * serial:.1f} ms per update "
            f"(learner + transport)",
            flush=True,
        )
        if "ros_cost_over_floor" in ys:
            c = ys["ros_cost_over_floor"]
            print(
                f"  bare cross-host round trip {np.median(ys['floor_round_trip_ms']):.2f} ms; ROS cost per "
                f"roll-out / that: {c['median']:.2f}x (90 % interval {c['low_90']:.2f}-{c['high_90']:.2f})",
                flush=True,
            )
        for r, proj in row["amdahl"]["learner_serial"].items():
            print(
                f"  Amdahl (learner's serial work), {r} run(s): "
                + ", ".join(
                    f"{p['hosts']} hosts {p['rollouts_per_s']:.0f}/s ({p['speedup_over_1_host']:.1f}x)"
                    for p in proj
                ),
                flush=True,
            )
        slow = []
        for rate in args.rates:
            got = over_hosts(case, args, 1, 1, ref["curves"], rate=rate)
            slow.append(got)
            ls = got["link_s_per_update"]
            out_kb, back_kb = got["request_bytes_per_update"] / 1e3, got["result_bytes_per_update"] / 1e3
            print(
                f"  behind {rate}: update {1e3 * got['update_s']:.1f} ms; per update {out_kb:.1f} kB to the "
                f"executor ({1e3 * ls['requests']:.1f} ms at {rate}), {back_kb:.1f} kB back "
                f"({1e3 * ls['results']:.1f} ms)",
                flush=True,
            )
        row["slow_links"] = slow
        results[case] = row
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
    return 0
