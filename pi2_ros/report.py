"""``pi2 report BAG [BAG ...] --out DIR``: learning curves, a summary table and the learned movements.

From each bag (several bags share one figure, for comparison):

- ``learning_curve.png``: the noiseless cost after every update (and before the first, computed from the
  recorded initial evaluation), with the spread (min..max, and median) of the roll-out costs each update
  used; log scale;
- ``summary.md``: one row per bag (run, task, algorithm, seed, updates, roll-outs, initial / final / best
  cost, wall time, final measurements), also printed;
- ``movement_<bag>.png`` (and with ``--video`` videos): the initial and the learned policy's movement, drawn
  by the task's own ``render`` hook (:class:`pi2_ros.tasks.TaskSpec`; the via-point arm: end-effector paths
  and the arm, the dog: rows of snapshots at the same times). A task without one, or a drawing that fails,
  gets a note (in the notes and summary.md) and the report goes on.

Movements are recomputed in process from the recorded theta (the simulators are deterministic).
matplotlib runs with the Agg backend (no display needed).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("paths", nargs="+", metavar="BAG", help="bag folders (one curve each)")
    parser.add_argument("--out", type=Path, required=True, help="directory for the figures and summary.md")
    parser.add_argument("--no-movement", action="store_true", help="skip the movement pictures / videos")
    parser.add_argument("--video", action="store_true", help="dog: also write a short video (slower)")


def _label(run: Any) -> str:
    return f"{run.path.name} ({run.run_info.algorithm}, seed {run.run_info.seed})"


def _theta(msg: Any, d: int, b: int) -> Any:
    import numpy as np

    return np.asarray(msg.theta, dtype=float).reshape(d, b)


def initial_cost(run: Any, task: Any) -> float:
    """Noiseless cost before the first update, from the recorded initial evaluation (NaN if missing)."""
    import numpy as np

    from pi2_ros.core.learner import rollout_total_costs

    found = run.accepted().get((0, -1))
    if found is None:
        return math.nan
    req, res = found
    cfg = task.dmp_config
    theta = _theta(req, cfg.n_dofs, cfg.n_bases)
    q = np.asarray(res.state_costs, dtype=float).reshape(1, -1)
    eps = np.zeros((1, cfg.n_steps, cfg.n_dofs, cfg.n_bases))
    phi = np.array([res.terminal_cost], dtype=float)
    r = np.asarray(task.control_weights(), dtype=float)
    cost = rollout_total_costs(theta, eps, q, phi, task.basis_vectors(), r)
    return float(cost[0])


def summary_row(run: Any, task: Any) -> dict[str, Any]:
    import numpy as np

    costs = [float(u.noiseless_cost) for u in run.updates]
    last = run.updates[-1] if run.updates else None
    measurements = dict(zip(last.measurement_names, map(float, last.measurement_values), strict=False)) \
        if last is not None else {}
    return {
        "bag": run.path.name,
        "run": run.run_info.run_id,
        "task": run.run_info.task,
        "algorithm": run.run_info.algorithm,
        "seed": int(run.run_info.seed),
        "updates": len(run.updates),
        "rollouts": int(last.rollouts_total) if last is not None else 0,
        "initial_cost": initial_cost(run, task),
        "final_cost": costs[-1] if costs else math.nan,
        "best_cost": float(np.min(costs)) if costs else math.nan,
        "wall_s": float(last.wall_time) if last is not None else math.nan,
        "measurements": measurements,
    }


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return "n/a" if math.isnan(x) else f"{x:.6g}"
    return str(x)


def summary_markdown(rows: list[dict[str, Any]], notes: list[str]) -> str:
    cols = ["bag", "run", "task", "algorithm", "seed", "updates", "rollouts", "initial_cost", "final_cost",
            "best_cost", "wall_s"]
    heads = ["bag", "run", "task", "algorithm", "seed", "updates", "roll-outs", "initial cost", "final cost",
             "best cost", "wall [s]", "final measurements"]
    lines = ["# PI2 training report", "", "| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in rows:
        meas = ", ".join(f"{k} {v:.4g}" for k, v in sorted(r["measurements"].items())[:6])
        lines.append("| " + " | ".join(_fmt(r[c]) for c in cols) + f" | {meas} |")
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


def plot_learning_curves(runs: list[Any], initial: list[float], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for run, c0 in zip(runs, initial, strict=True):
        x = np.array([int(u.update) + 1 for u in run.updates])
        y = np.array([float(u.noiseless_cost) for u in run.updates])
        if not math.isnan(c0):
            x, y = np.concatenate([[0], x]), np.concatenate([[c0], y])
        (line,) = ax.plot(x, y, lw=1.6, label=f"{_label(run)} noiseless")
        ux = np.array([int(u.update) for u in run.updates])  # the batch of update u ran with theta_u
        spread = [np.asarray(u.rollout_costs, dtype=float) for u in run.updates]
        ok = [i for i, s in enumerate(spread) if s.size]
        if ok:
            lo = np.array([spread[i].min() for i in ok])
            hi = np.array([spread[i].max() for i in ok])
            med = np.array([np.median(spread[i]) for i in ok])
            ax.fill_between(ux[ok], lo, hi, color=line.get_color(), alpha=0.18, lw=0,
                            label="roll-out costs (min..max)")
            ax.plot(ux[ok], med, color=line.get_color(), lw=0.8, ls="--", label="roll-out costs (median)")
    ax.set_yscale("log")
    ax.set_xlabel("update")
    ax.set_ylabel("cost")
    ax.set_title("learning curves")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    from pi2_ros.recording.reader import BagError
    from pi2_ros.recording.run import load_run
    from pi2_ros.tasks import make_task, task_spec

    try:
        runs = [load_run(p) for p in args.paths]
    except BagError as exc:
        print(f"pi2 report: {exc}", file=sys.stderr)
        return 1
    tasks, rows = [], []
    for r in runs:  # a configuration load_run checked; what the bag's numbers do to the task is named too
        try:
            tasks.append(make_task(r.config.task, r.config.task_params))
            rows.append(summary_row(r, tasks[-1]))
        except (ValueError, TypeError, KeyError, IndexError, ArithmeticError, MemoryError) as exc:
            print(f"pi2 report: {r.path}: its recorded run cannot be reported: {type(exc).__name__}: "
                  f"{' '.join(str(exc).split())}", file=sys.stderr)
            return 1
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    written = [plot_learning_curves(runs, [r["initial_cost"] for r in rows], out / "learning_curve.png")]
    if not args.no_movement:
        for r, task in zip(runs, tasks, strict=True):
            if not r.updates or (0, -1) not in r.accepted():
                notes.append(f"{r.path.name}: no movement picture (no recorded update or initial evaluation)")
                continue
            cfg = task.dmp_config
            thetas = {"initial": _theta(r.accepted()[(0, -1)][0], cfg.n_dofs, cfg.n_bases),
                      f"learned (update {int(r.updates[-1].update) + 1})":
                          _theta(r.updates[-1], cfg.n_dofs, cfg.n_bases)}
            try:
                spec = task_spec(r.config.task)
                files = spec.render_movement(task, thetas, out / f"movement_{r.path.name}", args.video)
                written += files
                if not files:
                    notes.append(f"{r.path.name}: task {r.config.task!r} draws no movement pictures")
            except Exception as exc:  # a drawing failure must not lose the rest of the report
                notes.append(f"{r.path.name}: movement picture failed: {type(exc).__name__}: {exc}")
            finally:
                close = getattr(task, "close", None)
                if close is not None:
                    close()
    text = summary_markdown(rows, notes)
    (out / "summary.md").write_text(text)
    written.append(out / "summary.md")
    print(text, end="")
    for n in notes:
        print(f"pi2 report: note: {n}", file=sys.stderr)
    print("pi2 report: wrote " + ", ".join(str(p) for p in written))
    return 0
