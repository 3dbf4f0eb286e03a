"""``pi2 bench viapoint``: the paper's multi-DOF via-point benchmark (section IV.A, Fig. 1 and its table).

For every updater, DOF count and seed: learn from the min-jerk initial policy, in process (serial executor,
or ``--workers`` processes over runs), resolved by :func:`pi2_ros.config.resolve` and built by
:func:`~pi2_ros.config.build_learner` (the same path as ``pi2 train`` and the learner node).  Reports
the final noiseless cost mean +- std beside the paper's numbers and the roll-outs each updater needs to reach
other updaters' final costs, writes JSON, a learning-curve figure (cost against roll-outs, log scale, one
panel per DOF count, and one figure per DOF count like Fig. 1a, c, e) and an end-effector path figure.

Defaults are the task settings chosen in docs/core.md (duration 0.5 s, dt 0.01, 10 bases) and the task's
recommended learner settings per updater and DOF count (K = 10 then 5 reused + 5 new, noise on the most
active basis, linearly annealed; the tuned settings of docs/updaters.md).  Roll-out budget: every updater
gets the roll-outs of the PI2 protocol,
K + (updates - 1)(K - reuse) = 505 by default; an updater that does not accept reused roll-outs
(``Updater.accepts_reuse``) runs with n_reuse = 0 and 1 + ceil((budget - K) / K) updates of K (510).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "GRADIENT_ALGOS",
    "PAPER",
    "add_arguments",
    "make_jobs",
    "rollouts_to_reach",
    "run",
    "run_one",
    "run_settings",
    "summarise",
    "updates_to_within",
]

#: The paper's PI2 row (final cost mean, std) and the gradient baselines, by DOF count.
PAPER: dict[str, dict[int, tuple[float, float]]] = {
    "pi2": {2: (98000, 5000), 10: (15700, 1300), 50: (2800, 150)},
    "reinforce": {2: (125000, 2000), 10: (22000, 700), 50: (19500, 24000)},
    "gpomdp": {2: (128000, 2000), 10: (28000, 23000), 50: (27000, 40000)},
    "enac": {2: (113000, 10000), 10: (48000, 8000), 50: (22000, 2000)},
}

#: The paper's gradient baselines (their final costs define the "roll-outs to reach" target).
GRADIENT_ALGOS = ("reinforce", "gpomdp", "enac")

#: Order of the rows in tables and legends (others follow alphabetically).
_ORDER = ("pi2", "reinforce", "gpomdp", "enac", "pi2_cma", "pibb", "cmaes")


def _sigma_entry(text: str) -> float | list[float]:
    """A --sigma entry: one std ("12") or one per joint ("10,30")."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a std or a comma-separated list of stds: {text!r}") from None
    return values[0] if len(values) == 1 else values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pi2 bench viapoint``."""
    g = parser.add_argument_group("benchmark")
    g.add_argument("--dofs", type=int, nargs="+", default=[2, 10, 50], help="DOF counts (links)")
    g.add_argument("--seeds", type=int, default=10, help="runs per DOF count (seeds 0 .. n-1)")
    g.add_argument(
        "--first-seed", type=int, default=0, help="first seed (held-out checks of tuned settings, e.g. 100)"
    )
    g.add_argument("--updates", type=int, default=100, help="updates of the PI2 protocol (sets the budget)")
    g.add_argument(
        "--algo", nargs="+", default=["pi2"], help="updater names from the registry, or 'all' for every one"
    )
    g.add_argument("--json", type=Path, default=None, help="write results here")
    g.add_argument("--out", type=Path, default=None, help="directory for the PNG figures")
    g.add_argument("--workers", type=int, default=1, help="processes over runs (results do not depend on it)")
    from pi2_ros.bench import farm

    farm.add_arguments(g)
    g.add_argument("--quiet", action="store_true", help="only the table")
    lr = parser.add_argument_group("learning (default: the task's recommended settings)")
    lr.add_argument("--rollouts", type=int, default=None, help="K of the first update")
    lr.add_argument("--reuse", type=int, default=None, help="best roll-outs kept per update (0 = none)")
    lr.add_argument(
        "--new", type=int, default=None, help="new roll-outs per later update (default K - reuse)"
    )
    lr.add_argument(
        "--noise",
        choices=["most_active", "gaussian", "gaussian_episodic"],
        default=None,
        help="exploration model (default: the task's recommendation; most_active, gaussian_episodic for the "
        "gradient methods, whose likelihood-ratio estimate needs noise on every parameter)",
    )
    lr.add_argument(
        "--sigma",
        type=_sigma_entry,
        nargs="+",
        default=None,
        help="noise std per --dofs entry, one for all joints or one per joint (e.g. 10,30); default: "
        "the task's recommendation for the updater and DOF count (pi2_sim/recommended.yaml)",
    )
    lr.add_argument("--schedule", choices=["linear", "exponential", "constant"], default=None)
    lr.add_argument("--decay", type=float, default=None, help="exponential schedule's factor per update")
    lr.add_argument(
        "--floor",
        type=float,
        default=None,
        help="schedule's lower bound on the noise factor",
    )
    lr.add_argument("--c", type=float, default=None, help="PI2's eq. (22) constant")
    lr.add_argument(
        "--lr", type=float, default=None, help="learning rate of the gradient updaters (default: recommended)"
    )
    lr.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="keyword for every selected updater (VALUE as JSON), e.g. --set cov_rate=0.1; repeatable",
    )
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


def rollouts_to_reach(curve_rollouts: list[int] | np.ndarray, curve: np.ndarray, target: float) -> int | None:
    """Roll-outs executed when the learning curve first reaches ``target`` (cost <= target), None if never.

    This is the definition of "roll-outs to reach cost X" in docs/updaters.md: applied to the mean curve
    over seeds; ``curve_rollouts[i]`` counts the exploration roll-outs before curve point i (evaluations not
    counted).
    """
    # Relative 1e-12: a curve's own final value must count as reached despite summation-order rounding.
    hit = np.flatnonzero(np.asarray(curve, dtype=float) <= target + 1e-12 * abs(target))
    return None if hit.size == 0 else int(np.asarray(curve_rollouts)[hit[0]])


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


def _parse_set(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set needs KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def run_settings(algo: str, sigma: float | list[float] | None, args: argparse.Namespace) -> dict[str, Any]:
    """The run settings the command line gives for ``algo`` (:func:`pi2_ros.config.resolve` adds the task's
    recommendations for the rest, docs/updaters.md).

    ``--c`` is PI2's, ``--lr`` the gradient updaters', ``--set`` any updater's keyword (``sigma_factor``:
    the covariance-adapting updaters' sigma0 = factor x sigma); ``--reuse`` applies to the updaters that can
    reuse roll-outs.
    """
    from pi2_ros.core.updaters import UPDATERS

    params: dict[str, Any] = {}
    if algo == "pi2" and args.c is not None:
        params["c"] = args.c
    elif algo in GRADIENT_ALGOS and args.lr is not None:
        params["learning_rate"] = args.lr
    params.update(_parse_set(args.set))
    settings: dict[str, Any] = {"algorithm_params": params}
    for flag, name in (("rollouts", "n_rollouts"), ("new", "n_new"), ("noise", "exploration"),
                       ("schedule", "schedule"), ("decay", "decay"), ("floor", "floor")):
        if getattr(args, flag) is not None:
            settings[name] = getattr(args, flag)
    if args.reuse is not None and getattr(UPDATERS[algo], "accepts_reuse", True):
        settings["n_reuse"] = args.reuse
    if sigma is not None:
        settings["sigma"] = sigma
    return settings


def make_jobs(args: argparse.Namespace, algos: list[str]) -> list[dict[str, Any]]:
    """A picklable job per (updater, DOF count, seed): {"algo", "dofs", "seed", "config": RunConfig dict}.

    Every updater gets the roll-out budget of ``--updates`` updates of the PI2 protocol (as resolved for
    PI2: 10 roll-outs, then 5 reused + 5 new), in as many updates as its own protocol needs.
    """
    from pi2_ros.config import resolve

    jobs: list[dict[str, Any]] = []
    for j, d in enumerate(args.dofs):
        sigma = None if args.sigma is None else args.sigma[min(j, len(args.sigma) - 1)]
        task_params = _task_params(args, d)
        protocol = resolve("viapoint", "pi2",
                           {**run_settings("pi2", sigma, args), "task_params": task_params})
        budget = protocol.learner.n_rollouts + (args.updates - 1) * protocol.learner.new_per_update
        for algo in algos:
            settings = {**run_settings(algo, sigma, args), "task_params": task_params}
            own = resolve("viapoint", algo, settings).learner
            new = own.new_per_update if own.n_reuse > 0 else own.n_rollouts
            n_updates = 1 + math.ceil((budget - own.n_rollouts) / new)
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                cfg = resolve("viapoint", algo, {**settings, "n_updates": n_updates, "seed": seed,
                                                  "run_id": f"viapoint-{algo}-{d}dof-seed{seed}"})
                jobs.append({"algo": algo, "dofs": d, "seed": seed, "config": cfg.to_dict()})
    return jobs


def run_one(job: dict[str, Any], executor: Any = None, task: Any = None) -> dict[str, Any]:
    """One learning run (picklable job dict -> result dict): curve, roll-outs, timing, final cost terms.
    Roll-outs run on ``executor`` (default: in-process, serially); ``task``: the job's task, if built."""
    from pi2_ros.config import RunConfig, build_learner
    from pi2_ros.core.executors import SerialExecutor
    from pi2_ros.core.learner import Callback
    from pi2_ros.tasks import make_task

    cfg = RunConfig.from_dict(job["config"])
    task = task or make_task(cfg.task, cfg.task_params)
    times: list[float] = []

    class Timer(Callback):
        def on_update(self, learner: Any, info: Any) -> None:
            times.append(info.update_time_s)

    learner = build_learner(cfg, task, executor or SerialExecutor(task), callbacks=[Timer()])
    curve = learner.learn()
    n = task.dmp_config.n_steps
    traj0 = task.simulate(np.broadcast_to(task.initial_theta(), (n, *learner.theta.shape)))
    traj1 = task.simulate(np.broadcast_to(learner.theta, (n, *learner.theta.shape)))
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
        return sorted(UPDATERS, key=lambda a: (_ORDER.index(a) if a in _ORDER else len(_ORDER), a))
    unknown = [n for n in names if n not in UPDATERS]
    if unknown:
        raise ValueError(f"unknown --algo {unknown}; registered: {', '.join(sorted(UPDATERS))}")
    return names


def run_jobs(jobs: list[dict[str, Any]], workers: int = 1, quiet: bool = False) -> list[dict[str, Any]]:
    """Run jobs serially or over ``workers`` processes (same results either way)."""
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            return list(pool.map(run_one, jobs))
    outs = []
    for job in jobs:
        outs.append(run_one(job))
        if not quiet:
            print(
                f"  {job['algo']} {job['dofs']:>2} DOF seed {job['seed']}: final {outs[-1]['curve'][-1]:.0f}",
                file=sys.stderr,
            )
    return outs


def summarise(jobs: list[dict[str, Any]], outs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One result entry per (updater, DOF count): the JSON layout of docs/core.md plus roll-outs-to-reach."""
    results = []
    keys = list(dict.fromkeys((j["algo"], j["dofs"]) for j in jobs))
    for algo, d in keys:
        runs = [(j, o) for j, o in zip(jobs, outs, strict=True) if j["algo"] == algo and j["dofs"] == d]
        curves = np.array([o["curve"] for _, o in runs])
        finals = curves[:, -1]
        mean_curve = curves.mean(axis=0)
        terms = {k: float(np.mean([o["final_terms"][k] for _, o in runs])) for k in runs[0][1]["final_terms"]}
        paper = PAPER.get(algo, {}).get(d)
        cfg = runs[0][0]["config"]
        results.append(
            {
                "algo": algo,
                "dofs": d,
                "seeds": len(runs),
                "final_cost_mean": float(finals.mean()),
                "final_cost_std": float(finals.std()),
                "final_costs": finals.tolist(),
                "rollouts": int(runs[0][1]["rollouts"]),
                "curves": curves.tolist(),
                "curve_rollouts": runs[0][1]["curve_rollouts"],
                "mean_curve": mean_curve.tolist(),
                "initial_cost": float(curves[0, 0]),
                "updates_to_5pct": [updates_to_within(c) for c in curves],
                "updates_to_5pct_mean_curve": updates_to_within(mean_curve),
                "update_time_ms": float(np.median([o["update_time_ms"] for _, o in runs])),
                "final_terms_mean": terms,
                "initial_terms": runs[0][1]["initial_terms"],
                "paper_mean": paper[0] if paper else None,
                "paper_std": paper[1] if paper else None,
                "settings": {
                    "algorithm_params": cfg["algorithm_params"],
                    "exploration": cfg["exploration"],
                    "learner": {k: v for k, v in cfg["learner"].items() if k != "run_id"},
                    "task_params": cfg["task_params"],
                },
                "_paths": (runs[0][1]["path_initial"], runs[0][1]["path_final"]),
            }
        )
    # Roll-outs of every updater's mean curve to reach every other's final mean cost at the same DOF count,
    # and to reach the best (lowest) final cost of the paper's gradient methods.
    for r in results:
        same = [o for o in results if o["dofs"] == r["dofs"]]
        r["rollouts_to_final_of"] = {
            o["algo"]: rollouts_to_reach(r["curve_rollouts"], np.array(r["mean_curve"]), o["final_cost_mean"])
            for o in same
        }
        grads = [o for o in same if o["algo"] in GRADIENT_ALGOS]
        if grads:
            best = min(grads, key=lambda o: o["final_cost_mean"])
            r["gradient_target"] = {"algo": best["algo"], "cost": best["final_cost_mean"]}
            r["rollouts_to_gradient_final"] = r["rollouts_to_final_of"][best["algo"]]
    return results


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; returns 0 (or 2 on bad options, with a message on stderr)."""
    try:
        algos = _algos(list(args.algo))
        if args.sigma is not None and len(args.sigma) not in (1, len(args.dofs)):
            raise ValueError(f"--sigma needs 1 or {len(args.dofs)} values (one per --dofs entry)")
        if args.seeds < 1 or args.updates < 1 or any(d < 1 for d in args.dofs):
            raise ValueError("--seeds, --updates and --dofs must be >= 1")
        if args.first_seed < 0:
            raise ValueError("--first-seed must be >= 0")
        jobs = make_jobs(args, algos)
    except ValueError as exc:
        print(f"pi2 bench viapoint: {exc}", file=sys.stderr)
        return 2

    t0 = time.perf_counter()
    from pi2_ros.bench.farm import from_arguments

    farm = from_arguments(args, "viapoint")
    if farm is not None:  # every run at once, each a learner of its own, over shared ROS executors
        with farm:
            outs = farm.run("pi2_ros.bench.viapoint:run_one", [[job] for job in jobs],
                            [job["config"]["task_params"] for job in jobs])
    else:
        outs = run_jobs(jobs, args.workers, args.quiet)
    wall = time.perf_counter() - t0
    results = summarise(jobs, outs)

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
    if any("gradient_target" in r for r in results):
        print("Roll-outs (mean curve) to reach the best gradient method's final cost X, and budget")
        for d in dofs:
            rs = [r for r in results if r["dofs"] == d and "gradient_target" in r]
            if not rs:
                continue
            tgt = rs[0]["gradient_target"]
            reach = [r["rollouts_to_gradient_final"] for r in rs]
            reach = ["-" if n is None else n for n in reach]
            cells = ", ".join(f"{r['algo']} {n}/{r['rollouts']}" for r, n in zip(rs, reach, strict=True))
            print(f"  {d:>2} DOF, X = {tgt['cost']:.0f} ({tgt['algo']}): {cells}")
    for r in results:
        t = r["final_terms_mean"]
        print(
            f"  {r['algo']} {r['dofs']:>2} DOF: converged (within 5 %) after"
            f" {np.mean(r['updates_to_5pct']):.0f}"
            f" updates (max {max(r['updates_to_5pct'])}); final = via {t['via']:.0f} + acceleration"
            f" {t['acceleration']:.0f} + control {t['control']:.0f} (via error {t['via_error']:.4f});"
            f" initial {r['initial_cost']:.0f}; update {r['update_time_ms']:.2f} ms"
        )


def _curve_axes(ax: Any, results: list[dict[str, Any]], d: int) -> None:
    for r in (r for r in results if r["dofs"] == d):
        curves = np.array(r["curves"])
        x = np.array(r["curve_rollouts"])
        mean, std = curves.mean(axis=0), curves.std(axis=0)
        (line,) = ax.plot(x, mean, label=f"{r['algo'].upper()} ({r['seeds']} seeds)")
        ax.fill_between(x, np.maximum(mean - std, 1e-9), mean + std, color=line.get_color(), alpha=0.2)
        if r["paper_mean"] is not None:
            ax.axhline(r["paper_mean"], color=line.get_color(), ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("roll-outs")
    ax.set_ylabel("cost")
    ax.set_title(f"{d}-DOF via-point (dotted: paper's final)")
    ax.legend(fontsize=7)


def _plot(results: list[dict[str, Any]], out: Path, via_time: float, dt: float) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pi2_ros.tasks import make_task

    arm = make_task("viapoint", {"n_dofs": 2})  # its kinematics: end_effector, joint_positions (any d)
    end_effector, joint_positions = arm.end_effector, arm.joint_positions
    out.mkdir(parents=True, exist_ok=True)
    dofs = sorted({r["dofs"] for r in results})
    written = []

    fig, axes = plt.subplots(1, len(dofs), figsize=(4.8 * len(dofs), 3.8), squeeze=False)
    for ax, d in zip(axes[0], dofs, strict=True):
        _curve_axes(ax, results, d)
    fig.tight_layout()
    path = out / "viapoint_learning_curves.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)
    if len({r["algo"] for r in results}) > 1:
        for d in dofs:  # one figure per DOF count with every updater, like the paper's Fig. 1a, c, e
            fig, ax = plt.subplots(figsize=(6.4, 4.4))
            _curve_axes(ax, results, d)
            fig.tight_layout()
            path = out / f"viapoint_learning_curves_{d}dof.png"
            fig.savefig(path, dpi=120)
            plt.close(fig)
            written.append(path)

    fig, axes = plt.subplots(1, len(dofs), figsize=(4.2 * len(dofs), 4.2), squeeze=False)
    via_index = round(via_time / dt)
    for ax, d in zip(axes[0], dofs, strict=True):
        rs = [r for r in results if r["dofs"] == d]
        lead = next((r for r in rs if r["algo"] == "pi2"), rs[0])
        y0 = np.array(lead["_paths"][0])
        y1 = np.array(lead["_paths"][1])
        for i in range(0, len(y1), max(1, len(y1) // 10)):
            pts = joint_positions(y1[i])
            ax.plot(pts[:, 0], pts[:, 1], color="0.7", lw=0.8)
        ee0 = end_effector(y0)
        ax.plot(ee0[:, 0], ee0[:, 1], "k--", label="initial")
        for r in rs:
            ee1 = end_effector(np.array(r["_paths"][1]))
            (line,) = ax.plot(ee1[:, 0], ee1[:, 1], "-", label=f"{r['algo'].upper()} (seed 0)")
            ax.plot(*ee1[via_index], "o", color=line.get_color(), ms=3)
        ax.plot(0.5, 0.5, "r*", ms=12, label="via-point G")
        ax.set_aspect("equal")
        ax.set_xlim(-0.1, 1.1)
        ax.set_ylim(-0.1, 1.0)
        ax.set_title(f"{d}-DOF end-effector path ({lead['algo'].upper()} arm)")
        ax.legend(fontsize=7, loc="lower left")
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
