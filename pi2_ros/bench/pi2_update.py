"""``pi2 bench pi2-update``: wall time of one PI2 update (Table I steps 2-5), pinned to one CPU core.

Default size: 50 DOF x 10 bases x K = 10 roll-outs x the via-point task's 51 samples (0.5 s at dt = 0.01),
with most-active-basis noise as in the learner.  Reports median and 90th percentile over ``--repeats``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

__all__ = ["add_arguments", "measure", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pi2 bench pi2-update``."""
    parser.add_argument("--dofs", type=int, default=50)
    parser.add_argument("--bases", type=int, default=10)
    parser.add_argument("--rollouts", type=int, default=10)
    parser.add_argument("--duration", type=float, default=0.5, help="[s]; with --dt sets the time steps")
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--no-pin", action="store_true", help="do not pin the process to one core")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")


def measure(
    n_dofs: int = 50,
    n_bases: int = 10,
    n_rollouts: int = 10,
    duration: float = 0.5,
    dt: float = 0.01,
    repeats: int = 300,
) -> dict[str, float]:
    """Time :class:`pi2_ros.core.updaters.PI2` on a synthetic batch; returns milliseconds and the sizes."""
    import numpy as np

    from pi2_ros.core.exploration import MostActiveBasisExploration
    from pi2_ros.core.updaters import RolloutBatch, make_updater
    from pi2_ros.tasks import make_task

    task = make_task("viapoint", {"n_dofs": n_dofs, "n_bases": n_bases, "duration": duration, "dt": dt})
    rng = np.random.default_rng(0)
    n = task.dmp_config.n_steps
    eps = MostActiveBasisExploration(task.activations(), n_dofs, 10.0).sample(rng, n_rollouts, 0)
    batch = RolloutBatch(
        theta=task.initial_theta(),
        eps=eps,
        state_costs=rng.random((n_rollouts, n)) * 100,
        terminal_costs=np.zeros(n_rollouts),
        basis=task.basis_vectors(),
        activations=task.activations(),
        control_weights=task.control_weights(),
    )
    updater = make_updater("pi2")
    for _ in range(5):
        updater.update(batch)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        updater.update(batch)
        times.append(time.perf_counter() - t0)
    ms = np.array(times) * 1e3
    return {
        "dofs": n_dofs,
        "bases": n_bases,
        "rollouts": n_rollouts,
        "steps": n,
        "median_ms": float(np.median(ms)),
        "p90_ms": float(np.percentile(ms, 90)),
        "min_ms": float(ms.min()),
    }


def run(args: argparse.Namespace) -> int:
    """Measure and print; 0 on success."""
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        # One core, as the target says; BLAS threads cannot spread beyond the affinity mask.
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    res = measure(args.dofs, args.bases, args.rollouts, args.duration, args.dt, args.repeats)
    res["pinned_one_core"] = not args.no_pin
    print(
        f"PI2 update, {res['dofs']} DOF x {res['bases']} bases x K = {res['rollouts']} x {res['steps']}"
        f" steps:"
        f" median {res['median_ms']:.2f} ms, p90 {res['p90_ms']:.2f} ms, min {res['min_ms']:.2f} ms"
        f" ({'one core' if res['pinned_one_core'] else 'unpinned'})"
    )
    if args.json is not None:
        args.json.write_text(json.dumps(res, indent=1))
    return 0
