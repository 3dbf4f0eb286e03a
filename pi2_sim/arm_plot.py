"""Pictures of the via-point arm's movements: end-effector paths, the arm drawn stroboscopically.

The via-point task's ``render`` hook (pi2_sim/tasks.py), which ``pi2 report`` calls.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pi2_sim.viapoint import ViaPointTask, end_effector, joint_positions


def movement_pictures(task: ViaPointTask, thetas: Mapping[str, np.ndarray], stem: Path,
                      video: bool = False) -> list[Path]:
    """One PNG: every policy's end-effector path (the first dashed), the last one's arm every 10 % of the
    movement, and the via-point. ``thetas``: label -> theta (n_dofs, n_bases). No video."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = task.dmp_config
    paths = {}
    for label, theta in thetas.items():
        states = task.simulate(np.broadcast_to(theta, (cfg.n_steps, cfg.n_dofs, cfg.n_bases)))
        paths[label] = task.trajectory(states)
    fig, ax = plt.subplots(figsize=(5, 5))
    last = list(paths.values())[-1]
    for i in range(0, len(last), max(1, len(last) // 10)):
        pts = joint_positions(last[i])
        ax.plot(pts[:, 0], pts[:, 1], color="0.65", lw=0.8)
    for k, (label, y) in enumerate(paths.items()):
        ee = end_effector(y)
        ax.plot(ee[:, 0], ee[:, 1], "k--" if k == 0 else "-", label=label)
    ax.plot(*task.config.via_point, "r*", ms=12, label="via-point")
    ax.plot(*end_effector(last)[task.via_index], "bo", ms=4)
    ax.set_aspect("equal")
    ax.set_title(f"{cfg.n_dofs}-DOF arm: {stem.name}")
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    path = stem.with_name(stem.name + ".png")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]
