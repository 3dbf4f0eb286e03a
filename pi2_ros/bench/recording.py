"""``pi2 bench recording``: what recording a run to a bag costs, measured side by side.

For each case (the 50-DOF via-point arm and the dog by default) the same training runs over ROS -- a real
learner process and executor processes, as ``pi2 train`` starts them -- alternately without and with
``bag`` set, ``--repeats`` times each. Per run it measures the training time from the learner's own log
(its "run ..." line, logged just before learning starts, to its "done" line; rclpy's nanosecond stamps),
and for the recorded runs the time spent inside the recorder (the bag's ``custom_data``
``pi2.recording_seconds``: serializing, writing, closing chunks and flushing after every trial; the
set-up -- creating the bag, loading message definitions, before learning starts -- is
``pi2.recording_setup_seconds``, reported apart; closing the bag happens after the run). Reported: the
median training time without and with the bag, their relative difference (side by side: noisy on a busy
machine: fastest runs, medians, and the median of the paired with/without ratios), and the recorder's
time as a share of the training time with the bag (wall time inside the recorder; an upper bound of what
it adds, since most results are recorded while the executors compute the next roll-outs; under CPU
contention it includes preemption), and "isolated": the recorded messages recorded again in the bench
process, without contention, over the training time without a bag. Target: the recorder's median share
under 3 % (the side-by-side differences are printed too, but on a shared machine they scatter by tens of
percent between identical runs).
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
    parser.add_argument("--repeats", type=int, default=5, help="runs without and with a bag (default 5)")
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


def rerecord_seconds(bag_path: Path, work: Path, repeats: int = 3) -> float:
    """Fastest of ``repeats`` re-recordings of the bag's messages (same order, same end_trial pattern as the
    learner) in this process: the recorder's own cost without the CPU contention of a live run."""
    from pi2_ros.recording.reader import open_bag
    from pi2_ros.recording.recorder import BagRecorder

    with open_bag(bag_path) as bag:
        messages = [(t, m) for t, _, m in bag.messages()]
    best = float("inf")
    for i in range(repeats):
        target = work / f"{bag_path.name}.rerecord{i}"
        rec = BagRecorder(target)
        for topic, m in messages:
            rec.record(topic, m)
            if topic != "/pi2/rollout_requests":
                rec.end_trial()
        best = min(best, rec.busy_seconds)
        rec.close()
        shutil.rmtree(target, ignore_errors=True)
    return best


def _sigma(value: float) -> Any:
    """The learner's 'sigma' parameter in the type it declares (a number, or a list of per-DOF values)."""
    from pi2_ros.learner_node import PARAMS

    default = next(p.default for p in PARAMS if p.name == "sigma")
    return [float(value)] if isinstance(default, list) else float(value)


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
                    "n_updates": case["n_updates"], "sigma": _sigma(case["sigma"]), "seed": rep,
                    "run_id": tag,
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
                        row["messages"] = bag.message_count
                    row["bag_bytes"] = sum(f.stat().st_size for f in (work / tag).iterdir())
                    row["recorder_isolated_s"] = rerecord_seconds(work / tag, work)
                runs.append(row)
                print(f"  {tag}: training {row['train_s']:.3f} s"
                      + (f", recorder {row['recorder_s']:.3f} s" if with_bag else ""), flush=True)
    finally:
        for p in executors:
            p.stop()
    without = [r["train_s"] for r in runs if not r["bag"]]
    with_ = [r["train_s"] for r in runs if r["bag"]]
    paired = [w / wo - 1.0 for w, wo in zip(with_, without, strict=True)]  # runs of one repeat are neighbours
    shares = [r["recorder_s"] / r["train_s"] for r in runs if r["bag"]]
    return {
        "case": name, **{k: v for k, v in case.items() if k != "entry"},
        "runs": runs,
        "median_train_s_without": statistics.median(without),
        "median_train_s_with": statistics.median(with_),
        "wall_overhead": statistics.median(with_) / statistics.median(without) - 1.0,
        "wall_overhead_paired": statistics.median(paired),
        "wall_overhead_min": min(with_) / min(without) - 1.0,
        "recorder_share": statistics.median(shares),
        "recorder_share_max": max(shares),
        "recorder_isolated_share": statistics.median(
            r["recorder_isolated_s"] for r in runs if r["bag"]) / statistics.median(without),
        "recorder_setup_s": statistics.median(r["recorder_setup_s"] for r in runs if r["bag"]),
        "target": 0.03,
        # on the direct measurement: side-by-side differences scatter by tens of % on a shared machine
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
    head = (f"{'case':<11} {'w/o [s]':>8} {'with [s]':>8} {'diff min':>8} {'median':>7} {'paired':>7} "
            f"{'recorder':>8} {'isolated':>8} {'set-up':>7}  target (recorder < 3 %)")
    print(head)
    for r in results:
        print(f"{r['case']:<11} {min(x['train_s'] for x in r['runs'] if not x['bag']):>8.3f} "
              f"{min(x['train_s'] for x in r['runs'] if x['bag']):>8.3f} "
              f"{100 * r['wall_overhead_min']:>7.1f}% {100 * r['wall_overhead']:>6.1f}% "
              f"{100 * r['wall_overhead_paired']:>6.1f}% {100 * r['recorder_share']:>7.2f}% "
              f"{100 * r['recorder_isolated_share']:>7.2f}% "
              f"{r['recorder_setup_s']:>6.3f}s  {'met' if r['meets_target'] else 'MISSED'}")
    print(f"({time.monotonic() - t0:.0f} s.) w/o, with: the fastest run of each kind; diff min: fastest with"
          " / fastest without - 1; median: the same with medians; paired: median over repeats of with /"
          " without - 1; recorder: median time inside the recorder / training time (an upper bound: most"
          " results are recorded while executors compute the next roll-outs; on a busy machine it includes"
          " preemption); isolated: the same messages re-recorded in this process (fastest of 3) / median"
          " training time without a bag; set-up: bag creation, before learning.")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"bench": "recording", "results": results}, indent=2))
    return 0 if all(r["meets_target"] for r in results) else 1
