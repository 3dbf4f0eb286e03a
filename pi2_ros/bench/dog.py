"""``pi2 bench dog``: the robot dog learns to jump across a gap (paper section IV.B, Fig. 2b).

Every updater runs the setting ``pi2 bench tune --task dog`` chose for it (the ``--tuned`` file) on the
evaluation seeds 0-9 (never a tuning seed), 100 trials per run as in the paper: PI2 and PI2-CMA 10 roll-outs
for the first update then 5 reused + 5 new, the others 10 new per update (:mod:`pi2_ros.bench.protocol`).
Every run starts from the DMPs fitted to the designed jump (``pi2_sim.dog_demonstration``); roll-outs run in
a :class:`~pi2_ros.core.executors.PoolExecutor` (``--workers`` processes, each with its own pybullet scene;
results do not depend on the number of workers).  ``--mirror`` (default) ties the left legs' exploration to
the right legs' (docs/dog.md); ``--no-mirror`` explores every DOF alone with the same tuned settings.

Reported per updater (printed and written with ``--json``, one section per mirror setting): the final
noiseless cost mean +- std with its 95 % interval; the landing of the final policy as the paper means it --
the jump's gain where the dog lands (x of its first touchdown on the far platform, against the
demonstration's), and "across" judged over the whole landing (the whole body ends beyond the gap, the trunk
stays within 60 degrees of upright at every step, feet touch the far platform first, the trunk never touches
anything, nothing falls into the gap); trials to 80 % of the run's improvement; every pair of updaters
compared on the same seeds (:func:`~pi2_ros.bench.paired.paired_difference`).  ``--out`` writes the
learning curves (mean +- std, like Fig. 2b).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from pi2_ros.bench import protocol
from pi2_ros.bench.paired import mean_interval, paired_difference
from pi2_ros.tasks import make_task

__all__ = ["ProtocolRunner", "add_arguments", "job", "job_of", "realtime_factor", "run", "run_job",
           "run_jobs", "run_one_of", "summarise", "trials_to_fraction"]

LANDING_KEYS = ("touchdown_x", "touchdown_nose_x", "hind_touchdown_x", "feet_first", "min_up_z",
                "trunk_contact", "floor_contact", "beyond", "upright", "across", "nose_x", "min_x")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pi2 bench dog``."""
    g = parser.add_argument_group("benchmark")
    g.add_argument("--algo", nargs="+", default=["all"], help="updater names, or 'all' (default)")
    g.add_argument("--seeds", type=int, default=10, help="evaluation runs per updater (seeds 0 ..)")
    g.add_argument("--first-seed", type=int, default=0, help="first evaluation seed (never a tuning seed)")
    g.add_argument("--trials", type=int, default=protocol.BUDGET["dog"],
                   help="roll-outs per run (default %(default)s, the paper's)")
    g.add_argument("--mirror", action=argparse.BooleanOptionalAction, default=True,
                   help="left and right legs explore mirror-symmetrically (pi2_sim.dog.MIRROR_SOURCE)")
    g.add_argument("--tuned", type=Path, default=Path("docs/benchmarks/tuned.json"),
                   help="settings file written by `pi2 bench tune --task dog` (default: %(default)s)")
    g.add_argument("--json", type=Path, default=None,
                   help="write the results here (the section of this mirror setting; others are kept)")
    g.add_argument("--out", type=Path, default=None, help="directory for the learning-curve PNG")
    g.add_argument("--workers", type=int, default=2, help="roll-out worker processes (pybullet scenes)")
    from pi2_ros.bench import farm

    farm.add_arguments(g)
    g.add_argument("--quiet", action="store_true", help="no per-run lines")


def trials_to_fraction(curve: np.ndarray, trials: np.ndarray, target: float, frac: float = 0.8) -> int | None:
    """First trial count at which the curve has made ``frac`` of the improvement curve[0] -> target."""
    curve = np.asarray(curve, dtype=float)
    gain = curve[0] - target
    if gain <= 0:
        return None
    hit = np.flatnonzero(curve <= curve[0] - frac * gain)
    return int(trials[hit[0]]) if hit.size else None


def job(algo: str, seed: int, setting: dict[str, Any], mirror: bool = True, trials: int | None = None,
        task: Any = None) -> dict[str, Any]:
    """A picklable run description (as :func:`pi2_ros.bench.viapoint.job`): updater, seed, setting, and the
    run they define (``config``: the RunConfig as a dict), with or without the mirror coupling."""
    if task is None:
        task = make_task("dog")
    coupling = task.exploration_couplings()["mirror"] if mirror else None
    cfg = protocol.run_config("dog", {}, algo, setting, seed, task, coupling=coupling, budget=trials)
    return {"algo": algo, "dofs": 0, "seed": int(seed), "setting": setting, "mirror": mirror,
            "config": cfg.to_dict()}


def run_job(spec: dict[str, Any], executor: Any, task: Any) -> dict[str, Any]:
    """One learning run of ``spec`` (:func:`job`) on ``executor``: its curve and the landing measurements
    of every noiseless roll-out (``failed``: why it stopped)."""
    from pi2_ros.config import RunConfig, build_learner
    from pi2_ros.core.learner import Callback

    evals: list[dict[str, float]] = []

    class Record(Callback):
        def on_rollouts(self, learner: Any, requests: list, results: list) -> None:
            evals.extend(dict(res.measurements) for req, res in zip(requests, results, strict=True)
                         if req.evaluation)

    learner = build_learner(RunConfig.from_dict(spec["config"]), task, executor, callbacks=[Record()])
    t0 = time.perf_counter()
    try:
        curve = learner.learn()
    except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        return {"failed": f"{type(exc).__name__}: {exc}", "curve": None}
    return {"failed": None, "curve": curve, "curve_rollouts": learner.curve_rollouts,
            "rollouts": learner.n_rollouts, "evals": [{k: e.get(k) for k in LANDING_KEYS} for e in evals],
            "wall_s": time.perf_counter() - t0}


def job_of(options: dict[str, Any], seed: int, task: Any = None) -> dict[str, Any]:
    """The job (:func:`job`) of parsed ``pi2 bench dog`` options (a JSON object: the first ``--algo``, its
    tuned setting, ``--mirror``, ``--trials``) for one seed."""
    algo = options["algo"][0] if options["algo"] != ["all"] else "pi2"
    setting = protocol.chosen_setting(protocol.load_tuned(Path(options["tuned"]), "dog"), algo)
    return job(algo, seed, setting, options["mirror"], options["trials"], task)


def run_one_of(options: dict[str, Any], seed: int, executor: Any, task: Any) -> dict[str, Any]:
    """The run of :func:`job_of` on ``executor`` (a ``--ros-executors`` run: bench/farm.py)."""
    return run_job(job_of(options, seed, task), executor, task)


class ProtocolRunner:
    """Runs dog jobs (:func:`job`) one after the other, each run's roll-outs spread over ``workers``
    pybullet processes."""

    def __init__(self, workers: int = 2) -> None:
        from functools import partial

        from pi2_ros.core.executors import PoolExecutor, SerialExecutor

        # the learner's copy: DMP, basis, R (roll-outs run in the executor's scenes)
        self.task = make_task("dog")
        self.executor = (PoolExecutor(partial(make_task, "dog"), n_workers=min(workers, 2)) if workers > 1
                         else SerialExecutor(self.task))

    def run_jobs(self, jobs: list[dict[str, Any]], quiet: bool = True) -> list[dict[str, Any]]:
        outs = []
        for spec in jobs:
            outs.append(run_job(spec, self.executor, self.task))
            if not quiet:
                o = outs[-1]
                final = "failed" if o["failed"] else f"{o['curve'][0]:.0f} -> {o['curve'][-1]:.0f}"
                print(f"  {spec['algo']} seed {spec['seed']}: {final}", file=sys.stderr, flush=True)
        return outs

    def close(self) -> None:
        self.executor.close()
        self.task.close()


def run_jobs(jobs: list[dict[str, Any]], workers: int = 2, quiet: bool = True) -> list[dict[str, Any]]:
    """Run dog jobs one after the other, each run's roll-outs over ``workers`` pybullet processes."""
    runner = ProtocolRunner(workers)
    try:
        return runner.run_jobs(jobs, quiet=quiet)
    finally:
        runner.close()


def realtime_factor(n: int = 5) -> dict[str, float]:
    """Wall time of a noiseless 2 s dog roll-out in this process (one core), and real time / wall time."""
    task = make_task("dog")
    theta = task.initial_theta()
    task.simulate(theta)  # builds the scene
    walls = []
    for _ in range(n):
        t0 = time.perf_counter()
        task.cost(task.simulate(theta))
        walls.append(time.perf_counter() - t0)
    task.close()
    med = float(np.median(walls))
    return {"rollout_s": task.rollout_duration, "wall_median_s": med, "wall_min_s": float(np.min(walls)),
            "realtime_factor": task.rollout_duration / med, "n": n}


def _landing(e: dict[str, Any], demo: dict[str, Any]) -> dict[str, Any]:
    return {
        "touchdown_x": e["touchdown_x"],
        "gain_m": e["touchdown_x"] - demo["touchdown_x"] if e["touchdown_x"] >= 0 else None,
        "hind_touchdown_x": e["hind_touchdown_x"] if e["hind_touchdown_x"] >= 0 else None,
        "feet_first": bool(e["feet_first"]),
        "upright_throughout": bool(e["min_up_z"] > np.cos(np.radians(60.0))),
        "trunk_contact": bool(e["trunk_contact"]),
        "floor_contact": bool(e["floor_contact"]),
        "beyond": bool(e["beyond"]),
        "across": bool(e["across"]),
        "final_nose_x": e["nose_x"],
    }


def summarise(jobs: list[dict[str, Any]], outs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per updater: final cost with its interval, the final policy's landing, speed; paired comparisons."""
    entries = []
    for algo in dict.fromkeys(j["algo"] for j in jobs):
        runs = [(j, o) for j, o in zip(jobs, outs, strict=True) if j["algo"] == algo]
        failed = [j["seed"] for j, o in runs if o["failed"]]
        if failed:
            raise RuntimeError(f"{algo} failed on seeds {failed}: {runs[0][1]['failed']}")
        curves = np.array([o["curve"] for _, o in runs])
        trials = np.array(runs[0][1]["curve_rollouts"])
        demo = runs[0][1]["evals"][0]
        landings = [_landing(o["evals"][-1], demo) for _, o in runs]
        gains = [x["gain_m"] for x in landings]
        entries.append({
            "algo": algo, "seeds": [j["seed"] for j, _ in runs], "setting": runs[0][0]["setting"],
            "final": mean_interval(curves[:, -1]), "final_costs": curves[:, -1].tolist(),
            "initial_cost": float(curves[0, 0]), "demonstration_landing": _landing(demo, demo),
            "gain_m": (mean_interval([g for g in gains if g is not None])
                       if sum(g is not None for g in gains) > 1 else None),
            "landed_beyond_gap_runs": sum(g is not None for g in gains),
            "across_runs": sum(x["across"] for x in landings),
            "beyond_but_not_clean_runs": sum(x["beyond"] and not x["across"] for x in landings),
            "per_run": [{"seed": j["seed"], "final_cost": float(o["curve"][-1]),
                         "trials_to_80pct_of_final": trials_to_fraction(np.array(o["curve"]), trials,
                                                                        o["curve"][-1]),
                         "across_at_trials": [int(t) for t, e in zip(trials, o["evals"], strict=True)
                                              if e["across"]],
                         "landing": x} for (j, o), x in zip(runs, landings, strict=True)],
            "curves": curves.tolist(), "curve_trials": trials.tolist(),
        })
    comparisons = []
    for i, a in enumerate(entries):
        for b in entries[i + 1:]:
            diff = paired_difference(a["final_costs"], b["final_costs"], (a["algo"], b["algo"]))
            comparisons.append({"a": a["algo"], "b": b["algo"], **diff})
    return {"entries": entries, "comparisons": comparisons}


def _plot(entries: list[dict[str, Any]], out: Path, mirror: bool) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for e in entries:
        curves, trials = np.array(e["curves"]), np.array(e["curve_trials"])
        # median and quartiles on a log scale: a run whose jump flips costs 10^5-10^6, and a mean +- std
        # band of such heavy-tailed costs says little about the typical run
        low, median, high = np.percentile(curves, [25, 50, 75], axis=0)
        (line,) = ax.plot(trials, median, label=f"{e['algo'].upper()} ({len(curves)} runs)")
        ax.fill_between(trials, low, high, color=line.get_color(), alpha=0.12)
    ax.axhline(entries[0]["initial_cost"], lw=0.8, color="k", ls=":", label="demonstration")
    ax.set_xlabel("number of roll-outs (trials)")
    ax.set_ylabel("cost of the noiseless roll-out")
    ax.set_yscale("log")
    ax.set_title(f"Dog jump, median and quartiles ({'mirrored' if mirror else 'independent'} exploration)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"dog_learning_curves_{'mirror' if mirror else 'no_mirror'}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _print(summary: dict[str, Any]) -> None:
    width = max(len(e["algo"]) for e in summary["entries"])
    for e in summary["entries"]:
        f, g = e["final"], e["gain_m"]
        gain = "-" if g is None else f"{g['mean']:+.3f} m [{g['low_95']:+.3f}, {g['high_95']:+.3f}]"
        interval = f"[{f['low_95']:.0f}, {f['high_95']:.0f}]"
        print(f"  {e['algo']:<{width}} final {f['mean']:.0f} +- {f['std']:.0f} {interval};"
              f" landing gain {gain} ({e['landed_beyond_gap_runs']}/{len(e['seeds'])} land beyond the gap);"
              f" across {e['across_runs']}/{len(e['seeds'])}")
    best = min(summary["entries"], key=lambda e: e["final"]["mean"])["algo"]
    verdicts = [f"vs {c['b'] if c['a'] == best else c['a']}: {c['verdict']}" for c in summary["comparisons"]
                if best in (c["a"], c["b"])]
    print(f"  lowest mean: {best}; paired over the same seeds: {', '.join(verdicts)}")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; print and (with --json) write the summary. 2 on bad options."""
    from pi2_ros.bench import farm

    try:
        tuned = protocol.load_tuned(args.tuned, "dog")
        algos = [a for a in protocol.updater_names(list(args.algo)) if a not in protocol.DOG_EXCLUDED]
        seeds = list(range(args.first_seed, args.first_seed + args.seeds))
        if len(seeds) < 2 or args.trials < protocol.ROLLOUTS:
            raise ValueError(f"need --seeds >= 2 (an interval needs two), --trials >= {protocol.ROLLOUTS}")
        protocol.check_seeds("dog", seeds)
        task = make_task("dog")
        jobs = [job(a, s, protocol.chosen_setting(tuned, a), args.mirror, args.trials, task)
                for a in algos for s in seeds]
        task.close()
    except ValueError as exc:
        print(f"pi2 bench dog: {exc}", file=sys.stderr)
        return 2
    rt = realtime_factor()
    outs, wall = farm.run_jobs(args, "dog", "pi2_ros.bench.dog:run_job", jobs, [{}] * len(jobs), run_jobs)
    try:
        summary = summarise(jobs, outs)
    except RuntimeError as exc:
        print(f"pi2 bench dog: {exc}", file=sys.stderr)
        return 1
    key = "mirror" if args.mirror else "no_mirror"
    print(f"dog, {key}, evaluation seeds {seeds[0]}-{seeds[-1]} ({len(jobs)} runs, {wall:.0f} s wall):")
    _print(summary)
    summary.update(protocol={"tuned": str(args.tuned), "evaluation_seeds": seeds,
                             "tuning_seeds": list(protocol.TUNING_SEEDS["dog"]), "trials": args.trials,
                             "excluded": protocol.DOG_EXCLUDED, "mirror": args.mirror, "wall_s": wall,
                             "workers": min(args.workers, 2)}, realtime=rt)
    if args.out is not None:
        summary["figure"] = str(_plot(summary["entries"], Path(args.out), args.mirror))
    if args.json is not None:
        data: dict[str, Any] = {}
        if args.json.exists():
            try:
                data = json.loads(args.json.read_text())
            except ValueError:
                data = {}
        data[key] = summary
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(data, indent=1))
        print(f"wrote {args.json}")
    return 0
