"""Declared ROS parameters from one table per node: declaration, validation and ``--help`` text.

A node lists its parameters once as :class:`Param` rows; :func:`declare_all` declares them with
descriptions and ranges (so ``ros2 param describe`` shows them and out-of-range values are rejected by
rclpy), reads them back, and raises :class:`ParameterError` naming the parameter when a value is wrong;
:func:`help_text` prints the same table for ``--help``.

A ROS parameter needs a default value. A run setting whose default is decided elsewhere (the learner's:
:func:`pi2_ros.config.resolve`, from the task's recommendation) is declared with an *unset* value instead
-- ``""`` for text, ``-1`` for a number, ``[]`` for a list -- and :func:`set_values` leaves it out.
"""

from __future__ import annotations

import array
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Param", "ParameterError", "declare_all", "help_text", "set_values"]

_NO_FALLBACK = object()


class ParameterError(ValueError):
    """A node parameter with a wrong value; the text names the parameter, the value and what is allowed."""


@dataclass(frozen=True)
class Param:
    """One node parameter.

    Attributes:
        name: parameter name.
        default: default value; its Python type fixes the ROS parameter type (bool, int, float, str, list).
        description: what it is, with units.
        low, high: inclusive numeric range (None: unbounded).
        choices: allowed values for a string parameter.
        fallback: for a parameter declared unset (``default`` is its unset marker): what ``--help``
            shows as the value a run gets when neither the user nor the task's recommendation sets it.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    fallback: Any = _NO_FALLBACK

    @property
    def unset(self) -> bool:
        """True if ``default`` is the unset marker, not a value."""
        return self.fallback is not _NO_FALLBACK

    def check(self, value: Any) -> Any:
        """Return ``value`` if allowed, else raise ParameterError naming this parameter."""
        if self.unset and _same(value, self.default):
            return self.default
        if isinstance(self.default, bool) != isinstance(value, bool):
            raise ParameterError(f"parameter '{self.name}' must be a bool, got {value!r}")
        if isinstance(self.default, (int, float)) and not isinstance(self.default, bool):
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ParameterError(f"parameter '{self.name}' must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"parameter '{self.name}' must be finite, got {value!r}")
            if (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
                raise ParameterError(
                    f"parameter '{self.name}' = {value!r} is out of range [{self.low}, {self.high}]"
                )
        if _is_numbers(self):
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                value = [float(value)]  # one number stands for a list of one
            if not isinstance(value, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
            ):
                raise ParameterError(
                    f"parameter '{self.name}' must be a number or a list of numbers, got {value!r}"
                )
            if not value:
                raise ParameterError(f"parameter '{self.name}' must hold at least one number")
            for v in value:
                Param(self.name, 0.0, self.description, self.low, self.high).check(float(v))
            return [float(v) for v in value]
        if self.choices is not None and value not in self.choices:
            raise ParameterError(f"parameter '{self.name}' = {value!r} is not one of {list(self.choices)}")
        return value


def _is_numbers(p: Param) -> bool:
    """A parameter holding a number or a list of numbers (its default a list of floats, or [] unset)."""
    return isinstance(p.default, list) and (not p.default or isinstance(p.default[0], float))


def _same(value: Any, marker: Any) -> bool:
    if isinstance(marker, list):
        return isinstance(value, list) and not value
    return type(value) is type(marker) and value == marker


def set_values(params: Sequence[Param], values: dict[str, Any]) -> dict[str, Any]:
    """``values`` without the parameters left at their unset marker."""
    by_name = {p.name: p for p in params}
    return {k: v for k, v in values.items()
            if not (k in by_name and by_name[k].unset and _same(v, by_name[k].default))}


def declare_all(node: Any, params: Sequence[Param]) -> dict[str, Any]:
    """Declare every parameter on ``node`` (an rclpy Node) and return their checked values by name."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.exceptions import InvalidParameterValueException, ParameterException

    values: dict[str, Any] = {}
    for p in params:
        descriptor = ParameterDescriptor(description=p.description)
        if p.choices:
            descriptor.additional_constraints = f"one of {list(p.choices)}"
        low = p.low
        if p.unset and low is not None and isinstance(p.default, (int, float)):
            low = min(low, p.default)  # the unset marker is a value rclpy must accept
        if _is_numbers(p):
            descriptor.dynamic_typing = True  # a number or a list of numbers; checked below
        elif isinstance(p.default, int) and not isinstance(p.default, bool) and (low is not None):
            descriptor.integer_range = [IntegerRange(
                from_value=int(low), to_value=int(p.high if p.high is not None else 2**62), step=1)]
        elif isinstance(p.default, float) and low is not None and p.high is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(p.high), step=0.0)]
        try:
            value = node.declare_parameter(p.name, p.default, descriptor).value
        except (InvalidParameterValueException, ParameterException, TypeError, ValueError) as exc:
            raise ParameterError(f"parameter '{p.name}': {exc}") from exc
        if isinstance(p.default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, (list, tuple, array.array)):
            value = list(value)  # rclpy gives array parameters as array.array
        values[p.name] = p.check(value)
    return values


def help_text(executable: str, description: str, params: Sequence[Param]) -> str:
    """Usage text for ``--help``: how to run the node, then one line per parameter."""
    lines = [
        f"usage: ros2 run {executable} [--ros-args -p NAME:=VALUE ... | --params-file FILE]",
        "",
        description,
        "",
        "parameters:",
    ]
    for p in params:
        extra = []
        if p.low is not None or p.high is not None:
            extra.append(f"range [{p.low}, {p.high}]")
        if p.choices:
            extra.append(f"one of {', '.join(p.choices)}")
        if p.unset:
            default = f"unset {p.default!r}: resolved, default {p.fallback}"
        else:
            default = f"default {p.default!r}"
        lines.append(f"  {p.name} ({default}{'; ' + '; '.join(extra) if extra else ''})")
        lines.append(f"      {p.description}")
    return "\n".join(lines)
