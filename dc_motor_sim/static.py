"""Static speed characteristic of a lab motor: document 003, eq. 3.11 with the derivatives zeroed.

In the steady state every derivative of eq. 3.11 (document 003) vanishes and the motor's static
equation is ``ω = k_M·U_A − k_S·M_R`` (eqs. 3.6 and 3.11, with eqs. 3.9–3.10). Writing the load
as a current, ``M_R = KΦ·I_S`` (the block diagram of eq. 3.15), it is

    ω = U_A/KΦ − I_S·R_AΣ/KΦ                                   (rad/s)

a family of parallel straight lines in the (U_A, ω) plane, one per load current, each lying
``Δω = I_S·R_AΣ/KΦ`` (eq. 3.21) below the no-load line ``ω = U_A/KΦ`` (eq. 3.19). At rated voltage
and ``I_S = I_load`` it passes through the rated point ω_load (eqs. 3.18, 3.20).

Document 003 §3.6 item 3 asks for this family at ``I_S = 0.25, 0.5, 0.75, 1 × I_load``; the idle
mode ``I_S = 0`` of item 2 is the family's first line. Its items 3 and 6 ask for the steady-state
speed with and without load and its error; :func:`steady_state_under_load` gives them for the
open-loop motor (the error is ``k_S·M_R``, the disturbance transfer function eq. 3.14 at s = 0).

The lines are straight for every U_A, including small and zero voltages where a loaded motor's
speed goes negative: the document's simplification 5 ("the motor shaft rotational speed versus
the armature voltage U_A is linear") and a load that does not stop at standstill (an active
load, such as a hoist). A passive friction load would not turn the motor backwards; this model
does not describe one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .model import MotorParameterError, _as_finite_real
from .presets import SeparatelyExcitedMotor

__all__ = [
    "STATIC_LOAD_FRACTIONS",
    "LoadPoint",
    "StaticFamily",
    "speed_drop",
    "static_family",
    "static_speed",
    "steady_state_under_load",
]

# Document 003 §3.6 item 3: I_S = 0.25, 0.5, 0.75, 1 × I_load; and item 2: the idle mode I_S = 0.
STATIC_LOAD_FRACTIONS: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
"""Load currents of the static family as fractions of I_load, dimensionless."""

# The default voltage axis of the family: 0 to U_rated in steps of 5 % of U_rated (21 points).
# The lines are straight, so the number of points only sets how a table of them reads.
_DEFAULT_POINTS = 21


def _motor(motor: object) -> SeparatelyExcitedMotor:
    """Return ``motor`` if it is a lab motor; MotorParameterError naming the type otherwise."""
    if not isinstance(motor, SeparatelyExcitedMotor):
        raise MotorParameterError(
            "motor must be a SeparatelyExcitedMotor (a lab motor of document 003, e.g. "
            f"get_lab_motor(1)), got {type(motor).__name__}"
        )
    return motor


def _finite_array(name: str, values: object) -> np.ndarray:
    """``values`` as a float array of finite real numbers; MotorParameterError otherwise."""
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError):  # ragged nesting
        raw = np.asarray(None)
    # Kinds i, u, f: integers and floats. Bools, strings and objects are refused, not coerced.
    if raw.dtype.kind not in "iuf":
        raise MotorParameterError(
            f"{name} must be a real number or an array of them, got {values!r}"
        )
    arr = raw.astype(float)
    if not np.all(np.isfinite(arr)):
        raise MotorParameterError(f"{name} must be finite, got {values!r}")
    return arr


def static_speed(
    motor: SeparatelyExcitedMotor, voltage: float | np.ndarray, load_current: float
) -> float | np.ndarray:
    """Steady-state speed ``ω = U_A/KΦ − I_S·R_AΣ/KΦ``, rad/s (document 003, eq. 3.11 static).

    Parameters
    ----------
    motor : SeparatelyExcitedMotor
        A lab motor (document 003 Table 3.1 with its derived constants).
    voltage : float or numpy.ndarray
        Armature voltage U_A, V, finite (an array gives one speed per voltage).
    load_current : float
        Static load current I_S, A, finite; the load torque is ``M_R = KΦ·I_S``, N·m.

    Returns
    -------
    float or numpy.ndarray
        Speed, rad/s: a float for a scalar voltage, an array of the voltage's shape otherwise.

    Raises
    ------
    MotorParameterError
        If ``motor`` is not a lab motor or a voltage or the load current is not finite.
    """
    lab = _motor(motor)
    u = _finite_array("voltage (V)", voltage)
    current = _as_finite_real("load_current (A)", load_current)
    speed = (u - current * lab.nameplate.r_armature_ohm) / lab.k_phi
    return float(speed) if speed.ndim == 0 else speed


def speed_drop(motor: SeparatelyExcitedMotor, load_current: float) -> float:
    """Speed lost to a static load, ``Δω = I_S·R_AΣ/KΦ = k_S·KΦ·I_S``, rad/s (eq. 3.21).

    It does not depend on the voltage: the static lines of the family are parallel.

    Parameters
    ----------
    motor : SeparatelyExcitedMotor
        A lab motor.
    load_current : float
        Static load current I_S, A, finite.

    Returns
    -------
    float
        The drop, rad/s (positive for a positive load current).

    Raises
    ------
    MotorParameterError
        If ``motor`` is not a lab motor or the load current is not finite.
    """
    lab = _motor(motor)
    current = _as_finite_real("load_current (A)", load_current)
    return current * lab.nameplate.r_armature_ohm / lab.k_phi


@dataclass(frozen=True, eq=False)
class StaticFamily:
    """The static characteristics ω(U_A) of one motor for several load currents.

    Attributes
    ----------
    motor : SeparatelyExcitedMotor
        The motor.
    voltages : numpy.ndarray
        Armature voltages U_A, V, shape ``(n,)``.
    load_fractions : numpy.ndarray
        Load currents as fractions of I_load, dimensionless, shape ``(m,)``.
    load_currents : numpy.ndarray
        Load currents ``I_S = fraction·I_load``, A, shape ``(m,)``.
    speeds : numpy.ndarray
        Steady-state speeds, rad/s, shape ``(m, n)``: row k is the line of ``load_currents[k]``.
    """

    motor: SeparatelyExcitedMotor
    voltages: np.ndarray
    load_fractions: np.ndarray
    load_currents: np.ndarray
    speeds: np.ndarray


def static_family(
    motor: SeparatelyExcitedMotor,
    voltages: Sequence[float] | np.ndarray | None = None,
    fractions: Sequence[float] = STATIC_LOAD_FRACTIONS,
) -> StaticFamily:
    """The family of static characteristics of document 003 §3.6 item 3.

    Parameters
    ----------
    motor : SeparatelyExcitedMotor
        A lab motor.
    voltages : sequence of float, optional
        Armature voltages, V, finite, one-dimensional and non-empty. Default: 0 V to the
        motor's rated voltage in 5 % steps (21 points).
    fractions : sequence of float, optional
        Load currents as fractions of I_load, dimensionless, finite, non-empty. Default
        :data:`STATIC_LOAD_FRACTIONS` (0, 0.25, 0.5, 0.75, 1).

    Returns
    -------
    StaticFamily
        The voltages, load currents and the speed of every pair.

    Raises
    ------
    MotorParameterError
        If ``motor`` is not a lab motor, or the voltages or fractions are empty, not
        one-dimensional or not finite.
    """
    lab = _motor(motor)
    if voltages is None:
        u = np.linspace(0.0, lab.rated_voltage, _DEFAULT_POINTS)
    else:
        u = _finite_array("voltages (V)", voltages)
    share = _finite_array("fractions (of I_load)", fractions)
    for name, arr in (("voltages (V)", u), ("fractions (of I_load)", share)):
        if arr.ndim != 1 or arr.size == 0:
            raise MotorParameterError(f"{name} must be a non-empty 1-D sequence, got {arr!r}")
    currents = share * lab.nameplate.i_load_a
    speeds = np.stack([static_speed(lab, u, float(i_s)) for i_s in currents])
    return StaticFamily(lab, u.copy(), share.copy(), currents, speeds)


@dataclass(frozen=True)
class LoadPoint:
    """Steady state of the open-loop motor at one static load (document 003 §3.6 items 3, 6).

    Attributes
    ----------
    fraction : float
        Load current as a fraction of I_load, dimensionless.
    load_current : float
        Static load current I_S, A.
    load_torque : float
        Load torque ``M_R = KΦ·I_S``, N·m.
    speed : float
        Steady-state speed, rad/s.
    error : float
        Steady-state speed error against the idle speed at the same voltage,
        ``ω(I_S = 0) − ω(I_S) = k_S·M_R``, rad/s (eq. 3.14 at s = 0).
    relative_error : float
        ``error`` over the idle speed, dimensionless (0.1 is 10 %).
    """

    fraction: float
    load_current: float
    load_torque: float
    speed: float
    error: float
    relative_error: float


def steady_state_under_load(
    motor: SeparatelyExcitedMotor,
    fractions: Sequence[float] = STATIC_LOAD_FRACTIONS,
    voltage: float | None = None,
) -> tuple[LoadPoint, ...]:
    """Open-loop steady-state speed and its error under each static load.

    Parameters
    ----------
    motor : SeparatelyExcitedMotor
        A lab motor.
    fractions : sequence of float, optional
        Load currents as fractions of I_load, dimensionless, finite. Default
        :data:`STATIC_LOAD_FRACTIONS`.
    voltage : float, optional
        Armature voltage, V, finite and > 0 (so that the idle speed, the error's reference, is
        not zero). Default: the motor's rated voltage.

    Returns
    -------
    tuple of LoadPoint
        One point per fraction, in the order given.

    Raises
    ------
    MotorParameterError
        If ``motor`` is not a lab motor, a fraction is not finite, or the voltage is not a
        finite number > 0.
    """
    lab = _motor(motor)
    u = lab.rated_voltage if voltage is None else _as_finite_real("voltage (V)", voltage)
    if u <= 0.0:
        raise MotorParameterError(
            f"voltage (V) must be > 0 (the idle speed is the error's reference), got {u!r}"
        )
    share = _finite_array("fractions (of I_load)", fractions)
    if share.ndim != 1 or share.size == 0:
        raise MotorParameterError(f"fractions must be a non-empty 1-D sequence, got {share!r}")
    idle = static_speed(lab, u, 0.0)
    points = []
    for fraction in share.tolist():
        current = fraction * lab.nameplate.i_load_a
        speed = static_speed(lab, u, current)
        error = idle - speed
        points.append(
            LoadPoint(
                fraction=fraction,
                load_current=current,
                load_torque=lab.load_torque(current),
                speed=speed,
                error=error,
                relative_error=error / idle,
            )
        )
    return tuple(points)
