"""Declared ROS parameters from one table per node: declaration, validation and ``--help`` text.

A node lists its parameters once as :class:`Param` rows; :func:`declare_all` declares them with
descriptions and ranges (so ``ros2 param describe`` shows them and out-of-range values are rejected by
rclpy), reads them back, and raises :class:`ParameterError` naming the parameter when a value is wrong;
:func:`help_text` prints the same table for ``--help``.
"""

from __future__ import annotations

import array
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Param", "ParameterError", "declare_all", "help_text"]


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
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None

    def check(self, value: Any) -> Any:
        """Return ``value`` if allowed, else raise ParameterError naming this parameter."""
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
        if isinstance(self.default, list) and self.default and isinstance(self.default[0], float):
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


def declare_all(node: Any, params: Sequence[Param]) -> dict[str, Any]:
    """Declare every parameter on ``node`` (an rclpy Node) and return their checked values by name."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.exceptions import InvalidParameterValueException, ParameterException

    values: dict[str, Any] = {}
    for p in params:
        descriptor = ParameterDescriptor(description=p.description)
        if p.choices:
            descriptor.additional_constraints = f"one of {list(p.choices)}"
        if isinstance(p.default, int) and not isinstance(p.default, bool) and (p.low is not None):
            descriptor.integer_range = [IntegerRange(
                from_value=int(p.low), to_value=int(p.high if p.high is not None else 2**62), step=1)]
        elif isinstance(p.default, list) and p.default and isinstance(p.default[0], float):
            descriptor.dynamic_typing = True  # a number or a list of numbers; checked below
        elif isinstance(p.default, float) and p.low is not None and p.high is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(p.low), to_value=float(p.high), step=0.0)]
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
        default = repr(p.default)
        lines.append(f"  {p.name} (default {default}{'; ' + '; '.join(extra) if extra else ''})")
        lines.append(f"      {p.description}")
    return "\n".join(lines)
