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

Before every run it syncs the file system (outside the measured window): the kernel writes a bag's pages
back 30 s after they were written, and without the sync that writeback would land on whichever later run is
training then. A run longer than 30 s pays for its own writeback, as a user's run does.

Reported, with / without a bag, each as the geometric mean over repeats and its 90 % bootstrap interval
(:mod:`pi2_ros.bench.paired`): the training time (**the target: at most +3 %**; "established" when the whole
interval is below it), each run's median update time, and the pooled update times; the recorder's time as a
share of the training time (all of its work, including what happens while the executors compute and so adds
nothing to the wall time); and "isolated": the recorded messages recorded again in the bench process, over
the training time without a bag.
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

from pi2_ros.bench.paired import paired_ratio, pooled_ratio

CASES: dict[str, dict[str, Any]] = {
    "viapoint50": {"task": "viapoint", "task_params": {"n_dofs": 50}, "n_updates": 100, "sigma": 10.0,
                   "executors": 1},
    "dog": {"task": "dog", "task_params": {}, "n_updates": 8, "sigma": 1.0, "executors": 2},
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


def node_command(entry: str, ros_args: list[str]) -> list[str]:
    """The command line of the learner or executor node (``entry``) with these ROS arguments."""
    module = {"learner": "pi2_ros.learner_node", "executor": "pi2_ros.executor_node"}[entry]
    from pi2_ros.processes import python_command

    return python_command(f"import sys; from {module} import main; sys.exit(main())", "--ros-args",
                          *ros_args)


def start_executors(name: str, case: dict[str, Any], work: Path) -> list[Any]:
    """The case's executor processes (NodeProcess), their logs in ``work``."""
    from pi2_ros.processes import NodeProcess

    return [
        NodeProcess(f"{name}_ex{i}", node_command("executor", ["-p", f"task:={case['task']}",
                                                               "-p", f"executor_id:={name}_ex{i}"]),
                    log_path=work / f"{name}_ex{i}.log")
        for i in range(case["executors"])
    ]


def learner_parameters(case: dict[str, Any], seed: int, run_id: str) -> dict[str, Any]:
    """The learner's parameters for one training run of ``case``: the task, its parameters, the updates and
    the noise; the learner resolves the rest (:func:`pi2_ros.config.resolve`)."""
    return {
        "task": case["task"], "task_params": json.dumps(case["task_params"]),
        "n_updates": case["n_updates"], "sigma": [float(case["sigma"])], "seed": seed, "run_id": run_id,
        "min_executors": case["executors"], "executor_wait": 120.0,
    }


def write_parameters(path: Path, params: dict[str, Any]) -> Path:
    """``params`` as the learner's ROS params file at ``path``."""
    import yaml

    path.write_text(yaml.safe_dump({"pi2_learner": {"ros__parameters": params}}))
    return path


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


def run_case(name: str, case: dict[str, Any], repeats: int, work: Path) -> dict[str, Any]:
    from pi2_ros.processes import NodeProcess
    from pi2_ros.recording.reader import open_bag

    executors = start_executors(name, case, work)
    runs: list[dict[str, Any]] = []
    try:
        for rep in range(repeats):
            order = (False, True) if rep % 2 == 0 else (True, False)
            for with_bag in order:
                tag = f"{name}_{rep}_{'bag' if with_bag else 'nobag'}"
                params = learner_parameters(case, rep, tag)
                if with_bag:
                    params["bag"] = str(work / tag)
                # The kernel writes dirty pages back 30 s after they were written (vm.dirty_expire_centisecs):
                # without this, a bag's writeback lands on whichever later run is training then, with or
                # without a bag. Outside the measured window, so that every run pays for its own bytes only.
                os.sync()
                pfile = write_parameters(work / f"{tag}.yaml", params)
                learner = NodeProcess(tag, node_command("learner", ["--params-file", str(pfile)]),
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
    shares = [r["recorder_s"] / r["train_s"] for r in runs if r["bag"]]
    by_run = {(r["repeat"], r["bag"]): r for r in runs}
    pairs = [(by_run[(k, True)], by_run[(k, False)]) for k in range(repeats)]  # neighbours in time
    train_ratio = paired_ratio([w["train_s"] for w, _ in pairs], [wo["train_s"] for _, wo in pairs])
    return {
        "case": name, **case,
        "runs": runs,
        "median_train_s_without": statistics.median(without),
        "median_train_s_with": statistics.median(with_),
        "update_median_s_without": statistics.median(x for r in runs if not r["bag"] for x in r["update_s"]),
        "update_median_s_with": statistics.median(x for r in runs if r["bag"] for x in r["update_s"]),
        # pi2_ros.bench.paired: geometric mean over pairs of with / without, 90 % bootstrap interval
        "train_ratio": train_ratio,
        "update_ratio": paired_ratio([w["update_median_s"] for w, _ in pairs],
                                     [wo["update_median_s"] for _, wo in pairs]),
        "pooled_update_ratio": pooled_ratio([w["update_s"] for w, _ in pairs],
                                            [wo["update_s"] for _, wo in pairs]),
        "recorder_share": statistics.median(shares),
        "recorder_share_max": max(shares),
        "recorder_isolated_share": statistics.median(
            r["recorder_isolated_s"] for r in runs if r["bag"]) / statistics.median(without),
        "recorder_setup_s": statistics.median(r["recorder_setup_s"] for r in runs if r["bag"]),
        "target": 0.03,
        # side by side: the training time, paired by repeat; established when the interval is below too
        "meets_target": train_ratio["ratio"] < 1.03,
        "established": train_ratio["high_90"] < 1.03,
    }


def percent(r: dict[str, float]) -> str:
    """A paired ratio as a change in percent, with its 90 % interval and number of pairs."""
    return (f"{100 * (r['ratio'] - 1):+5.1f} % (90 %: {100 * (r['low_90'] - 1):+.1f} to "
            f"{100 * (r['high_90'] - 1):+.1f} %, {r['pairs']} pairs)")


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
    for r in results:
        verdict = ("met" if r["meets_target"] else "MISSED") + (
            ", established (the whole interval below)" if r["established"] else ", not established")
        print(f"{r['case']}: training {r['median_train_s_without']:.2f} s without / "
              f"{r['median_train_s_with']:.2f} s with a bag (medians), one update "
              f"{1e3 * r['update_median_s_without']:.2f} / {1e3 * r['update_median_s_with']:.2f} ms")
        print(f"  training time, paired  {percent(r['train_ratio'])}  target +3 % at most: {verdict}")
        print(f"  median update, paired  {percent(r['update_ratio'])}")
        print(f"  updates, pooled        {percent(r['pooled_update_ratio'])}")
        print(f"  recorder {100 * r['recorder_share']:.2f} % of the training time (all of its work, most of"
              f" it while the executors compute), isolated {100 * r['recorder_isolated_share']:.2f} %, "
              f"set-up {r['recorder_setup_s']:.3f} s")
    print(f"({time.monotonic() - t0:.0f} s.) paired: geometric mean over repeats of with / without, and its"
          " 90 % bootstrap interval (pi2_ros.bench.paired); pooled: the median of all updates with / without;"
          " isolated: the same messages re-recorded in this process (fastest of 3) / median training time"
          " without a bag; set-up: creating the bag, before learning.")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"bench": "recording", "results": results}, indent=2))
    return 0 if all(r["meets_target"] for r in results) else 1
