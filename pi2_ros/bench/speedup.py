"""``pi2 bench speedup``: how many times fewer roll-outs PI2 needs than each gradient method (the paper's
"order of magnitude faster", section IV.A), from the JSON files of two ``pi2 bench viapoint`` runs.

An equal-budget run (505 / 510 roll-outs) cannot show a 10x speed-up on its own: a gradient method that is
still improving at its last roll-out reaches its final cost at 510, so PI2 would have to get there in 51.
So the gradient methods are also run with more than ten times the budget (``--updates 1100``), and for every
gradient method G and DOF count this reports, with "roll-outs to reach X" the first exploration roll-out at
which a mean learning curve over the seeds is <= X (:func:`pi2_ros.bench.viapoint.rollouts_to_reach`):

- ``equal``: at the equal budget, roll-outs G needs to reach its own final cost / roll-outs PI2 needs for it;
- ``to_long_final``: G's final cost after the long budget, X_G; roll-outs G needs for X_G / roll-outs PI2
  needs for X_G in its equal-budget run (None: PI2 does not get there within its own budget);
- ``to_pi2_final``: PI2's final cost at the equal budget, X; roll-outs G needs for X in the long run /
  roll-outs PI2 needs for X (None: G never gets there within the long budget, i.e. more than budget / PI2's).

Example::

    pi2 bench viapoint --algo all --dofs 2 10 50 --seeds 10 --json out/all.json
    pi2 bench viapoint --algo pi2 reinforce gpomdp enac --updates 1100 --seeds 3 --json out/long.json
    pi2 bench speedup out/all.json out/long.json --json out/speedup.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from pi2_ros.bench.viapoint import GRADIENT_ALGOS, rollouts_to_reach

__all__ = ["add_arguments", "run", "speedups"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pi2 bench speedup``."""
    parser.add_argument("equal", type=Path, help="JSON of the equal-budget run (needs pi2 and gradient rows)")
    parser.add_argument("long", type=Path, help="JSON of the long-budget run of the gradient methods")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")


def _reach(entry: dict[str, Any], cost: float) -> int | None:
    return rollouts_to_reach(entry["curve_rollouts"], np.array(entry["mean_curve"]), cost)


def _ratio(numerator: int | None, denominator: int | None) -> float | None:
    return None if numerator is None or not denominator else numerator / denominator


def speedups(equal: list[dict[str, Any]], long: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (DOF count, gradient method) found in both result lists (the ``results`` of the JSON)."""
    eq = {(r["algo"], r["dofs"]): r for r in equal}
    lg = {(r["algo"], r["dofs"]): r for r in long}
    rows = []
    for (algo, d), g_long in sorted(lg.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        if algo not in GRADIENT_ALGOS or ("pi2", d) not in eq or (algo, d) not in eq:
            continue
        pi2, g_eq = eq["pi2", d], eq[algo, d]
        x_eq, x_long, x_pi2 = g_eq["final_cost_mean"], g_long["final_cost_mean"], pi2["final_cost_mean"]
        rows.append(
            {
                "dofs": d,
                "algo": algo,
                "budget": {
                    "pi2": pi2["rollouts"], algo: g_eq["rollouts"], f"{algo}_long": g_long["rollouts"]
                },
                "final": {"pi2": x_pi2, algo: x_eq, f"{algo}_long": x_long},
                "equal": {
                    "cost": x_eq,
                    "gradient_rollouts": _reach(g_eq, x_eq),
                    "pi2_rollouts": _reach(pi2, x_eq),
                },
                "to_long_final": {
                    "cost": x_long,
                    "gradient_rollouts": _reach(g_long, x_long),
                    "pi2_rollouts": _reach(pi2, x_long),
                },
                "to_pi2_final": {
                    "cost": x_pi2,
                    "gradient_rollouts": _reach(g_long, x_pi2),
                    "pi2_rollouts": _reach(pi2, x_pi2),
                },
            }
        )
        for key in ("equal", "to_long_final", "to_pi2_final"):
            part = rows[-1][key]
            part["speedup"] = _ratio(part["gradient_rollouts"], part["pi2_rollouts"])
    return rows


def _fmt(part: dict[str, Any], budget: int) -> str:
    g, p, s = part["gradient_rollouts"], part["pi2_rollouts"], part["speedup"]
    if p is None:
        return f"PI2 (equal budget) never {part['cost']:.0f}"
    if g is None:
        return f"> {budget}/{p} = > {budget / p:.1f}x (G never)"
    return f"{g}/{p} = {s:.1f}x"


def run(args: argparse.Namespace) -> int:
    """Print and (with ``--json``) write the speed-ups; 2 on unreadable or unsuitable input."""
    try:
        equal = json.loads(args.equal.read_text())["results"]
        long = json.loads(args.long.read_text())["results"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f"pi2 bench speedup: cannot read a viapoint benchmark JSON: {exc}", file=sys.stderr)
        return 2
    rows = speedups(equal, long)
    if not rows:
        print(
            f"pi2 bench speedup: no (DOF count, gradient method) with a pi2 row in {args.equal} and a row in "
            f"{args.long}",
            file=sys.stderr,
        )
        return 2
    print("PI2's speed-up: roll-outs a gradient method G needs / roll-outs PI2 needs, to reach the cost")
    print(f"{'DOF':>4} {'G':<10} {'G own final, equal budget':<30} {'G own final, long budget':<34} "
          f"{'PI2 final (equal budget)':<34}")
    for r in rows:
        long_budget = r["budget"][f"{r['algo']}_long"]
        print(
            f"{r['dofs']:>4} {r['algo']:<10} {_fmt(r['equal'], r['budget'][r['algo']]):<30} "
            f"{_fmt(r['to_long_final'], long_budget):<34} {_fmt(r['to_pi2_final'], long_budget):<34}"
        )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"speedups": rows}, indent=1))
        print(f"wrote {args.json}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pi2 bench speedup", description=__doc__.split("\n\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
