"""``pi2 bench tune``: tune every updater alike on the tuning seeds and write the settings file.

For the via-point arm (``--task viapoint``, per DOF count) or the dog (``--task dog``), every updater runs
every setting of its grid (:func:`pi2_ros.bench.protocol.grid`: the same number of settings for every
updater) on the tuning seeds (:data:`~pi2_ros.bench.protocol.TUNING_SEEDS`) with the protocol's roll-out
budget, and the setting with the lowest mean final cost is chosen.  The file (``--json``, default
docs/benchmarks/tuned.json) keeps one section per task with the protocol, every grid, every run's final
cost and the choice; ``pi2 bench viapoint`` and ``pi2 bench dog`` read it.  Running one task keeps the
other task's section, and tuning some updaters (or DOF counts) keeps the other entries of the task's
section (``protocol.invocations`` lists each invocation and its wall time).  ``--recommended FILE`` then
writes the chosen settings into a task package's recommended-settings file (the format of
:mod:`pi2_ros.recommended`; its comments and every row not tuned are kept), so that a run started with no
settings of its own is the run the benchmark reports.

Example::

    pi2 bench tune --task viapoint --workers 2
    pi2 bench tune --task dog --recommended pi2_sim/recommended.yaml
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pi2_ros.bench import protocol, viapoint

__all__ = ["add_arguments", "recommended_block", "run", "stage_jobs", "tune_one", "write_recommended"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pi2 bench tune``."""
    parser.add_argument("--task", choices=["viapoint", "dog"], default="viapoint")
    parser.add_argument("--algo", nargs="+", default=["all"],
                        help="updater names or ablations (protocol.VARIANTS), or 'all' (default: every "
                        "registered updater)")
    parser.add_argument("--dofs", type=int, nargs="+", default=[2, 10, 50], help="via-point DOF counts")
    parser.add_argument("--json", type=Path, default=viapoint.DEFAULT_TUNED,
                        help="settings file to write (default: %(default)s)")
    parser.add_argument("--workers", type=int, default=2,
                        help="via-point: processes over runs; dog: roll-out processes (at most 2)")
    parser.add_argument("--recommended", type=Path, default=None, metavar="YAML",
                        help="also write the task's chosen settings into this recommended-settings file")
    parser.add_argument("--quiet", action="store_true", help="no per-run lines")


def stage_jobs(task: str, algo: str, n_dofs: int | None, indices: list[int], seeds: list[int]
               ) -> list[dict[str, Any]]:
    """Jobs for the given grid settings of one updater on the given tuning seeds."""
    settings = protocol.grid(task, algo, n_dofs or 0)
    if task == "dog":
        from pi2_ros.bench.dog import job as dog_job

        return [{**dog_job(algo, seed, settings[i]), "index": i} for i in indices for seed in seeds]
    return [{**viapoint.job(algo, n_dofs or 0, seed, settings[i]), "index": i}
            for i in indices for seed in seeds]


def tune_one(task: str, algo: str, n_dofs: int | None, run: Callable[[list[dict[str, Any]]], list[dict]]
             ) -> dict[str, Any]:
    """Successive halving for one updater (protocol docstring): the grid with every run's final cost."""
    seeds = list(protocol.TUNING_SEEDS[task])
    settings = protocol.grid(task, algo, n_dofs or 0)
    rows = [{"setting": st, "seeds": [], "finals": [], "failed": []} for st in settings]

    def add(jobs: list[dict[str, Any]], outs: list[dict[str, Any]]) -> None:
        for spec, out in zip(jobs, outs, strict=True):
            row = rows[spec["index"]]
            row["seeds"].append(spec["seed"])
            row["finals"].append(None if out["failed"] else float(out["curve"][-1]))
            if out["failed"]:
                row["failed"].append(out["failed"])

    first = stage_jobs(task, algo, n_dofs, list(range(len(settings))), seeds[:1])
    add(first, run(first))
    def cost(row: dict[str, Any]) -> float:
        return math.inf if row["finals"][0] is None else row["finals"][0]

    best = protocol.finalists(task, [cost(r) for r in rows])
    second = stage_jobs(task, algo, n_dofs, best, seeds[1:])
    add(second, run(second))
    for row in rows:
        done = all(f is not None for f in row["finals"])
        row["mean"] = float(np.mean(row["finals"])) if done else None
    chosen = protocol.choose({i: [math.inf if f is None else f for f in rows[i]["finals"]] for i in best})
    return {"grid": rows, "finalists": best, "chosen_index": chosen, "chosen": settings[chosen]}


def recommended_block(task: str, section: dict[str, Any]) -> dict[str, Any]:
    """The chosen settings of a tuned.json ``task`` section as a task package's recommended settings
    (``updater -> DOF count or "*" -> run settings``: exploration, sigma, schedule, decay, floor, n_reuse,
    n_updates, algorithm_params), so that a run started with no settings runs what the benchmark reports."""
    from pi2_ros.tasks import make_task

    block: dict[str, Any] = {}
    tables = section["results"].items() if task == "viapoint" else [("*", section["results"])]
    for d, table in tables:
        built = make_task("viapoint", {"n_dofs": int(d)}) if task == "viapoint" else make_task("dog", {})
        for algo, entry in table.items():
            s = entry["chosen"]
            scale = protocol.task_scale(task, built, s.get("shape", "uniform"))
            sigma = [round(float(v), 6) for v in s["sigma_factor"] * scale]
            reuse = int(s["reuse"])
            row = {"exploration": s["noise"] or "most_active", "sigma": sigma, "schedule": s["schedule"],
                   "decay": s["decay"], "floor": s["floor"], "n_reuse": reuse,
                   "n_updates": protocol.n_updates(task, reuse), "algorithm_params": dict(s["params"])}
            block.setdefault(algo, {})[d if d == "*" else int(d)] = row
    return block


def _protocol_doc(task: str, algos: list[str], n_settings: int) -> dict[str, Any]:
    budget = protocol.BUDGET[task]
    seeds = list(protocol.TUNING_SEEDS[task])
    return {
        "tuning_seeds": seeds,
        "evaluation_seeds": list(protocol.EVALUATION_SEEDS),
        "budget_rollouts_per_run": budget,
        "settings_per_updater": n_settings,
        "finalists": protocol.FINALISTS[task],
        "runs_per_updater": protocol.runs_per_updater(task),
        "tuning_rollouts_per_updater": protocol.runs_per_updater(task) * budget,
        "choice": "successive halving: every setting on the first tuning seed, the finalists lowest there on"
                  " the others; the finalist with the lowest mean final cost over all tuning seeds (a failed"
                  " run counts as +inf)",
        "updaters": algos,
        "excluded": {a: why for a, why in protocol.DOG_EXCLUDED.items()} if task == "dog" else {},
    }


def _read(path: Path) -> dict[str, Any]:
    """The settings file's sections ({} if there is none yet); ValueError naming the file if unreadable."""
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a settings file ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a settings file (a JSON object of task sections)")
    return data


def _write(path: Path, task: str, section: dict[str, Any]) -> None:
    data = _read(path)
    data[task] = section
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))


def write_recommended(path: Path, task: str, section: dict[str, Any]) -> None:
    """Put the chosen settings of a tuned.json ``task`` section (:func:`recommended_block`) into the
    recommended-settings file ``path``: each tuned (updater, DOF count) row is replaced, everything else
    (the leading comments, the ``"*"`` rows, rows not tuned) is kept."""
    import yaml

    text = path.read_text() if path.exists() else ""
    lines = text.splitlines(keepends=True)
    n_header = next((i for i, line in enumerate(lines) if line.strip() and not line.startswith("#")),
                    len(lines))
    data = yaml.safe_load("".join(lines[n_header:])) or {}
    table = data.setdefault(task, {})
    for algo, rows in recommended_block(task, section).items():
        table.setdefault(algo, {}).update(rows)
    body = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=110)
    path.write_text("".join(lines[:n_header]) + body)


def run(args: argparse.Namespace) -> int:
    """Run the tuning; 0 on success, 2 on bad options.  The file is rewritten after every updater."""
    try:
        algos = protocol.updater_names(list(args.algo))
        if args.task == "dog":
            algos = [a for a in algos if a not in protocol.DOG_EXCLUDED]
    except ValueError as exc:
        print(f"pi2 bench tune: {exc}", file=sys.stderr)
        return 2
    try:
        before = _read(args.json).get(args.task, {})
    except ValueError as exc:
        print(f"pi2 bench tune: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    results: dict[str, Any] = json.loads(json.dumps(before.get("results", {})))  # kept unless tuned again
    earlier = list(before.get("protocol", {}).get("invocations", []))
    if before and not earlier:  # a section written by one invocation
        earlier = [{"updaters": before.get("protocol", {}).get("updaters", []),
                    "wall_s": before.get("protocol", {}).get("wall_s")}]
    invocation = {"updaters": algos, "dofs": list(args.dofs) if args.task == "viapoint" else None}
    if args.task == "viapoint":
        def run_stage(jobs: list[dict[str, Any]]) -> list[dict[str, Any]]:
            return viapoint.run_jobs(jobs, args.workers, quiet=True)

        targets = [(a, d) for d in args.dofs for a in algos]
    else:
        from pi2_ros.bench import dog

        runner = dog.ProtocolRunner(args.workers)

        def run_stage(jobs: list[dict[str, Any]]) -> list[dict[str, Any]]:
            return runner.run_jobs(jobs, quiet=True)

        targets = [(a, None) for a in algos]
    try:
        for algo, d in targets:
            t1 = time.perf_counter()
            entry = tune_one(args.task, algo, d, run_stage)
            table = results.setdefault(str(d), {}) if d is not None else results
            table[algo] = entry
            tuned = protocol.updater_names(sorted({a for t in ([results] if d is None else results.values())
                                                   for a in t}))
            invocations = [*earlier, {**invocation, "wall_s": time.perf_counter() - t0}]
            section = {"protocol": {**_protocol_doc(args.task, tuned, protocol.GRID_SIZE[args.task]),
                                    "wall_s": sum(i["wall_s"] or 0.0 for i in invocations),
                                    "invocations": invocations},
                       "results": results}
            _write(args.json, args.task, section)
            row = entry["grid"][entry["chosen_index"]]
            if not args.quiet:
                where = f" {d} DOF" if d is not None else ""
                print(f"{args.task}{where} {algo}: setting {entry['chosen_index']} (finalists "
                      f"{entry['finalists']}), mean {row['mean']} ({time.perf_counter() - t1:.0f} s): "
                      f"{json.dumps(entry['chosen'])}", flush=True)
    finally:
        if args.task == "dog":
            runner.close()
    print(f"({time.perf_counter() - t0:.0f} s wall); wrote {args.json}")
    if args.recommended is not None:
        write_recommended(args.recommended, args.task, _read(args.json)[args.task])
        print(f"wrote the chosen settings into {args.recommended}")
    return 0
