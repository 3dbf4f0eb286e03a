"""The task registry: every task any installed package registers in the ``pi2.tasks`` entry-point group.

A package registers a task in its ``setup.py`` (or ``pyproject.toml``) by naming a :class:`TaskSpec`::

    entry_points={"pi2.tasks": ["throw = my_tasks.registration:THROW"]}

The entry point's name is the task's name: ``pi2 train --task throw``, ``-p task:=throw`` of the learner and
executor nodes. The learner and every executor build their task from the same (name, JSON parameters) pair,
which travels in each roll-out request, so both sides agree on the DMP and the cost without sharing
anything else. This module imports no task package: a task's module is imported when it is first built.
See docs/your-own-task.md.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cache
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import numpy as np

from pi2_ros.core.task import Task

__all__ = [
    "ENTRY_POINT_GROUP", "TaskCache", "TaskSpec", "make_task", "recommended", "registered", "rescan",
    "task_spec",
]

ENTRY_POINT_GROUP = "pi2.tasks"


@dataclass(frozen=True)
class TaskSpec:
    """What a package registers for one task.

    Attributes:
        factory: builds the task from its keyword parameters (JSON values): a callable, or
            ``"module:attribute"``, imported only when the task is first built (the arm never pays for
            the dog's pybullet).
        description: one line for listings.
        parameters: the task parameters' names and what they mean (for listings and docs).
        recommended: the task's recommended learner settings, ``(updater name, n_dofs) -> settings`` (a
            :class:`~pi2_ros.recommended.RecommendedSettings`, or any callable); None: none.
        render: draws movements for ``pi2 report``: ``(task, {label: theta (n_dofs, n_bases)}, stem: Path,
            video: bool) -> [files written]``, files named ``stem`` + a suffix; a callable or
            ``"module:attribute"`` (imported when first used); None: no pictures.
    """

    factory: Callable[..., Task] | str
    description: str = ""
    parameters: Mapping[str, str] = field(default_factory=dict)
    recommended: Callable[[str, int], Mapping[str, Any]] | None = None
    render: Callable[..., list[Path]] | str | None = None

    def build(self, params: Mapping[str, Any] | None = None) -> Task:
        """The task with keyword parameters ``params`` (TypeError from the factory for bad ones)."""
        return _load(self.factory)(**dict(params or {}))

    def render_movement(self, task: Task, thetas: Mapping[str, np.ndarray], stem: Path,
                        video: bool = False) -> list[Path]:
        """Pictures (and with ``video`` videos) of the policies ``thetas``' movements; [] if none."""
        return [] if self.render is None else list(_load(self.render)(task, thetas, stem, video))


def _load(target: Callable[..., Any] | str) -> Callable[..., Any]:
    """A callable, or the attribute ``"module:attribute"`` names."""
    if isinstance(target, str):
        module, _, attr = target.partition(":")
        return getattr(importlib.import_module(module), attr)
    return target


@cache
def _loaded() -> tuple[dict[str, TaskSpec], dict[str, str]]:
    """(name -> spec, name -> why it could not be loaded) of every entry point in the group."""
    specs: dict[str, TaskSpec] = {}
    broken: dict[str, str] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in specs or ep.name in broken:
            broken[ep.name] = f"registered twice (again by {ep.value})"
            specs.pop(ep.name, None)
            continue
        try:
            spec = ep.load()
        except Exception as exc:  # a broken plugin must not hide the others
            broken[ep.name] = f"{ep.value} does not load: {type(exc).__name__}: {exc}"
            continue
        if not isinstance(spec, TaskSpec):
            broken[ep.name] = f"{ep.value} is a {type(spec).__name__}, not a pi2_ros.tasks.TaskSpec"
            continue
        specs[ep.name] = spec
    return specs, broken


def rescan() -> None:
    """Read the entry points again (they are read once per process): after a package was installed, or its
    folder put on ``sys.path``, in this process."""
    _loaded.cache_clear()


def registered() -> dict[str, TaskSpec]:
    """Every installed task that loads, by name."""
    return dict(_loaded()[0])


def task_spec(name: str) -> TaskSpec:
    """The registration of task ``name``.

    Raises:
        ValueError: no installed package registers it (the message lists the installed tasks), or its
            registration is broken (the message says how).
    """
    specs, broken = _loaded()
    if name in specs:
        return specs[name]
    if name in broken:
        raise ValueError(f"task {name!r}: {broken[name]}")
    installed = ", ".join(sorted(specs)) or "none"
    raise ValueError(f"unknown task {name!r}; installed tasks: {installed} "
                     f"(a package adds one through the {ENTRY_POINT_GROUP!r} entry points)")


def make_task(name: str, params: Mapping[str, Any] | None = None) -> Task:
    """Build task ``name`` with keyword parameters ``params``.

    Raises:
        ValueError: unknown task name, or parameters the task does not accept (the message names them).
    """
    spec = task_spec(name)
    try:
        return spec.build(params)
    except TypeError as exc:
        raise ValueError(f"task {name!r}: bad parameters {dict(params or {})}: {exc}") from exc


def recommended(name: str, updater: str, n_dofs: int) -> dict[str, Any]:
    """Task ``name``'s recommended settings for ``updater`` on ``n_dofs`` DOFs (empty if it has none)."""
    spec = task_spec(name)
    return dict(spec.recommended(updater, n_dofs)) if spec.recommended is not None else {}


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
