"""``pi2 bench recording``: what recording a run to a bag costs, measured side by side.

For each case (the 50-DOF via-point arm and the dog by default) the same training runs over ROS -- a real
learner process and executor processes, as ``pi2 train`` starts them -- alternately without and with
``bag`` set, ``--repeats`` times each. Per run it measures the training time from the learner's own log
(its "run ..." line, logged just before learning starts, to its "done" line; rclpy's nanosecond stamps),
and for the recorded runs the time spent inside the recorder (the bag's ``custom_data``
``pi2.recording_seconds``: serializing, writing, closing chunks and flushing after every trial, closing
the bag; its set-up -- creating the bag and loading message definitions, before learning starts -- is
``pi2.recording_setup_seconds``, reported apart). Reported: the median training time without and with the
bag, their relative difference (side by side: noisy on a busy machine), and the recorder's own time as a
share of the training time with the bag: wall time inside the recorder (includes preemption on a busy
machine) and its CPU time. The target: a median wall share under 3 %.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

CASES: dict[str, dict[str, Any]] = {
    "viapoint50": {"task": "viapoint", "task_params": {"n_dofs": 50}, "n_updates": 100, "sigma": 10.0,
                   "entry": "main_arm", "executors": 1},
    "dog": {"task": "dog", "task_params": {}, "n_updates": 8, "sigma": 1.0, "entry": "main_dog",
            "executors": 2},
}

_STAMP = re.compile(r"\[(\d+\.\d+)\] \[pi2_learner\]: (.*)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=sorted(CASES),
                        help="what to train (default: all)")
    parser.add_argument("--repeats", type=int, default=3, help="runs without and with a bag (default 3)")
    parser.add_argument("--updates", type=int, help="override the updates per run of every case")
    parser.add_argument("--json", type=Path, help="write the measurements here")
    parser.add_argument("--keep", type=Path, help="keep the bags and logs in this directory")


def training_seconds(log: str) -> float:
    """Seconds between the learner's "run ..." line (training starts) and its "done" line."""
    start = end = None
    for line in log.splitlines():
        m = _STAMP.search(line)
        if not m:
            continue
        if m.group(2).startswith("run ") and start is None:
            start = float(m.group(1))
        elif m.group(2).startswith("done:"):
            end = float(m.group(1))
    if start is None or end is None:
        raise RuntimeError("the learner's log has no start/done lines; did the run fail?\n" + log[-2000:])
    return end - start


def _node(entry: str, ros_args: list[str]) -> list[str]:
    module = "pi2_ros.learner_node" if entry == "main" else "pi2_sim.executor_node"
    return [sys.executable, "-c", f"import sys; from {module} import {entry}; sys.exit({entry}())",
            "--ros-args", *ros_args]


def run_case(name: str, case: dict[str, Any], repeats: int, work: Path) -> dict[str, Any]:
    import yaml

    from pi2_ros.processes import NodeProcess
    from pi2_ros.recording.reader import open_bag

    executors = [
        NodeProcess(f"{name}_ex{i}", _node(case["entry"], ["-p", f"executor_id:={name}_ex{i}"]),
                    log_path=work / f"{name}_ex{i}.log")
        for i in range(case["executors"])
    ]
    runs: list[dict[str, Any]] = []
    try:
        for rep in range(repeats):
            order = (False, True) if rep % 2 == 0 else (True, False)
            for with_bag in order:
                tag = f"{name}_{rep}_{'bag' if with_bag else 'nobag'}"
                params = {
                    "task": case["task"], "task_params": json.dumps(case["task_params"]),
                    "n_updates": case["n_updates"], "sigma": case["sigma"], "seed": rep, "run_id": tag,
                    "min_executors": case["executors"], "executor_wait": 120.0,
                }
                if with_bag:
                    params["bag"] = str(work / tag)
                pfile = work / f"{tag}.yaml"
                pfile.write_text(yaml.safe_dump({"pi2_learner": {"ros__parameters": params}}))
                learner = NodeProcess(tag, _node("main", ["--params-file", str(pfile)]),
                                      log_path=work / f"{tag}.log")
                code = learner.wait(1800)
                if code != 0:
                    raise RuntimeError(f"{tag}: learner exited with {code}:\n{learner.output()[-2000:]}")
                row = {"repeat": rep, "bag": with_bag, "train_s": training_seconds(learner.output())}
                if with_bag:
                    with open_bag(work / tag) as bag:
                        row["recorder_s"] = float(bag.custom_data["pi2.recording_seconds"])
                        row["recorder_setup_s"] = float(bag.custom_data.get("pi2.recording_setup_seconds", 0))
                        row["recorder_cpu_s"] = float(bag.custom_data.get("pi2.recording_cpu_seconds", 0))
                        row["messages"] = bag.message_count
                    row["bag_bytes"] = sum(f.stat().st_size for f in (work / tag).iterdir())
                runs.append(row)
                print(f"  {tag}: training {row['train_s']:.3f} s"
                      + (f", recorder {row['recorder_s']:.3f} s" if with_bag else ""), flush=True)
    finally:
        for p in executors:
            p.stop()
    without = [r["train_s"] for r in runs if not r["bag"]]
    with_ = [r["train_s"] for r in runs if r["bag"]]
    shares = [r["recorder_s"] / r["train_s"] for r in runs if r["bag"]]
    cpu_shares = [r["recorder_cpu_s"] / r["train_s"] for r in runs if r["bag"]]
    return {
        "case": name, **{k: v for k, v in case.items() if k != "entry"},
        "runs": runs,
        "median_train_s_without": statistics.median(without),
        "median_train_s_with": statistics.median(with_),
        "wall_overhead": statistics.median(with_) / statistics.median(without) - 1.0,
        "recorder_share": statistics.median(shares),
        "recorder_share_max": max(shares),
        "recorder_cpu_share": statistics.median(cpu_shares),
        "recorder_setup_s": statistics.median(r["recorder_setup_s"] for r in runs if r["bag"]),
        "target": 0.03,
        "meets_target": statistics.median(shares) < 0.03,
    }


def run(args: argparse.Namespace) -> int:
    if args.repeats < 1:
        print("pi2 bench recording: --repeats must be >= 1", file=sys.stderr)
        return 2
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="pi2-bench-recording-"))
    work.mkdir(parents=True, exist_ok=True)
    results = []
    t0 = time.monotonic()
    try:
        for name in args.cases:
            case = dict(CASES[name])
            if args.updates:
                case["n_updates"] = args.updates
            print(f"{name}: {case['task']} {case['task_params']}, {case['n_updates']} updates, "
                  f"{args.repeats} x without / with a bag", flush=True)
            results.append(run_case(name, case, args.repeats, work))
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    print()
    head = f"{'case':<12} {'train w/o [s]':>13} {'train with [s]':>14} {'wall diff':>9} {'recorder':>9}"
    print(head + f" {'(cpu)':>7} {'set-up [s]':>10}  target")
    for r in results:
        print(f"{r['case']:<12} {r['median_train_s_without']:>13.3f} {r['median_train_s_with']:>14.3f} "
              f"{100 * r['wall_overhead']:>8.1f}% {100 * r['recorder_share']:>8.2f}% "
              f"{100 * r['recorder_cpu_share']:>6.2f}% "
              f"{r['recorder_setup_s']:>10.3f}  "
              f"{'< 3 %: met' if r['meets_target'] else '>= 3 %: MISSED'}")
    print(f"({time.monotonic() - t0:.0f} s; recorder = time inside the recorder / training time with the bag,"
          f" median; wall diff = median with / median without - 1)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"bench": "recording", "results": results}, indent=2))
    return 0 if all(r["meets_target"] for r in results) else 1
