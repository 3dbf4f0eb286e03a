"""The comparison protocol of ``pi2 bench tune``, ``pi2 bench viapoint`` and ``pi2 bench dog``.

Every updater is tuned alike and reported on seeds no tuning run used:

* **Seeds.** Tuning runs use :data:`TUNING_SEEDS` (100-102); reported figures
  use :data:`EVALUATION_SEEDS` (0-9).  The two sets are disjoint (checked by :func:`check_seeds`).
* **Budget.** Every run gets the roll-outs of the paper's protocol, K + (updates - 1)(K - reuse) with K = 10,
  reuse 5 and 100 updates on the arm (505), 100 trials on the dog; a rule that reuses no roll-outs runs
  1 + ceil((budget - K) / K) updates of K (510 / 100).  Every updater gets the same number of settings
  (:data:`GRID_SIZE`: 12 on the arm, 4 on the dog) x the same tuning seeds, so the same number of tuning
  roll-outs.
* **Dimensions.** The exploration noise of every rule: its level ``sigma_factor`` x the task's scale
  (:func:`task_scale`) -- sigma0 for the rules that adapt their own covariance (CMA-ES, PI^BB, PI2-CMA) --,
  its schedule, and the noise kind where the rule allows several (PI2: the paper's most-active-basis noise
  or episodic Gaussian noise; the likelihood-ratio gradients need noise on every parameter, so they run
  episodic Gaussian noise); plus the rule's own rate (learning rate, decay of the adapted covariance).
  :func:`grid` lists each rule's settings.
* **Choice, by successive halving.** Every setting runs on the first tuning seed; the :data:`FINALISTS`
  settings with the lowest final cost there run on the other tuning seeds too, and the finalist with the
  lowest mean final cost over all tuning seeds is chosen (a failed run counts as +inf; ties go to the first
  in the grid).  Per updater that is GRID_SIZE + FINALISTS x (tuning seeds - 1) runs: 12 + 4 x 2 = 20 on
  the arm, 4 + 2 x 1 = 6 on the dog.

A setting is plain data (JSON): ``{"noise", "sigma_factor", "schedule", "decay", "floor", "reuse",
"params"}``; :func:`run_config` turns (task, updater, setting, seed) into the run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "BUDGET",
    "DOG_SCALE",
    "EVALUATION_SEEDS",
    "GRID_SIZE",
    "OWN_EXPLORATION",
    "TUNING_SEEDS",
    "VARIANTS",
    "check_seeds",
    "choose",
    "chosen_setting",
    "finalists",
    "grid",
    "load_tuned",
    "n_updates",
    "run_config",
    "runs_per_updater",
    "task_scale",
    "updater_names",
    "updater_of",
]

#: Seeds of the tuning runs and of the reported runs, per task.
TUNING_SEEDS: dict[str, tuple[int, ...]] = {"viapoint": (100, 101, 102), "dog": (100, 101)}
EVALUATION_SEEDS: tuple[int, ...] = tuple(range(10))
#: Roll-outs per run (K = 10, then 5 reused + 5 new: the PI2 protocol of the paper).
BUDGET: dict[str, int] = {"viapoint": 10 + 99 * 5, "dog": 100}
ROLLOUTS = 10
#: Settings per updater in the tuning grid (the same for every updater: the same tuning budget).
GRID_SIZE: dict[str, int] = {"viapoint": 12, "dog": 4}
#: The dog's exploration scale (docs/dog.md): std on thigh and calf, on the hip abduction joints [theta
#: units]; what ``sigma_factor`` multiplies.
DOG_SCALE: dict[str, float] = {"sigma": 1000.0, "hip_sigma": 100.0}
#: Order of the updaters in tables and legends (others follow alphabetically).
ORDER = ("pi2", "reinforce", "gpomdp", "reinforce_kc", "enac", "pi2_cma", "pibb", "cmaes", "cmaes_sep")
#: Settings of the grid that go on from the first tuning seed to the others.
FINALISTS: dict[str, int] = {"viapoint": 4, "dog": 2}
#: Updaters that sample their own noise (sigma is their sigma0; the run's exploration model is unused).
OWN_EXPLORATION = ("cmaes", "cmaes_sep", "pibb", "pi2_cma")
GRADIENT = ("reinforce", "gpomdp", "reinforce_kc", "enac")
#: Ablations of REINFORCE-KC (docs/benchmarks.md), tuned and run only when named in ``--algo``: a name, the
#: updater it runs and the keywords that change it.  reinforce_trust: REINFORCE with REINFORCE-KC's trust
#: region and without the known control cost; reinforce_kc_no_trust: REINFORCE-KC without its trust region.
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "reinforce_trust": ("reinforce", {"trust": 2.0}),
    "reinforce_kc_no_trust": ("reinforce_kc", {"trust": None}),
}
#: Exploration levels of the likelihood-ratio gradients' arm grid (x the task's scale, episodic noise).
GRADIENT_LEVELS = (0.25, 1.0)
#: Updaters the dog is not tuned or run with, and why.
DOG_EXCLUDED = {
    "enac": "its regression is determined only after 301 roll-outs (6 free DOFs x 50 bases + 1 with the "
    "mirror coupling; 601 without), so within the dog's 100 trials it never steps",
}


def check_seeds(task: str, seeds: list[int] | tuple[int, ...]) -> None:
    """Raise ValueError if any reported seed was a tuning seed of ``task``."""
    used = sorted(set(seeds) & set(TUNING_SEEDS[task]))
    if used:
        raise ValueError(f"seeds {used} are tuning seeds of {task}: report on seeds no tuning run used")


def _setting(noise: str | None, sigma_factor: float, schedule: str = "linear", floor: float = 0.5,
             decay: float = 0.99, reuse: int = 0, shape: str = "uniform", params: dict[str, Any] | None = None
             ) -> dict[str, Any]:
    """A grid entry: exploration (noise kind, level, its shape over the DOFs, schedule), roll-out reuse,
    updater keywords."""
    return {"noise": noise, "sigma_factor": sigma_factor, "shape": shape, "schedule": schedule,
            "floor": floor, "decay": decay, "reuse": reuse, "params": dict(params or {})}


SHAPES = ("uniform", "parameters")


def _rates(center: float, n: int = 6) -> list[float]:
    """n values (learning rates, levels) a factor of 3 apart, the 3rd from the bottom at ``center`` (2
    significant digits)."""
    return [float(f"{center * 3.0 ** (i - 2):.2g}") for i in range(n)]


def _by_dofs(n_dofs: int, at_2: float, at_10: float, at_50: float) -> float:
    """A grid's centre for ``n_dofs``, log-interpolated between its values at 2, 10 and 50 DOF."""
    return float(np.exp(np.interp(np.log(n_dofs), np.log([2, 10, 50]), np.log([at_2, at_10, at_50]))))


# Where each grid is centred, per DOF count: set from the tuning seeds (never the reported ones) so that
# every choice lies inside its grid. Centred alike for every DOF count, the best setting lies at an end for
# CMA-ES's sigma0 at 2 and 50 DOF, eNAC's rate at 10 and 50, PI^BB's sigma0 at 2 and PI2's level at 50; the
# grid's size, the budget, is the same either way.


def _viapoint_rate_center(algo: str, n_dofs: int, level: float = 1.0) -> float:
    # REINFORCE / GPOMDP steps scale like 1 / (cost curvature), which falls with d; eNAC steps along
    # sigma^2 x the gradient (the natural gradient for the Fisher matrix I / sigma^2), so its rate is
    # centred at 1 / level^2 of the level-1 centre
    if algo == "enac":
        return _by_dofs(n_dofs, 0.03, 0.03 / 9, 0.03 / 27) / level**2
    return _by_dofs(n_dofs, 0.3, 0.1, 0.03)


def _cma_sigma0s(n_dofs: int) -> list[float]:
    """CMA-ES's six sigma0 levels, a factor 3 apart: 0.27-66 x the task's scale at 2 DOF, 0.03-7.3 at 10,
    0.0033-0.81 at 50."""
    return _rates(_by_dofs(n_dofs, 0.03 * 3**4, 0.03 * 3**2, 0.03))


def _pi2_levels(n_dofs: int) -> tuple[float, ...]:
    """PI2's three noise levels: 0.5 / 0.7 / 1.0 x the task's scale; one step down at 50 DOF."""
    levels = (0.35, 0.5, 0.7, 1.0)
    first = round(float(np.interp(np.log(n_dofs), np.log([2, 10, 50]), [1, 1, 0])))
    return levels[first:first + 3]


def _adapting_levels(algo: str, n_dofs: int) -> tuple[float, ...]:
    """sigma0 levels of PI^BB and PI2-CMA: 0.25 / 1 / 4 x the task's scale; PI^BB's 1 / 4 / 16 at 2 DOF."""
    centre = _by_dofs(n_dofs, 4.0, 1.0, 1.0) if algo == "pibb" else 1.0
    return tuple(float(f"{centre * f:.2g}") for f in (0.25, 1.0, 4.0))


def grid(task: str, algo: str, n_dofs: int) -> list[dict[str, Any]]:
    """The tuning grid of ``algo`` on ``task`` (:data:`GRID_SIZE` settings; module docstring)."""
    if algo in VARIANTS:
        base, changes = VARIANTS[algo]
        return [{**s, "params": {**s["params"], **changes}} for s in grid(task, base, n_dofs)]
    if task == "viapoint":
        out = _viapoint_grid(algo, n_dofs)
    elif task == "dog":
        out = _dog_grid(algo)
    else:
        raise ValueError(f"no tuning grid for task {task!r}")
    if len(out) != GRID_SIZE[task]:
        raise AssertionError(f"{algo} on {task}: {len(out)} settings, the protocol gives {GRID_SIZE[task]}")
    return out


def _viapoint_grid(algo: str, n_dofs: int) -> list[dict[str, Any]]:
    if algo == "pi2":
        return [_setting(noise, f, shape=shape, reuse=5) for noise in ("most_active", "gaussian_episodic")
                for f in _pi2_levels(n_dofs) for shape in SHAPES]
    if algo in GRADIENT:
        # their exploration level is tuned (the likelihood ratio's precision and, for REINFORCE-KC, its trust
        # region scale with it); the shape is "uniform", the lower of the two where they differed most
        # (eNAC at 10 DOF, 12 % on the first tuning seed with level 1)
        return [_setting("gaussian_episodic", level, shape="uniform", floor=0.1,
                         params={"learning_rate": lr})
                for level in GRADIENT_LEVELS for lr in _rates(_viapoint_rate_center(algo, n_dofs, level))]
    if algo in ("cmaes", "cmaes_sep"):
        return [_setting(None, f, shape=shape) for f in _cma_sigma0s(n_dofs) for shape in SHAPES]
    if algo in ("pibb", "pi2_cma"):
        reuse = 5 if algo == "pi2_cma" else 0
        return [_setting(None, f, reuse=reuse, shape=shape, params={"cov_rate": 0.01, "decay": d})
                for f in _adapting_levels(algo, n_dofs) for d in (0.97, 1.0) for shape in SHAPES]
    raise ValueError(f"no via-point tuning grid for updater {algo!r}")


def _dog_grid(algo: str) -> list[dict[str, Any]]:
    if algo in DOG_EXCLUDED:
        raise ValueError(f"{algo} is not run on the dog: {DOG_EXCLUDED[algo]}")
    if algo == "pi2":
        return [_setting("most_active", f, schedule="exponential", decay=d, floor=0.0, reuse=5)
                for f in (0.5, 1.0) for d in (0.85, 0.95)]
    if algo in GRADIENT:
        return [_setting("gaussian_episodic", 1.0, schedule="exponential", decay=0.85, floor=0.0,
                         params={"learning_rate": lr}) for lr in (0.1, 0.3, 1.0, 3.0)]
    if algo in ("cmaes", "cmaes_sep"):
        return [_setting(None, f) for f in (0.25, 0.5, 1.0, 2.0)]
    if algo in ("pibb", "pi2_cma"):
        reuse = 5 if algo == "pi2_cma" else 0
        return [_setting(None, f, reuse=reuse, params={"cov_rate": 0.01, "decay": d})
                for f in (0.5, 1.0) for d in (0.9, 1.0)]
    raise ValueError(f"no dog tuning grid for updater {algo!r}")


def finalists(task: str, first_seed_costs: list[float]) -> list[int]:
    """Indices (grid order) of the :data:`FINALISTS` settings lowest on the first tuning seed."""
    costs = [c if math.isfinite(c) else math.inf for c in first_seed_costs]
    order = sorted(range(len(costs)), key=lambda i: (costs[i], i))
    return sorted(order[: FINALISTS[task]])


def choose(scores: dict[int, list[float]]) -> int:
    """Index of the finalist with the lowest mean final cost over the tuning seeds (non-finite = +inf).

    Args:
        scores: grid index -> the final costs of that setting on every tuning seed (the finalists).
    """
    means = {i: float(np.mean(s)) if np.all(np.isfinite(s)) else math.inf for i, s in scores.items()}
    return min(means, key=lambda i: (means[i], i))


def runs_per_updater(task: str) -> int:
    """Tuning runs every updater gets: the grid on the first seed, the finalists on the others."""
    return GRID_SIZE[task] + FINALISTS[task] * (len(TUNING_SEEDS[task]) - 1)


#: The via-point arm's exploration scale by DOF count [theta units]: the noise level the first PI2 sweep
#: of docs/core.md settled on; the grids' levels multiply it.
VIAPOINT_SCALE: dict[int, float] = {2: 20.0, 10: 15.0, 50: 10.0}


def recommended_sigma(n_dofs: int) -> float:
    """:data:`VIAPOINT_SCALE`, interpolated in log(d) between (and held beyond) its DOF counts."""
    ds = sorted(VIAPOINT_SCALE)
    return float(np.interp(np.log(n_dofs), np.log(ds), [VIAPOINT_SCALE[d] for d in ds]))


def task_scale(task: str, task_obj: Any, shape: str = "uniform") -> np.ndarray:
    """The exploration scale of a task, (D,) [theta units]: what ``sigma_factor`` multiplies.

    Via-point arm: :func:`viapoint_scale` (d) for every DOF (``shape`` "uniform"), or shared
    out over the DOFs in proportion to the RMS of each DOF's initial parameters, with the same mean
    ("parameters": a joint that moves twice as far has parameters twice as large and explores twice as
    much).  Dog: 1000 on thigh and calf, 100 on the hip abduction joints (docs/dog.md; one shape).
    """
    if task == "viapoint":
        rms = np.sqrt(np.mean(np.asarray(task_obj.initial_theta(), dtype=float) ** 2, axis=1))
        if shape == "uniform" or not rms.mean() > 0:
            return np.full(len(rms), recommended_sigma(len(rms)))
        if shape != "parameters":
            raise ValueError(f"unknown exploration shape {shape!r}; choose from {SHAPES}")
        return recommended_sigma(len(rms)) * rms / rms.mean()
    if task == "dog":
        return np.tile([DOG_SCALE["hip_sigma"], DOG_SCALE["sigma"], DOG_SCALE["sigma"]], 4)
    raise ValueError(f"no exploration scale for task {task!r}")


def updater_names(names: list[str]) -> list[str]:
    """The registered updaters ``names`` (``["all"]``: every one; :data:`VARIANTS` only by name) in
    :data:`ORDER`; ValueError naming the unknown ones."""
    from pi2_ros.core.updaters import UPDATERS

    if names == ["all"]:
        names = list(UPDATERS)
    unknown = [n for n in names if n not in UPDATERS and n not in VARIANTS]
    if unknown:
        raise ValueError(f"unknown --algo {unknown}; registered: {', '.join(sorted(UPDATERS))}; "
                         f"ablations: {', '.join(VARIANTS)}")
    return sorted(names, key=lambda a: (ORDER.index(a) if a in ORDER else len(ORDER), a))


def updater_of(algo: str) -> str:
    """The registered updater an ``--algo`` name runs: itself, or the one a :data:`VARIANTS` entry changes."""
    return VARIANTS[algo][0] if algo in VARIANTS else algo


def load_tuned(path: Path, task: str) -> dict[str, Any]:
    """The ``task`` section of a ``pi2 bench tune`` file; ValueError naming the file if unusable."""
    try:
        data = json.loads(Path(path).read_text())
        return data[task]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: no {task} settings ({exc}); run `pi2 bench tune --task {task}`") from None


def chosen_setting(tuned: dict[str, Any], algo: str, n_dofs: int | None = None) -> dict[str, Any]:
    """The setting the tuning chose for ``algo`` (at ``n_dofs`` on the arm)."""
    table = tuned["results"] if n_dofs is None else tuned["results"].get(str(n_dofs), {})
    if algo not in table:
        where = "" if n_dofs is None else f" at {n_dofs} DOF"
        raise ValueError(f"the tuned settings have no {algo}{where}; run `pi2 bench tune` for it")
    return table[algo]["chosen"]


def n_updates(task: str, reuse: int, budget: int | None = None) -> int:
    """Updates that spend the task's roll-out budget: K first, then K - reuse new ones per update."""
    budget = BUDGET[task] if budget is None else budget
    return 1 + math.ceil((budget - ROLLOUTS) / (ROLLOUTS - reuse))


def run_config(task: str, task_params: dict[str, Any], algo: str, setting: dict[str, Any], seed: int,
               task_obj: Any, coupling: tuple[list[int], list[float]] | None = None,
               budget: int | None = None) -> Any:
    """The :class:`~pi2_ros.config.RunConfig` of one protocol run.

    Args:
        task, task_params: the task; algo: updater name; setting: a grid entry; seed: the run's seed.
        task_obj: the task built from them (its scale, :func:`task_scale`, and samples per roll-out);
        coupling: (source, sign) of a DOF coupling (the dog's mirror) or None; budget: roll-outs (default
            :data:`BUDGET`).
    """
    scale = task_scale(task, task_obj, setting.get("shape", "uniform"))
    n_steps = task_obj.dmp_config.n_steps
    from pi2_ros.config import RunConfig
    from pi2_ros.core.exploration import ExplorationConfig
    from pi2_ros.core.learner import LearnerConfig

    sigma = [float(v) for v in setting["sigma_factor"] * np.asarray(scale, dtype=float)]
    reuse = int(setting["reuse"])
    updates = n_updates(task, reuse, budget)
    params = dict(setting["params"])
    if algo in OWN_EXPLORATION:
        params.update(sigma=sigma, n_steps=int(n_steps))
    source, sign = coupling if coupling is not None else (None, None)
    return RunConfig(
        task=task,
        task_params=dict(task_params),
        algorithm=updater_of(algo),
        algorithm_params=params,
        exploration=ExplorationConfig(
            kind=setting["noise"] or "most_active",
            sigma=sigma,
            schedule=setting["schedule"],
            decay=float(setting["decay"]),
            floor=float(setting["floor"]),
            n_updates=updates,
            coupled_to=source,
            coupling_sign=sign,
        ),
        learner=LearnerConfig(
            n_updates=updates,
            n_rollouts=ROLLOUTS,
            n_reuse=reuse,
            n_new=ROLLOUTS - reuse if reuse > 0 else None,
            run_id=f"{task}-{algo}-seed{seed}",
        ),
        seed=int(seed),
    )
