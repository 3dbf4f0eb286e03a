"""``pi2 report BAG [BAG ...] --out DIR``: learning curves, a summary table and the learned movements.

From each bag (several bags share one figure, for comparison):

- ``learning_curve.png``: the noiseless cost after every update (and before the first, computed from the
  recorded initial evaluation), with the spread (min..max, and median) of the roll-out costs each update
  used; log scale;
- ``summary.md``: one row per bag (run, task, algorithm, seed, updates, roll-outs, initial / final / best
  cost, wall time, final measurements), also printed;
- for the via-point arm ``movement_<bag>.png``: end-effector path of the initial and the learned policy with
  the learned arm drawn stroboscopically (kinematics from :mod:`pi2_sim.viapoint`); for the dog
  ``dog_<bag>.png``, the initial and the learned jump as two rows of snapshots at the same times
  (:func:`pi2_sim.render.render_dog_strip`), and with ``--video`` one MP4 each (``render_video``). When a
  drawing module is missing in this build the report says so (in its notes and summary.md) and goes on.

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


def _rollout_states(task: Any, theta: Any) -> Any:
    import numpy as np

    cfg = task.dmp_config
    return task.simulate(np.broadcast_to(theta, (cfg.n_steps, cfg.n_dofs, cfg.n_bases)))


def plot_viapoint_movement(run: Any, task: Any, path: Path) -> Path:
    """Initial vs learned end-effector path, the learned arm drawn stroboscopically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pi2_sim.viapoint import end_effector, joint_positions

    cfg = task.dmp_config
    first = run.accepted()[(0, -1)][0]
    y0 = task.trajectory(_rollout_states(task, _theta(first, cfg.n_dofs, cfg.n_bases)))
    y1 = task.trajectory(_rollout_states(task, _theta(run.updates[-1], cfg.n_dofs, cfg.n_bases)))
    ee0, ee1 = end_effector(y0), end_effector(y1)
    fig, ax = plt.subplots(figsize=(5, 5))
    for i in range(0, len(y1), max(1, len(y1) // 10)):
        pts = joint_positions(y1[i])
        ax.plot(pts[:, 0], pts[:, 1], color="0.65", lw=0.8)
    ax.plot(ee0[:, 0], ee0[:, 1], "k--", label="initial")
    ax.plot(ee1[:, 0], ee1[:, 1], "b-", label=f"learned (update {int(run.updates[-1].update) + 1})")
    via = getattr(getattr(task, "config", None), "via_point", None)
    if via is not None:
        ax.plot(*via, "r*", ms=12, label="via-point")
        ax.plot(*ee1[task.via_index], "bo", ms=4)
    ax.set_aspect("equal")
    ax.set_title(f"{cfg.n_dofs}-DOF arm: {run.path.name}")
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def dog_movement(run: Any, task: Any, out: Path, video: bool, notes: list[str]) -> list[Path]:
    """Initial and learned jump with pi2_sim.render's strip/video functions (if this build has them)."""
    try:
        from pi2_sim import render
    except ImportError as exc:
        notes.append(f"{run.path.name}: no dog pictures: pi2_sim.render is not available in this build "
                     f"({exc})")
        return []
    cfg = task.dmp_config
    first = run.accepted()[(0, -1)][0]
    thetas = {"initial": _theta(first, cfg.n_dofs, cfg.n_bases),
              "learned": _theta(run.updates[-1], cfg.n_dofs, cfg.n_bases)}
    written: list[Path] = []
    pair = getattr(render, "render_dog_strip", None)
    strip = getattr(render, "render_strip", None)
    vid = getattr(render, "render_video", None)
    try:
        if pair is not None:  # one figure: initial and learned rows at the same times (paper Fig. 3)
            p = out / f"dog_{run.path.name}.png"
            pair(thetas["initial"], thetas["learned"], p, labels=("initial", "learned"), task=task)
            written.append(p)
        elif strip is not None:
            for name, theta in thetas.items():
                p = out / f"dog_{run.path.name}_{name}.png"
                strip(task, theta, p)
                written.append(p)
        else:
            notes.append(f"{run.path.name}: pi2_sim.render has no strip function; no dog picture")
        if video:
            if vid is None:
                notes.append(f"{run.path.name}: pi2_sim.render has no render_video; no dog video")
            else:
                for name, theta in thetas.items():
                    p = out / f"dog_{run.path.name}_{name}.mp4"
                    vid(task, theta, p)
                    written.append(p)
    except Exception as exc:  # a drawing failure must not lose the rest of the report
        notes.append(f"{run.path.name}: dog picture failed: {type(exc).__name__}: {exc}")
    return written


def run(args: argparse.Namespace) -> int:
    from pi2_ros.recording.reader import BagError
    from pi2_ros.recording.run import load_run
    from pi2_sim.tasks import make_task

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
            try:
                if r.config.task == "viapoint":
                    written.append(plot_viapoint_movement(r, task, out / f"movement_{r.path.name}.png"))
                elif r.config.task == "dog":
                    written += dog_movement(r, task, out, args.video, notes)
                else:
                    notes.append(f"{r.path.name}: no movement picture for task {r.config.task!r}")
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
