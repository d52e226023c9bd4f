"""Declare a parameter table on a node, and the one ``time_mode`` parameter.

Every descriptor is built from a :class:`ncs_nodekit.table.Param`: rclpy itself then rejects a
wrong type or an out-of-range value with its reason, and a read-only parameter cannot change
after start-up.
"""

from __future__ import annotations

from collections.abc import Iterable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from ncs_nodekit.table import TIME_MODE, TIME_MODES, Param

__all__ = ["TIME_MODES", "declare_table", "declare_time_mode", "descriptor"]

# An array without a default is declared by its type (an empty list has no type).
_UNSET = {
    "double_array": (Parameter.Type.DOUBLE_ARRAY, ParameterType.PARAMETER_DOUBLE_ARRAY),
    "string_array": (Parameter.Type.STRING_ARRAY, ParameterType.PARAMETER_STRING_ARRAY),
}


def descriptor(param: Param) -> ParameterDescriptor:
    """The ParameterDescriptor of one table row (type, description, range, read-only)."""
    # The type is left to rclpy, which takes it from the default; only an array without a
    # default names it.
    d = ParameterDescriptor(description=param.description, read_only=param.read_only)
    if param.default is None:
        d.type = _UNSET[param.type][1]
    if param.range is not None and param.type == "double":
        lo, hi = param.range
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    elif param.range is not None:
        lo, hi = param.range
        d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return d


def declare_table(node: Node, table: Iterable[Param]) -> None:
    """Declare every row of ``table`` on ``node`` (an array without a default by its type)."""
    for param in table:
        value = param.default
        if value is None:
            value = _UNSET[param.type][0]
        elif isinstance(value, tuple):
            value = list(value)
        node.declare_parameter(param.name, value, descriptor(param))


def declare_time_mode(node: Node, error: type[Exception]) -> bool:
    """Declare the read-only ``time_mode`` and check it; True in lockstep.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    error : type of Exception
        What to raise on a bad value (the node's start-up error, so that its ``main`` exits 2).

    Raises
    ------
    error
        ``time_mode`` is neither ``wall`` nor ``lockstep``, or lockstep without
        ``use_sim_time``.
    """
    mode = node.declare_parameter(TIME_MODE.name, TIME_MODE.default, descriptor(TIME_MODE)).value
    if mode not in TIME_MODES:
        raise error(f"time_mode must be one of {', '.join(TIME_MODES)}, got {mode!r}")
    lockstep = mode == "lockstep"
    if lockstep and not node.get_parameter("use_sim_time").value:
        raise error("time_mode lockstep needs use_sim_time:=true")
    return lockstep
