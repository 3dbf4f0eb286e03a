"""One typed configuration object for a training run, and the one function that builds its learner.

``pi2 train``, the learner node, the benchmarks and ``--resume`` all describe a run as a :class:`RunConfig`
(task + its parameters, updater, exploration, roll-out budget, seed) and build the core
:class:`~pi2_ros.core.learner.Learner` with :func:`build_learner`, so a run in-process and the same run
over ROS are the same computation. ROS-free.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import yaml

from pi2_ros.core.exploration import ExplorationConfig, make_exploration
from pi2_ros.core.learner import Callback, Learner, LearnerConfig, LearnerState
from pi2_ros.core.task import Executor, Task
from pi2_ros.core.updaters import make_updater

__all__ = ["RunConfig", "build_learner", "recommended_algorithm"]


@dataclass
class RunConfig:
    """A training run.

    Attributes:
        task: task name (:data:`pi2_sim.tasks.TASKS`); task_params: its keyword parameters.
        algorithm: updater name (:data:`pi2_ros.core.updaters.UPDATERS`); algorithm_params: its keywords.
        exploration: noise model; learner: roll-out budget (its ``run_id`` names the run).
        seed: seeds the run's only random generator (numpy PCG64).
    """

    task: str = "viapoint"
    task_params: dict[str, Any] = field(default_factory=dict)
    algorithm: str = "pi2"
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


def recommended_algorithm(
    algo: str, n_dofs: int, n_steps: int, sigma: float | list[float], n_reuse: int = 5, n_rollouts: int = 10
) -> tuple[dict[str, Any], int]:
    """An updater's tuned keyword parameters and the roll-out reuse it should run with (docs/updaters.md).

    PI2: none (c = 10); REINFORCE / GPOMDP / eNAC: the learning rate tuned per DOF count on the via-point arm
    (interpolated for other counts); PI2-CMA / PI^BB: their tuned settings, sigma0 = factor x ``sigma`` and
    ``n_steps``; CMA-ES: sigma0 = factor x ``sigma`` and ``n_steps``. Updaters that do not accept reused
    roll-outs (``Updater.accepts_reuse``) get n_reuse = 0; the others keep ``n_reuse`` unless tuned.
    """
    from pi2_ros.core.updaters import UPDATERS

    if algo not in UPDATERS:
        raise ValueError(f"unknown updater {algo!r}; registered: {', '.join(sorted(UPDATERS))}")
    reuse = n_reuse if getattr(UPDATERS[algo], "accepts_reuse", True) else 0
    scaled = (lambda f: f * sigma) if not isinstance(sigma, list) else (lambda f: [f * s for s in sigma])
    params: dict[str, Any] = {}
    if algo in ("reinforce", "gpomdp", "enac"):
        from pi2_ros.core.updaters.gradient import tuned_learning_rate

        params = {"learning_rate": tuned_learning_rate(algo, n_dofs)}
    elif algo in ("pi2_cma", "pibb"):
        from pi2_ros.core.updaters.pi2_cma import TUNED_SETTINGS

        tuned = dict(TUNED_SETTINGS[algo])
        factor = tuned.pop("sigma_factor")
        reuse = min(tuned.pop("n_reuse"), n_rollouts - 1)
        params = {**tuned, "sigma": scaled(factor), "n_steps": n_steps}
    elif algo == "cmaes":
        from pi2_ros.core.updaters.cmaes import TUNED_SIGMA_FACTOR

        params = {"sigma": scaled(TUNED_SIGMA_FACTOR), "n_steps": n_steps}
    return params, reuse
