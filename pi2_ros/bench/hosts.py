"""``pi2 bench hosts``: training across emulated hosts -- roll-outs/s against the number of executor hosts,
for one run and for several concurrent runs, the learner's serial time, what N hosts would give (Amdahl),
and training behind slow links.

Hosts are network namespaces on a bridge (:mod:`pi2_ros.bench.netns`: UDP only, discovery range SUBNET):
the learners on a learner host, one executor per executor host; concurrent runs are concurrent learner
processes sharing the executors (:mod:`pi2_ros.bench.farm`). The runs are the benchmarks' own (``pi2 bench
viapoint`` at 50 DOF, ``pi2 bench dog``), each checked against the same run in-process: every curve must be
identical, or the bench fails.

Measured per case:

- in-process, alone (one process, each batch run as an executor node runs it: one vectorised pass for the
  arm, one roll-out after the other for the dog): per roll-out time t_r and the learner's serial time
  per update s_learner = (run wall time - time inside the executor) / updates;
- over hosts, for every N in ``--hosts`` and R in ``--runs``: roll-outs/s of all runs together (roll-outs,
  evaluations included, over the longest run's wall time);
- the targets' comparison, ``--pairs`` lockstep runs (:func:`lockstep_run`): the same run over ROS with
  one executor host and in-process, in one learner process, alternating in blocks of updates (every dog
  update, every 10 arm updates), so that both sides meet the same state of the machine: the update time
  T_1 over ROS against in-process, and for the arm the ROS cost per roll-out, (T_1 - in-process update
  time) / k, against a bare round trip of one roll-out's request/result between the learner host and the
  executor host, timed one after the other after the run (``pi2 bench transport``'s yardstick, across
  hosts) and right after every block; the serial part of an update over ROS, s = s_learner + (T_1 -
  in-process update time) (the learner's own work and what ROS adds to an update; k roll-outs per update);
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
                        help="lockstep runs of the targets' comparison, each over 1 executor host and "
                             "in-process at once")
    parser.add_argument("--json", type=Path, help="write the figures here")


def _close(task: Any) -> None:
    """Release a task's resources (the dog's pybullet scene), if it holds any."""
    close = getattr(task, "close", None)
    if close is not None:
        close()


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
    """Every seed's run in this process, serially, timed: the reference curves and t_r, s_learner. Batches
    run as an executor node runs them (:func:`~pi2_ros.core.executors.batch_executor`)."""
    from pi2_ros.core.executors import batch_executor
    from pi2_ros.tasks import make_task

    task_name, fn, runs, params = _case_runs(case, args, n_runs)
    curves, per_run = [], []
    for run_args, p in zip(runs, params, strict=True):
        task = make_task(task_name, p)
        timed = _Timed(batch_executor(task))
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
        _close(task)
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


def _case_spec(case: str, args: argparse.Namespace) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """(task, task parameters, the job of seed 0) of a case: the run the targets' comparison times."""
    task_name, _, runs, params = _case_runs(case, args, 1)
    if case == "dog":
        from pi2_ros.bench.dog import job_of

        return task_name, params[0], job_of(*runs[0])
    return task_name, params[0], runs[0][0]


def lockstep_run(spec: dict[str, Any], block: int, round_trips: int, warm_round_trips: int, ros_first: bool,
                 executor: Any, task: Any) -> dict[str, Any]:
    """The run of ``spec`` twice at once, ``block`` updates at a time: over ROS (``executor``: the farm's
    pool, whose executor is on another host) and in this process (serial executor, a task of its own).
    Every update is timed; each block runs on both sides, one right after the other, which side goes first
    alternating; with ``round_trips`` each block is followed by that many bare round trips of one
    roll-out's request/result to the echo of the executor's host
    (:class:`~pi2_ros.bench.transport.RoundTrips`), and the run by
    ``warm_round_trips`` more, one after the other (``pi2 bench transport``'s floor). Both curves must be
    the same.

    Returns the ROS run's curve and roll-outs (as a run's result); per update ``ros_update_s`` and
    ``local_update_s`` [s]; per block ``floor_ms`` (the median of its round trips [ms]); ``warm_floor_ms``,
    the median of the round trips after the run [ms]."""
    import rclpy

    from pi2_ros.bench.transport import RoundTrips, request_messages
    from pi2_ros.config import RunConfig, build_learner
    from pi2_ros.core.executors import batch_executor
    from pi2_ros.tasks import make_task

    cfg = RunConfig.from_dict(spec["config"])
    local_task = make_task(cfg.task, cfg.task_params)
    learners = {"ros": build_learner(cfg, task, executor),
                "local": build_learner(cfg, local_task, batch_executor(local_task))}
    steps = {side: learner.updates() for side, learner in learners.items()}
    times: dict[str, list[float]] = {"ros": [], "local": []}
    floor_ms: list[float] = []
    warm: list[float] = []
    node = trips = None
    try:
        if round_trips:
            msgs, _ = request_messages((cfg.task, cfg.task_params), 1)
            node = rclpy.create_node("pi2_bench_lockstep_floor", context=executor.node.context)
            trips = RoundTrips(node)
            for _ in range(20):  # warm-up; also waits for the reply path to be matched
                trips.exchange(msgs)
        n_updates = learners["ros"].config.n_updates
        for b, first in enumerate(range(0, n_updates, block)):
            for side in ("ros", "local") if (b % 2 == 0) == ros_first else ("local", "ros"):
                for _ in range(first, min(first + block, n_updates)):
                    t0 = time.perf_counter()
                    next(steps[side])
                    times[side].append(time.perf_counter() - t0)
            if trips is not None:
                floor_ms.append(1e3 * float(np.median([trips.exchange(msgs) for _ in range(round_trips)])))
        if trips is not None:
            warm = [trips.exchange(msgs) for _ in range(warm_round_trips)]
    finally:
        if trips is not None:
            trips.close()
        if node is not None:
            node.destroy_node()
        _close(local_task)
    ros, local = learners["ros"], learners["local"]
    if ros.curve != local.curve:
        raise RuntimeError("lockstep: the run over ROS and the same run in-process have different curves")
    return {"curve": ros.curve, "rollouts": ros.n_rollouts, "ros_update_s": times["ros"],
            "local_update_s": times["local"], "floor_ms": floor_ms,
            "warm_floor_ms": 1e3 * float(np.median(warm)) if warm else None}


#: bare round trips after every block of the arm's lockstep runs (their median is that block's floor)
LOCKSTEP_ROUND_TRIPS = 3
#: updates per block of a lockstep run: an arm update (~10 ms) is shorter than a wake-up's effects on the
#: next one, so the sides switch every 10 updates; a dog update (~0.4 s) is not
LOCKSTEP_BLOCK = {"viapoint50": 10, "dog": 1}


def yardstick(case: str, args: argparse.Namespace, reference: list[list[float]]) -> dict[str, Any]:
    """The targets' comparison: ``--pairs`` lockstep runs (:func:`lockstep_run`, seed 0) on a learner host
    with one executor host, which side starts alternating between runs. Per run, the mean update time
    over ROS and in-process over the updates after the first (whose evaluation, 10 roll-outs and, once,
    the executor's scene differ from the rest); for the arm also the ROS cost per roll-out, (ROS -
    in-process) / k, over the run's bare round trip: the median of ``--round-trips`` one after the other
    (the yardstick of ``pi2 bench transport``), and the median of those timed right after each block
    (both ends idle before, as the roll-outs' messages find them). Ratios over runs: the geometric mean of
    ROS / in-process, the median of cost / round trip, each with a 90 % bootstrap interval over runs."""
    from pi2_ros.bench.farm import Farm
    from pi2_ros.bench.paired import median_interval, paired_ratio
    from pi2_ros.bench.transport import echo_argv

    task_name, params, spec = _case_spec(case, args)
    round_trips = LOCKSTEP_ROUND_TRIPS if case == "viapoint50" else 0
    local, ros, floors, warm_floors, loads = [], [], [], [], []
    with Farm(task_name, 1, hosts=True) as farm:
        net = farm.network
        if round_trips:
            echo = echo_argv(_n_steps(task_name, params))
            net.start("exec0", "echo", echo, log_path=farm.log_dir / "echo.log")
        for p in range(args.pairs):
            loads.append(os.getloadavg()[0])
            run_args = [spec, LOCKSTEP_BLOCK[case], round_trips, args.round_trips if round_trips else 0,
                        p % 2 == 0]
            out = farm.run("pi2_ros.bench.hosts:lockstep_run", [run_args], [params])[0]
            if out["curve"] != reference[0]:
                raise RuntimeError(f"{case}: a lockstep run's curve differs from the same run in-process")
            ros.append(float(np.mean(out["ros_update_s"][1:])))
            local.append(float(np.mean(out["local_update_s"][1:])))
            if round_trips:
                floors.append(float(np.median(out["floor_ms"])))
                warm_floors.append(out["warm_floor_ms"])
    result: dict[str, Any] = {"design": "lockstep", "in_process_update_s": local, "ros_1_host_update_s": ros,
                              "load": loads, "ros_1_host_over_in_process": paired_ratio(ros, local)}
    if floors:
        cost = [1e3 * (r - i) / ROLLOUTS_PER_UPDATE for r, i in zip(ros, local, strict=True)]
        result["floor_round_trip_ms"] = warm_floors
        result["ros_cost_ms_per_rollout"] = cost
        result["ros_cost_over_floor"] = median_interval(
            [c / f for c, f in zip(cost, warm_floors, strict=True)])
        result["after_update_round_trip_ms"] = floors
        result["ros_cost_over_after_update_round_trip"] = median_interval(
            [c / f for c, f in zip(cost, floors, strict=True)])
    return result


def _n_steps(task_name: str, params: dict[str, Any]) -> int:
    from pi2_ros.tasks import make_task

    task = make_task(task_name, params)
    try:
        return task.dmp_config.n_steps
    finally:
        _close(task)


def _rate_bits(rate: str) -> float:
    """tc rate units ("10mbit", "1mbit", "500kbit") -> bits per second."""
    units = {"gbit": 1e9, "mbit": 1e6, "kbit": 1e3, "bit": 1.0}
    for unit, scale in units.items():
        if rate.lower().endswith(unit):
            return float(rate[: -len(unit)]) * scale
    raise ValueError(f"rate {rate!r}: use tc units, e.g. 10mbit")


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
    measured in-process (what a learner host with a core of its own pays), and that plus what ROS added
    to an update in the targets' pairs (what this machine paid, transport and contention for its cores
    included)."""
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
        print(f"  targets: {args.pairs} lockstep runs, in-process / over 1 executor host", flush=True)
        ys = row["targets"] = yardstick(case, args, ref["curves"])
        t1 = float(np.median(ys["ros_1_host_update_s"]))
        # what ROS adds to an update is serial (the learner waits for it), measured within each pair
        added = float(np.median([r - i for r, i in zip(ys["ros_1_host_update_s"], ys["in_process_update_s"],
                                                         strict=True)]))
        serial = s_learner + max(0.0, added)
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
            a = ys["ros_cost_over_after_update_round_trip"]
            print(
                f"  round trip right after each block {np.median(ys['after_update_round_trip_ms']):.2f} ms; "
                f"ROS cost per roll-out / that: {a['median']:.2f}x (90 % interval {a['low_90']:.2f}-"
                f"{a['high_90']:.2f})",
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
