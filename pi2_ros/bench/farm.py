"""Several runs at once over one pool of ROS executors: a simulation farm shared by concurrent learners.

A benchmark of 10 seeds, or a sweep, has more roll-outs at once than one run (one dog update has 6): with
``--ros-executors N`` the benchmarks (``pi2 bench dog``, ``pi2 bench viapoint``) run all their runs at the
same time, each as a learner of its own (a process with its own rclpy node and
:class:`~pi2_ros.executor_pool.RosExecutorPool`), over N executor nodes that serve whichever run asks.
Every run's curve is the one it has alone: a roll-out's result depends only on its request.

With ``--ros-hosts`` every executor runs on an emulated host of its own and the learners on a learner host
(:mod:`pi2_ros.bench.netns`: network namespaces on a bridge, UDP only; needs root).

How an executor shares itself among runs: each learner sends its batch to the executors it hears from,
fewest outstanding first, and an executor answers the batches it is sent in turn across runs
(:mod:`pi2_ros.fair_queue`), so no run waits behind another run's backlog.
"""

from __future__ import annotations

import argparse
import os
import secrets
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

__all__ = ["Farm", "add_arguments", "from_arguments", "learner_main", "run_jobs"]

def add_arguments(group: argparse._ArgumentGroup | argparse.ArgumentParser) -> None:
    """The farm's options, for a benchmark's parser."""
    group.add_argument("--ros-executors", type=int, metavar="N",
                       help="run every run at once, each as a learner of its own, over N ROS executor "
                            "nodes shared by all (pi2_ros/bench/farm.py); default: in-process")
    group.add_argument("--ros-hosts", action="store_true",
                       help="with --ros-executors: each executor on an emulated host of its own, the "
                            "learners on another (network namespaces, needs root)")


def from_arguments(args: argparse.Namespace, task: str) -> Farm | None:
    """The farm the options ask for (None: run in-process)."""
    if not getattr(args, "ros_executors", None):
        if getattr(args, "ros_hosts", False):
            raise SystemExit("--ros-hosts needs --ros-executors N")
        return None
    if args.ros_executors < 1:
        raise SystemExit("--ros-executors must be >= 1")
    return Farm(task, args.ros_executors, hosts=args.ros_hosts)


def run_jobs(args: argparse.Namespace, task: str, fn: str, jobs: list[dict[str, Any]],
             task_params: Sequence[dict[str, Any]],
             local: Callable[[list[dict[str, Any]], int, bool], list[dict[str, Any]]],
             ) -> tuple[list[dict[str, Any]], float]:
    """A benchmark's jobs run as its options ask: (results in job order, wall time [s]).

    With ``--ros-executors`` every job runs at once over a :class:`Farm`, each a learner of its own calling
    ``fn(job, executor, task)`` with the job's ``task_params``; otherwise ``local(jobs, args.workers,
    args.quiet)`` runs them in this process or its workers.
    """
    t0 = time.perf_counter()
    farm = from_arguments(args, task)
    if farm is None:
        outs = local(jobs, args.workers, args.quiet)
    else:
        with farm:
            outs = farm.run(fn, [[j] for j in jobs], task_params)
    return outs, time.perf_counter() - t0


def learner_main() -> int:
    """One run in a learner process of its own (``argv``: the job JSON file, the result JSON file): an
    rclpy node and a pool over the farm's executors; writes ``fn(*args, pool, task)`` and what the pool saw.
    """
    import importlib
    import json

    import rclpy

    from pi2_ros.contract import RequestContext
    from pi2_ros.executor_pool import ExecutorGone, RosExecutorPool
    from pi2_ros.tasks import make_task

    # stopped by SIGINT or SIGTERM alike, through the finally below (the node and its DDS state go cleanly)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    job = json.loads(Path(sys.argv[1]).read_text())
    module, name = job["fn"].split(":")
    fn = getattr(importlib.import_module(module), name)
    task = make_task(job["task"], job["task_params"])
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f"pi2_farm_run_{job['index']}", context=context)
    wait_s = float(job["wait_s"])
    pool = RosExecutorPool(node, RequestContext(task=job["task"], task_params=job["task_params"],
                                                dmp=task.dmp(), start=task.start, goal=task.goal),
                           executor_wait=wait_s, rollout_timeout=max(30.0, wait_s),
                           # an executor's heartbeat waits for the batch it computes: 6 dog roll-outs on a
                           # loaded machine take longer than the nodes' default 3 s
                           heartbeat_timeout=max(30.0, wait_s / 4))
    try:
        if len(pool.wait_for_executors(job["executors"], wait_s)) < job["executors"]:
            raise ExecutorGone(f"fewer than {job['executors']} executors appeared within {wait_s:.0f} s")
        t0 = time.perf_counter()
        out = fn(*job["args"], pool, task)
        out["farm"] = {"wall_s": time.perf_counter() - t0, "served": dict(pool.served),
                       "reissues": pool.reissues}
        Path(sys.argv[2]).write_text(json.dumps(out, default=_plain))
        return 0
    finally:
        pool.close()
        node.destroy_node()
        context.try_shutdown()
        close = getattr(task, "close", None)
        if close is not None:
            close()


def _plain(value: Any) -> Any:
    """JSON for numpy values in a run's result."""
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


class Farm(AbstractContextManager):
    """N executor processes (``pi2_ros executor`` serving ``task``), on this machine or on emulated hosts;
    stopped by :meth:`close`.

    Args:
        task: task name (a registered task).
        n_executors: executor processes.
        hosts: each executor on a host of its own, the learners on the host "learner".
        log_dir: where the executors' logs go (default: a temp dir).
    """

    def __init__(self, task: str, n_executors: int, hosts: bool = False, log_dir: Path | None = None) -> None:
        from pi2_ros.processes import NodeProcess, ros2_run_path

        os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.task = task
        self.n_executors = n_executors
        self.log_dir = log_dir or Path(tempfile.mkdtemp(prefix="pi2-farm-"))
        self.network = None
        self.executors: list[Any] = []
        self.executor_ids = [f"farm_{secrets.token_hex(2)}_{i}" for i in range(n_executors)]
        try:
            if hosts:
                from pi2_ros.bench.netns import Network

                self.network = Network(["learner", *(f"exec{i}" for i in range(n_executors))])
            for i, executor_id in enumerate(self.executor_ids):
                argv = [str(ros2_run_path("pi2_ros", "executor")), "--ros-args", "-p", f"task:={task}",
                        "-p", f"executor_id:={executor_id}"]
                log = self.log_dir / f"{executor_id}.log"
                if self.network is not None:
                    self.executors.append(self.network.start(f"exec{i}", executor_id, argv, log_path=log))
                else:
                    self.executors.append(NodeProcess(executor_id, argv, log_path=log))
        except BaseException:
            self.close()
            raise

    def run(self, fn: str, runs: Sequence[Sequence[Any]], task_params: Sequence[dict[str, Any]],
            wait_s: float = 120.0) -> list[dict[str, Any]]:
        """Run every run at once, each in a learner process of its own (on the learner host, with hosts)
        whose executor is a :class:`~pi2_ros.executor_pool.RosExecutorPool` over this farm: ``fn``
        ("module:function") is called as ``fn(*run, executor, task)``. Returns the results (JSON) in run
        order, each with a "farm" entry (wall_s, served per executor, reissues).

        Args:
            fn: the function that runs one learning run, e.g. "pi2_ros.bench.viapoint:run_one".
            runs: per run, its arguments before the executor (JSON values).
            task_params: per run, the task's parameters.
        """
        import json

        from pi2_ros.processes import NodeProcess, python_command

        procs = []
        folder = Path(tempfile.mkdtemp(prefix="runs-", dir=self.log_dir))
        try:
            for i, (args, params) in enumerate(zip(runs, task_params, strict=True)):
                job = {"fn": fn, "task": self.task, "task_params": params, "args": list(args), "index": i,
                       "executors": self.n_executors, "wait_s": wait_s}
                (folder / f"job{i}.json").write_text(json.dumps(job, default=_plain))
                argv = python_command("import sys; from pi2_ros.bench.farm import learner_main; "
                                      "sys.exit(learner_main())", str(folder / f"job{i}.json"),
                                      str(folder / f"out{i}.json"))
                log = folder / f"run{i}.log"
                procs.append(self.network.start("learner", f"run{i}", argv, log_path=log)
                             if self.network is not None else NodeProcess(f"run{i}", argv, log_path=log))
            outs = []
            for i, proc in enumerate(procs):
                if proc.wait() != 0:
                    raise RuntimeError(f"farm run {i} failed: {proc.output()[-3000:]}")
                outs.append(json.loads((folder / f"out{i}.json").read_text()))
            return outs
        finally:
            for proc in procs:
                proc.stop()

    def close(self) -> None:
        """Stop the executors and remove the emulated hosts, if any."""
        for proc in self.executors:
            proc.stop()
        self.executors.clear()
        if self.network is not None:
            self.network.close()
            self.network = None

    def __exit__(self, *exc: object) -> None:
        self.close()
