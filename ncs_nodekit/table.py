"""A parameter table: name, type, default, range, description and read-only flag (pure).

Each node's core exports its table (``dc_motor_sim.parameters``, ``pi_controller.parameters``,
``delay_relay.parameters``), so that the node's descriptors, the launcher, the configuration and
the tests read the same defaults. :mod:`ncs_nodekit.params` turns a table into ROS declarations.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

__all__ = ["PARAMETER_TYPES", "TIME_MODE", "TIME_MODES", "Param", "defaults"]

PARAMETER_TYPES = ("bool", "int", "double", "string", "double_array", "string_array")
"""The parameter types a table row may have (the ROS parameter types the nodes use)."""

_PYTHON_TYPES = {bool: "bool", int: "int", float: "double", str: "string"}


@dataclass(frozen=True)
class Param:
    """One row of a parameter table.

    Parameters
    ----------
    name : str
        Parameter name.
    default : object
        Default value; None for an array parameter without a default (declared by type).
    description : str
        What it means, with its unit.
    range : tuple of two numbers, optional
        Inclusive bounds that rclpy enforces (numbers only).
    read_only : bool
        Fixed after start-up.
    type : str, optional
        One of :data:`PARAMETER_TYPES`; by default inferred from ``default``.
    """

    name: str
    default: Any
    description: str
    range: tuple[float, float] | None = None
    read_only: bool = False
    type: str = ""

    def __post_init__(self) -> None:
        if not self.type:
            kind = _PYTHON_TYPES.get(type(self.default))
            if kind is None and isinstance(self.default, list | tuple) and self.default:
                kind = "string_array" if isinstance(self.default[0], str) else "double_array"
            if kind is None:
                raise ValueError(f"parameter {self.name}: give a type for {self.default!r}")
            object.__setattr__(self, "type", kind)
        if self.type not in PARAMETER_TYPES:
            raise ValueError(f"parameter {self.name}: unknown type {self.type!r}")
        if self.range is not None and self.type not in ("int", "double"):
            raise ValueError(f"parameter {self.name}: a range needs a number type")


def defaults(table: Iterable[Param]) -> dict[str, Any]:
    """Name → default of every row (None where an array has no default)."""
    return {p.name: p.default for p in table}


TIME_MODES = ("wall", "lockstep")
"""``wall``: real time; ``lockstep``: simulated time driven by :mod:`ncs_lockstep`."""

TIME_MODE = Param("time_mode", "wall", f"one of {', '.join(TIME_MODES)}", read_only=True)
"""The one ``time_mode`` parameter of every node (:func:`ncs_nodekit.params.declare_time_mode`)."""
