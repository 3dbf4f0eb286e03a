"""Side-by-side timing designs: two sides of a comparison take turns in short blocks, pair by pair.

Lab tooling, not part of the installed package: how the transport and recording figures were measured on a
shared 2-core machine, where the same work runs up to 10 % faster or slower from one process to the next and
from one minute to the next. The product commands (``pi2 bench transport``, ``pi2 bench recording``) measure
whole runs; this tool compares neighbouring blocks of updates instead. It drives the processes it starts
through files in a work folder (``ready``, ``go_<k>``, ``paused_<k>``, ``stamps.json``) and their command
lines; see tools/timing/README.md.

    .venv/bin/python tools/timing/side_by_side.py transport --case dog --block 6 --rounds 16 \\
        [--compare executors] --json out.json
    .venv/bin/python tools/timing/side_by_side.py recording --case viapoint50 --block 100 --repeats 6 \\
        --updates 3000 --json out.json

The processes it starts run this same file with a private subcommand (``_paced-learner``,
``_paced-local``, ``_ceiling-worker``, ``_recorder-blocks``). Uses only public APIs of pi2_ros.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pi2_ros.bench.paired import paired_ratio

TRANSPORT_CASES = {"viapoint10": ("viapoint", {"n_dofs": 10}), "viapoint50": ("viapoint", {"n_dofs": 50}),
                   "dog": ("dog", {})}
POLL_S = 0.02  # how often a waiting side looks for its file: seldom, so that it takes no CPU from the other


def _self(subcommand: str, argv: Sequence[str] = ()) -> list[str]:
    """The command line of this file with a (private) subcommand."""
    return [sys.executable, str(Path(__file__).resolve()), subcommand, *argv]


def _ros_argv(argv: Sequence[str]) -> list[str]:
    """A program name and the ``--ros-args`` part of ``argv``, for rclpy."""
    argv = list(argv)
    return [sys.argv[0], *(argv[argv.index("--ros-args"):] if "--ros-args" in argv else [])]


# --- transport: two sides in fresh processes take turns ------------------------------------------------


class Pace:
    """Makes a learner take turns with the tool: it waits for the file ``go_<k>`` before its block k of
    ``block`` updates, writes ``paused_<k+1>`` after it, and writes the perf_counter stamp of every update
    to ``stamps.json`` at the end. A core learner callback (:class:`pi2_ros.core.learner.Callback`)."""

    def __init__(self, block: int, folder: Path) -> None:
        self.block, self.folder, self.stamps, self.k = block, folder, [], 0

    def _wait(self) -> None:
        go = self.folder / f"go_{self.k}"
        while not go.exists():
            # The latency lands on the first update of the next block, which is not counted.
            time.sleep(POLL_S)

    def on_start(self, learner: Any) -> None:
        (self.folder / "ready").touch()  # set up, scene loaded, initial evaluation done
        self._wait()

    def on_update(self, learner: Any, info: Any) -> None:
        self.stamps.append(time.perf_counter())
        if (info.update + 1) % self.block == 0 and info.update + 1 < learner.config.n_updates:
            self.k += 1
            (self.folder / f"paused_{self.k}").touch()
            self._wait()

    def on_end(self, learner: Any) -> None:
        (self.folder / "stamps.json").write_text(json.dumps(self.stamps))

    def on_rollouts(self, *args: Any) -> None:
        pass


def paced_learner_main(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """The learner node (its ROS parameters after ``--ros-args``), paced by a :class:`Pace`."""
    from pi2_ros.learner_node import DESCRIPTION, PARAMS, LearnerNode
    from pi2_ros.node_main import run_node

    pace = Pace(args.block, args.dir)

    class Paced(LearnerNode):
        def __init__(self) -> None:
            super().__init__()
            self.learner.callbacks.append(pace)

    return run_node(Paced, "side_by_side.py (paced learner)", DESCRIPTION, PARAMS, argv=_ros_argv(argv))


def paced_local_main(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """In-process training (serial executor) of the case, paced like :func:`paced_learner_main`."""
    from pi2_ros.bench.transport import case_config
    from pi2_ros.config import build_learner
    from pi2_ros.core.executors import SerialExecutor
    from pi2_ros.tasks import make_task

    case = TRANSPORT_CASES[args.case]
    task = make_task(*case)
    learner = build_learner(case_config(case, args.updates), task, SerialExecutor(task))
    learner.callbacks.append(Pace(args.block, args.dir))
    learner.learn()
    return 0


def ceiling_worker_main(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """One plain process of :func:`parallel_ceiling`: on "all" runs an update's 6 roll-outs, on "part" its
    half ``args.part`` of them, and prints the wall time [s]."""
    from pi2_ros.bench.transport import first_requests
    from pi2_ros.core.executors import SerialExecutor

    requests, task = first_requests(TRANSPORT_CASES[args.case], 6)
    executor = SerialExecutor(task)
    executor.execute(requests[:1])  # the scene is loaded and warm before anything is timed
    print("ready", flush=True)
    for command in sys.stdin:  # until "stop", or the tool's end of the pipe closes
        if command.strip() == "stop":
            break
        t0 = time.perf_counter()
        executor.execute(requests if command.strip() == "all" else requests[args.part::2])
        print(time.perf_counter() - t0, flush=True)
    return 0


def parallel_ceiling(case_name: str, repeats: int = 4) -> dict[str, Any]:
    """What this machine allows two executors, whatever the transport: one update's 6 roll-outs run by one
    plain process (no learner, no ROS), against 3 + 3 run by two processes at once. Two fresh processes;
    which one runs alone alternates. Returns {"single_s", "parallel_s": per repeat, "ratio": paired_ratio
    of single / parallel} (the speed-up two executors could reach if the learner cost nothing)."""
    import subprocess

    procs = [
        subprocess.Popen(_self("_ceiling-worker", ["--case", case_name, "--part", str(part)]),
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        for part in range(2)
    ]

    def ask(proc: Any, command: str) -> None:
        proc.stdin.write(command + "\n")
        proc.stdin.flush()

    def answer(proc: Any) -> str:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError(f"parallel_ceiling: a worker stopped (exit code {proc.wait()})")
        return line.strip()

    try:
        for proc in procs:
            if answer(proc) != "ready":
                raise RuntimeError("parallel_ceiling: a worker did not start")
        single, parallel = [], []
        for r in range(repeats):
            ask(procs[r % 2], "all")
            single.append(float(answer(procs[r % 2])))
            for proc in procs:
                ask(proc, "part")
            parallel.append(max(float(answer(proc)) for proc in procs))
        for proc in procs:
            ask(proc, "stop")
    finally:
        for proc in procs:
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return {"single_s": single, "parallel_s": parallel, "ratio": paired_ratio(single, parallel)}


def block_medians(stamps: list[float], block: int) -> list[float]:
    """Per block of ``block`` updates, the median time of its updates but the first (whose time spans the
    other side's turn); ``stamps[u]`` is when update u ended."""
    out = []
    for start in range(0, len(stamps) - block + 1, block):
        out.append(float(np.median(np.diff(stamps[start:start + block]))))
    return out


def _wait_for(path: Path, proc: Any, what: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        if not proc.alive() or time.monotonic() > deadline:
            raise RuntimeError(f"paced {what}: {proc.output()[-2000:]}")
        time.sleep(POLL_S)


def interleaved_round(case_name: str, block: int, blocks: int, folder: Path,
                      sides: tuple[int, int] = (1, 0)) -> tuple[list[tuple[float, float]], list[int]]:
    """One round: two sides in fresh processes take turns, ``blocks`` blocks of ``block`` updates each,
    ABBA. A side is a number of executors: n > 0 is a paced learner node with n executors in a ROS domain
    of its own, 0 the paced in-process learner. Returns (first side, second side) median update times [s]
    per pair of neighbouring blocks, and per side how many executors its learner used (from its "done"
    line; 0 in-process)."""
    from pi2_ros.bench.recording import write_parameters
    from pi2_ros.bench.transport import case_parameters
    from pi2_ros.processes import NodeProcess, ros2_run_path

    case = TRANSPORT_CASES[case_name]
    n_updates = block * blocks
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    names = [f"side{i}" for i in range(2)]
    dirs = {name: folder / name for name in names}
    procs: dict[str, Any] = {}
    helpers: list[Any] = []
    try:
        for i, (name, n) in enumerate(zip(names, sides, strict=True)):
            dirs[name].mkdir(parents=True)
            pace = ["--block", str(block), "--dir", str(dirs[name])]
            if n == 0:
                argv = _self("_paced-local", [*pace, "--case", case_name, "--updates", str(n_updates)])
                procs[name] = NodeProcess(f"paced_local_{i}", argv, log_path=folder / f"{name}.log")
                continue
            env = {"ROS_DOMAIN_ID": str((domain + 1 + i) % 102)}  # the two ROS sides must not see each other
            params = {**case_parameters(case, n_updates), "min_executors": n,
                      "run_id": f"timing-{folder.name}-{name}",
                      "heartbeat_timeout": 60.0}  # a learner does not spin while the other side has its turn
            params_file = write_parameters(folder / f"{name}.yaml", params)
            for e in range(n):
                helpers.append(NodeProcess(
                    f"executor_{i}_{e}", [str(ros2_run_path("pi2_ros", "executor")), "--ros-args",
                                          "-p", f"task:={case[0]}",
                                          "-p", f"executor_id:=timing_executor_{folder.name}_{i}_{e}"],
                    log_path=folder / f"{name}_executor{e}.log", env=env))
            argv = _self("_paced-learner", [*pace, "--ros-args", "--params-file", str(params_file)])
            procs[name] = NodeProcess(f"paced_learner_{i}", argv, log_path=folder / f"{name}.log", env=env)
        for name in names:  # neither side starts up during a turn
            _wait_for(dirs[name] / "ready", procs[name], f"{name} did not start", 120)
        turns = dict.fromkeys(names, 0)
        for j in range(blocks):
            for name in (names if j % 2 == 0 else names[::-1]):
                k = turns[name]
                (dirs[name] / f"go_{k}").touch()
                turns[name] = k = k + 1
                done = dirs[name] / (f"paused_{k}" if k < blocks else "stamps.json")
                _wait_for(done, procs[name], f"{name} stopped", 600)
        for name in names:
            if procs[name].wait(60) != 0:
                raise RuntimeError(f"paced {name} failed: {procs[name].output()[-2000:]}")
        stamps = [json.loads((dirs[name] / "stamps.json").read_text()) for name in names]
        used = []
        for name, n in zip(names, sides, strict=True):
            found = re.search(r"roll-outs per executor \{([^}]*)\}", procs[name].output()) if n else None
            used.append(found.group(1).count(":") if found else 0)
    finally:
        for p in [*procs.values(), *helpers]:
            p.stop()
    return list(zip(block_medians(stamps[0], block), block_medians(stamps[1], block), strict=True)), used


def interleaved(case_name: str, block: int, rounds: int, log_dir: Path, blocks: int = 4,
                sides: tuple[int, int] = (1, 0)) -> dict[str, Any]:
    """``rounds`` rounds of :func:`interleaved_round`, each with fresh processes on both sides -- the same
    work runs up to 10 % faster or slower in one process than in another here, for the process's whole
    life, so each side must draw its processes anew -- compared pair by pair. The ratio is first side /
    second side (update times), its interval resamples rounds."""
    pairs: list[tuple[float, float]] = []
    per_round, used, ceilings = [], [], []
    for r in range(rounds):
        folder = Path(tempfile.mkdtemp(prefix=f"round{r}-", dir=log_dir))
        got, n_used = interleaved_round(case_name, block, blocks, folder, sides)
        pairs += got
        used.append(n_used)
        per_round.append(paired_ratio([a for a, _ in got], [b for _, b in got])["ratio"])
        if sides == (1, 2):  # and what the machine allowed two executors in this round
            ceilings.append(parallel_ceiling(case_name))
    out = {"block": block, "rounds": rounds, "blocks_per_round": blocks, "sides_executors": list(sides),
           "pairs": pairs, "round_ratios": per_round, "executors_used": used,
           # pairs of one round share their processes: the interval resamples rounds
           "ratio": paired_ratio(per_round, [1.0] * rounds)}
    if ceilings:
        ceiling = [c["ratio"]["ratio"] for c in ceilings]
        out["ceilings"] = ceilings
        out["ceiling"] = paired_ratio(ceiling, [1.0] * rounds)
        # the share of the machine's speed-up the system reaches, round by round
        out["of_ceiling"] = paired_ratio(per_round, ceiling)
    return out


def transport(args: argparse.Namespace) -> dict[str, Any]:
    sides = (1, 0) if args.compare == "in-process" else (1, 2)
    log_dir = Path(tempfile.mkdtemp(prefix="pi2-timing-transport-"))
    row = {"case": args.case, "compare": args.compare,
           **interleaved(args.case, args.block, args.rounds, log_dir, sides=sides)}
    r = row["ratio"]
    what = ("ROS 1 executor / in-process, update time" if args.compare == "in-process"
            else "2 executors / 1 executor, roll-outs/s")
    print(f"{args.case}: {what}, neighbouring {args.block}-update blocks: {r['ratio']:.3f} (90 % interval "
          f"{r['low_90']:.3f}-{r['high_90']:.3f}; {len(row['pairs'])} pairs in {r['pairs']} rounds of fresh "
          f"processes)", flush=True)
    if "ceiling" in row:
        c, f = row["ceiling"], row["of_ceiling"]
        print(f"{args.case}: the machine's ceiling, the same roll-outs in 2 plain processes / 1 (no learner, "
              f"no ROS): {c['ratio']:.3f} ({c['low_90']:.3f}-{c['high_90']:.3f}); the 2 executors reach "
              f"{f['ratio']:.3f} of it ({f['low_90']:.3f}-{f['high_90']:.3f})", flush=True)
    return row


# --- recording: one recorded run whose recorder is off in every other block -----------------------------


def recorder_blocks_main(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """The learner node, with its recorder off in every other block of updates: block
    ``update // args.block`` records when it is even, or odd with ``args.phase`` 1. A message counts for
    the update it belongs to. Such a bag misses half of the run."""
    from pi2_ros.learner_node import DESCRIPTION, PARAMS, LearnerNode
    from pi2_ros.node_main import run_node

    block, phase = args.block, args.phase

    class Interleaved(LearnerNode):
        def on_message(self, kind: str, m: Any, data: bytes | None = None) -> None:
            inner = getattr(m, "requests", None) or getattr(m, "results", None)
            update = inner[0].update if inner else getattr(m, "update", 0)
            if (update // block + phase) % 2 == 0:
                super().on_message(kind, m, data)

    return run_node(Interleaved, "side_by_side.py (recorder in blocks)", DESCRIPTION, PARAMS,
                    argv=_ros_argv(argv))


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


def recording(args: argparse.Namespace) -> dict[str, Any]:
    """Per repeat one recorded training run whose recorder is off in every other block of ``args.block``
    updates (which block comes first alternates between repeats); every pair of neighbouring blocks is one
    side-by-side comparison."""
    from pi2_ros.bench.recording import (
        CASES,
        learner_parameters,
        percent,
        start_executors,
        update_seconds,
        write_parameters,
    )
    from pi2_ros.processes import NodeProcess

    if args.block < 3:
        raise SystemExit("side_by_side.py recording: --block must be >= 3 (the first 2 updates of a block "
                         "are not counted)")
    case = dict(CASES[args.case])
    if args.updates:
        case["n_updates"] = args.updates
    if case["n_updates"] < 2 * args.block + 1:
        raise SystemExit(f"side_by_side.py recording: {case['n_updates']} updates hold no pair of "
                         f"{args.block}-update blocks; give --updates >= {2 * args.block + 1}")
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="pi2-timing-recording-"))
    work.mkdir(parents=True, exist_ok=True)
    name = args.case
    print(f"{name}: {case['task']} {case['task_params']}, {case['n_updates']} updates, {args.repeats} "
          f"recorded runs, the recorder off every other {args.block} updates", flush=True)
    executors = start_executors(name, case, work)
    runs: list[dict[str, Any]] = []
    try:
        for rep in range(args.repeats):
            tag, phase = f"{name}_{rep}_interleaved", rep % 2
            params = {**learner_parameters(case, rep, tag), "bag": str(work / tag)}
            os.sync()  # as pi2 bench recording does: every run pays for its own writeback only
            pfile = write_parameters(work / f"{tag}.yaml", params)
            argv = _self("_recorder-blocks", ["--block", str(args.block), "--phase", str(phase),
                                              "--ros-args", "--params-file", str(pfile)])
            learner = NodeProcess(tag, argv, log_path=work / f"{tag}.log")
            code = learner.wait(1800)
            if code != 0:
                raise RuntimeError(f"{tag}: learner exited with {code}:\n{learner.output()[-2000:]}")
            steps = update_seconds(learner.output())
            pairs = interleaved_pairs(steps, args.block, phase)
            runs.append({"repeat": rep, "phase": phase, "update_s": steps, "pairs": pairs})
            r = paired_ratio([a for a, _ in pairs], [b for _, b in pairs])
            print(f"  {tag}: {len(pairs)} block pairs, recorder on / off {r['ratio']:.3f}", flush=True)
    finally:
        for p in executors:
            p.stop()
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    pairs = [pair for r in runs for pair in r["pairs"]]
    ratio = paired_ratio([a for a, _ in pairs], [b for _, b in pairs])
    row = {"case": name, **case, "interleave": args.block,
           "runs": runs, "block_ratio": ratio, "target": 0.03, "meets_target": ratio["ratio"] < 1.03,
           "established": ratio["high_90"] < 1.03}
    verdict = ("met" if row["meets_target"] else "MISSED") + (
        ", established (the whole interval below)" if row["established"] else ", not established")
    print(f"{name}: median update with the recorder on / off in neighbouring blocks of {args.block} updates "
          f"{percent(ratio)}  target +3 % at most: {verdict}")
    return row


# --- command line -------------------------------------------------------------------------------------


def parser() -> argparse.ArgumentParser:
    from pi2_ros.bench.recording import CASES as RECORDING_CASES

    top = argparse.ArgumentParser(prog="side_by_side.py", description=__doc__.split("\n\n")[0])
    subs = top.add_subparsers(dest="command", required=True, metavar="{transport,recording}")
    t = subs.add_parser("transport", help="ROS against in-process training, or 1 executor against 2, in "
                                          "alternating blocks of updates, fresh processes every round")
    t.add_argument("--case", choices=sorted(TRANSPORT_CASES), default="dog")
    t.add_argument("--block", type=int, default=6, help="updates per turn (4 turns a side per round, ABBA)")
    t.add_argument("--rounds", type=int, default=16, help="rounds, each with fresh processes")
    t.add_argument("--compare", choices=["in-process", "executors"], default="in-process",
                   help="ROS with 1 executor against in-process training, or 1 executor against 2")
    t.add_argument("--json", type=Path, help="write the figures here")
    r = subs.add_parser("recording", help="one recorded run per repeat whose recorder is off in every "
                                          "other block of updates, compared block by block")
    r.add_argument("--case", choices=sorted(RECORDING_CASES), default="viapoint50")
    r.add_argument("--block", type=int, default=100, help="updates per block (>= 3)")
    r.add_argument("--repeats", type=int, default=6, help="recorded runs")
    r.add_argument("--updates", type=int, help="updates per run (default: the case's)")
    r.add_argument("--json", type=Path, help="write the figures here")
    r.add_argument("--keep", type=Path, help="keep the bags and logs in this directory")
    for private in ("_paced-learner", "_paced-local", "_ceiling-worker", "_recorder-blocks"):
        p = subs.add_parser(private)
        p.add_argument("--block", type=int)
        p.add_argument("--dir", type=Path)
        p.add_argument("--case", choices=sorted(TRANSPORT_CASES))
        p.add_argument("--updates", type=int)
        p.add_argument("--part", type=int)
        p.add_argument("--phase", type=int)
    return top


PRIVATE = {"_paced-learner": paced_learner_main, "_paced-local": paced_local_main,
           "_ceiling-worker": ceiling_worker_main, "_recorder-blocks": recorder_blocks_main}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    own = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    args = parser().parse_args(own)
    if args.command in PRIVATE:
        return PRIVATE[args.command](args, argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    row = transport(args) if args.command == "transport" else recording(args)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"tool": f"side_by_side {args.command}", "results": [row]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
