"""``pi2 bench recording``: what recording a run to a bag costs, measured side by side.

For each case (the 50-DOF via-point arm and the dog by default) the same training runs over ROS -- a real
learner process and executor processes, as ``pi2 train`` starts them -- alternately without and with
``bag`` set, ``--repeats`` times each (the order alternates too, so a drift of the machine's speed hits both
alike). Per run it reads the learner's own log (rclpy's nanosecond stamps): the training time, from its
"run ..." line (logged just before learning starts) to its "done" line, and the time of every update (from
one "update k/N" line to the next), whose median is robust to the bursts of a shared machine. For the
recorded runs it also reads the recorder's own figures from the bag's ``custom_data``:
``pi2.recording_seconds`` (serializing, writing, closing chunks and flushing after every trial) and
``pi2.recording_setup_seconds`` (creating the bag and loading message definitions, before learning starts;
reported apart; closing the bag happens after the run).

Reported: the side-by-side difference with / without a bag of the median update time (per repeat, then the
median over repeats: **the target, under 3 %**), of the pooled update times, and of the training times
(fastest, median, paired); the recorder's time as a share of the training time (all of its work, including
what happens while the executors compute and so adds nothing to the wall time); and "isolated": the
recorded messages recorded again in the bench process, over the training time without a bag.
"""

from __future__ import annotations

import argparse
import itertools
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


_UPDATE = re.compile(r"^update (\d+)/\d+: ")


def update_seconds(log: str) -> list[float]:
    """Time of each update after the first, from the stamps of the learner's "update k/N" lines."""
    stamps = []
    for line in log.splitlines():
        m = _STAMP.search(line)
        if m and _UPDATE.match(m.group(2)):
            stamps.append(float(m.group(1)))
    return [b - a for a, b in itertools.pairwise(stamps)]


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
    """Fastest of ``repeats`` re-recordings of the bag's messages in this process, as the learner records
    them (same order, the CDR bytes it has already, end_trial after every message but a request): the
    recorder's own cost without the CPU contention and cold starts of a live run."""
    from pi2_ros.recording.reader import open_bag
    from pi2_ros.recording.recorder import BagRecorder

    with open_bag(bag_path) as bag:
        messages = [(r.topic, r.message, r.data) for r in bag.raw()]
    best = float("inf")
    for i in range(repeats):
        target = work / f"{bag_path.name}.rerecord{i}"
        rec = BagRecorder(target)
        for topic, m, data in messages:
            rec.record(topic, m, data)
            if topic not in ("/pi2/rollout_requests", "/pi2/rollout_request_batches"):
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
                steps = update_seconds(learner.output())
                row = {"repeat": rep, "bag": with_bag, "train_s": training_seconds(learner.output()),
                       "update_s": steps, "update_median_s": statistics.median(steps)}
                if with_bag:
                    with open_bag(work / tag) as bag:
                        row["recorder_s"] = float(bag.custom_data["pi2.recording_seconds"])
                        row["recorder_setup_s"] = float(bag.custom_data.get("pi2.recording_setup_seconds", 0))
                        row["messages"] = bag.message_count
                    row["bag_bytes"] = sum(f.stat().st_size for f in (work / tag).iterdir())
                    row["recorder_isolated_s"] = rerecord_seconds(work / tag, work)
                runs.append(row)
                print(f"  {tag}: training {row['train_s']:.3f} s, "
                      f"update {1e3 * row['update_median_s']:.2f} ms"
                      + (f", recorder {row['recorder_s']:.3f} s" if with_bag else ""), flush=True)
    finally:
        for p in executors:
            p.stop()
    without = [r["train_s"] for r in runs if not r["bag"]]
    with_ = [r["train_s"] for r in runs if r["bag"]]
    paired = [w / wo - 1.0 for w, wo in zip(with_, without, strict=True)]  # runs of one repeat are neighbours
    shares = [r["recorder_s"] / r["train_s"] for r in runs if r["bag"]]
    by_repeat = {(r["repeat"], r["bag"]): r["update_median_s"] for r in runs}
    paired_update = [by_repeat[(k, True)] / by_repeat[(k, False)] - 1.0 for k in range(repeats)]
    pooled_with = statistics.median(x for r in runs if r["bag"] for x in r["update_s"])
    pooled_without = statistics.median(x for r in runs if not r["bag"] for x in r["update_s"])
    return {
        "case": name, **{k: v for k, v in case.items() if k != "entry"},
        "runs": runs,
        "median_train_s_without": statistics.median(without),
        "median_train_s_with": statistics.median(with_),
        "wall_overhead": statistics.median(with_) / statistics.median(without) - 1.0,
        "wall_overhead_paired": statistics.median(paired),
        "wall_overhead_min": min(with_) / min(without) - 1.0,
        "update_median_s_without": pooled_without,
        "update_median_s_with": pooled_with,
        "update_overhead_pooled": pooled_with / pooled_without - 1.0,
        "update_overhead_paired": statistics.median(paired_update),
        "recorder_share": statistics.median(shares),
        "recorder_share_max": max(shares),
        "recorder_isolated_share": statistics.median(
            r["recorder_isolated_s"] for r in runs if r["bag"]) / statistics.median(without),
        "recorder_setup_s": statistics.median(r["recorder_setup_s"] for r in runs if r["bag"]),
        "target": 0.03,
        # side by side, on the robust statistic: the median update time, paired by repeat
        "meets_target": statistics.median(paired_update) < 0.03,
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
    head = (f"{'case':<11} {'update w/o':>10} {'with':>8} {'paired':>7} {'pooled':>7}  "
            f"{'train w/o':>9} {'with':>7} {'paired':>7}  {'recorder':>8} {'isolated':>8} {'set-up':>7}"
            "  target")
    print(head)
    for r in results:
        print(f"{r['case']:<11} {1e3 * r['update_median_s_without']:>8.2f}ms "
              f"{1e3 * r['update_median_s_with']:>6.2f}ms "
              f"{100 * r['update_overhead_paired']:>6.1f}% {100 * r['update_overhead_pooled']:>6.1f}%  "
              f"{r['median_train_s_without']:>8.2f}s {r['median_train_s_with']:>6.2f}s "
              f"{100 * r['wall_overhead_paired']:>6.1f}%  {100 * r['recorder_share']:>7.2f}% "
              f"{100 * r['recorder_isolated_share']:>7.2f}% {r['recorder_setup_s']:>6.3f}s  "
              f"{'met' if r['meets_target'] else 'MISSED'} (paired update < 3 %)")
    print(f"({time.monotonic() - t0:.0f} s.) update: median time of one update without / with a bag, pooled"
          " over the repeats; paired: median over repeats of (median update with / median update without) - 1"
          " (the target); pooled: the same on the pooled medians; train: median training time, and its paired"
          " difference; recorder: time inside the recorder / training time (all of its work; most of it runs"
          " while the executors compute); isolated: the same messages re-recorded in this process (fastest"
          " of 3) / median training time without a bag; set-up: bag creation, before learning.")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"bench": "recording", "results": results}, indent=2))
    return 0 if all(r["meets_target"] for r in results) else 1
