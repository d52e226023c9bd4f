"""The ``shear_frame_sim`` node's parameter table and the checks it needs (pure: no rclpy).

The checks are those the descriptors cannot express.

The actuator's range is the chosen preset's storeys, so the table is built for a frame
(:func:`parameter_table`); :data:`PARAMETERS` is the table of the default preset. The node
declares ``time_mode`` besides (:data:`ncs_nodekit.table.TIME_MODE`).

Defaults follow document 001 §6: the damped five-storey frame of its response runs
(``udwadia5``) and the actuator at storey 4 (Examples 6.1 and 6.2).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ncs_nodekit.table import Param
from shear_frame_sim.ground import SYNTHETIC
from shear_frame_sim.model import PRESETS, ShearFrame, ShearFrameError, get_frame

__all__ = [
    "DEFAULT_ACTUATOR",
    "DEFAULT_PRESET",
    "PARAMETERS",
    "PRESET",
    "check_force_limit",
    "check_initial",
    "parameter_table",
    "trip_threshold",
]

DEFAULT_PRESET = "udwadia5"
DEFAULT_ACTUATOR = 4
"""Document 001 §6, Examples 6.1 and 6.2: the controller (actuator) is at mass 4."""
FORCE_LIMIT_MAX = 1e9
"""Largest accepted actuator limit, N (in effect none for the presets: 1e9 N moves a storey of
stiffness 1600 N/m by 6e5 m)."""

PRESET = Param("preset", DEFAULT_PRESET, f"frame preset: {', '.join(PRESETS)}", read_only=True)
_OPERATION = (
    Param(
        "rate_hz",
        1000.0,
        "sampling rate of structure/state and structure/ground, Hz",
        (1.0, 20000.0),
    ),
    Param(
        "command_timeout",
        0.5,
        "watchdog: zero the force after this silence, s (0 = off)",
        (0.0, 3600.0),
    ),
    Param(
        "force_limit",
        1000.0,
        "actuator limit: forces are clipped to ±force_limit, N, > 0",
        (0.0, FORCE_LIMIT_MAX),
    ),
    Param(
        "displacement_trip",
        0.0,
        "guard: trip (force 0, held) when a storey's |x| exceeds it, m (0 = off)",
        (0.0, 1e6),
    ),
    Param("reset_trip", False, "set true to clear a trip"),
    Param(
        "ground",
        "",
        f"ground motion: '' none, '{SYNTHETIC}' (Kanai–Tajimi), or a .AT2 / .csv file path",
        read_only=True,
    ),
    Param("ground_scale", 1.0, "factor on the ground acceleration record", (-100.0, 100.0)),
    Param("ground_seed", 0, "seed of the synthetic ground record", (0, 2**31 - 1), read_only=True),
    Param(
        "ground_start",
        0.0,
        "when the ground record starts, s after the node starts",
        (0.0, 86400.0),
        read_only=True,
    ),
    Param(
        "initial_displacement",
        None,
        "initial storey displacements x_1..x_n, m (empty: zeros)",
        read_only=True,
        type="double_array",
    ),
    Param(
        "initial_velocity",
        None,
        "initial storey velocities x'_1..x'_n, m/s (empty: zeros)",
        read_only=True,
        type="double_array",
    ),
    Param("diagnostics_period", 1.0, "diagnostics period, s", (0.01, 3600.0)),
)


def parameter_table(frame: ShearFrame | None = None) -> tuple[Param, ...]:
    """The table, with the actuator's range 1 … n of ``frame`` (default: the default preset)."""
    frame = frame or get_frame(DEFAULT_PRESET)
    actuator = Param(
        "actuator",
        min(DEFAULT_ACTUATOR, frame.n),
        f"actuator storey j (1..{frame.n}) that structure/command's force acts on",
        (1, frame.n),
        read_only=True,
    )
    return (PRESET, actuator, *_OPERATION)


PARAMETERS = parameter_table()
"""The table for the default preset."""


def check_force_limit(value: object) -> float:
    """``value`` as an actuator limit in (0, 1e9] N.

    Raises
    ------
    ShearFrameError
        If it is not a number in that range (0 is in the descriptor's range only because a
        range cannot exclude its end).
    """
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not (ok and 0.0 < value <= FORCE_LIMIT_MAX):
        raise ShearFrameError(f"force_limit must be in (0, {FORCE_LIMIT_MAX:g}] N, got {value!r}")
    return float(value)


def trip_threshold(value: float) -> float:
    """The simulator's x_trip (m) for the ``displacement_trip`` parameter (0 = off = inf)."""
    return float(value) if value > 0 else math.inf


def check_initial(values: Sequence[float] | None, n: int, name: str) -> list[float]:
    """An initial vector parameter: empty (zeros) or n finite numbers.

    Raises
    ------
    ShearFrameError
        If it has another length or a value that is not finite; the message names it.
    """
    out = [float(v) for v in (values or [])]
    if out and (len(out) != n or not all(math.isfinite(v) for v in out)):
        raise ShearFrameError(
            f"{name} must be empty or {n} finite numbers (one per storey), got {list(values)!r}"
        )
    return out or [0.0] * n
