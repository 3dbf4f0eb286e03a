"""The run definition: one typed :class:`RunConfig`, every default once, and :func:`resolve`.

Every way to start a run builds it here from the same inputs -- a task name, an updater name and the
settings the user gave (:data:`SETTINGS` names them; they are the learner node's parameters, the keys of
its params files, and what ``pi2 train`` and ``pi2 bench`` pass on):

1. the generic defaults (:data:`SETTINGS`, taken from the core's dataclasses),
2. under the task's recommended settings for this updater and DOF count (its registration's data file,
   :mod:`pi2_ros.recommended`),
3. under the user's settings,
4. then what the updater needs: no reused roll-outs for an updater that cannot use them
   (``Updater.accepts_reuse``), the task's ``n_steps`` and an initial ``sigma`` (``sigma_factor`` x the
   run's exploration sigma) for an updater that takes them (CMA-ES, PI2-CMA, PI^BB).

The result is recorded with the run (its RunInfo) and built into the core
:class:`~pi2_ros.core.learner.Learner` by :func:`build_learner`, so the same inputs give the same run
in-process and over ROS. ROS-free.
"""

from __future__ import annotations

import dataclasses
import inspect
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import yaml

from pi2_ros.core.exploration import ExplorationConfig, make_exploration
from pi2_ros.core.learner import Callback, Learner, LearnerConfig, LearnerState
from pi2_ros.core.task import Executor, Task
from pi2_ros.core.updaters import UPDATERS, make_updater

__all__ = [
    "DEFAULT_ALGORITHM", "DEFAULT_TASK", "SETTINGS", "RunConfig", "SettingError", "build_learner", "resolve",
]

_E = ExplorationConfig()
_L = LearnerConfig()

DEFAULT_TASK = "viapoint"
DEFAULT_ALGORITHM = "pi2"

#: Every run setting a user may give, with its generic default (used when neither the user nor the task's
#: recommendation sets it). ``n_new`` 0: n_rollouts - n_reuse; ``coupling`` "": every DOF explores on its
#: own; ``run_id`` "": a fresh unique id.
SETTINGS: dict[str, Any] = {
    "task_params": {},
    "algorithm_params": {},
    "seed": 0,
    "run_id": "",
    "n_updates": _L.n_updates,
    "n_rollouts": _L.n_rollouts,
    "n_reuse": _L.n_reuse,
    "n_new": 0,
    "exploration": _E.kind,
    "sigma": _E.sigma,
    "schedule": _E.schedule,
    "decay": _E.decay,
    "floor": _E.floor,
    "coupling": "",
    "return_trajectories": _L.keep_trajectories,
}


class SettingError(ValueError):
    """A run that cannot be resolved; ``setting`` names the setting (or "task" / "algorithm") at fault."""

    def __init__(self, setting: str, message: str) -> None:
        super().__init__(message)
        self.setting = setting


@dataclass
class RunConfig:
    """A training run, resolved (what :func:`resolve` returns and a bag's RunInfo records).

    Attributes:
        task: task name (:mod:`pi2_ros.tasks`); task_params: its keyword parameters.
        algorithm: updater name (:data:`pi2_ros.core.updaters.UPDATERS`); algorithm_params: its keywords.
        exploration: noise model; learner: roll-out budget (its ``run_id`` names the run).
        seed: seeds the run's only random generator (numpy PCG64).
    """

    task: str = DEFAULT_TASK
    task_params: dict[str, Any] = field(default_factory=dict)
    algorithm: str = DEFAULT_ALGORITHM
    algorithm_params: dict[str, Any] = field(default_factory=dict)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ValueError naming them."""
        data = dict(data)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"RunConfig: unknown keys {sorted(unknown)}")
        try:
            if isinstance(data.get("exploration"), dict):
                data["exploration"] = ExplorationConfig(**data["exploration"])
            if isinstance(data.get("learner"), dict):
                data["learner"] = LearnerConfig(**data["learner"])
        except TypeError as exc:
            raise ValueError(f"RunConfig: {exc}") from exc
        return cls(**data)

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)

    @classmethod
    def from_yaml(cls, text: str) -> RunConfig:
        return cls.from_dict(yaml.safe_load(text) or {})


def resolve(
    task: str | None = None, algorithm: str | None = None, overrides: Mapping[str, Any] | None = None
) -> RunConfig:
    """The run of ``task`` learned by ``algorithm`` with the user's settings ``overrides``.

    Args:
        task: a registered task's name (None: :data:`DEFAULT_TASK`).
        algorithm: a registered updater's name (None: :data:`DEFAULT_ALGORITHM`).
        overrides: settings the user gave, by :data:`SETTINGS` name; a name absent means "recommended".

    Raises:
        SettingError: an unknown task, updater or setting, a setting the updater cannot run with (n_reuse > 0
            for an updater that cannot reuse roll-outs), a bad roll-out budget, or task parameters the task
            does not accept; ``setting`` and the message name what is wrong.
    """
    from pi2_ros.tasks import make_task, recommended, task_spec

    given = dict(overrides or {})
    unknown = set(given) - set(SETTINGS)
    if unknown:
        raise SettingError(sorted(unknown)[0], f"unknown run settings {sorted(unknown)}; known: "
                                               f"{', '.join(sorted(SETTINGS))}")
    task = task or DEFAULT_TASK
    algorithm = algorithm or DEFAULT_ALGORITHM
    if algorithm not in UPDATERS:
        raise SettingError("algorithm", f"unknown updater {algorithm!r}; registered: "
                                        f"{', '.join(sorted(UPDATERS))}")
    try:
        task_spec(task)
    except ValueError as exc:
        raise SettingError("task", str(exc)) from exc
    task_params = dict(given.get("task_params") or {})
    try:
        built = make_task(task, task_params)
    except ValueError as exc:
        raise SettingError("task_params", str(exc)) from exc
    n_dofs, n_steps = built.dmp_config.n_dofs, built.dmp_config.n_steps
    tips = recommended(task, algorithm, n_dofs)
    unknown = set(tips) - set(SETTINGS)
    if unknown:
        raise SettingError("task", f"task {task!r} recommends unknown settings {sorted(unknown)}")
    s = {**SETTINGS, **tips, **given}
    s["algorithm_params"] = {**dict(tips.get("algorithm_params") or {}),
                             **dict(given.get("algorithm_params") or {})}

    updater = UPDATERS[algorithm]
    if not getattr(updater, "accepts_reuse", True):
        if int(given.get("n_reuse") or 0) > 0:
            raise SettingError("n_reuse", f"updater {algorithm!r} cannot reuse roll-outs: n_reuse must be 0, "
                                          f"got {given['n_reuse']}")
        s["n_reuse"] = 0
    sigma = _sigma(s["sigma"])
    s["algorithm_params"] = _updater_keywords(algorithm, s["algorithm_params"], n_steps, sigma)

    exploration = ExplorationConfig(kind=s["exploration"], sigma=sigma, schedule=s["schedule"],
                                    decay=float(s["decay"]), floor=float(s["floor"]),
                                    n_updates=int(s["n_updates"]))
    if s["coupling"]:
        offered = built.exploration_couplings()
        if s["coupling"] not in offered:
            raise SettingError("coupling", f"coupling {s['coupling']!r}: task {task!r} offers "
                                           f"{', '.join(sorted(offered)) or 'no couplings'}")
        source, sign = offered[s["coupling"]]
        exploration = dataclasses.replace(exploration, coupled_to=list(source), coupling_sign=list(sign))
    k, reuse, new = int(s["n_rollouts"]), int(s["n_reuse"]), int(s["n_new"])
    if reuse > k:
        raise SettingError("n_reuse", f"n_reuse = {reuse} must not exceed n_rollouts = {k}")
    if reuse == k and new == 0:
        raise SettingError("n_new", "n_new must be > 0 when n_reuse == n_rollouts (no new roll-outs)")
    try:
        learner = LearnerConfig(
            n_updates=int(s["n_updates"]), n_rollouts=k, n_reuse=reuse, n_new=new or None,
            run_id=s["run_id"] or f"run-{uuid.uuid4().hex[:12]}",
            keep_trajectories=bool(s["return_trajectories"]),
        )
    except ValueError as exc:
        raise SettingError("n_rollouts",
                           f"roll-out budget (n_rollouts, n_reuse, n_new, n_updates): {exc}") from exc
    return RunConfig(task=task, task_params=task_params, algorithm=algorithm,
                     algorithm_params=s["algorithm_params"], exploration=exploration, learner=learner,
                     seed=int(s["seed"]))


def _sigma(value: Any) -> float | list[float]:
    """One std for every DOF (a number, or a list of one) or one per DOF."""
    if isinstance(value, (list, tuple)):
        values = [float(v) for v in value]
        return values[0] if len(values) == 1 else values
    return float(value)


def _updater_keywords(algorithm: str, params: dict[str, Any], n_steps: int,
                      sigma: float | list[float]) -> dict[str, Any]:
    """``params`` with what the updater needs from the run: ``n_steps`` and ``sigma`` if it takes them."""
    params = dict(params)
    factor = params.pop("sigma_factor", None)
    takes = inspect.signature(UPDATERS[algorithm]).parameters
    if "n_steps" in takes and "n_steps" not in params:
        params["n_steps"] = n_steps
    if "sigma" in takes and "sigma" not in params:
        f = 1.0 if factor is None else float(factor)
        params["sigma"] = [f * v for v in sigma] if isinstance(sigma, list) else f * sigma
    elif factor is not None and "sigma" not in takes:
        raise SettingError("algorithm_params",
                           f"updater {algorithm!r} has no initial sigma: sigma_factor does not apply")
    return params


def build_learner(
    config: RunConfig,
    task: Task,
    executor: Executor,
    callbacks: Sequence[Callback] = (),
    state: LearnerState | None = None,
) -> Learner:
    """The core learner of ``config`` for ``task`` (built by the caller from config.task/task_params)."""
    exploration = make_exploration(config.exploration, task.activations(), task.dmp_config.n_dofs)
    updater = make_updater(config.algorithm, **config.algorithm_params)
    return Learner(
        task=task,
        executor=executor,
        updater=updater,
        exploration=exploration,
        config=config.learner,
        rng=config.seed,
        callbacks=callbacks,
        state=state,
    )
