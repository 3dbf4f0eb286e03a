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

import numpy as np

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
    parser.add_argument(
        "--interleave", type=int, metavar="BLOCK",
        help="instead of runs with and without a bag: one recorded run per repeat whose recorder is off in "
             "every other block of BLOCK updates, compared block by block (pairs seconds apart)",
    )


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
    module, function = {"learner": ("pi2_ros.learner_node", "main"),
                        "executor": ("pi2_ros.executor_node", "main"),
                        "interleaved_learner": ("pi2_ros.bench.recording", "interleaved_main")}[entry]
    return [sys.executable, "-c", f"import sys; from {module} import {function}; sys.exit({function}())",
            "--ros-args", *ros_args]


def interleaved_main() -> int:
    """The learner, with its recorder off in every other block of updates (``--interleave``): block
    ``update // PI2_BENCH_BLOCK`` records when it is even, or odd with ``PI2_BENCH_PHASE=1``. A message
    counts for the update it belongs to. Bench only: such a bag misses half of the run."""
    from pi2_ros.learner_node import DESCRIPTION, PARAMS, LearnerNode
    from pi2_ros.node_main import run_node

    block, phase = int(os.environ["PI2_BENCH_BLOCK"]), int(os.environ["PI2_BENCH_PHASE"])

    class Interleaved(LearnerNode):
        def on_message(self, kind: str, m: Any, data: bytes | None = None) -> None:
            inner = getattr(m, "requests", None) or getattr(m, "results", None)
            update = inner[0].update if inner else getattr(m, "update", 0)
            if (update // block + phase) % 2 == 0:
                super().on_message(kind, m, data)

    return run_node(Interleaved, "pi2 bench recording (interleaved learner)", DESCRIPTION, PARAMS)


def interleaved_pairs(update_s: list[float], block: int, phase: int,
                      skip: int = 2) -> list[tuple[float, float]]:
    """(median update with the recorder on, median with it off) for each pair of neighbouring blocks.

    ``update_s[i]`` is the time of update i + 1 (the first update is not timed). The first ``skip`` updates
    of every block are left out: the messages of update k are recorded during update k + 1.
    """
    pairs = []
    times = np.asarray(update_s)
    updates = np.arange(1, times.size + 1)
    blocks = updates // block
    for first in range(0, int(blocks.max()), 2):
        sides = []
        for b in (first, first + 1):
            sel = times[(blocks == b) & (updates - b * block >= skip)]
            sides.append(float(np.median(sel)) if sel.size else None)
        if None in sides:
            continue
        on_first = (first + phase) % 2 == 0
        pairs.append((sides[0], sides[1]) if on_first else (sides[1], sides[0]))
    return pairs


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
        NodeProcess(f"{name}_ex{i}",
                    _node("executor", ["-p", f"task:={case['task']}", "-p", f"executor_id:={name}_ex{i}"]),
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
                # The kernel writes dirty pages back 30 s after they were written (vm.dirty_expire_centisecs):
                # without this, a bag's writeback lands on whichever later run is training then, with or
                # without a bag. Outside the measured window, so that every run pays for its own bytes only.
                os.sync()
                pfile = work / f"{tag}.yaml"
                pfile.write_text(yaml.safe_dump({"pi2_learner": {"ros__parameters": params}}))
                learner = NodeProcess(tag, _node("learner", ["--params-file", str(pfile)]),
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


def run_interleaved(name: str, case: dict[str, Any], repeats: int, block: int, work: Path) -> dict[str, Any]:
    """``--interleave BLOCK``: per repeat one recorded training run whose recorder is off in every other block
    of ``block`` updates (which block comes first alternates between repeats); every pair of neighbouring
    blocks is one side-by-side comparison."""
    import yaml

    from pi2_ros.processes import NodeProcess

    executors = [
        NodeProcess(f"{name}_ex{i}",
                    _node("executor", ["-p", f"task:={case['task']}", "-p", f"executor_id:={name}_ex{i}"]),
                    log_path=work / f"{name}_ex{i}.log")
        for i in range(case["executors"])
    ]
    runs: list[dict[str, Any]] = []
    try:
        for rep in range(repeats):
            tag, phase = f"{name}_{rep}_interleaved", rep % 2
            params = {
                "task": case["task"], "task_params": json.dumps(case["task_params"]),
                "n_updates": case["n_updates"], "sigma": _sigma(case["sigma"]), "seed": rep, "run_id": tag,
                "min_executors": case["executors"], "executor_wait": 120.0, "bag": str(work / tag),
            }
            os.sync()  # as in run_case
            pfile = work / f"{tag}.yaml"
            pfile.write_text(yaml.safe_dump({"pi2_learner": {"ros__parameters": params}}))
            env = {"PI2_BENCH_BLOCK": str(block), "PI2_BENCH_PHASE": str(phase)}
            learner = NodeProcess(tag, _node("interleaved_learner", ["--params-file", str(pfile)]),
                                  log_path=work / f"{tag}.log", env=env)
            code = learner.wait(1800)
            if code != 0:
                raise RuntimeError(f"{tag}: learner exited with {code}:\n{learner.output()[-2000:]}")
            steps = update_seconds(learner.output())
            pairs = interleaved_pairs(steps, block, phase)
            runs.append({"repeat": rep, "phase": phase, "update_s": steps, "pairs": pairs})
            r = paired_ratio([a for a, _ in pairs], [b for _, b in pairs])
            print(f"  {tag}: {len(pairs)} block pairs, recorder on / off {r['ratio']:.3f}", flush=True)
    finally:
        for p in executors:
            p.stop()
    pairs = [pair for r in runs for pair in r["pairs"]]
    ratio = paired_ratio([a for a, _ in pairs], [b for _, b in pairs])
    return {"case": name, **case, "interleave": block,
            "runs": runs, "block_ratio": ratio, "target": 0.03, "meets_target": ratio["ratio"] < 1.03,
            "established": ratio["high_90"] < 1.03}


def _pct(r: dict[str, float]) -> str:
    return (f"{100 * (r['ratio'] - 1):+5.1f} % (90 %: {100 * (r['low_90'] - 1):+.1f} to "
            f"{100 * (r['high_90'] - 1):+.1f} %, {r['pairs']} pairs)")


def run(args: argparse.Namespace) -> int:
    if args.repeats < 1:
        print("pi2 bench recording: --repeats must be >= 1", file=sys.stderr)
        return 2
    if args.interleave is not None and args.interleave < 3:
        print("pi2 bench recording: --interleave must be >= 3 (the first 2 updates of a block are not "
              "counted)", file=sys.stderr)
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
            if args.interleave and case["n_updates"] < 2 * args.interleave + 1:
                print(f"pi2 bench recording: {name}: {case['n_updates']} updates hold no pair of "
                      f"{args.interleave}-update blocks; give --updates >= {2 * args.interleave + 1}",
                      file=sys.stderr)
                return 2
            print(f"{name}: {case['task']} {case['task_params']}, {case['n_updates']} updates, "
                  + (f"{args.repeats} recorded runs, the recorder off every other {args.interleave} updates"
                     if args.interleave else f"{args.repeats} x without / with a bag"), flush=True)
            if args.interleave:
                results.append(run_interleaved(name, case, args.repeats, args.interleave, work))
            else:
                results.append(run_case(name, case, args.repeats, work))
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    print()
    for r in results:
        verdict = ("met" if r["meets_target"] else "MISSED") + (
            ", established (the whole interval below)" if r["established"] else ", not established")
        if "interleave" in r:
            print(f"{r['case']}: median update with the recorder on / off in neighbouring blocks of "
                  f"{r['interleave']} updates {_pct(r['block_ratio'])}  target +3 % at most: {verdict}")
            continue
        print(f"{r['case']}: training {r['median_train_s_without']:.2f} s without / "
              f"{r['median_train_s_with']:.2f} s with a bag (medians), one update "
              f"{1e3 * r['update_median_s_without']:.2f} / {1e3 * r['update_median_s_with']:.2f} ms")
        print(f"  training time, paired  {_pct(r['train_ratio'])}  target +3 % at most: {verdict}")
        print(f"  median update, paired  {_pct(r['update_ratio'])}")
        print(f"  updates, pooled        {_pct(r['pooled_update_ratio'])}")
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
