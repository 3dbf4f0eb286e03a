"""``pi2 bench transport``: what ROS costs per roll-out, against in-process training and the bare floor.

Measures in one run, on this machine:

- the floor: a bare rclpy round trip between two processes of messages of the sizes a roll-out needs
  (a RolloutRequest out, a RolloutResult back), sequential (median) and in a burst of K (per message);
- training wall time per update (the median over the updates after the first) in-process (serial; the dog
  also with a 2-process pool) and over ROS with 1 and 2 executor processes, for the 10- and 50-DOF via-point
  arm and the dog;
- the ROS cost per roll-out, (ROS - in-process) wall time per update / roll-outs per update, against the
  floor for the same message sizes.

Every figure is given per repeat and as the median over repeats. Repeats alternate which side trains
first, and the ratios are also given as the geometric mean over repeats and pooled over every update, with
90 % bootstrap intervals (:mod:`pi2_ros.bench.paired`).

Over ROS, the learner and the executors are separate processes started through their ros2 run entry
points (as ``pi2 train`` does); the learner's wall time comes from its PolicyUpdate messages.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pi2_ros.bench.paired import median_interval, paired_ratio, pooled_ratio

CASES = [("viapoint", {"n_dofs": 10}), ("viapoint", {"n_dofs": 50}), ("dog", {})]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", type=Path, help="write the figures here")
    parser.add_argument("--updates", type=int, default=100, help="updates per via-point training run")
    parser.add_argument("--dog-updates", type=int, default=12, help="updates per dog training run")
    parser.add_argument("--round-trips", type=int, default=200, help="bare round trips per message size")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of every measurement of a case")
    parser.add_argument(
        "--cases",
        nargs="+",
        default=["viapoint10", "viapoint50", "dog"],
        help="which of viapoint10, viapoint50, dog",
    )


def echo_main() -> int:
    """The floor's far end: answers every RolloutRequest with a RolloutResult of ``argv[1]`` state costs."""
    import rclpy

    from pi2_msgs.msg import RolloutRequest, RolloutResult
    from pi2_ros.contract import CONTRACT_VERSION
    from pi2_ros.node_main import run_node
    from pi2_ros.topics import WORK_QOS

    n_steps = int(sys.argv[1])

    def make() -> Any:
        node = rclpy.create_node("pi2_bench_echo")
        reply = RolloutResult(contract_version=CONTRACT_VERSION, state_costs=[1.0] * n_steps)
        pub = node.create_publisher(RolloutResult, "/pi2_bench/results", WORK_QOS)

        def on_request(m: RolloutRequest) -> None:
            reply.update, reply.rollout = m.update, m.rollout
            pub.publish(reply)

        node.create_subscription(RolloutRequest, "/pi2_bench/requests", on_request, WORK_QOS)
        return node

    return run_node(make, "pi2_bench_echo", "bare round-trip echo", [], argv=sys.argv[:1])


def case_config(case: tuple[str, dict], updates: int) -> Any:
    """The run of this case with ``updates`` updates (:func:`pi2_ros.config.resolve`; everything else
    recommended): the same run in-process and over ROS (:func:`case_parameters`)."""
    from pi2_ros.config import resolve

    return resolve(case[0], None, {"task_params": dict(case[1]), "n_updates": updates})


def case_parameters(case: tuple[str, dict], updates: int) -> dict[str, Any]:
    """The learner parameters of :func:`case_config`'s run: the same settings, which the learner node
    resolves the same way."""
    return {"task": case[0], "task_params": json.dumps(case[1], sort_keys=True), "n_updates": updates}


def first_requests(case: tuple[str, dict], k: int) -> tuple[list[Any], Any]:
    """K roll-out requests of a first update, as the case's learner draws them, and the task."""
    from pi2_ros.config import build_learner
    from pi2_ros.core.task import RolloutRequest
    from pi2_ros.tasks import make_task

    task = make_task(case[0], case[1])
    learner = build_learner(case_config(case, 1), task, executor=None)  # type: ignore[arg-type]
    eps = learner.exploration.sample(learner.rng, k, 0)
    return [RolloutRequest("bench", 0, i, learner.theta, eps[i]) for i in range(k)], task


def request_messages(case: tuple[str, dict], k: int) -> tuple[list[Any], int]:
    """K request messages as the learner would send them for this task, and N."""
    from pi2_ros.contract import RequestContext, request_to_msg

    requests, task = first_requests(case, k)
    ctx = RequestContext(task=case[0], task_params=case[1], dmp=task.dmp(), start=task.start, goal=task.goal)
    return [request_to_msg(r, ctx) for r in requests], task.dmp_config.n_steps


class RoundTrips:
    """Bare round trips from ``node`` to an :func:`echo_main` process: each request message published
    as it is, answered by the echo with a result of the same size as a roll-out's. ``node`` gets an
    executor of its own; :meth:`close` removes it."""

    def __init__(self, node: Any, timeout: float = 30.0) -> None:
        from rclpy.executors import SingleThreadedExecutor

        from pi2_msgs.msg import RolloutRequest, RolloutResult
        from pi2_ros.topics import WORK_QOS

        self.node = node
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(node)
        self._got: list[int] = []
        self._pub = node.create_publisher(RolloutRequest, "/pi2_bench/requests", WORK_QOS)
        node.create_subscription(RolloutResult, "/pi2_bench/results", lambda m: self._got.append(m.rollout),
                                 WORK_QOS)
        deadline = time.monotonic() + timeout
        while not (self._pub.get_subscription_count() and node.count_publishers("/pi2_bench/results")):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the round trips' echo was not seen within {timeout:.0f} s")
            self._executor.spin_once(timeout_sec=0.05)

    def exchange(self, batch: Sequence[Any]) -> float:
        """Publish ``batch`` and wait for every answer; the wall time [s]."""
        self._got.clear()
        t0 = time.perf_counter()
        for m in batch:
            self._pub.publish(m)
        while len(self._got) < len(batch):
            self._executor.spin_once(timeout_sec=1.0)
        return time.perf_counter() - t0

    def close(self) -> None:
        self._executor.shutdown()


def echo_argv(n_steps: int) -> list[str]:
    """The command line of the echo for a task of ``n_steps`` steps."""
    from pi2_ros.processes import python_command

    return python_command("from pi2_ros.bench.transport import echo_main; echo_main()", str(n_steps))


def floor(case: tuple[str, dict], round_trips: int, k: int = 5, far_side: Sequence[str] = ()
          ) -> dict[str, float]:
    """Bare round trips of this case's request/result sizes between two processes (``far_side``: a prefix
    of the echo's command line, e.g. ``ip netns exec HOST``, to put it on another host)."""
    import rclpy
    from rclpy.serialization import serialize_message

    from pi2_msgs.msg import RolloutResult
    from pi2_ros.processes import NodeProcess

    msgs, n_steps = request_messages(case, k)
    echo = NodeProcess("echo", [*far_side, *echo_argv(n_steps)])
    context = rclpy.Context()
    rclpy.init(context=context)
    node = trips = None
    try:
        node = rclpy.create_node("pi2_bench_floor", context=context)
        trips = RoundTrips(node)
        for _ in range(20):  # warm-up; also waits for the reply path to be matched
            trips.exchange(msgs[:1])
        rtt = [trips.exchange(msgs[:1]) for _ in range(round_trips)]
        burst = [trips.exchange(msgs) / len(msgs) for _ in range(max(10, round_trips // 10))]
        return {
            "request_bytes": len(serialize_message(msgs[0])),
            "result_bytes": len(serialize_message(RolloutResult(state_costs=np.ones(n_steps).tolist()))),
            "round_trip_ms_median": 1e3 * float(np.median(rtt)),
            "round_trip_ms_p90": 1e3 * float(np.percentile(rtt, 90)),
            "burst_ms_per_message": 1e3 * float(np.median(burst)),
        }
    finally:
        if trips is not None:
            trips.close()
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
        echo.stop()


def in_process(case: tuple[str, dict], updates: int, workers: int) -> np.ndarray:
    """The wall time [s] of each update after the first, in this process the way an executor node runs a
    batch (:func:`~pi2_ros.core.executors.batch_executor`), or in a process pool."""
    import functools

    from pi2_ros.config import build_learner
    from pi2_ros.core.executors import PoolExecutor, batch_executor
    from pi2_ros.core.learner import Callback
    from pi2_ros.tasks import make_task

    config = case_config(case, updates)
    task = make_task(case[0], case[1])
    executor = (
        batch_executor(task)
        if workers == 1
        else PoolExecutor(functools.partial(make_task, case[0], case[1]), n_workers=workers)
    )
    try:
        learner = build_learner(config, task, executor)
        stamps: list[float] = []

        class Stamp(Callback):
            def on_update(self, learner: Any, info: Any) -> None:
                stamps.append(time.perf_counter())

        learner.callbacks.append(Stamp())
        learner.learn()
        # The updates after the first (no scene loading, no first batch of 10), as over ROS.
        return np.diff(stamps)
    finally:
        close = getattr(executor, "close", None)
        if close:
            close()


def over_ros(case: tuple[str, dict], updates: int, executors: int, log_dir: Path) -> np.ndarray:
    """The wall time [s] of each update after the first over ROS: learner + ``executors`` executor
    processes."""
    import rclpy
    import yaml
    from rclpy.executors import SingleThreadedExecutor

    from pi2_msgs.msg import PolicyUpdate
    from pi2_ros.processes import NodeProcess, ros2_run_path
    from pi2_ros.topics import UPDATES, UPDATES_QOS

    exe = "executor"
    params = {
        **case_parameters(case, updates),
        "min_executors": executors,
        "run_id": f"bench-{case[0]}-{executors}",
    }
    params_file = log_dir / f"{case[0]}_{executors}.yaml"
    params_file.write_text(yaml.safe_dump({"pi2_learner": {"ros__parameters": params}}))
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("pi2_bench_watch", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    updates_seen: list[PolicyUpdate] = []
    node.create_subscription(PolicyUpdate, UPDATES, updates_seen.append, UPDATES_QOS)
    procs: list[NodeProcess] = []
    try:
        learner = NodeProcess(
            "learner",
            [str(ros2_run_path("pi2_ros", "learner")), "--ros-args", "--params-file", str(params_file)],
            log_path=log_dir / "learner.log",
        )
        procs.append(learner)
        # The learner waits for its executors: start them once this watcher sees its update publisher.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and node.count_publishers(UPDATES) < 1:
            executor.spin_once(timeout_sec=0.05)
        for i in range(executors):
            argv = [str(ros2_run_path("pi2_ros", exe)), "--ros-args", "-p", f"task:={case[0]}",
                    "-p", f"executor_id:=bench_{exe}_{i}"]
            procs.append(NodeProcess(f"{exe}_{i}", argv, log_path=log_dir / f"{exe}_{i}.log"))
        while learner.alive():
            executor.spin_once(timeout_sec=0.05)
        if learner.wait() != 0:
            raise RuntimeError(f"learner failed: {learner.output()[-2000:]}")
        deadline = time.monotonic() + 10
        while len(updates_seen) < updates and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if len(updates_seen) < updates:
            raise RuntimeError(f"saw {len(updates_seen)} of {updates} policy updates")
        # wall_time runs from the learner's start of training (initial evaluation included).
        # As in-process: from the end of the first update to the end of the last (the executors' first
        # request loads their scene; the first update runs 10 roll-outs).
        return np.diff([u.wall_time for u in updates_seen])
    finally:
        for p in procs:
            p.stop()
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


def _measure(name: str, case: tuple[str, dict], updates: int, round_trips: int, log_dir: Path,
             ros_first: bool = False) -> dict[str, Any]:
    """One repeat of every measurement of a case, in a row (so that a drift of the machine hits all alike);
    ``ros_first`` runs the ROS trainings before the in-process ones (repeats alternate, so that a drift
    within a repeat does not favour either side)."""
    per_update_rollouts = 6  # 5 new (after the first update: 5 reused) + 1 noiseless evaluation
    row: dict[str, Any] = {"floor": floor(case, round_trips), "ros_first": ros_first}
    times: dict[str, np.ndarray] = {}

    def local() -> None:
        times["in_process"] = in_process(case, updates, 1)
        if case[0] == "dog":
            times["in_process_2_workers"] = in_process(case, updates, 2)

    def ros() -> None:
        for n in (1, 2):
            times[f"ros_{n}_executors"] = over_ros(case, updates, n, log_dir)

    for part in ((ros, local) if ros_first else (local, ros)):
        part()
    for key, t in times.items():
        row[f"{key}_s_per_update"] = float(np.median(t))
    row["update_s"] = {key: t.tolist() for key, t in times.items()}
    ros_cost = (row["ros_1_executors_s_per_update"] - row["in_process_s_per_update"]) / per_update_rollouts
    row["ros_cost_ms_per_rollout"] = 1e3 * ros_cost
    row["ros_cost_over_floor"] = row["ros_cost_ms_per_rollout"] / row["floor"]["round_trip_ms_median"]
    row["ros_1_over_in_process"] = row["ros_1_executors_s_per_update"] / row["in_process_s_per_update"]
    row["ros_2_over_1_rollouts_per_s"] = (row["ros_1_executors_s_per_update"]
                                          / row["ros_2_executors_s_per_update"])
    f = row["floor"]
    print(
        f"{name}: request {f['request_bytes']} B, floor round trip {f['round_trip_ms_median']:.2f} ms "
        f"(burst {f['burst_ms_per_message']:.2f} ms/msg); per update: in-process "
        f"{1e3 * row['in_process_s_per_update']:.1f} ms, ROS 1 exec "
        f"{1e3 * row['ros_1_executors_s_per_update']:.1f} ms, 2 exec "
        f"{1e3 * row['ros_2_executors_s_per_update']:.1f} ms; ROS cost "
        f"{row['ros_cost_ms_per_rollout']:.2f} ms/roll-out = {row['ros_cost_over_floor']:.2f}x floor; "
        f"ROS 1 exec / in-process {row['ros_1_over_in_process']:.3f}; "
        f"2 vs 1 executors {row['ros_2_over_1_rollouts_per_s']:.2f}x",
        flush=True,
    )
    return row


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    log_dir = Path(tempfile.mkdtemp(prefix="pi2-bench-transport-"))
    names = {"viapoint10": CASES[0], "viapoint50": CASES[1], "dog": CASES[2]}
    results = []
    for name in args.cases:
        case = names[name]
        updates = args.dog_updates if case[0] == "dog" else args.updates
        repeats = [_measure(name, case, updates, args.round_trips, log_dir, ros_first=bool(i % 2))
                   for i in range(args.repeats)]
        row: dict[str, Any] = {"case": name, "updates": updates, "repeats": repeats}
        for key in ("in_process_s_per_update", "ros_1_executors_s_per_update", "ros_2_executors_s_per_update",
                    "ros_cost_ms_per_rollout", "ros_cost_over_floor", "ros_1_over_in_process",
                    "ros_2_over_1_rollouts_per_s"):
            row[key] = float(np.median([r[key] for r in repeats]))
        floors = [r["floor"]["round_trip_ms_median"] for r in repeats]
        row["floor_round_trip_ms_median"] = float(np.median(floors))
        times = {key: [r["update_s"][key] for r in repeats] for key in repeats[0]["update_s"]}
        medians = {key: [r[f"{key}_s_per_update"] for r in repeats] for key in times}
        row["ros_cost_over_floor_interval"] = median_interval([r["ros_cost_over_floor"] for r in repeats])
        row["paired_ros_1_over_in_process"] = paired_ratio(medians["ros_1_executors"], medians["in_process"])
        row["pooled_ros_1_over_in_process"] = pooled_ratio(times["ros_1_executors"], times["in_process"])
        row["paired_ros_2_over_1_rollouts_per_s"] = paired_ratio(medians["ros_1_executors"],
                                                                 medians["ros_2_executors"])
        results.append(row)
    print("\nmedian over repeats (targets: ROS cost <= 1.5x floor for the arm; dog: ROS 1 exec within 5 % of"
          " in-process, 2 exec >= 1.6x the roll-outs/s of 1):")
    for row in results:
        g1, p1, g2 = (row["paired_ros_1_over_in_process"], row["pooled_ros_1_over_in_process"],
                      row["paired_ros_2_over_1_rollouts_per_s"])
        print(f"  {row['case']:<11} floor {row['floor_round_trip_ms_median']:.2f} ms, ROS cost "
              f"{row['ros_cost_ms_per_rollout']:.2f} ms/roll-out = {row['ros_cost_over_floor']:.2f}x floor, "
              f"ROS 1 exec / in-process {row['ros_1_over_in_process']:.3f}, "
              f"2 vs 1 executors {row['ros_2_over_1_rollouts_per_s']:.2f}x")
        c = row["ros_cost_over_floor_interval"]
        print(f"  {'':<11} ROS cost / floor {c['median']:.2f}x, 90 % interval "
              f"{c['low_90']:.2f}-{c['high_90']:.2f}x")
        print(f"  {'':<11} geometric mean over repeats: ROS 1 exec / in-process {g1['ratio']:.3f} "
              f"(90 % interval {g1['low_90']:.3f}-{g1['high_90']:.3f}; pooled updates {p1['ratio']:.3f}, "
              f"{p1['low_90']:.3f}-{p1['high_90']:.3f}), 2 vs 1 executors {g2['ratio']:.2f}x "
              f"({g2['low_90']:.2f}-{g2['high_90']:.2f})")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"results": results}, indent=2))
    return 0
