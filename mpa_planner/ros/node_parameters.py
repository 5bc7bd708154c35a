"""
The node's parameters on the ROS side: declare them from the table, coerce before a set.

The table, the validation and the typed snapshot are ROS-free (:mod:`~mpa_planner.app.parameters`);
this module only turns them into rclpy declarations and callbacks.
"""

from __future__ import annotations

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.parameter import Parameter

from ..app.parameters import PARAMETERS, RENAMED, Settings, coerce

__all__ = ["declare", "coerce_before_set", "validate_set"]

_TYPES = {
    str: ParameterType.PARAMETER_STRING,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    bool: ParameterType.PARAMETER_BOOL,
    list: ParameterType.PARAMETER_DOUBLE_ARRAY,
    tuple: ParameterType.PARAMETER_STRING_ARRAY,
}


def _descriptor(spec) -> ParameterDescriptor:
    d = ParameterDescriptor(
        description=spec.description, type=_TYPES[spec.kind], read_only=spec.read_only
    )
    if spec.low is not None and spec.kind is int:
        d.integer_range = [IntegerRange(from_value=spec.low, to_value=spec.high, step=1)]
    elif spec.low is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=spec.low, to_value=spec.high, step=0.0)
        ]
    return d


def _given(node, name, default):
    """
    Return the start-up value of ``name`` (``-p``, a parameter file), else ``default``.

    Read through rclpy's public API: declared untyped (any type the user wrote is taken as it
    is), read, then undeclared so that it is declared again with its type and descriptor.
    """
    untyped = ParameterDescriptor(dynamic_typing=True)
    value = node.declare_parameter(name, default, untyped).value
    node.undeclare_parameter(name)
    return value


def declare(node) -> Settings:
    """
    Declare every parameter of :data:`~mpa_planner.app.parameters.PARAMETERS` on ``node``.

    Start-up values (``-p``, a parameter file) are coerced first (an integer for a double is
    accepted); a bad one ends the node with one line naming it (SystemExit, exit code 1).
    """
    renamed = {}
    for old, new in RENAMED.items():
        value = _given(node, old, None)
        if value is not None:
            renamed[new] = value
            node.get_logger().warn(f"parameter {old} is now called {new}: please rename it")
    values = {}
    try:
        for name, spec in PARAMETERS.items():
            given = _given(node, name, None)
            if given is None:
                given = renamed.get(name, spec.default)
            value = coerce(name, given)
            declared = node.declare_parameter(name, value, _descriptor(spec), ignore_override=True)
            values[name] = declared.value
        return Settings.from_values(values)
    except ValueError as e:
        raise SystemExit(f"planner_node: bad parameter {e}") from None


def coerce_before_set(params: list) -> list:
    """Return ``params`` with an integer (array) where a double (array) is wanted made one."""
    out = []
    for p in params:
        kind = PARAMETERS[p.name].kind if p.name in PARAMETERS else None
        if kind is float and p.type_ == Parameter.Type.INTEGER:
            p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        elif kind is list and p.type_ == Parameter.Type.INTEGER_ARRAY:
            p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in p.value])
        out.append(p)
    return out


def validate_set(settings: Settings, params: list):
    """Return ``(result, new Settings or None)`` for a set of ``params`` on top of ``settings``."""
    values = {name: getattr(settings, name) for name in PARAMETERS}
    values.update({p.name: p.value for p in params if p.name in PARAMETERS})
    try:
        return SetParametersResult(successful=True), Settings.from_values(values)
    except ValueError as e:
        return SetParametersResult(successful=False, reason=str(e)), None
