"""``pi2 bench optimum``: the via-point arm's noiseless cost at its optimum, the floor every updater is read
against.

No updater of the benchmark can end below the minimum of the noiseless cost J(theta) (via-point +
acceleration + 0.5 theta^T R theta, eq. 24 with the task's terms) over theta. This command finds it
without a roll-out budget: CMA-ES (the ``cma`` package) on J itself from theta0, run to convergence from
several initial step sizes and seeds; the minimum is taken as found where every run converged (``cma``'s
own tests, not the evaluation budget, stopped it) and the runs agree; otherwise the lowest cost found is
an upper bound of the minimum, and is reported as one. Each run's cost terms are written, so the
optimum's trade-off (via-point error against control cost) can be set beside the updaters' final
policies (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

__all__ = ["add_arguments", "find_minimum", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pi2 bench optimum``."""
    parser.add_argument("--dofs", type=int, nargs="+", default=[2, 10], help="arm sizes (links)")
    parser.add_argument("--sigma0", type=float, nargs="+", default=[0.1, 0.5],
                        help="initial step sizes, each x mean |theta0|: one run per value")
    parser.add_argument("--max-evals", type=int, default=400_000, help="cost evaluations per run at most")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")


def find_minimum(n_dofs: int, sigma0: float, seed: int, max_evals: int) -> dict[str, Any]:
    """One CMA-ES run on the noiseless cost of the ``n_dofs`` arm from theta0, initial step ``sigma0`` x
    mean |theta0|, until ``cma``'s own convergence tests (tolfun and tolx 1e-12) or ``max_evals``; returns
    the best cost, its terms (:meth:`ViaPointTask.cost_breakdown`), the evaluations and why it stopped."""
    import cma
    import numpy as np

    from pi2_ros.tasks import make_task

    task = make_task("viapoint", {"n_dofs": n_dofs})
    theta0 = task.initial_theta()
    n = task.dmp_config.n_steps
    r = task.control_weights()

    def costs(xs: list[np.ndarray]) -> list[float]:
        # the population at once (simulate_batch): the terms are cost_breakdown's, summed the same way
        thetas = np.asarray(xs).reshape(len(xs), *theta0.shape)
        states = task.simulate_batch(np.broadcast_to(thetas[:, None], (len(xs), n, *theta0.shape)))
        terms = task.cost_terms(states)
        control = 0.5 * np.sum(r[None, :, None] * thetas**2, axis=(1, 2)) * n
        return list(terms["via"] + np.sum(terms["acceleration"], axis=1) + control)

    t0 = time.perf_counter()
    es = cma.CMAEvolutionStrategy(
        theta0.ravel(), sigma0 * float(np.mean(np.abs(theta0))),
        {"seed": seed, "verbose": -9, "tolfun": 1e-12, "tolx": 1e-12, "maxfevals": max_evals},
    )
    while not es.stop():
        xs = es.ask()
        es.tell(xs, costs(xs))
    best = np.asarray(es.result.xbest).reshape(theta0.shape)
    return {
        "dofs": n_dofs,
        "sigma0_x_mean_abs_theta0": sigma0,
        "seed": seed,
        "cost": float(es.result.fbest),
        "terms": task.cost_breakdown(best),
        "initial_cost": task.cost_breakdown(theta0)["total"],
        "evaluations": int(es.result.evaluations),
        "stopped": {k: (v if isinstance(v, (int, float, str)) else str(v)) for k, v in es.stop().items()},
        # stopped by the evaluation budget, not by cma's convergence tests: the cost is an upper bound
        "converged": "maxfevals" not in es.stop(),
        "wall_s": time.perf_counter() - t0,
    }


def run(args: argparse.Namespace) -> int:
    """Run every (dofs, sigma0), print the minimum and the runs' spread; 0 on success."""
    settings = {"dofs": args.dofs, "sigma0": args.sigma0, "max_evals": args.max_evals}
    out: dict[str, Any] = {"settings": settings, "optimum": {}}
    for d in args.dofs:
        runs = [find_minimum(d, s, seed, args.max_evals) for seed, s in enumerate(args.sigma0, start=1)]
        best = min(r["cost"] for r in runs)
        spread = max(r["cost"] for r in runs) - best
        converged = all(r["converged"] for r in runs)
        out["optimum"][str(d)] = {"cost": best, "converged": converged, "spread_between_runs": spread,
                                  "runs": runs}
        terms = min(runs, key=lambda r: r["cost"])["terms"]
        what = "minimum of the noiseless cost" if converged else "upper bound of the minimum (not converged)"
        print(f"{d} DOF: {what} {best:.3f} (runs within {spread:.2g} of it; from "
              f"{runs[0]['initial_cost']:.0f} at theta0): via {terms['via']:.1f} "
              f"(error {terms['via_error']:.3f}), acceleration {terms['acceleration']:.1f}, "
              f"control {terms['control']:.1f}; "
              f"{', '.join(str(r['evaluations']) for r in runs)} evaluations")
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1))
    return 0
