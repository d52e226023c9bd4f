"""The ``structure_controller`` node's parameters, topics and their checks (pure: no rclpy).

The layout is parameters, read-only after start-up: channel k (k = 1..N) reads storey
``sensor_storeys[k-1]`` with weight ``sensor_weights[k-1]`` from ``controller/channel_<k>``, so
a new layout needs no code. The gains, the integrator and the force limit may change at runtime.
The node declares ``time_mode`` besides (:data:`ncs_nodekit.table.TIME_MODE`).

The defaults are document 001's Example 6.1 (§6, Figs. 2-5): actuator and sensor at storey 4
of the five-storey frame, a_4 = 1, velocity feedback τ_c(s) = s (K1 = 1, K0 = K2 = 0) and
μ = 20, the stable collocated gain of its Fig. 4.

``sensor_storeys`` is an integer array, a type :class:`ncs_nodekit.table.Param` has no row for,
so it is described here by :data:`SENSOR_STOREYS` and its default, and declared by the node.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from numbers import Integral, Real

from ncs_nodekit.table import Param
from structure_controller.law import (
    DEFAULT_INTEGRATOR,
    INTEGRATORS,
    Channel,
    StructureConfigError,
    check_settings,
)

__all__ = [
    "COMMAND_TOPIC",
    "GAIN_RANGE",
    "PARAMETERS",
    "SENSOR_STOREYS",
    "SENSOR_STOREYS_DEFAULT",
    "SENSOR_STOREYS_DESCRIPTION",
    "channel_topic",
    "check_layout",
    "check_values",
    "storey_name",
]

COMMAND_TOPIC = "controller/command"
"""The output: sensor_msgs/JointState, name ``['storey_<j>']``, effort[0] the force (N)."""

GAIN_RANGE = (0.0, 1e6)
"""The range of μ (1) and of K0 (N/m), K1 (N·s/m), K2 (N/(m·s))."""

SENSOR_STOREYS = "sensor_storeys"
"""Name of the integer-array parameter: storey s_k of each channel (1-based)."""
SENSOR_STOREYS_DEFAULT = (4,)
"""Document 001 Example 6.1: one sensor, at storey 4."""
SENSOR_STOREYS_DESCRIPTION = (
    "storey s_k (1-based) that channel k reads from controller/channel_<k>, one per channel"
)

_STOREY_RANGE = (1, 1000)
_LIMIT_RANGE = (0.0, 1e12)  # finite; > 0 is checked in check_values (a range cannot exclude 0)

PARAMETERS = (
    Param(
        "sensor_weights",
        (1.0,),
        "weight a_k (1) of each channel, one per sensor_storeys entry",
        read_only=True,
    ),
    Param(
        "n_storeys",
        5,
        "storeys of the frame, for the range of the storeys",
        _STOREY_RANGE,
        read_only=True,
    ),
    Param(
        "actuator_storey",
        4,
        "storey j of the actuator: the command's name is storey_<j>",
        _STOREY_RANGE,
        read_only=True,
    ),
    Param("mu", 20.0, "overall gain μ (1), document 001 eq. 7", GAIN_RANGE),
    Param("k0", 0.0, "position gain K0, N/m", GAIN_RANGE),
    Param("k1", 1.0, "velocity gain K1, N·s/m", GAIN_RANGE),
    Param("k2", 0.0, "integral gain K2, N/(m·s)", GAIN_RANGE),
    Param("integrator", DEFAULT_INTEGRATOR, f"PI form: one of {', '.join(INTEGRATORS)}"),
    Param("force_limit", math.inf, "largest |force|, N (> 0; inf: no limit)"),
    Param(
        "position_limit",
        1000.0,
        "a measured |displacement| above this is invalid, m",
        _LIMIT_RANGE,
        read_only=True,
    ),
    Param(
        "velocity_limit",
        10000.0,
        "a measured |velocity| above this is invalid, m/s",
        _LIMIT_RANGE,
        read_only=True,
    ),
    Param("diagnostics_period", 1.0, "diagnostics publication period, s", (0.01, 3600.0)),
)


def channel_topic(k: int) -> str:
    """The input topic of channel ``k`` (1-based): ``controller/channel_<k>``."""
    return f"controller/channel_{k}"


def storey_name(storey: int) -> str:
    """The JointState name of a storey (1-based): ``storey_<s>``."""
    return f"storey_{storey}"


def _storey(name: str, value: object, n_storeys: int) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or not 1 <= value <= n_storeys:
        raise StructureConfigError(
            f"{name} must be an integer in 1..{n_storeys} (n_storeys), got {value!r}"
        )
    return int(value)


def check_layout(
    storeys: Sequence[int], weights: Sequence[float], n_storeys: int, actuator_storey: int
) -> tuple[Channel, ...]:
    """The channels of a layout, after checking it.

    Parameters
    ----------
    storeys : sequence of int
        Storey s_k of each channel, 1..``n_storeys``.
    weights : sequence of float
        Weight a_k (1) of each channel, finite, not all 0; as many as ``storeys``.
    n_storeys : int
        Storeys of the frame, >= 1.
    actuator_storey : int
        Storey j of the actuator, 1..``n_storeys``.

    Returns
    -------
    tuple of Channel
        Channel k = 1..N.

    Raises
    ------
    StructureConfigError
        Naming the parameter, its rule and the value.
    """
    if isinstance(n_storeys, bool) or not isinstance(n_storeys, Integral) or n_storeys < 1:
        raise StructureConfigError(f"n_storeys must be an integer >= 1, got {n_storeys!r}")
    storeys, weights = list(storeys), list(weights)
    if not storeys:
        raise StructureConfigError("sensor_storeys must name at least one storey")
    if len(weights) != len(storeys):
        raise StructureConfigError(
            f"sensor_weights must have one weight per sensor_storeys entry: {len(storeys)} "
            f"storeys, {len(weights)} weights"
        )
    _storey("actuator_storey", actuator_storey, n_storeys)
    channels = []
    for k, (s, a) in enumerate(zip(storeys, weights, strict=True), start=1):
        _storey(f"sensor_storeys[{k - 1}]", s, n_storeys)
        if isinstance(a, bool) or not isinstance(a, Real) or not math.isfinite(a):
            raise StructureConfigError(
                f"sensor_weights[{k - 1}] must be a finite number, got {a!r}"
            )
        channels.append(Channel(int(s), float(a)))
    if all(c.weight == 0.0 for c in channels):
        raise StructureConfigError("every sensor weight is 0: there is no feedback")
    return tuple(channels)


def check_values(values: Mapping[str, object]) -> None:
    """Check what rclpy's ranges cannot: the law's settings, and the measurement limits > 0.

    Parameters
    ----------
    values : mapping
        Parameter values by name (at least mu, k0, k1, k2, integrator, force_limit,
        position_limit, velocity_limit).

    Raises
    ------
    StructureConfigError
        Naming the parameter, its rule and the value.
    """
    check_settings(
        mu=values["mu"],
        k0=values["k0"],
        k1=values["k1"],
        k2=values["k2"],
        integrator=values["integrator"],
        force_limit=values["force_limit"],
    )
    for name, unit in (("position_limit", "m"), ("velocity_limit", "m/s")):
        v = values[name]
        if isinstance(v, bool) or not isinstance(v, Real) or not 0.0 < v < math.inf:
            raise StructureConfigError(f"{name} must be a finite number > 0 ({unit}), got {v!r}")
