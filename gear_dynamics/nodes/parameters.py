"""Node parameters declared from one table: name, default, description, unit, range.

Every node declares its parameters through :func:`declare_parameters`, so each one
carries a ``ParameterDescriptor`` (description with the unit, a numeric range or the
allowed choices) and ``--ros-args --params-file config/NAME.yaml`` works as on any
ROS install. A value outside its range or choices raises :class:`ConfigError` naming
the node, the parameter, the value and what was expected, before the node does anything.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from gear_dynamics.errors import ConfigError

_BIG = 1e300   # descriptor bound standing in for "unbounded" (ranges need finite-looking floats)


@dataclass(frozen=True)
class Param:
    """One node parameter. ``low``/``high`` bound numbers (inclusive); ``choices`` bound strings."""
    name: str
    default: Any
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    choices: tuple = ()
    read_only: bool = False

    def expectation(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        kind = "an integer" if isinstance(self.default, int) and not isinstance(self.default, bool) else "a number"
        return f"{kind} in [{lo}, {hi}]" + (f" {self.unit}" if self.unit else "")


def _descriptor(p: Param):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    text = p.description + (f" [{p.unit}]" if p.unit else "")
    if p.choices:
        text += " (one of: " + ", ".join(str(c) for c in p.choices) + ")"
    d = ParameterDescriptor(description=text, read_only=p.read_only)
    if isinstance(p.default, bool) or (p.low is None and p.high is None):
        return d
    if isinstance(p.default, int):
        d.integer_range = [IntegerRange(from_value=int(p.low if p.low is not None else -2**62),
                                        to_value=int(p.high if p.high is not None else 2**62), step=0)]
    elif isinstance(p.default, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(p.low if p.low is not None else -_BIG),
                                                     to_value=float(p.high if p.high is not None else _BIG),
                                                     step=0.0)]
    return d


def check_value(node_name: str, p: Param, value):
    """The value, or ConfigError if it is out of range / not a choice / not finite."""
    source = f"node {node_name}"
    key = f"parameter {p.name}"
    if p.choices:
        if value not in p.choices:
            raise ConfigError(source, key, value, p.expectation())
        return value
    if isinstance(p.default, bool):
        if not isinstance(value, bool):
            raise ConfigError(source, key, value, "true or false")
        return value
    if isinstance(p.default, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, key, value, p.expectation())
        if isinstance(p.default, float):
            value = float(value)
            if math.isnan(value):
                raise ConfigError(source, key, value, p.expectation())
        if (p.low is not None and value < p.low) or (p.high is not None and value > p.high):
            raise ConfigError(source, key, value, p.expectation())
    return value


def declare_parameters(node, params) -> dict:
    """Declare every Param on ``node``; returns {name: checked value}.

    Integer defaults accept an integer override only; float defaults accept an
    integer too (ROS YAML writes ``2`` for ``2.0``), converted to float.
    """
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    values = {}
    for p in params:
        try:
            if isinstance(p.default, float):
                # dynamic typing so an integer in a params file still works for a float parameter
                desc = _descriptor(p)
                desc.dynamic_typing = True
                raw = node.declare_parameter(p.name, p.default, desc).value
            else:
                raw = node.declare_parameter(p.name, p.default, _descriptor(p)).value
        except (InvalidParameterValueException, InvalidParameterTypeException) as err:
            override = _override(node, p.name)
            raise ConfigError(f"node {node.get_name()}", f"parameter {p.name}",
                              override if override is not None else str(err), p.expectation()) from None
        if isinstance(raw, list) or raw is None:
            raw = p.default if raw is None else raw
        values[p.name] = check_value(node.get_name(), p, raw)
    return values


def _override(node, name):
    """The value given for ``name`` on the command line or in a params file, if any."""
    try:
        ov = node._parameter_overrides.get(name)   # rclpy keeps them here; only for the message
        return None if ov is None else ov.value
    except AttributeError:
        return None


def yaml_defaults(node_name: str, params) -> dict:
    """The ``ros__parameters`` mapping of a params file holding every default (config/NAME.yaml)."""
    return {node_name: {"ros__parameters": {p.name: p.default for p in params}}}
