"""``pi2 bench viapoint``: the paper's multi-DOF via-point benchmark (section IV.A, Fig. 1 and its table).

Every updater runs the setting ``pi2 bench tune`` chose for it on the tuning seeds (the ``--tuned`` file,
docs/benchmarks/tuned.json) on the evaluation seeds 0-9, which no tuning run used, with the same roll-out
budget (:mod:`pi2_ros.bench.protocol`).  Runs are in-process (:class:`~pi2_ros.core.executors.
VectorisedExecutor`, one numpy pass per batch of roll-outs), ``--workers`` processes over runs (results do
not depend on it).

Reported (printed, and written with ``--json``), per DOF count and updater: the final noiseless cost
mean +- std with the 95 % t interval of the mean; its via-point / acceleration / control terms; speed as the
roll-outs each seed needs to reach 1.05 x the best final mean cost of any updater at that DOF count (runs
that never reach it counted as such); every pair of updaters compared on the same seeds
(:func:`~pi2_ros.bench.paired.paired_difference`: "A lower" only where the 95 % interval of the mean
difference excludes 0); the paper's numbers beside ours.  ``--out`` writes the learning curves (cost
against roll-outs, like Fig. 1a, c, e) and the learned end-effector paths.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from pi2_ros.bench import protocol
from pi2_ros.bench.paired import mean_interval, paired_difference

__all__ = [
    "PAPER",
    "add_arguments",
    "budget",
    "evaluation_jobs",
    "job",
    "make_jobs",
    "rollouts_to_reach",
    "run",
    "run_jobs",
    "run_one",
    "speed",
    "summarise",
]

#: The paper's final costs (mean, std) by updater and DOF count (its table in section IV.A).
PAPER: dict[str, dict[int, tuple[float, float]]] = {
    "pi2": {2: (98000, 5000), 10: (15700, 1300), 50: (2800, 150)},
    "reinforce": {2: (125000, 2000), 10: (22000, 700), 50: (19500, 24000)},
    "gpomdp": {2: (128000, 2000), 10: (28000, 23000), 50: (27000, 40000)},
    "enac": {2: (113000, 10000), 10: (48000, 8000), 50: (22000, 2000)},
}

#: Speed threshold: this x the best final mean cost of any updater at the DOF count.
SPEED_FACTOR = 1.05
DEFAULT_TUNED = Path("docs/benchmarks/tuned.json")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pi2 bench viapoint``."""
    g = parser.add_argument_group("benchmark")
    g.add_argument("--algo", nargs="+", default=["all"],
                   help="updater names or ablations (protocol.VARIANTS), or 'all' (default: every registered "
                   "updater)")
    g.add_argument("--dofs", type=int, nargs="+", default=[2, 10, 50], help="DOF counts (links)")
    g.add_argument("--seeds", type=int, default=10, help="evaluation runs per updater and DOF count")
    g.add_argument("--first-seed", type=int, default=0, help="first evaluation seed (never a tuning seed)")
    g.add_argument("--tuned", type=Path, default=DEFAULT_TUNED,
                   help="settings file written by `pi2 bench tune` (default: %(default)s)")
    g.add_argument("--json", type=Path, default=None, help="write results here")
    g.add_argument("--out", type=Path, default=None, help="directory for the PNG figures")
    g.add_argument("--updates", type=int, default=100,
                   help="updates of the PI2 protocol: every updater's roll-out budget (default 100: 505)")
    g.add_argument("--workers", type=int, default=2, help="processes over runs (at most 2 on 2 cores)")
    from pi2_ros.bench import farm

    farm.add_arguments(g)
    g.add_argument("--quiet", action="store_true", help="only the tables")
    g.add_argument("--merge", type=Path, nargs="+", default=None, metavar="JSON",
                   help="run nothing: combine the entries of earlier --json files (same evaluation "
                        "seeds) and compare them all, as if run together")


def task_params(n_dofs: int) -> dict[str, Any]:
    """The via-point task of the benchmark (docs/core.md's defaults) for ``n_dofs`` links."""
    return {"n_dofs": int(n_dofs)}


def rollouts_to_reach(curve_rollouts: list[int] | np.ndarray, curve: np.ndarray, target: float) -> int | None:
    """Roll-outs executed when the learning curve first reaches ``target`` (cost <= target), None if never.

    ``curve_rollouts[i]`` counts the exploration roll-outs before curve point i (evaluations not counted).
    """
    # Relative 1e-12: a curve's own final value must count as reached despite summation-order rounding.
    hit = np.flatnonzero(np.asarray(curve, dtype=float) <= target + 1e-12 * abs(target))
    return None if hit.size == 0 else int(np.asarray(curve_rollouts)[hit[0]])


def job(algo: str, n_dofs: int, seed: int, setting: dict[str, Any], paths: bool = False,
        budget: int | None = None, task: Any = None) -> dict[str, Any]:
    """A picklable run description: one updater, DOF count, seed and setting, and the run it defines
    (``config``: the :class:`~pi2_ros.config.RunConfig` as a dict). ``task``: the task, if built."""
    from pi2_ros.tasks import make_task

    params = task_params(n_dofs)
    task = task if task is not None else make_task("viapoint", params)
    cfg = protocol.run_config("viapoint", params, algo, setting, seed, task, budget=budget)
    return {"algo": algo, "dofs": int(n_dofs), "seed": int(seed), "setting": setting, "paths": paths,
            "config": cfg.to_dict()}


def budget(updates: int) -> int:
    """Roll-outs of the PI2 protocol with ``updates`` updates: 10, then 5 new per update."""
    return protocol.ROLLOUTS + (updates - 1) * (protocol.ROLLOUTS - 5)


def evaluation_jobs(tuned: dict[str, Any], algos: list[str], dofs: list[int], seeds: list[int],
                    updates: int = 100) -> list[dict[str, Any]]:
    """One job per (updater, DOF count, evaluation seed) with the tuned setting; refuses tuning seeds."""
    from pi2_ros.tasks import make_task

    protocol.check_seeds("viapoint", seeds)
    tasks = {d: make_task("viapoint", task_params(d)) for d in dofs}
    return [job(a, d, s, protocol.chosen_setting(tuned, a, d), paths=(s == seeds[0]), budget=budget(updates),
                task=tasks[d]) for a in algos for d in dofs for s in seeds]


def make_jobs(args: argparse.Namespace, algos: list[str]) -> list[dict[str, Any]]:
    """The evaluation jobs of parsed ``pi2 bench viapoint`` options (``--tuned``, ``--dofs``, ``--seeds``,
    ``--first-seed``, ``--updates``)."""
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    tuned = protocol.load_tuned(args.tuned, "viapoint")
    return evaluation_jobs(tuned, protocol.updater_names(list(algos)), list(args.dofs), seeds, args.updates)


def run_one(spec: dict[str, Any], executor: Any = None, task: Any = None) -> dict[str, Any]:
    """One learning run; its curve, roll-out counts and final cost terms (``failed``: why it stopped).

    Roll-outs run on ``executor`` (default: in process, one numpy pass per batch); ``task``: the job's
    task, if built."""
    from pi2_ros.config import RunConfig, build_learner
    from pi2_ros.core.executors import VectorisedExecutor
    from pi2_ros.tasks import make_task

    cfg = RunConfig.from_dict(spec["config"])
    task = task if task is not None else make_task(cfg.task, cfg.task_params)
    learner = build_learner(cfg, task, executor if executor is not None else VectorisedExecutor(task))
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging rule ends in the except below
            curve = learner.learn()
    except (RuntimeError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        # a diverging rule (non-finite parameters or costs) ends its run; it counts as +inf
        return {"failed": f"{type(exc).__name__}: {exc}", "curve": None}
    out: dict[str, Any] = {
        "failed": None,
        "curve": curve,
        "curve_rollouts": learner.curve_rollouts,
        "rollouts": learner.n_rollouts,
        "final_terms": task.cost_breakdown(learner.theta),
    }
    if spec.get("paths"):
        out["initial_terms"] = task.cost_breakdown(task.initial_theta())
        out["theta_final"] = learner.theta.tolist()  # drawn by the task's render hook (_plot)
    return out


def run_jobs(jobs: list[dict[str, Any]], workers: int = 2, quiet: bool = False) -> list[dict[str, Any]]:
    """Run jobs in ``workers`` processes (1 = in this process); the same results either way."""
    def report(spec: dict[str, Any], out: dict[str, Any]) -> None:
        if not quiet:
            final = "failed" if out["failed"] else f"{out['curve'][-1]:.0f}"
            print(f"  {spec['algo']} {spec['dofs']:>2} DOF seed {spec['seed']}: {final}", file=sys.stderr,
                  flush=True)

    if workers > 1:
        with ProcessPoolExecutor(min(workers, 2)) as pool:
            outs = list(pool.map(run_one, jobs, chunksize=1))
        for spec, out in zip(jobs, outs, strict=True):
            report(spec, out)
        return outs
    outs = []
    for spec in jobs:
        outs.append(run_one(spec))
        report(spec, outs[-1])
    return outs


def speed(entries: list[dict[str, Any]], factor: float = SPEED_FACTOR) -> dict[str, Any]:
    """Roll-outs to reach ``factor`` x the best final mean cost, per seed, for the entries of one DOF count.

    Returns ``{"threshold", "best_algo", "per_algo": {algo: {"rollouts": [per seed or None], "reached",
    "median_reached"}}}``.
    """
    best = min(entries, key=lambda e: e["final"]["mean"])
    threshold = factor * best["final"]["mean"]
    per_algo = {}
    for e in entries:
        n = [rollouts_to_reach(e["curve_rollouts"], np.array(c), threshold) for c in e["curves"]]
        hit = [v for v in n if v is not None]
        per_algo[e["algo"]] = {"rollouts": n, "reached": len(hit), "runs": len(n),
                               "median_reached": float(np.median(hit)) if hit else None}
    return {"threshold": threshold, "factor": factor, "best_algo": best["algo"], "per_algo": per_algo}


def summarise(jobs: list[dict[str, Any]], outs: list[dict[str, Any]]) -> dict[str, Any]:
    """Entries per (updater, DOF count), paired comparisons and speed per DOF count (the JSON layout)."""
    entries: list[dict[str, Any]] = []
    for algo, d in dict.fromkeys((j["algo"], j["dofs"]) for j in jobs):
        runs = [(j, o) for j, o in zip(jobs, outs, strict=True) if j["algo"] == algo and j["dofs"] == d]
        failed = [j["seed"] for j, o in runs if o["failed"]]
        if failed:
            raise RuntimeError(f"{algo} at {d} DOF failed on seeds {failed}: {runs[0][1]['failed']}")
        curves = np.array([o["curve"] for _, o in runs])
        finals = curves[:, -1]
        terms = {k: mean_interval([o["final_terms"][k] for _, o in runs]) for k in ("via", "acceleration",
                                                                                  "control", "via_error")}
        first = next(o for j, o in runs if j.get("paths"))
        paper = PAPER.get(algo, {}).get(d)
        entries.append({
            "algo": algo, "dofs": d, "seeds": [j["seed"] for j, _ in runs],
            "setting": runs[0][0]["setting"],
            "final": mean_interval(finals), "final_costs": finals.tolist(),
            "final_terms": terms, "initial_terms": first["initial_terms"],
            "rollouts": int(runs[0][1]["rollouts"]), "curve_rollouts": runs[0][1]["curve_rollouts"],
            "curves": curves.tolist(), "initial_cost": float(curves[0, 0]),
            "paper": None if paper is None else {"mean": paper[0], "std": paper[1]},
            "_theta_final": first["theta_final"], "_task_params": runs[0][0]["config"]["task_params"],
        })
    return compare(entries)


def compare(entries: list[dict[str, Any]]) -> dict[str, Any]:
    """Paired comparisons of every pair of entries and speed, per DOF count (the rest of the JSON layout)."""
    comparisons, speeds = [], {}
    for d in dict.fromkeys(e["dofs"] for e in entries):
        same = [e for e in entries if e["dofs"] == d]
        speeds[str(d)] = speed(same)
        for i, a in enumerate(same):
            for b in same[i + 1:]:
                if a["seeds"] != b["seeds"]:
                    raise RuntimeError(f"{a['algo']} and {b['algo']} at {d} DOF ran on different seeds")
                comparisons.append({"dofs": d, "a": a["algo"], "b": b["algo"],
                                    **paired_difference(a["final_costs"], b["final_costs"],
                                                        (a["algo"], b["algo"]))})
    return {"entries": entries, "comparisons": comparisons, "speed": speeds}


def lowest(summary: dict[str, Any], n_dofs: int) -> dict[str, Any]:
    """The updater with the lowest mean final cost at ``n_dofs`` and how each other compares with it."""
    same = [e for e in summary["entries"] if e["dofs"] == n_dofs]
    best = min(same, key=lambda e: e["final"]["mean"])["algo"]
    against = {}
    for c in summary["comparisons"]:
        if c["dofs"] == n_dofs and best in (c["a"], c["b"]):
            other = c["b"] if c["a"] == best else c["a"]
            against[other] = c["verdict"]
    return {"algo": best, "against": against,
            "lower_than_all": all(v == f"{best} lower" for v in against.values())}


def _print(summary: dict[str, Any]) -> None:
    entries = summary["entries"]
    for d in dict.fromkeys(e["dofs"] for e in entries):
        same = [e for e in entries if e["dofs"] == d]
        sp = summary["speed"][str(d)]
        seeds = f"{same[0]['seeds'][0]}-{same[0]['seeds'][-1]}"
        print(f"\n{d}-DOF via-point, evaluation seeds {seeds}: final cost"
              f" mean +- std [95 % interval of the mean] (paper); via / acceleration / control; roll-outs to"
              f" {sp['factor']} x best = {sp['threshold']:.0f} (median over the runs that reach it)")
        width = max(len(e["algo"]) for e in same)
        for e in same:
            f, t, s = e["final"], e["final_terms"], sp["per_algo"][e["algo"]]
            paper = "" if e["paper"] is None else f" ({e['paper']['mean']:.0f} +- {e['paper']['std']:.0f})"
            reach = f"{s['reached']}/{s['runs']} reach it" + (
                f", median {s['median_reached']:.0f}" if s["median_reached"] is not None else "")
            interval = f"[{f['low_95']:.0f}, {f['high_95']:.0f}]"
            print(f"  {e['algo']:<{width}} {f['mean']:>9.0f} +- {f['std']:<7.0f} {interval}"
                  f"{paper}; {t['via']['mean']:.0f} / {t['acceleration']['mean']:.0f} /"
                  f" {t['control']['mean']:.0f}; {reach}")
        low = lowest(summary, d)
        print(f"  lowest mean: {low['algo']}; paired over the same seeds: " + ", ".join(
            f"vs {o}: {v}" for o, v in low["against"].items()))


def _curve_axes(ax: Any, entries: list[dict[str, Any]], d: int) -> None:
    for e in (e for e in entries if e["dofs"] == d):
        curves = np.array(e["curves"])
        x = np.array(e["curve_rollouts"])
        mean, std = curves.mean(axis=0), curves.std(axis=0, ddof=1)
        (line,) = ax.plot(x, mean, label=f"{e['algo'].upper()} ({len(curves)} seeds)")
        ax.fill_between(x, np.maximum(mean - std, 1e-9), mean + std, color=line.get_color(), alpha=0.15)
        if e["paper"] is not None:
            ax.axhline(e["paper"]["mean"], color=line.get_color(), ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("roll-outs")
    ax.set_ylabel("cost")
    ax.set_title(f"{d}-DOF via-point (dotted: paper's final)")
    ax.legend(fontsize=7)


def _plot(entries: list[dict[str, Any]], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pi2_ros.tasks import make_task, task_spec

    out.mkdir(parents=True, exist_ok=True)
    written = []
    dofs = list(dict.fromkeys(e["dofs"] for e in entries))
    for d in dofs:  # one figure per DOF count with every updater, like the paper's Fig. 1a, c, e
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        _curve_axes(ax, entries, d)
        fig.tight_layout()
        path = out / f"viapoint_learning_curves_{d}dof.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    # The movements, drawn by the task's own render hook (the registry's, as pi2 report draws them): the
    # initial policy dashed, each updater's final policy of the first seed, PI2's arm drawn last.
    spec = task_spec("viapoint")
    for d in dofs:
        same = sorted((e for e in entries if e["dofs"] == d and "_theta_final" in e),
                      key=lambda e: e["algo"] == "pi2")
        if not same:  # entries read back from JSON (--merge) carry no policies
            continue
        task = make_task("viapoint", same[0]["_task_params"])
        thetas = {"initial": task.initial_theta()}
        for e in same:
            thetas[f"{e['algo'].upper()} (seed {e['seeds'][0]})"] = np.array(e["_theta_final"])
        written += spec.render_movement(task, thetas, out / f"viapoint_paths_{d}dof")
    return written


def _merge(args: argparse.Namespace) -> int:
    entries, protocols = [], []
    try:
        for path in args.merge:
            data = json.loads(path.read_text())
            entries += data["entries"]
            protocols.append({**data["protocol"], "file": str(path),
                              "entries": [[e["algo"], e["dofs"]] for e in data["entries"]]})
        keys = [(e["algo"], e["dofs"]) for e in entries]
        if len(set(keys)) != len(keys):
            raise ValueError("an (updater, DOF count) appears in more than one file")
        summary = compare(entries)
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        print(f"pi2 bench viapoint --merge: {exc}", file=sys.stderr)
        return 2
    _print(summary)
    if args.json is not None:
        dofs = dict.fromkeys(e["dofs"] for e in entries)
        out = {**summary, "lowest": {str(d): lowest(summary, d) for d in dofs},
               "protocol": {**{k: v for k, v in protocols[0].items()
                               if k not in ("file", "entries", "wall_s")},
                            "wall_s": sum(p["wall_s"] for p in protocols), "merged": protocols}}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
        print(f"wrote {args.json}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; 0, or 2 on bad options or an unusable settings file (a message on stderr)."""
    if args.merge:
        return _merge(args)
    try:
        tuned = protocol.load_tuned(args.tuned, "viapoint")
        algos = protocol.updater_names(list(args.algo))
        if args.seeds < 2 or any(d < 1 for d in args.dofs) or args.first_seed < 0:
            raise ValueError("need --seeds >= 2 (an interval needs two runs), --dofs >= 1, --first-seed >= 0")
        if args.updates < 1:
            raise ValueError("need --updates >= 1")
        seeds = list(range(args.first_seed, args.first_seed + args.seeds))
        jobs = evaluation_jobs(tuned, algos, list(args.dofs), seeds, args.updates)
    except ValueError as exc:
        print(f"pi2 bench viapoint: {exc}", file=sys.stderr)
        return 2
    from pi2_ros.bench import farm

    outs, wall = farm.run_jobs(args, "viapoint", "pi2_ros.bench.viapoint:run_one", jobs,
                               [j["config"]["task_params"] for j in jobs], run_jobs)
    try:
        summary = summarise(jobs, outs)
    except RuntimeError as exc:
        print(f"pi2 bench viapoint: {exc}", file=sys.stderr)
        return 1
    _print(summary)
    print(f"({len(jobs)} runs, {wall:.1f} s wall, {min(args.workers, 2)} worker(s))")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        clean = {**summary, "entries": [{k: v for k, v in e.items() if not k.startswith("_")}
                                        for e in summary["entries"]]}
        dofs = dict.fromkeys(e["dofs"] for e in summary["entries"])
        clean["lowest"] = {str(d): lowest(summary, d) for d in dofs}
        clean["protocol"] = {"tuned": str(args.tuned), "evaluation_seeds": seeds,
                             "tuning_seeds": list(protocol.TUNING_SEEDS["viapoint"]),
                             "budget": budget(args.updates), "wall_s": wall,
                             "workers": min(args.workers, 2)}
        args.json.write_text(json.dumps(clean, indent=1))
        print(f"wrote {args.json}")
    if args.out is not None:
        for path in _plot(summary["entries"], args.out):
            print(f"wrote {path}")
    return 0
