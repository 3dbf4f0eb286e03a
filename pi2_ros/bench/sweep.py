"""``pi2 bench sweep``: sweep one updater setting on the via-point benchmark (e.g. the gradient methods'
learning rates, as the paper tuned them per task).

For every value of ``--param`` and every updater and DOF count, run the via-point benchmark of
:mod:`pi2_ros.bench.viapoint` (same options, same roll-out budget) with that keyword set, and report the final
cost mean +- std over the seeds; the best value per (updater, DOF count) is the lowest mean final cost among
the runs that stayed finite.  The tuned values are written by hand into the task's recommended settings
(pi2_sim/recommended.yaml), with the sweep's figures in docs/updaters.md.

Example::

    pi2 bench sweep --algo reinforce gpomdp --dofs 2 10 50 --seeds 3 \\
        --param learning_rate --values 0.01 0.03 0.1 0.3 1 3 --json results/sweep_lr.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from pi2_ros.bench import viapoint

__all__ = ["add_arguments", "best_values", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options: those of ``pi2 bench viapoint`` plus the swept keyword and its values."""
    viapoint.add_arguments(parser)
    s = parser.add_argument_group("sweep")
    s.add_argument(
        "--param", required=True, help="updater keyword to sweep, e.g. learning_rate, sigma_factor"
    )
    s.add_argument("--values", nargs="+", required=True, help="values (JSON each, e.g. 0.1 or true)")
    parser.set_defaults(seeds=3)


def best_values(rows: list[dict[str, Any]]) -> dict[tuple[str, int], dict[str, Any]]:
    """Lowest finite mean final cost per (updater, DOF count) among the swept values."""
    best: dict[tuple[str, int], dict[str, Any]] = {}
    for row in rows:
        key = (row["algo"], row["dofs"])
        if not np.all(np.isfinite(row["final_costs"])):
            continue
        if key not in best or row["final_cost_mean"] < best[key]["final_cost_mean"]:
            best[key] = row
    return best


def run(args: argparse.Namespace) -> int:
    """Run the sweep; 0 on success, 2 on bad options."""
    try:
        algos = viapoint._algos(list(args.algo))
        values = [json.loads(v) if v not in ("nan",) else v for v in args.values]
    except (ValueError, json.JSONDecodeError) as exc:
        print(f"pi2 bench sweep: {exc}", file=sys.stderr)
        return 2
    base_set = list(args.set)
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for value in values:
        args.set = [*base_set, f"{args.param}={json.dumps(value)}"]
        try:
            jobs = viapoint.make_jobs(args, algos)
        except (ValueError, TypeError) as exc:
            print(f"pi2 bench sweep: {exc}", file=sys.stderr)
            return 2
        outs = viapoint.run_jobs(jobs, args.workers, quiet=True)
        for r in viapoint.summarise(jobs, outs):
            rows.append(
                {
                    "algo": r["algo"],
                    "dofs": r["dofs"],
                    "param": args.param,
                    "value": value,
                    "seeds": r["seeds"],
                    "final_cost_mean": r["final_cost_mean"],
                    "final_cost_std": r["final_cost_std"],
                    "final_costs": r["final_costs"],
                    "rollouts": r["rollouts"],
                    "mean_curve": r["mean_curve"],
                    "curve_rollouts": r["curve_rollouts"],
                }
            )
            if not args.quiet:
                print(
                    f"  {r['algo']} {r['dofs']:>2} DOF {args.param}={value}: "
                    f"{r['final_cost_mean']:.0f} +- {r['final_cost_std']:.0f}",
                    file=sys.stderr,
                    flush=True,
                )
    wall = time.perf_counter() - t0
    args.set = base_set

    dofs = sorted({r["dofs"] for r in rows})
    best = best_values(rows)
    print(f"Sweep of {args.param}: final cost mean +- std over {args.seeds} seeds (* = best)")
    for algo in algos:
        print(f"{algo.upper():<12}" + "".join(f"{f'{d}-DOFs':>26}" for d in dofs))
        for value in values:
            line = f"  {json.dumps(value):<10}"
            for d in dofs:
                r = next(r for r in rows if r["algo"] == algo and r["dofs"] == d and r["value"] == value)
                mark = "*" if best.get((algo, d)) is r else " "
                line += f"{r['final_cost_mean']:>14.4g} +- {r['final_cost_std']:<8.3g}{mark}"
            print(line)
    for (algo, d), r in sorted(best.items()):
        print(f"best {algo} {d} DOF: {args.param} = {json.dumps(r['value'])} ({r['final_cost_mean']:.0f})")
    print(f"({len(rows) * args.seeds} runs, {wall:.1f} s wall)")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "param": args.param,
            "values": values,
            "rows": rows,
            "best": [{"algo": a, "dofs": d, "value": r["value"]} for (a, d), r in sorted(best.items())],
        }
        args.json.write_text(json.dumps(payload, indent=1))
        print(f"wrote {args.json}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m pi2_ros.bench.sweep``)."""
    parser = argparse.ArgumentParser(prog="pi2 bench sweep", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main(None if len(sys.argv) > 1 else ["--help"]))
