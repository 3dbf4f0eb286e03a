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

__all__ = ["RunConfig", "build_learner"]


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
