"""Recommended learner settings as data: the file format a task package ships, and its look-up.

A task's registration (:class:`pi2_ros.tasks.TaskSpec`) may point at a YAML file of settings tuned for it;
:func:`pi2_ros.config.resolve` applies them under the user's own settings. The file::

    <task name>:
      <updater name, or "*" for every updater>:
        <DOF count, or "*" for every DOF count>: {<setting>: <value>, ...}

Settings are the run settings of :data:`pi2_ros.config.SETTINGS` (``sigma``, ``floor``, ``schedule``,
``n_reuse``, ...) and ``algorithm_params``, the updater's keyword parameters, where ``sigma_factor`` means
"the updater's own initial std ``sigma`` = sigma_factor x the run's exploration sigma".

Look-up of (task, updater, d DOFs): the blocks ``"*"/"*"``, ``"*"/d``, ``updater/"*"``, ``updater/d`` are
merged in that order (later wins; ``algorithm_params`` merged key by key). For a d between two listed DOF
counts every number is interpolated geometrically (linearly in log d and log value; linearly in value when
one of the two is not positive); beyond the listed counts the nearest one's settings hold. Lists of unequal
length are averaged to one number before interpolating; text takes the nearer row's value; a setting only one
of the two rows lists is taken from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cache
from importlib import resources
from typing import Any

import yaml

__all__ = ["RecommendedSettings", "interpolate", "load_recommended"]

ANY = "*"


class RecommendedSettings:
    """The recommended settings of one task (one top-level block of a recommendation file).

    Args:
        table: {updater or "*": {DOF count or "*": {setting: value}}}.
    """

    def __init__(self, table: Mapping[str, Mapping[Any, Mapping[str, Any]]]) -> None:
        if not isinstance(table, Mapping):
            raise ValueError(f"recommended settings must be a mapping of updater names, got {table!r}")
        self.table: dict[str, dict[Any, dict[str, Any]]] = {}
        for updater, rows in table.items():
            if not isinstance(rows, Mapping):
                raise ValueError(f"recommended settings for {updater!r}: want DOF count -> settings")
            checked: dict[Any, dict[str, Any]] = {}
            for key, settings in rows.items():
                if key != ANY and (isinstance(key, bool) or not isinstance(key, int) or key < 1):
                    raise ValueError(f"recommended settings for {updater!r}: DOF count {key!r} is not '*' "
                                     "or an integer >= 1")
                if not isinstance(settings, Mapping):
                    raise ValueError(f"recommended settings for {updater!r}/{key!r} must be a mapping")
                checked[key] = dict(settings)
            self.table[str(updater)] = checked

    def __call__(self, updater: str, n_dofs: int) -> dict[str, Any]:
        """The settings for ``updater`` on ``n_dofs`` DOFs (empty if the file says nothing about them)."""
        merged: dict[str, Any] = {}
        for block in (ANY, updater):
            rows = self.table.get(block, {})
            for part in (rows.get(ANY, {}), interpolate(rows, n_dofs)):
                _merge(merged, part)
        return merged


def _merge(into: dict[str, Any], part: Mapping[str, Any]) -> None:
    for key, value in part.items():
        if key == "algorithm_params" and isinstance(value, Mapping):
            into[key] = {**into.get(key, {}), **value}
        else:
            into[key] = value


def interpolate(rows: Mapping[Any, Mapping[str, Any]], n_dofs: int) -> dict[str, Any]:
    """The settings of the numbered ``rows`` at ``n_dofs`` (rules in the module docstring)."""
    counts = sorted(k for k in rows if k != ANY)
    if not counts:
        return {}
    if n_dofs <= counts[0]:
        return dict(rows[counts[0]])
    if n_dofs >= counts[-1]:
        return dict(rows[counts[-1]])
    hi = next(c for c in counts if c >= n_dofs)
    if hi == n_dofs:
        return dict(rows[hi])
    lo = counts[counts.index(hi) - 1]
    t = (math.log(n_dofs) - math.log(lo)) / (math.log(hi) - math.log(lo))
    return _between(rows[lo], rows[hi], t)


def _between(a: Mapping[str, Any], b: Mapping[str, Any], t: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in {**a, **b}:
        if key not in a or key not in b:
            out[key] = a[key] if key in a else b[key]
        else:
            out[key] = _value(a[key], b[key], t)
    return out


def _value(a: Any, b: Any, t: float) -> Any:
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return _between(a, b, t)
    if _number(a) and _number(b):
        return _number_between(float(a), float(b), t)
    if _numbers(a) or _numbers(b):
        la = [float(v) for v in a] if _numbers(a) else [float(a)] if _number(a) else None
        lb = [float(v) for v in b] if _numbers(b) else [float(b)] if _number(b) else None
        if la is not None and lb is not None:
            if len(la) == len(lb):
                return [_number_between(x, y, t) for x, y in zip(la, lb, strict=True)]
            return [_number_between(sum(la) / len(la), sum(lb) / len(lb), t)]
    return a if t <= 0.5 else b


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _numbers(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(_number(x) for x in v)


def _number_between(a: float, b: float, t: float) -> float:
    if a > 0 and b > 0:
        return math.exp((1 - t) * math.log(a) + t * math.log(b))
    return (1 - t) * a + t * b


@cache
def _file(package: str, resource: str) -> dict[str, Any]:
    text = resources.files(package).joinpath(resource).read_text()
    doc = yaml.safe_load(text) or {}
    if not isinstance(doc, dict):
        raise ValueError(f"{package}/{resource}: want a mapping of task names")
    return doc


def load_recommended(package: str, resource: str, task: str) -> RecommendedSettings:
    """Task ``task``'s block of the recommendation file ``resource`` shipped as package data of ``package``.

    Raises:
        ValueError: the file is malformed or has no block for ``task``.
    """
    doc = _file(package, resource)
    if task not in doc:
        raise ValueError(f"{package}/{resource} has no settings for task {task!r}")
    return RecommendedSettings(doc[task])
