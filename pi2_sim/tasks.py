"""The task registry: task name + JSON parameters -> a core :class:`~pi2_ros.core.task.Task`.

The learner and every executor build their task from the same (name, parameters) pair, which travels in
each roll-out request, so both sides agree on the DMP and the cost without sharing anything else.
Constructors are imported lazily: the arm never pays for pybullet.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Mapping
from typing import Any

from pi2_ros.core.task import Task

__all__ = ["TASKS", "TaskCache", "make_task"]

#: name -> (module, class); parameters are the class's keyword arguments.
TASKS: dict[str, tuple[str, str]] = {
    "viapoint": ("pi2_sim.viapoint", "ViaPointTask"),
    "dog": ("pi2_sim.dog", "DogTask"),
}


def make_task(name: str, params: Mapping[str, Any] | None = None) -> Task:
    """Build task ``name`` with keyword parameters ``params``.

    Raises:
        ValueError: unknown task name, or parameters the task does not accept (the message names them).
    """
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; known tasks: {', '.join(sorted(TASKS))}")
    module, cls = TASKS[name]
    factory = getattr(importlib.import_module(module), cls)
    try:
        return factory(**dict(params or {}))
    except TypeError as exc:
        raise ValueError(f"task {name!r}: bad parameters {dict(params or {})}: {exc}") from exc


class TaskCache:
    """Tasks by (name, parameters), built once: an executor serves many requests for the same task (the dog's
    pybullet scene is loaded once, not per roll-out). Call it like :func:`make_task`."""

    def __init__(self) -> None:
        self._tasks: dict[tuple[str, str], Task] = {}

    def __call__(self, name: str, params: Mapping[str, Any] | None = None) -> Task:
        key = (name, json.dumps(dict(params or {}), sort_keys=True))
        if key not in self._tasks:
            self._tasks[key] = make_task(name, params)
        return self._tasks[key]
