"""Time-domain specifications and steady-state errors of a lab motor (document 003 §3.6, 6–7).

Document 003 asks to "assess the time domain specifications" (§3.6 item 7) and "the steady-state
errors" (item 6) of the separately excited motor whose speed answers the armature voltage through

    W(s) = k_M/(T_A·T_M·s² + T_M·s + 1) = k_M/(T²·s² + 2ξ·T·s + 1)        (eq. 3.13, end of §3.5)

with ``T = sqrt(T_A·T_M)`` and ``ξ = T_M/(2·sqrt(T_A·T_M))``. The document names the measures but
defines none (it points to outside pages), so the usual textbook ones are used: overshoot in % of
the final value, the 10–90 % rise time, the time of the first peak, and the settling time as the
last time the response leaves a band of ±5 % or ±2 % of its final value.

Every measure is computed from the exact step response of W(s), written in closed form for the
three cases (``ξ < 1``, ``ξ = 1``, ``ξ > 1``; see :func:`second_order_step`), and every instant is
a root of that exact response, found by Brent's method: the peaks are zeros of its derivative
(the impulse response), the rise and settling instants are crossings of their levels. No time
comes from reading a sampled curve.

The armature current's step response (the starting current, §3.6 item 2.1) is computed from the
motor's state space (``DCMotorParams.state_space()``) by the matrix exponential, and its peak as
the first zero of its derivative.

The steady-state error to a load step of the speed loop closed by ``C(s) = Kp + Ki/s`` is the
final value (theorem) of the closed loop's disturbance transfer function ω/M_R, built with the
block-diagram algebra of :class:`~ncs_testbed.margins.rational.Rational` from the motor's block
diagram (eqs. 3.15–3.17, 3.27–3.30); :func:`load_disturbance_transfer` says how.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from numbers import Real

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from dc_motor_sim.model import DCMotorParams, MotorParameterError
from dc_motor_sim.presets import SeparatelyExcitedMotor
from ncs_testbed.margins.rational import Rational, controller

__all__ = [
    "RISE_LEVELS",
    "SETTLING_BANDS",
    "CurrentPeak",
    "StepSpecs",
    "armature_current_step",
    "load_disturbance_transfer",
    "motor_speed_step",
    "motor_step_specs",
    "second_order_impulse",
    "second_order_step",
    "settling_time",
    "starting_current",
    "steady_state_load_error",
    "step_specs",
]

# Settling bands, fractions of the final value: document 003 gives none; ±5 % and ±2 % are the
# two usual ones, and both are reported.
SETTLING_BANDS: tuple[float, float] = (0.05, 0.02)
"""The two settling bands reported, as fractions of the final value (±5 %, ±2 %)."""

RISE_LEVELS: tuple[float, float] = (0.1, 0.9)
"""Levels of the rise time, fractions of the final value (the usual 10 % → 90 %)."""

# Brent's method stops within this many units of the response's time scale T: far below any
# figure printed, and above the float spacing of the instants found (≈ 1e-16·t).
_XTOL_IN_T = 1e-13

# Smallest damping factor accepted: the settling search of an underdamped response samples its
# derivative over ln(1/(band·sqrt(1 − ξ²)))/σ seconds in steps of π/(8ω_d), about
# 2.6·ln(1/band)/ξ points: 10⁵ at ξ = 1e-4, a response ringing for thousands of periods.
_MIN_XI = 1e-4

# Grid steps that bracket a zero of the derivative: an eighth of the spacing of its zeros
# (π/ω_d for an oscillating response) or of the fastest time constant, so no zero is skipped.
_GRID_PER_SPACING = 8


@dataclass(frozen=True)
class StepSpecs:
    """Time-domain specifications of a second-order step response.

    Attributes
    ----------
    final_value : float
        Steady-state value ``gain·amplitude``, in the output's units (rad/s for a motor's speed).
    overshoot : float
        Maximum overshoot, % of the final value; 0 when the response never exceeds it (ξ ≥ 1).
    peak_time : float
        Time of the first (largest) peak, s; NaN when there is none (ξ ≥ 1).
    peak_value : float
        Value at the first peak, the output's units; the final value when there is no peak.
    rise_start, rise_end : float
        First instants at which the response reaches 10 % and 90 % of its final value, s.
    settling_time_5, settling_time_2 : float
        Last instant at which the response leaves the band ±5 % (±2 %) of its final value, s.
    xi : float
        Damping factor ξ, dimensionless.
    T : float
        Characteristic time T = 1/ω_n, s.
    """

    final_value: float
    overshoot: float
    peak_time: float
    peak_value: float
    rise_start: float
    rise_end: float
    settling_time_5: float
    settling_time_2: float
    xi: float
    T: float

    @property
    def rise_time(self) -> float:
        """Rise time 10 % → 90 % of the final value, s."""
        return self.rise_end - self.rise_start

    @property
    def regime(self) -> str:
        """``"underdamped"`` (ξ < 1), ``"critically damped"`` (ξ = 1) or ``"overdamped"``."""
        if self.xi < 1.0:
            return "underdamped"
        return "critically damped" if self.xi == 1.0 else "overdamped"

    def as_dict(self) -> dict[str, float | str]:
        """All fields with ``rise_time`` and ``regime``, for a table row."""
        return {**asdict(self), "rise_time": self.rise_time, "regime": self.regime}


def _second_order(T: float, xi: float) -> tuple[float, float]:
    """``(T, ξ)`` as floats after checking T > 0 and ξ ≥ :data:`_MIN_XI`; ValueError otherwise."""
    for name, value in (("T (s)", T), ("xi (damping factor)", xi)):
        if isinstance(value, bool) or not isinstance(value, Real):
            raise ValueError(f"{name} must be a real number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if float(T) <= 0.0:
        raise ValueError(f"T (s) must be > 0, got {float(T)!r}")
    if float(xi) < _MIN_XI:
        raise ValueError(
            f"xi (damping factor) must be >= {_MIN_XI:g}, got {float(xi)!r}: ξ = 0 never "
            "settles, and the settling search samples about 2.6·ln(1/band)/ξ points"
        )
    return float(T), float(xi)


def _gain(name: str, value: object) -> float:
    """``value`` as a finite, non-zero float; ValueError otherwise."""
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(float(value)):
        raise ValueError(f"{name} must be a finite number other than 0, got {value!r}")
    if float(value) == 0.0:
        raise ValueError(f"{name} must be a finite number other than 0, got {value!r}")
    return float(value)


def _decay(t: np.ndarray | float, T: float, xi: float) -> tuple[np.ndarray, np.ndarray]:
    """``e^{-σt}·C(t)`` and ``e^{-σt}·S(t)`` (S in s) of the normalised second order.

    With ``σ = ξ/T`` the unit step response of ``1/(T²s² + 2ξTs + 1)`` is
    ``1 − e^{-σt}·(C(t) + σ·S(t))`` and its derivative ``e^{-σt}·S(t)/T²``, where
    ``C = cos ω_d t``, ``S = sin(ω_d t)/ω_d`` (ξ < 1, ``ω_d = sqrt(1 − ξ²)/T``),
    ``C = 1``, ``S = t`` (ξ = 1), and ``C = cosh βt``, ``S = sinh(βt)/β`` (ξ > 1,
    ``β = sqrt(ξ² − 1)/T``). The overdamped terms are written with the two real poles and
    ``expm1`` so that neither cancels nor overflows, near ξ = 1 or for large t.
    """
    t = np.asarray(t, dtype=float)
    if xi < 1.0:
        wd = math.sqrt((1.0 - xi) * (1.0 + xi)) / T
        envelope = np.exp(-xi / T * t)
        return envelope * np.cos(wd * t), envelope * np.sin(wd * t) / wd
    if xi == 1.0:
        envelope = np.exp(-t / T)
        return envelope, t * envelope
    root = math.sqrt((xi - 1.0) * (xi + 1.0))
    beta = root / T
    slow = np.exp(-t / (T * (xi + root)))  # e^{p1 t}, p1 = −1/(T(ξ + √(ξ²−1))): the slow pole
    fast = np.exp(-(xi + root) / T * t)  # e^{p2 t}, p2 = −(ξ + √(ξ²−1))/T
    return 0.5 * (slow + fast), slow * (-np.expm1(-2.0 * beta * t)) / (2.0 * beta)


def _error(t: np.ndarray | float, T: float, xi: float) -> np.ndarray:
    """``1 − y(t)/y(∞)`` of the normalised unit step response, dimensionless."""
    c_part, s_part = _decay(t, T, xi)
    return c_part + (xi / T) * s_part


def second_order_step(
    t: np.ndarray | float, gain: float, T: float, xi: float
) -> np.ndarray | float:
    """Exact unit-step response of ``gain/(T²s² + 2ξTs + 1)``.

    Parameters
    ----------
    t : float or numpy.ndarray
        Times after the step, s (≥ 0 is the physical range).
    gain : float
        Static gain, output units per input unit (k_M in (rad/s)/V for eq. 3.13).
    T : float
        Characteristic time T, s, > 0.
    xi : float
        Damping factor ξ, dimensionless, ≥ 1e-4.

    Returns
    -------
    float or numpy.ndarray
        ``gain·(1 − e^{-σt}(C(t) + σS(t)))``, output units, the shape of ``t``.

    Raises
    ------
    ValueError
        If T is not a finite number > 0, ξ one ≥ 1e-4, or the gain is 0 or not finite.
    """
    T, xi = _second_order(T, xi)
    out = _gain("gain", gain) * (1.0 - _error(t, T, xi))
    return float(out) if out.ndim == 0 else out


def second_order_impulse(
    t: np.ndarray | float, gain: float, T: float, xi: float
) -> np.ndarray | float:
    """Exact impulse response (the step response's derivative) of ``gain/(T²s² + 2ξTs + 1)``.

    Parameters
    ----------
    t : float or numpy.ndarray
        Times, s.
    gain : float
        Static gain, output units per input unit.
    T : float
        Characteristic time, s, > 0.
    xi : float
        Damping factor, dimensionless, ≥ 1e-4.

    Returns
    -------
    float or numpy.ndarray
        ``gain·e^{-σt}·S(t)/T²``, output units per s, the shape of ``t``.

    Raises
    ------
    ValueError
        If T is not a finite number > 0, ξ one ≥ 1e-4, or the gain is 0 or not finite.
    """
    T, xi = _second_order(T, xi)
    out = _gain("gain", gain) * _decay(t, T, xi)[1] / T**2
    return float(out) if out.ndim == 0 else out


def _root(f: Callable[[float], float], lo: float, hi: float, scale: float) -> float:
    """The root of ``f`` in ``[lo, hi]`` (a sign change), by Brent's method, s."""
    return float(brentq(f, lo, hi, xtol=_XTOL_IN_T * scale, rtol=4.0 * np.finfo(float).eps))


def _sign_changes(
    f: Callable[[np.ndarray], np.ndarray], t_end: float, step: float, scale: float
) -> list[float]:
    """Every zero of ``f`` in ``(0, t_end]`` at which it changes sign, s, in increasing order.

    ``f`` is sampled every ``step`` s or less; each sign change between two samples is refined
    by Brent's method. ``step`` must be shorter than the spacing of the zeros.
    """
    grid = np.linspace(0.0, t_end, math.ceil(t_end / step) + 1)
    values = f(grid)
    roots = []
    for k in range(1, grid.size):
        if values[k] == 0.0:
            roots.append(float(grid[k]))
        elif values[k - 1] * values[k] < 0.0:
            roots.append(_root(lambda x: float(f(np.asarray(x))), grid[k - 1], grid[k], scale))
    return roots


def _slow_time(T: float, xi: float) -> float:
    """Slowest time constant of a response with ξ ≥ 1, ``T·(ξ + sqrt(ξ² − 1))``, s."""
    return T * (xi + math.sqrt((xi - 1.0) * (xi + 1.0)))


def _bracket_below(g: Callable[[float], float], start: float) -> float:
    """A time at which the decreasing ``g`` is < 0, by doubling from ``start``, s."""
    hi = start
    while g(hi) >= 0.0:
        hi *= 2.0
    return hi


def _envelope_time(T: float, xi: float, band: float) -> float:
    """Time after which an underdamped response stays within ``1 ± band``, s.

    ``|1 − y/y∞| ≤ e^{-σt}·sqrt(1 + (σ/ω_d)²) = e^{-σt}/sqrt(1 − ξ²)``, which is ``band`` at the
    time returned.
    """
    return math.log(1.0 / (band * math.sqrt((1.0 - xi) * (1.0 + xi)))) * T / xi


def _extrema(T: float, xi: float, t_end: float) -> list[float]:
    """Times of the extrema of an underdamped step response in ``(0, t_end]``, s.

    They are the zeros of its derivative ``e^{-σt}·S(t)``, found by root finding on a grid of
    an eighth of their spacing π/ω_d.
    """
    wd = math.sqrt((1.0 - xi) * (1.0 + xi)) / T
    return _sign_changes(lambda t: _decay(t, T, xi)[1], t_end, math.pi / wd / _GRID_PER_SPACING, T)


def settling_time(T: float, xi: float, band: float) -> float:
    """Last time the unit step response of ``1/(T²s² + 2ξTs + 1)`` leaves ``1 ± band``, s.

    Parameters
    ----------
    T : float
        Characteristic time, s, > 0.
    xi : float
        Damping factor, dimensionless, ≥ 1e-4.
    band : float
        Half-width of the band, fraction of the final value, in (0, 1).

    Returns
    -------
    float
        The settling time, s: a root of ``|1 − y(t)| = band``.

    Raises
    ------
    ValueError
        If T is not a finite number > 0, ξ one ≥ 1e-4, or the band is not in (0, 1).

    Notes
    -----
    For ξ ≥ 1 the error ``1 − y`` falls monotonically from 1 (the derivative ``e^{-σt}S(t)``
    is ≥ 0), so the settling time is its single crossing of ``band``. For ξ < 1 the error swings
    between its extrema, the zeros of the derivative; after the last extremum outside the band
    the response moves monotonically into it, and the exit is the crossing in that interval.
    The envelope bound ``e^{-σt}/sqrt(1 − ξ²)`` ends the search.
    """
    T, xi = _second_order(T, xi)
    if isinstance(band, bool) or not (isinstance(band, Real) and 0.0 < band < 1.0):
        raise ValueError(f"band must be a fraction in (0, 1), got {band!r}")

    def outside(t: float) -> float:
        return float(_error(t, T, xi)) - band

    if xi >= 1.0:
        return _root(outside, 0.0, _bracket_below(outside, _slow_time(T, xi)), T)
    # The response starts at rest (error 1 > band at t = 0, and zero slope: it is an extremum).
    # Extrema after the envelope time are inside the band, so the search ends there.
    t_env = _envelope_time(T, xi, band)
    turns = [0.0, *_extrema(T, xi, t_env)]
    errors = _error(np.asarray(turns), T, xi)
    last = int(np.flatnonzero(np.abs(errors) > band)[-1])
    side = math.copysign(band, float(errors[last]))
    # From the last extremum outside the band the response moves monotonically to the next
    # extremum, or, if there is none before it, past the envelope time, where it is inside.
    hi = turns[last + 1] if last + 1 < len(turns) else t_env
    return _root(lambda t: float(_error(t, T, xi)) - side, turns[last], hi, T)


def step_specs(gain: float, T: float, xi: float, amplitude: float = 1.0) -> StepSpecs:
    """Specifications of the response of ``gain/(T²s² + 2ξTs + 1)`` to a step of ``amplitude``.

    Parameters
    ----------
    gain : float
        Static gain, output units per input unit, finite and ≠ 0.
    T : float
        Characteristic time, s, > 0.
    xi : float
        Damping factor, dimensionless, ≥ 1e-4.
    amplitude : float, optional
        Height of the input step, input units, finite and ≠ 0. Default 1 (the unit step).

    Returns
    -------
    StepSpecs
        Overshoot, peak, rise and settling instants and the final value.

    Raises
    ------
    ValueError
        If T is not a finite number > 0, ξ one ≥ 1e-4, or the gain or amplitude is zero or
        not finite.
    """
    T, xi = _second_order(T, xi)
    final = _gain("gain", gain) * _gain("amplitude", amplitude)

    def reached(level: float) -> Callable[[float], float]:
        return lambda t: level - (1.0 - float(_error(t, T, xi)))  # < 0 once the level is passed

    if xi < 1.0:
        # The derivative e^{-σt}·sin(ω_d t)/ω_d changes sign once in every half period, so a
        # window of one period holds the first peak.
        period = 2.0 * math.pi * T / math.sqrt((1.0 - xi) * (1.0 + xi))
        peak_time = _extrema(T, xi, period)[0]
        # The overshoot is −(1 − y/y∞) at the peak, taken from the error term itself so that
        # a tiny overshoot (ξ near 1) is not lost in the rounding of 1 + overshoot.
        excess = -float(_error(peak_time, T, xi))
        # The response rises monotonically up to its first peak, which is above 1.
        rise_hi = [peak_time, peak_time]
    else:
        peak_time, excess = math.nan, 0.0
        rise_hi = [_bracket_below(reached(level), T) for level in RISE_LEVELS]
    rise = [
        _root(reached(level), 0.0, hi, T) for level, hi in zip(RISE_LEVELS, rise_hi, strict=True)
    ]
    return StepSpecs(
        final_value=final,
        overshoot=100.0 * max(excess, 0.0),
        peak_time=peak_time,
        peak_value=final * (1.0 + excess),
        rise_start=rise[0],
        rise_end=rise[1],
        settling_time_5=settling_time(T, xi, SETTLING_BANDS[0]),
        settling_time_2=settling_time(T, xi, SETTLING_BANDS[1]),
        xi=xi,
        T=T,
    )


def _finite_real(name: str, value: object) -> float:
    """``value`` as a float if it is a finite real number (not a bool); MotorParameterError."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Real):
        raise MotorParameterError(f"{name} must be a real number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise MotorParameterError(f"{name} must be finite, got {number!r}")
    return number


def _lab_motor(motor: object) -> SeparatelyExcitedMotor:
    """``motor`` if it is a lab motor; MotorParameterError naming its type otherwise."""
    if not isinstance(motor, SeparatelyExcitedMotor):
        raise MotorParameterError(
            "motor must be a SeparatelyExcitedMotor (a lab motor of document 003, e.g. "
            f"get_lab_motor(1)), got {type(motor).__name__}"
        )
    return motor


def _voltage(motor: SeparatelyExcitedMotor, voltage: float | None) -> float:
    """The step's voltage, V: the motor's rated voltage by default, else finite and ≠ 0."""
    if voltage is None:
        return motor.rated_voltage
    u = _finite_real("voltage (V)", voltage)
    if u == 0.0:
        raise MotorParameterError("voltage (V) must not be 0: a zero step has no response")
    return u


def motor_step_specs(motor: SeparatelyExcitedMotor, voltage: float | None = None) -> StepSpecs:
    """Specifications of the lab motor's speed after a voltage step at no load (eq. 3.13).

    Parameters
    ----------
    motor : SeparatelyExcitedMotor
        A lab motor; W(s) uses its k_M, T and ξ (document 003 §3.5).
    voltage : float, optional
        Height of the armature-voltage step, V, finite and ≠ 0. Default: the rated voltage
        (the switching-on of §3.6 item 2.1).

    Returns
    -------
    StepSpecs
        The specifications; speeds in rad/s, times in s. The final value is the no-load speed
        ``k_M·U`` (eq. 3.19).

    Raises
    ------
    MotorParameterError
        If ``motor`` is not a lab motor or the voltage is invalid.
    """
    lab = _lab_motor(motor)
    return step_specs(lab.k_M, lab.T, lab.xi, _voltage(lab, voltage))


def motor_speed_step(
    motor: SeparatelyExcitedMotor, t: np.ndarray | float, voltage: float | None = None
) -> np.ndarray | float:
    """The lab motor's speed after a voltage step at no load, rad/s (exact, eq. 3.13).

    Parameters
    ----------
    motor : SeparatelyExcitedMotor
        A lab motor.
    t : float or numpy.ndarray
        Times after the step, s.
    voltage : float, optional
        Step height, V; default the rated voltage.

    Returns
    -------
    float or numpy.ndarray
        Speed, rad/s, the shape of ``t``.

    Raises
    ------
    MotorParameterError
        If ``motor`` is not a lab motor or the voltage is invalid.
    """
    lab = _lab_motor(motor)
    return second_order_step(t, lab.k_M * _voltage(lab, voltage), lab.T, lab.xi)


def _params(motor: DCMotorParams | SeparatelyExcitedMotor) -> DCMotorParams:
    """The state-space constants of either kind of motor; MotorParameterError otherwise."""
    if isinstance(motor, SeparatelyExcitedMotor):
        return motor.to_params()
    if isinstance(motor, DCMotorParams):
        return motor
    raise MotorParameterError(
        f"motor must be a DCMotorParams or a SeparatelyExcitedMotor, got {type(motor).__name__}"
    )


def _forcing(params: DCMotorParams, voltage: float, load_torque: float) -> np.ndarray:
    """The constant input term ``B·u + E·T_l`` of the speed–current state space, shape (2,)."""
    ss = params.state_space()
    u = _finite_real("voltage (V)", voltage)
    t_l = _finite_real("load_torque (N·m)", load_torque)
    return (ss.B * u + ss.E * t_l)[:, 0]


def _times(t: np.ndarray | float) -> np.ndarray:
    """Times as a float array, checked finite and ≥ 0 (the response starts at the step)."""
    arr = np.asarray(t, dtype=float)
    if not (np.all(np.isfinite(arr)) and np.all(arr >= 0.0)):
        raise MotorParameterError("t (s) must be finite and >= 0 (times after the step)")
    return arr


def armature_current_step(
    motor: DCMotorParams | SeparatelyExcitedMotor,
    t: np.ndarray | float,
    voltage: float,
    load_torque: float = 0.0,
) -> np.ndarray | float:
    """Armature current after a voltage step from rest, exactly, from the state space, A.

    With ``x = [ω, i_a]`` and ``dx/dt = A·x + w``, ``w = B·u + E·T_l`` constant,
    ``x(t) = ∫₀ᵗ e^{Aτ} dτ · w``: the top-right block of ``exp([[A, w], [0, 0]]·t)``.

    Parameters
    ----------
    motor : DCMotorParams or SeparatelyExcitedMotor
        The motor (a lab motor is mapped by ``to_params()``).
    t : float or numpy.ndarray
        Times after the step, s, finite and ≥ 0.
    voltage : float
        Armature voltage step, V, finite.
    load_torque : float, optional
        Load torque applied with the step, N·m (document 003 §3.6 item 2.2); default 0.

    Returns
    -------
    float or numpy.ndarray
        Armature current, A, the shape of ``t``.

    Raises
    ------
    MotorParameterError
        If the motor, a time, the voltage or the load torque is invalid.
    """
    params = _params(motor)
    times = _times(t)
    out = _state_after_step(params, times.ravel(), _forcing(params, voltage, load_torque))[:, 1]
    out = out.reshape(times.shape)
    return float(out) if out.ndim == 0 else out


def _state_after_step(params: DCMotorParams, t: np.ndarray, w: np.ndarray) -> np.ndarray:
    """States ``[ω, i_a]`` at the times ``t`` (1-D) after a step of ``w`` from rest, (n, 2)."""
    a = params.state_space().A
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = a
    augmented[:2, 2] = w
    return expm(t[:, None, None] * augmented)[:, :2, 2]


@dataclass(frozen=True)
class CurrentPeak:
    """Peak of the armature current after a voltage step (the starting current).

    Attributes
    ----------
    peak : float
        Largest armature current, A (the final current when the current never exceeds it).
    time : float
        Time of the peak after the step, s; NaN when there is none.
    final : float
        Steady-state armature current, A (0 for a lab motor at no load: it has no friction).
    """

    peak: float
    time: float
    final: float


def starting_current(
    motor: DCMotorParams | SeparatelyExcitedMotor, voltage: float, load_torque: float = 0.0
) -> CurrentPeak:
    """Peak armature current after switching a motor on at rest (document 003 §3.6 item 2.1).

    Parameters
    ----------
    motor : DCMotorParams or SeparatelyExcitedMotor
        The motor.
    voltage : float
        Armature voltage step, V, finite and > 0.
    load_torque : float, optional
        Load torque applied with the step, N·m; default 0 (no load).

    Returns
    -------
    CurrentPeak
        The peak current, its time and the final current.

    Raises
    ------
    MotorParameterError
        If the motor, the voltage (≤ 0 or not finite) or the load torque is invalid.

    Notes
    -----
    The peak is the first zero of ``di_a/dt = [0 1]·e^{At}·w``. It is bracketed by marching
    ``e^{A(t + h)}·w = e^{Ah}·(e^{At}·w)`` in steps h of an eighth of the fastest time constant
    (or of the half period π/ω_d when the poles are complex), one matrix exponential for the
    whole march, until the slope changes sign; Brent's method then refines the zero on the
    exact ``e^{At}·w``. The slope at t = 0 is ``u/L_a > 0``.
    """
    params = _params(motor)
    u = _finite_real("voltage (V)", voltage)
    if u <= 0.0:
        raise MotorParameterError(f"voltage (V) must be > 0 to start the motor, got {u!r}")
    w = _forcing(params, u, load_torque)
    a = params.state_space().A
    final = float(np.linalg.solve(a, -w)[1])
    poles = np.linalg.eigvals(a)
    scale = 1.0 / float(np.max(np.abs(poles)))
    if np.any(poles.imag != 0.0):
        scale = min(scale, math.pi / float(np.max(np.abs(poles.imag))))
    step = scale / _GRID_PER_SPACING
    # Ten slowest time constants: a first turn of the current, if any, comes well before.
    steps = math.ceil(10.0 / float(np.min(np.abs(poles.real))) / step)
    advance = expm(a * step)
    slope_vector = w.copy()  # e^{At}·w at t = k·step
    for k in range(steps):
        following = advance @ slope_vector
        if following[1] <= 0.0:
            t_peak = _root(lambda t: float((expm(a * t) @ w)[1]), k * step, (k + 1) * step, scale)
            peak = float(_state_after_step(params, np.array([t_peak]), w)[0, 1])
            return CurrentPeak(peak=peak, time=t_peak, final=final)
        slope_vector = following
    return CurrentPeak(peak=final, time=math.nan, final=final)


def load_disturbance_transfer(
    motor: SeparatelyExcitedMotor, kp: float, ki: float = 0.0
) -> Rational:
    """ω(s)/M_R(s) of the lab motor's speed loop closed by ``C(s) = Kp + Ki/s``.

    Built from the block diagram of document 003 (eqs. 3.15–3.17, Fig. 3.2): the armature
    ``W_e = (1/R_AΣ)/(T_A·s + 1)`` (eq. 3.16) from ``U_A − E_M`` to ``I_A``, the mechanics
    ``W_m = KΦ/(J·s) = R_AΣ/(KΦ·T_M·s)`` (eq. 3.17) from ``I_A − I_S`` to ω, the back EMF
    ``E_M = KΦ·ω``, and the controller ``U_A = −C·ω`` (the reference is held, so only the load's
    effect is followed).
    Then ``I_A = −W_e·(C + KΦ)·ω`` (eqs. 3.29, 3.30) and, closing the loop (eq. 3.27),
    ``ω/I_S = −W_m/(1 + W_m·W_e·(C + KΦ))``; the load torque is ``M_R = KΦ·I_S``.

    The result is ``−k_S·(T_A·s + 1)/(T_A·T_M·s² + T_M·s + 1 + k_M·C)``, which is also what the
    state space gives. Eq. 3.14's open-loop ``k_S/(T_A·T_M·s² + T_M·s + 1)`` lacks the zero
    ``T_A·s + 1``: its derivation (eq. 3.5) differentiates ``I_A`` with M_R held constant (the
    document's simplification 3), so it holds for a constant load only. The static gain, all that
    the steady-state error needs, is the same in both.

    Parameters
    ----------
    motor : SeparatelyExcitedMotor
        A lab motor.
    kp : float
        Proportional gain, V per rad/s.
    ki : float, optional
        Integral gain, V per rad; 0 (the default) is P control.

    Returns
    -------
    Rational
        ω/M_R, (rad/s)/(N·m). Its denominator is the closed loop's characteristic polynomial
        ``T_A·T_M·s³ + T_M·s² + (Kp + KΦ)·s + Ki`` (PI) or ``T_A·T_M·s² + T_M·s + Kp + KΦ`` (P).

    Raises
    ------
    MotorParameterError
        If ``motor`` is not a lab motor.
    ncs_testbed.margins.quasipoly.MarginError
        If a gain is not a finite number or both are zero.
    """
    lab = _lab_motor(motor)
    r = lab.nameplate.r_armature_ohm
    electric = Rational([1.0 / r], [1.0, lab.T_A])  # eq. 3.16
    # Eq. 3.17 in its first and middle forms, KΦ/(J·s) = R_AΣ/(KΦ·T_M·s); the document's last
    # form R_AΣ/(T_M·s) has lost the factor 1/KΦ of the middle one.
    mechanical = Rational([r / lab.k_phi], [0.0, lab.T_M])
    around = electric * (controller(kp, ki) + lab.k_phi)
    return mechanical.feedback(around) * (-1.0 / lab.k_phi)


def steady_state_load_error(
    motor: SeparatelyExcitedMotor, kp: float, ki: float = 0.0, load_torque: float | None = None
) -> float:
    """Steady-state speed error after a step of load torque, by the final value theorem, rad/s.

    ``e_ss = −lim_{s→0} s·(ω/M_R)(s)·M/s = −(ω/M_R)(0)·M``: the speed the load takes away from
    the held reference. With an integrator (``ki > 0``) it is 0; with P control it is
    ``k_S·M/(1 + Kp·k_M)``.

    Parameters
    ----------
    motor : SeparatelyExcitedMotor
        A lab motor.
    kp : float
        Proportional gain, V per rad/s.
    ki : float, optional
        Integral gain, V per rad; default 0 (P control).
    load_torque : float, optional
        Height of the load step M, N·m; default the rated load ``KΦ·I_load``.

    Returns
    -------
    float
        The error, rad/s (positive when the load slows the motor).

    Raises
    ------
    ValueError
        If the closed loop is not stable (a pole with real part ≥ 0): the final value theorem
        does not apply then. MotorParameterError (a ValueError) for an invalid motor or torque.
    """
    lab = _lab_motor(motor)
    torque = (
        lab.load_torque_rated()
        if load_torque is None
        else _finite_real("load_torque (N·m)", load_torque)
    )
    closed = load_disturbance_transfer(lab, kp, ki)
    poles = closed.poles()
    if np.any(poles.real >= 0.0):
        raise ValueError(
            f"the speed loop with kp = {kp!r}, ki = {ki!r} is not stable (poles "
            f"{np.round(poles, 6).tolist()}): the final value theorem does not apply"
        )
    # + 0.0 turns the −0.0 of an exact zero (an integrator's) into 0.0.
    return -closed.dc_gain() * torque + 0.0
