"""``pi2 bench dog``: the robot dog learns to jump across a gap (paper section IV.B, Fig. 2b).

Every run starts from the DMPs fitted to the designed jump (``pi2_sim.dog_demonstration``) and learns with the
core's :class:`~pi2_ros.core.learner.Learner` as in the paper: 10 roll-outs for the first update, then the
best 5 kept (costs recomputed with the current theta) plus 5 new per update, 100 trials per run.  Roll-outs
run in a :class:`~pi2_ros.core.executors.PoolExecutor` (``--workers`` processes, each with its own pybullet
scene); results do not depend on the number of workers.

Reports (printed and written with ``--json``): initial / final noiseless cost, jump gain of the nose, how many
runs land the whole body beyond the gap, per run the best noiseless result and the trials to 80 % of its
improvement, how often "most of the improvement within about 30 trials" holds, and how much faster than real
time a 2 s roll-out runs on one core.  ``--out`` writes the learning curve (mean +- 1 std, like Fig. 2b).

Exploration defaults (docs/dog.md says why): noise on the most active basis function of each DOF, held while
that basis is most active (the paper's choice), std 1000 (theta units) on thigh and knee, 100 on the hip
abduction joints, annealed by 0.85 per update.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["add_arguments", "realtime_factor", "run", "run_one", "trials_to_fraction"]

def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pi2 bench dog``."""
    g = parser.add_argument_group("benchmark")
    g.add_argument("--runs", type=int, default=10, help="learning runs (seeds 0 .. runs-1 + --seed)")
    g.add_argument("--trials", type=int, default=100, help="roll-outs per run (paper: 100)")
    g.add_argument("--json", type=Path, default=None, help="write the results here")
    g.add_argument("--out", type=Path, default=None, help="directory for the learning-curve PNG")
    g.add_argument("--workers", type=int, default=2, help="roll-out worker processes (pybullet scenes)")
    g.add_argument("--algo", default="pi2", help="updater name from the core's registry")
    g.add_argument("--seed", type=int, default=0, help="first run's seed")
    g.add_argument("--quiet", action="store_true", help="no per-run lines")
    from pi2_ros.bench import farm

    farm.add_arguments(g)
    lr = parser.add_argument_group("learning (default: the dog's recommended settings, docs/dog.md)")
    lr.add_argument("--rollouts", type=int, default=None, help="roll-outs of the first update")
    lr.add_argument("--reuse", type=int, default=None, help="best roll-outs kept per update")
    lr.add_argument("--noise", choices=["most_active", "gaussian", "gaussian_episodic"], default=None)
    lr.add_argument("--sigma", type=float, default=None, help="noise std, thigh and knee DOFs")
    lr.add_argument("--hip-sigma", type=float, default=None, help="noise std, hip DOFs")
    lr.add_argument("--decay", type=float, default=None, help="noise factor per update")
    lr.add_argument("--floor", type=float, default=None, help="lower bound of that factor")
    lr.add_argument("--c", type=float, default=None, help="PI2's eq. (22) constant")
    lr.add_argument(
        "--mirror",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="left and right legs explore mirror-symmetrically (the dog's 'mirror' coupling)",
    )


def trials_to_fraction(curve: np.ndarray, trials: np.ndarray, target: float, frac: float = 0.8) -> int | None:
    """First trial count at which the curve has made ``frac`` of the improvement curve[0] -> target."""
    curve = np.asarray(curve, dtype=float)
    gain = curve[0] - target
    if gain <= 0:
        return None
    hit = np.flatnonzero(curve <= curve[0] - frac * gain)
    return int(trials[hit[0]]) if hit.size else None


def run_config(args: argparse.Namespace, seed: int) -> Any:
    """The run of one seed: the command line's settings over the dog's recommended ones
    (:func:`pi2_ros.config.resolve`), with as many updates as ``--trials`` roll-outs allow."""
    from pi2_ros.config import resolve
    from pi2_ros.core.updaters import UPDATERS

    settings: dict[str, Any] = {}
    for flag, name in (("rollouts", "n_rollouts"), ("noise", "exploration"), ("decay", "decay"),
                       ("floor", "floor")):
        if getattr(args, flag) is not None:
            settings[name] = getattr(args, flag)
    if args.reuse is not None and getattr(UPDATERS[args.algo], "accepts_reuse", True):
        settings["n_reuse"] = args.reuse
    if args.c is not None and args.algo == "pi2":
        settings["algorithm_params"] = {"c": args.c}
    if args.mirror is not None:
        settings["coupling"] = "mirror" if args.mirror else ""
    if args.sigma is not None or args.hip_sigma is not None:  # per leg: hip, upper, lower
        sigma = list(resolve("dog", args.algo, settings).exploration.sigma)
        for j in range(len(sigma)):
            value = args.hip_sigma if j % 3 == 0 else args.sigma
            if value is not None:
                sigma[j] = value
        settings["sigma"] = sigma
    own = resolve("dog", args.algo, settings).learner
    n_updates = 1 + max(0, (args.trials - own.n_rollouts) // (own.n_rollouts - own.n_reuse))
    return resolve("dog", args.algo,
                   {**settings, "n_updates": n_updates, "seed": seed, "run_id": f"dog-{seed}"})


def run_one(args: argparse.Namespace, seed: int, executor: Any, task: Any) -> dict[str, Any]:
    """One learning run; returns its curve and landing measurements."""
    from pi2_ros.config import build_learner
    from pi2_ros.core.learner import Callback

    config = run_config(args, seed)
    evals: list[dict[str, float]] = []

    class Record(Callback):
        def on_rollouts(self, learner: Any, requests: list, results: list) -> None:
            for req, res in zip(requests, results, strict=True):
                if req.evaluation:
                    evals.append(dict(res.measurements))

    learner = build_learner(config, task, executor, callbacks=[Record()])
    t0 = time.perf_counter()
    curve = np.array(learner.learn(), dtype=float)
    wall = time.perf_counter() - t0
    trials = np.array(learner.curve_rollouts)
    nose = np.array([e["nose_x"] for e in evals])
    min_x = np.array([e["min_x"] for e in evals])
    across = np.array([bool(e["across"]) for e in evals])
    beyond = np.array([bool(e.get("beyond", e["across"])) for e in evals])
    best = int(np.argmin(curve))
    return {
        "seed": seed,
        "config": config.to_dict(),
        "curve": curve.tolist(),
        "trials": trials.tolist(),
        "nose_x": nose.tolist(),
        "min_x": min_x.tolist(),
        "initial_cost": float(curve[0]),
        "final_cost": float(curve[-1]),
        "initial_nose_x": float(nose[0]),
        "final_nose_x": float(nose[-1]),
        "jump_gain_m": float(nose[-1] - nose[0]),
        "across": bool(across[-1]),
        "beyond_but_fallen": bool(beyond[-1] and not across[-1]),
        "best_cost": float(curve[best]),
        "best_trials": int(trials[best]),
        "best_jump_gain_m": float(nose[best] - nose[0]),
        "best_across": bool(across[best]),
        "across_at": [int(t) for t, a in zip(trials, across, strict=True) if a],
        "trials_to_80pct_of_best": trials_to_fraction(curve, trials, curve[best], 0.8),
        "trials_to_80pct_of_final": trials_to_fraction(curve, trials, curve[-1], 0.8),
        "theta_final": learner.theta.tolist(),
        "wall_s": wall,
    }


def run_one_of(options: dict[str, Any], seed: int, executor: Any, task: Any) -> dict[str, Any]:
    """:func:`run_one` with the options as a JSON object (a run of ``--ros-executors``: bench/farm.py)."""
    return run_one(argparse.Namespace(**options), seed, executor, task)


def realtime_factor(n: int = 10) -> dict[str, float]:
    """Wall time of a noiseless 2 s dog roll-out in this process (one core), and real time / wall time."""
    from pi2_ros.tasks import make_task

    task = make_task("dog")
    duration = task.rollout_duration
    theta = task.initial_theta()
    task.simulate(theta)  # builds the scene
    walls = []
    for _ in range(n):
        t0 = time.perf_counter()
        task.cost(task.simulate(theta))
        walls.append(time.perf_counter() - t0)
    task.close()
    med = float(np.median(walls))
    return {
        "rollout_s": duration,
        "wall_median_s": med,
        "wall_min_s": float(np.min(walls)),
        "realtime_factor": duration / med,
        "realtime_factor_best": duration / float(np.min(walls)),
        "n": n,
    }


def _summary(results: list[dict[str, Any]], args: argparse.Namespace, rt: dict[str, float]) -> dict[str, Any]:
    finals = np.array([r["final_cost"] for r in results])
    gains = np.array([r["jump_gain_m"] for r in results])
    init = np.array([r["initial_cost"] for r in results])
    t80 = [r["trials_to_80pct_of_best"] for r in results]
    within30 = sum(1 for t in t80 if t is not None and t <= 30)
    # the same, counted only over runs whose best cost is at most half the initial one (a small improvement
    # reaches 80 % of itself early; the paper's claim is about a large one)
    big = [r for r in results if r["best_cost"] <= 0.5 * r["initial_cost"]]
    within30_big = sum(1 for r in big if (r["trials_to_80pct_of_best"] or 10**9) <= 30)
    return {
        "runs": len(results),
        "trials": args.trials,
        "algo": args.algo,
        "initial_cost_mean": float(init.mean()),
        "final_cost_mean": float(finals.mean()),
        "final_cost_std": float(finals.std()),
        "final_below_initial": int(np.sum(finals < init)),
        "jump_gain_m_mean": float(gains.mean()),
        "jump_gain_m_std": float(gains.std()),
        "across_runs": int(sum(r["across"] for r in results)),
        "beyond_but_fallen_runs": int(sum(r["beyond_but_fallen"] for r in results)),
        "best_across_runs": int(sum(r["best_across"] for r in results)),
        "most_improvement_within_30_trials": within30,
        "runs_halving_the_cost": len(big),
        "most_improvement_within_30_trials_of_those": within30_big,
        "per_run": [
            {
                k: r[k]
                for k in (
                    "seed",
                    "initial_cost",
                    "final_cost",
                    "jump_gain_m",
                    "across",
                    "beyond_but_fallen",
                    "best_cost",
                    "best_trials",
                    "best_jump_gain_m",
                    "best_across",
                    "trials_to_80pct_of_best",
                    "trials_to_80pct_of_final",
                    "final_nose_x",
                )
            }
            for r in results
        ],
        "curves": [r["curve"] for r in results],
        "curve_trials": results[0]["trials"] if results else [],
        "realtime": rt,
        "settings": _settings(results[0]["config"] if results else None, args.workers),
    }


def _settings(config: dict[str, Any] | None, workers: int) -> dict[str, Any]:
    """The resolved learning settings of the runs (the same for every seed)."""
    if config is None:
        return {"workers": workers}
    e, learner = config["exploration"], config["learner"]
    return {"noise": e["kind"], "sigma": e["sigma"], "decay": e["decay"], "floor": e["floor"],
            "rollouts": learner["n_rollouts"], "reuse": learner["n_reuse"],
            "algorithm_params": config["algorithm_params"], "mirror": e["coupled_to"] is not None,
            "workers": workers}


def _plot(summary: dict[str, Any], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = np.array(summary["curves"])
    trials = np.array(summary["curve_trials"])
    mean, std = curves.mean(axis=0), curves.std(axis=0)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.fill_between(trials, mean - std, mean + std, alpha=0.3, label="+-1 std")
    ax.plot(trials, mean, lw=2, label=f"mean of {len(curves)} runs")
    ax.plot(trials, np.median(curves, axis=0), lw=1.5, ls="--", color="k", label="median")
    for i, c in enumerate(curves):  # outcomes split into groups: show every run
        ax.plot(trials, c, lw=0.6, alpha=0.5, color="gray", label="single runs" if i == 0 else None)
    ax.axhline(curves[0, 0], lw=0.8, color="r", ls=":", label="demonstration")
    ax.set_ylim(0, min(curves.max(), 3 * curves[0, 0]) * 1.05)
    ax.set_xlabel("number of roll-outs (trials)")
    ax.set_ylabel("cost of the noiseless roll-out")
    ax.set_title("Dog jump with PI2 +-1 std (cf. Fig. 2b)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "dog_learning_curve.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; print and (with --json) write the summary."""
    from functools import partial

    from pi2_ros.bench.farm import from_arguments
    from pi2_ros.core.executors import PoolExecutor, SerialExecutor
    from pi2_ros.tasks import make_task

    try:
        first = run_config(args, args.seed).learner
    except ValueError as exc:
        print(f"pi2 bench dog: {exc}", file=sys.stderr)
        return 2
    if args.runs < 1 or args.trials < first.n_rollouts or first.n_reuse >= first.n_rollouts:
        print("need --runs >= 1, --trials >= --rollouts and --reuse < --rollouts", file=sys.stderr)
        return 2
    rt = realtime_factor()
    seeds = [args.seed + i for i in range(args.runs)]
    farm = from_arguments(args, "dog")
    if farm is not None:  # every run at once, each a learner of its own, over shared ROS executors
        with farm:
            options = json.loads(json.dumps(vars(args), default=str))
            results = farm.run("pi2_ros.bench.dog:run_one_of", [[options, s] for s in seeds],
                               [{}] * len(seeds))
        for r in results:
            _print_run(args, r)
        return _report(results, args, rt)
    task = make_task("dog")  # the learner's copy: DMP, basis, R (roll-outs run in the executor's scenes)
    if args.workers > 1:
        executor = PoolExecutor(partial(make_task, "dog"), n_workers=args.workers)
    else:
        executor = SerialExecutor(task)
    results = []
    try:
        for seed in seeds:
            results.append(run_one(args, seed, executor, task))
            _print_run(args, results[-1])
    finally:
        executor.close()
    return _report(results, args, rt)


def _print_run(args: argparse.Namespace, r: dict[str, Any]) -> None:
    if not args.quiet:
        print(
            f"run {r['seed']}: cost {r['initial_cost']:.0f} -> {r['final_cost']:.0f}"
            f" (best {r['best_cost']:.0f} at {r['best_trials']} trials),"
            f" gain {r['jump_gain_m']:+.3f} m,"
            f" across {r['across']}, 80% of best after {r['trials_to_80pct_of_best']} trials,"
            f" {r['wall_s']:.1f} s",
            flush=True,
        )


def _report(results: list[dict[str, Any]], args: argparse.Namespace, rt: dict[str, float]) -> int:
    summary = _summary(results, args, rt)
    if args.out is not None:
        summary["figure"] = str(_plot(summary, Path(args.out)))
        thetas = {f"run{r['seed']}": np.array(r["theta_final"]) for r in results}
        np.savez_compressed(Path(args.out) / "dog_final_thetas.npz", **thetas)
    brief = {k: v for k, v in summary.items() if k not in ("curves", "per_run")}
    print(json.dumps(brief, indent=1))
    if args.json is not None:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pi2 bench dog", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
