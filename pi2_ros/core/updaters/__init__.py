"""Policy-improvement rules ("updaters") and the registry of their names.

The interface is :class:`~pi2_ros.core.updaters.base.Updater` (docs/updaters.md); every rule the project
ships is listed in :data:`UPDATERS`, which is what ``--algo`` of ``pi2 train`` / ``pi2 bench``, the learner
node's ``algorithm`` parameter and :func:`make_updater` select from. A rule of another package is added with
:func:`register_updater`.
"""

from __future__ import annotations

from typing import Any

from pi2_ros.core.updaters.base import RolloutBatch, Updater, UpdateResult, episodic_costs, immediate_costs
from pi2_ros.core.updaters.cmaes import CMAES, SeparableCMAES
from pi2_ros.core.updaters.gradient import ENAC, GPOMDP, REINFORCE, REINFORCEKC
from pi2_ros.core.updaters.pi2 import PI2
from pi2_ros.core.updaters.pi2_cma import PI2CMA, PIBB

__all__ = [
    "CMAES",
    "ENAC",
    "GPOMDP",
    "PI2",
    "PI2CMA",
    "PIBB",
    "REINFORCE",
    "REINFORCEKC",
    "UPDATERS",
    "RolloutBatch",
    "SeparableCMAES",
    "UpdateResult",
    "Updater",
    "episodic_costs",
    "immediate_costs",
    "make_updater",
    "register_updater",
]

#: Every updater by name (its class's ``name``).
UPDATERS: dict[str, type[Updater]] = {
    cls.name: cls
    for cls in (PI2, REINFORCE, REINFORCEKC, GPOMDP, ENAC, PI2CMA, PIBB, CMAES, SeparableCMAES)
}


def register_updater(cls: type[Updater]) -> type[Updater]:
    """Add an updater class of another package to :data:`UPDATERS` under its ``name``; returns it."""
    if not cls.name:
        raise ValueError(f"{cls!r} has no name")
    if cls.name in UPDATERS and UPDATERS[cls.name] is not cls:
        raise ValueError(f"updater name {cls.name!r} is already registered by {UPDATERS[cls.name]!r}")
    UPDATERS[cls.name] = cls
    return cls


def make_updater(name: str, **kwargs: Any) -> Updater:
    """Instantiate a registered updater; unknown names list the registered ones."""
    try:
        factory = UPDATERS[name]
    except KeyError:
        raise ValueError(f"unknown updater {name!r}; registered: {', '.join(sorted(UPDATERS))}") from None
    return factory(**kwargs)
