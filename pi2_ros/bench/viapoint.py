"""``pi2 bench viapoint``: the paper's multi-DOF via-point benchmark (section IV.A, Fig. 1 and its table).

For every DOF count and seed: learn with the chosen updater from the min-jerk initial policy, in process
(serial executor, or ``--workers`` processes over seeds), then report the final noiseless cost mean +- std
beside the paper's numbers, write JSON, a learning-curve figure (cost against roll-outs, log scale, one panel
per DOF count) and an end-effector path figure (initial vs learned, learned arm drawn stroboscopically).

Defaults are the settings chosen in docs/core.md (duration 0.5 s, dt 0.01, 10 bases, K = 10 then 5 reused + 5
new, noise on the most active basis, linearly annealed to 10 %, 100 updates).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DEFAULT_SIGMA", "PAPER", "add_arguments", "default_sigma", "run", "run_one", "updates_to_within"]

#: The paper's PI2 row (final cost mean, std) and the gradient baselines, by DOF count.
PAPER: dict[str, dict[int, tuple[float, float]]] = {
    "pi2": {2: (98000, 5000), 10: (15700, 1300), 50: (2800, 150)},
    "reinforce": {2: (125000, 2000), 10: (22000, 700), 50: (19500, 24000)},
    "gpomdp": {2: (128000, 2000), 10: (28000, 23000), 50: (27000, 40000)},
    "enac": {2: (113000, 10000), 10: (48000, 8000), 50: (22000, 2000)},
}

#: Exploration std (theta units) per DOF count; the only tuned parameter (docs/core.md).
DEFAULT_SIGMA: dict[int, float] = {2: 20.0, 10: 15.0, 50: 10.0}


def default_sigma(n_dofs: int) -> float:
    """DEFAULT_SIGMA, interpolated in log(d) for other DOF counts."""
    if n_dofs in DEFAULT_SIGMA:
        return DEFAULT_SIGMA[n_dofs]
    ds = sorted(DEFAULT_SIGMA)
    return float(np.interp(np.log(n_dofs), np.log(ds), [DEFAULT_SIGMA[d] for d in ds]))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pi2 bench viapoint``."""
    g = parser.add_argument_group("benchmark")
    g.add_argument("--dofs", type=int, nargs="+", default=[2, 10, 50], help="DOF counts (links)")
    g.add_argument("--seeds", type=int, default=10, help="runs per DOF count (seeds 0 .. n-1)")
    g.add_argument("--updates", type=int, default=100, help="updates per run")
    g.add_argument(
        "--algo", nargs="+", default=["pi2"], help="updater names from the registry, or 'all' for every one"
    )
    g.add_argument("--json", type=Path, default=None, help="write results here")
    g.add_argument("--out", type=Path, default=None, help="directory for the PNG figures")
    g.add_argument("--workers", type=int, default=1, help="processes over runs (results do not depend on it)")
    g.add_argument("--quiet", action="store_true", help="only the table")
    lr = parser.add_argument_group("learning (defaults: docs/core.md)")
    lr.add_argument("--rollouts", type=int, default=10, help="K of the first update")
    lr.add_argument("--reuse", type=int, default=5, help="best roll-outs kept per update (0 = none)")
    lr.add_argument(
        "--new", type=int, default=None, help="new roll-outs per later update (default K - reuse)"
    )
    lr.add_argument(
        "--noise",
        choices=["most_active", "gaussian", "gaussian_episodic"],
        default="most_active",
        help="exploration model",
    )
    lr.add_argument(
        "--sigma", type=float, nargs="+", default=None, help="noise std per --dofs entry (default: table)"
    )
    lr.add_argument("--schedule", choices=["linear", "exponential", "constant"], default="linear")
    lr.add_argument("--decay", type=float, default=0.99, help="exponential schedule's factor per update")
    lr.add_argument("--floor", type=float, default=0.1, help="schedule's lower bound on the noise factor")
    lr.add_argument("--c", type=float, default=10.0, help="PI2's eq. (22) constant")
    t = parser.add_argument_group("task (defaults: docs/core.md)")
    t.add_argument("--bases", type=int, default=10, help="basis functions per DOF")
    t.add_argument("--duration", type=float, default=0.5, help="movement duration [s]")
    t.add_argument("--dt", type=float, default=0.01, help="time step [s]")
    t.add_argument("--via-time", type=float, default=0.3, help="via-point time [s]")
    t.add_argument("--no-dt-scale", action="store_true", help="sum r_t per step (costs 1/dt times larger)")
    t.add_argument("--acc-term", choices=["acceleration", "forcing"], default="acceleration")
    t.add_argument("--fit", choices=["lwr", "lstsq"], default="lwr", help="DMP fit of the min-jerk demo")
    t.add_argument(
        "--theta-units",
        choices=["forcing", "normalised"],
        default="forcing",
        help="forcing: dcp.m, s = (g-y0)/(g_fit-y0_fit); normalised: raw (g-y0) in g_t",
    )


def updates_to_within(curve: np.ndarray, rel: float = 0.05) -> int:
    """First update index from which the curve stays within ``rel`` of its final value."""
    curve = np.asarray(curve, dtype=float)
    outside = np.abs(curve - curve[-1]) > rel * abs(curve[-1])
    idx = np.flatnonzero(outside)
    return 0 if idx.size == 0 else int(idx[-1] + 1)


def _task_params(args: argparse.Namespace, n_dofs: int) -> dict[str, Any]:
    return {
        "n_dofs": n_dofs,
        "n_bases": args.bases,
        "duration": args.duration,
        "dt": args.dt,
        "via_time": args.via_time,
        "scale_by_dt": not args.no_dt_scale,
        "acc_term": args.acc_term,
        "fit_method": args.fit,
        "theta_units": args.theta_units,
    }


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """One learning run (picklable job dict -> result dict): curve, roll-outs, timing, final cost terms."""
    from pi2_ros.core.executors import SerialExecutor
    from pi2_ros.core.exploration import ExplorationConfig, make_exploration
    from pi2_ros.core.learner import Callback, Learner, LearnerConfig
    from pi2_ros.core.updaters import make_updater
    from pi2_sim.viapoint import ViaPointTask

    task = ViaPointTask(**job["task"])
    explo = make_exploration(
        ExplorationConfig(**job["exploration"]), task.activations(), task.dmp_config.n_dofs
    )
    times: list[float] = []

    class Timer(Callback):
        def on_update(self, learner: Learner, info: Any) -> None:
            times.append(info.update_time_s)

    learner = Learner(
        task,
        SerialExecutor(task),
        make_updater(job["algo"], **job.get("algo_params", {})),
        explo,
        LearnerConfig(**job["learner"]),
        rng=job["seed"],
        callbacks=[Timer()],
    )
    curve = learner.learn()
    traj0 = task.simulate(
        np.broadcast_to(task.initial_theta(), (task.dmp_config.n_steps, *learner.theta.shape))
    )
    traj1 = task.simulate(np.broadcast_to(learner.theta, (task.dmp_config.n_steps, *learner.theta.shape)))
    return {
        "curve": curve,
        "curve_rollouts": learner.curve_rollouts,
        "rollouts": learner.n_rollouts,
        "update_time_ms": 1e3 * float(np.median(times)) if times else None,
        "final_terms": task.cost_breakdown(learner.theta),
        "initial_terms": task.cost_breakdown(task.initial_theta()),
        "path_initial": traj0.y.tolist(),
        "path_final": traj1.y.tolist(),
    }


def _algos(names: list[str]) -> list[str]:
    from pi2_ros.core.updaters import UPDATERS

    if names == ["all"]:
        return sorted(UPDATERS)
    unknown = [n for n in names if n not in UPDATERS]
    if unknown:
        raise ValueError(f"unknown --algo {unknown}; registered: {', '.join(sorted(UPDATERS))}")
    return names


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; returns 0 (or 2 on bad options, with a message on stderr)."""
    try:
        algos = _algos(list(args.algo))
        if args.sigma is not None and len(args.sigma) not in (1, len(args.dofs)):
            raise ValueError(f"--sigma needs 1 or {len(args.dofs)} values (one per --dofs entry)")
        if args.seeds < 1 or args.updates < 1 or any(d < 1 for d in args.dofs):
            raise ValueError("--seeds, --updates and --dofs must be >= 1")
    except ValueError as exc:
        print(f"pi2 bench viapoint: {exc}", file=sys.stderr)
        return 2

    jobs: list[dict[str, Any]] = []
    for algo in algos:
        for j, d in enumerate(args.dofs):
            sigma = default_sigma(d) if args.sigma is None else args.sigma[min(j, len(args.sigma) - 1)]
            for seed in range(args.seeds):
                jobs.append(
                    {
                        "algo": algo,
                        "algo_params": {"c": args.c} if algo == "pi2" else {},
                        "dofs": d,
                        "seed": seed,
                        "task": _task_params(args, d),
                        "exploration": {
                            "kind": args.noise,
                            "sigma": sigma,
                            "schedule": args.schedule,
                            "decay": args.decay,
                            "floor": args.floor,
                            "n_updates": args.updates,
                        },
                        "learner": {
                            "n_updates": args.updates,
                            "n_rollouts": args.rollouts,
                            "n_reuse": args.reuse,
                            "n_new": args.new,
                            "run_id": f"viapoint-{algo}-{d}dof-seed{seed}",
                        },
                    }
                )
    t0 = time.perf_counter()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            outs = list(pool.map(run_one, jobs))
    else:
        outs = []
        for job in jobs:
            outs.append(run_one(job))
            if not args.quiet:
                print(
                    f"  {job['algo']} {job['dofs']:>2} DOF seed {job['seed']}: "
                    f"final {outs[-1]['curve'][-1]:.0f}",
                    file=sys.stderr,
                )
    wall = time.perf_counter() - t0

    results = []
    for algo in algos:
        for d in args.dofs:
            runs = [(j, o) for j, o in zip(jobs, outs, strict=True) if j["algo"] == algo and j["dofs"] == d]
            curves = np.array([o["curve"] for _, o in runs])
            finals = curves[:, -1]
            conv = [updates_to_within(c) for c in curves]
            mean_curve = curves.mean(axis=0)
            terms = {
                k: float(np.mean([o["final_terms"][k] for _, o in runs])) for k in runs[0][1]["final_terms"]
            }
            init_terms = runs[0][1]["initial_terms"]
            paper = PAPER.get(algo, {}).get(d)
            results.append(
                {
                    "algo": algo,
                    "dofs": d,
                    "seeds": len(runs),
                    "final_cost_mean": float(finals.mean()),
                    "final_cost_std": float(finals.std()),
                    "rollouts": int(runs[0][1]["rollouts"]),
                    "curves": curves.tolist(),
                    "curve_rollouts": runs[0][1]["curve_rollouts"],
                    "initial_cost": float(curves[0, 0]),
                    "updates_to_5pct": conv,
                    "updates_to_5pct_mean_curve": updates_to_within(mean_curve),
                    "update_time_ms": float(np.median([o["update_time_ms"] for _, o in runs])),
                    "final_terms_mean": terms,
                    "initial_terms": init_terms,
                    "paper_mean": paper[0] if paper else None,
                    "paper_std": paper[1] if paper else None,
                    "settings": {k: v for k, v in runs[0][0].items() if k not in ("seed",)},
                    "_paths": (runs[0][1]["path_initial"], runs[0][1]["path_final"]),
                }
            )

    _print_table(results)
    print(f"({len(jobs)} runs, {wall:.1f} s wall)")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        clean = [{k: v for k, v in r.items() if not k.startswith("_")} for r in results]
        args.json.write_text(json.dumps({"results": clean}, indent=1))
        print(f"wrote {args.json}")
    if args.out is not None:
        for path in _plot(results, args.out, args.via_time, args.dt):
            print(f"wrote {path}")
    return 0


def _print_table(results: list[dict[str, Any]]) -> None:
    dofs = sorted({r["dofs"] for r in results})
    print("Final noiseless cost, mean +- std over seeds (paper's value in brackets)")
    print(f"{'Algorithm':<12}" + "".join(f"{f'{d}-DOFs':>34}" for d in dofs))
    for algo in dict.fromkeys(r["algo"] for r in results):
        row = f"{algo.upper():<12}"
        for d in dofs:
            r = next((r for r in results if r["algo"] == algo and r["dofs"] == d), None)
            if r is None:
                row += f"{'-':>34}"
                continue
            cell = f"{r['final_cost_mean']:.0f} +- {r['final_cost_std']:.0f}"
            if r["paper_mean"] is not None:
                cell += f" [{r['paper_mean']:.0f} +- {r['paper_std']:.0f}]"
            row += f"{cell:>34}"
        print(row)
    for r in results:
        t = r["final_terms_mean"]
        print(
            f"  {r['algo']} {r['dofs']:>2} DOF: converged (within 5 %) after"
            f" {np.mean(r['updates_to_5pct']):.0f}"
            f" updates (max {max(r['updates_to_5pct'])}); final = via {t['via']:.0f} + acceleration"
            f" {t['acceleration']:.0f} + control {t['control']:.0f} (via error {t['via_error']:.4f});"
            f" initial {r['initial_cost']:.0f}; update {r['update_time_ms']:.2f} ms"
        )


def _plot(results: list[dict[str, Any]], out: Path, via_time: float, dt: float) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pi2_sim.viapoint import end_effector, joint_positions

    out.mkdir(parents=True, exist_ok=True)
    dofs = sorted({r["dofs"] for r in results})
    written = []

    fig, axes = plt.subplots(1, len(dofs), figsize=(4.5 * len(dofs), 3.6), squeeze=False)
    for ax, d in zip(axes[0], dofs, strict=True):
        for r in (r for r in results if r["dofs"] == d):
            curves = np.array(r["curves"])
            x = np.array(r["curve_rollouts"])
            mean, std = curves.mean(axis=0), curves.std(axis=0)
            (line,) = ax.plot(x, mean, label=f"{r['algo'].upper()} ({r['seeds']} seeds)")
            ax.fill_between(x, np.maximum(mean - std, 1e-9), mean + std, color=line.get_color(), alpha=0.25)
            if r["paper_mean"] is not None:
                ax.axhline(r["paper_mean"], color=line.get_color(), ls=":", lw=1, label="paper final")
        ax.set_yscale("log")
        ax.set_xlabel("roll-outs")
        ax.set_ylabel("cost")
        ax.set_title(f"{d}-DOF via-point")
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "viapoint_learning_curves.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)

    fig, axes = plt.subplots(1, len(dofs), figsize=(4.2 * len(dofs), 4.2), squeeze=False)
    via_index = round(via_time / dt)
    for ax, d in zip(axes[0], dofs, strict=True):
        r = next(r for r in results if r["dofs"] == d)
        y0, y1 = (np.array(p) for p in r["_paths"])
        ee0, ee1 = end_effector(y0), end_effector(y1)
        for i in range(0, len(y1), max(1, len(y1) // 10)):
            pts = joint_positions(y1[i])
            ax.plot(pts[:, 0], pts[:, 1], color="0.6", lw=0.8)
        ax.plot(ee0[:, 0], ee0[:, 1], "k--", label="initial")
        ax.plot(ee1[:, 0], ee1[:, 1], "b-", label=f"{r['algo'].upper()} learned (seed 0)")
        ax.plot(*ee1[via_index], "bo", ms=4)
        ax.plot(0.5, 0.5, "r*", ms=12, label="via-point G")
        ax.set_aspect("equal")
        ax.set_xlim(-0.1, 1.1)
        ax.set_ylim(-0.1, 1.0)
        ax.set_title(f"{d}-DOF end-effector path")
        ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    path = out / "viapoint_paths.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m pi2_ros.bench.viapoint``)."""
    parser = argparse.ArgumentParser(prog="pi2 bench viapoint", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
