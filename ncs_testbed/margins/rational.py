"""Rational transfer functions and the delayed loop L(s)·e^{-sT} built from them.

A plant is any real rational G(s) = N(s)/D(s) (a motor preset, a lab motor, or coefficients
given by the user), the controller C(s) is P, PI, PD, PID or a constant gain, and the loop is
L(s)·e^{-sT} with L = C·G. Its characteristic equation 1 + L(s)e^{-sT} = 0 is
P(s) + Q(s)e^{-sT} = 0 with P = D_C·D_G and Q = N_C·N_G (document 000, eqs. 4–5), which is the
:class:`~ncs_testbed.margins.quasipoly.QuasiPolynomial` every margin method takes.

The products are formed without cancelling common factors: a pole cancelled by a zero is still
a root of the closed loop, and hiding it would hide an unstable mode.

The algebra of block diagrams (series, parallel, feedback; document 003, eqs. 3.27–3.30) is
here too, so that a diagram can be reduced to the loop it describes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npp

from ncs_testbed.margins.characteristic import controller_polynomials
from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial, horner

__all__ = ["DelayedLoop", "Rational", "controller", "motor_plant"]


def _coefficients(name: str, values: object) -> np.ndarray:
    """Finite real coefficients as a float array, trailing (highest-power) zeros trimmed."""
    try:
        arr = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError) as exc:
        raise MarginError(f"{name}: expected numbers, got {values!r}") from exc
    if arr.ndim != 1 or arr.size == 0:
        raise MarginError(f"{name}: expected a non-empty list of coefficients")
    if not np.all(np.isfinite(arr)):
        raise MarginError(f"{name}: coefficients must be finite, got {arr.tolist()}")
    nonzero = np.flatnonzero(arr)
    if nonzero.size == 0:
        raise MarginError(f"{name} is identically zero")
    return arr[: nonzero[-1] + 1].copy()


@dataclass(frozen=True, eq=False)
class Rational:
    """G(s) = num(s)/den(s), real coefficients in **ascending** powers of s.

    Parameters
    ----------
    num, den : array_like
        Ascending coefficients ``[c0, c1, ...]``; use :meth:`from_descending` for the
        MATLAB/numpy order. Both must be finite and not identically zero.
    """

    num: np.ndarray
    den: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "num", _coefficients("numerator", self.num))
        object.__setattr__(self, "den", _coefficients("denominator", self.den))

    @classmethod
    def from_descending(cls, num: Sequence[float], den: Sequence[float]) -> Rational:
        """From coefficients in descending powers, as ``tf([1], [1, 2, 1])`` takes them."""
        return cls(_reversed("numerator", num), _reversed("denominator", den))

    @classmethod
    def constant(cls, gain: float) -> Rational:
        """The constant transfer function ``gain``."""
        return cls([gain], [1.0])

    @classmethod
    def from_control(cls, tf: Any) -> Rational:
        """From a SISO ``control.TransferFunction`` (python-control; continuous time).

        Raises
        ------
        MarginError
            If ``tf`` is not SISO or is discrete-time.
        """
        if getattr(tf, "ninputs", 1) != 1 or getattr(tf, "noutputs", 1) != 1:
            raise MarginError("only SISO transfer functions describe a single loop")
        if getattr(tf, "dt", 0) not in (0, None):
            raise MarginError(
                f"a discrete-time transfer function (dt = {tf.dt}) is not a plant here"
            )
        return cls.from_descending(tf.num[0][0], tf.den[0][0])

    def to_control(self) -> Any:
        """As a ``control.TransferFunction`` (imports python-control)."""
        import control

        return control.tf(self.num[::-1].tolist(), self.den[::-1].tolist())

    @property
    def num_descending(self) -> np.ndarray:
        """Numerator coefficients in descending powers."""
        return self.num[::-1].copy()

    @property
    def den_descending(self) -> np.ndarray:
        """Denominator coefficients in descending powers."""
        return self.den[::-1].copy()

    @property
    def relative_degree(self) -> int:
        """The degree of den minus that of num: > 0 for a strictly proper transfer function."""
        return (self.den.size - 1) - (self.num.size - 1)

    def __call__(self, s: complex | np.ndarray) -> complex | np.ndarray:
        """G(s) (s in rad/s; a scalar or an array)."""
        return horner(self.num, s) / horner(self.den, s)

    def poles(self) -> np.ndarray:
        """Roots of the denominator, rad/s, sorted."""
        return np.sort_complex(npp.polyroots(self.den)) if self.den.size > 1 else np.array([])

    def zeros(self) -> np.ndarray:
        """Roots of the numerator, rad/s, sorted."""
        return np.sort_complex(npp.polyroots(self.num)) if self.num.size > 1 else np.array([])

    def dc_gain(self) -> float:
        """G(0); ±inf with a pole at the origin."""
        if self.den[0] == 0.0:
            return math.copysign(math.inf, float(self.num[0])) if self.num[0] else math.nan
        return float(self.num[0] / self.den[0])

    def __mul__(self, other: Rational | float) -> Rational:
        """Series connection (document 003, eq. 3.30); no factor is cancelled."""
        o = other if isinstance(other, Rational) else Rational.constant(float(other))
        return Rational(npp.polymul(self.num, o.num), npp.polymul(self.den, o.den))

    __rmul__ = __mul__

    def __add__(self, other: Rational | float) -> Rational:
        """Parallel connection (document 003, eq. 3.29)."""
        o = other if isinstance(other, Rational) else Rational.constant(float(other))
        num = npp.polyadd(npp.polymul(self.num, o.den), npp.polymul(o.num, self.den))
        return Rational(num, npp.polymul(self.den, o.den))

    __radd__ = __add__

    def feedback(self, other: Rational | float = 1.0, sign: int = -1) -> Rational:
        """The closed loop of this forward path and ``other`` (document 003, eqs. 3.27 and 3.28).

        Parameters
        ----------
        other : Rational or float
            The feedback path H(s). Default: unity feedback.
        sign : {-1, +1}
            −1 for negative feedback, G/(1 + GH); +1 for positive, G/(1 − GH).
        """
        if sign not in (-1, 1):
            raise MarginError(f"sign must be -1 or +1, got {sign!r}")
        o = other if isinstance(other, Rational) else Rational.constant(float(other))
        num = npp.polymul(self.num, o.den)
        loop = npp.polymul(self.num, o.num)
        base = npp.polymul(self.den, o.den)
        den = npp.polysub(base, loop) if sign == 1 else npp.polyadd(base, loop)
        return Rational(num, den)

    def describe(self, digits: int = 4) -> str:
        """``(num)/(den)`` in descending powers of s."""
        return f"({_poly_text(self.num, digits)})/({_poly_text(self.den, digits)})"

    def to_dict(self) -> dict[str, list[float]]:
        """Descending coefficients, as given on the command line."""
        return {"num": self.num_descending.tolist(), "den": self.den_descending.tolist()}


def _reversed(name: str, values: object) -> np.ndarray:
    """Descending coefficients as an ascending array (leading zeros are dropped)."""
    try:
        arr = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError) as exc:
        raise MarginError(f"{name}: expected numbers, got {values!r}") from exc
    return arr[::-1]


def _poly_text(coef: np.ndarray, digits: int) -> str:
    """Descending-power text of a polynomial in s, e.g. ``s^2 + 2s + 1``."""
    terms: list[tuple[str, str]] = []
    for power in range(coef.size - 1, -1, -1):
        c = float(coef[power])
        if c == 0.0:
            continue
        mag = f"{abs(c):.{digits}g}"
        var = "" if power == 0 else ("s" if power == 1 else f"s^{power}")
        terms.append(("-" if c < 0 else "+", var if (mag == "1" and var) else mag + var))
    if not terms:
        return "0"
    text = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    return text + "".join(f" {sign} {body}" for sign, body in terms[1:])


def controller(kp: float = 0.0, ki: float = 0.0, kd: float = 0.0) -> Rational:
    """C(s) = Kp + Ki/s + Kd·s: P (Ki = Kd = 0, a constant gain), PI, PD or PID.

    Parameters
    ----------
    kp : float
        Proportional gain (plant input units per output unit).
    ki : float
        Integral gain, per second.
    kd : float
        Derivative gain, seconds.
    """
    num, den = controller_polynomials(kp, ki, kd)
    return Rational(num, den)


def motor_plant(motor: Any) -> Rational:
    """The voltage-to-speed G(s) of a :class:`~dc_motor_sim.model.DCMotorParams` (eq. 2)."""
    num, den = motor.transfer_function()
    return Rational.from_descending(num, den)


@dataclass(frozen=True, eq=False)
class DelayedLoop:
    """The loop C(s)·G(s)·e^{-sT} under negative unity feedback.

    Parameters
    ----------
    plant : Rational
        G(s).
    controller : Rational
        C(s); :func:`controller` builds the P/PI/PD/PID forms.
    delay : float
        T, the total loop delay, s (≥ 0). Only the sum of the delays on the two paths
        matters for the LTI loop (document 000, §2).
    label : str
        What the loop is, for reports.
    """

    plant: Rational
    controller: Rational
    delay: float = 0.0
    label: str = ""

    def __post_init__(self) -> None:
        t = float(self.delay)
        if not math.isfinite(t) or t < 0.0:
            raise MarginError(f"the delay must be finite and >= 0 s, got {self.delay!r}")
        object.__setattr__(self, "delay", t)

    @property
    def open_loop(self) -> Rational:
        """L(s) = C(s)·G(s), without the delay."""
        return self.controller * self.plant

    def with_delay(self, delay: float) -> DelayedLoop:
        """The same loop with another delay T, s."""
        return DelayedLoop(self.plant, self.controller, delay, self.label)

    def scaled(self, k: float) -> DelayedLoop:
        """The loop with its gain multiplied by k (the controller becomes k·C)."""
        return DelayedLoop(self.plant, self.controller * float(k), self.delay, self.label)

    def equation(self) -> QuasiPolynomial:
        """P(s) + Q(s)e^{-sT}: P = den L, Q = num L.

        Raises
        ------
        MarginError
            If L is not strictly proper (a PD or PID on a plant of relative degree one, or an
            improper plant): the equation is then neutral, and its margin is not defined by the
            methods here.
        """
        lo = self.open_loop
        if lo.relative_degree <= 0:
            raise MarginError(
                f"the loop L(s) = {lo.describe()} is not strictly proper (relative degree "
                f"{lo.relative_degree}): with a delay its characteristic equation is neutral, "
                "which the margin methods here do not analyse; use a plant of higher relative "
                "degree or drop the derivative term"
            )
        return QuasiPolynomial.from_ascending(lo.den, lo.num)

    def characteristic_polynomial(self) -> np.ndarray:
        """P(s) + Q(s), the characteristic polynomial at T = 0, ascending coefficients."""
        lo = self.open_loop
        return npp.polyadd(lo.den, lo.num)

    def frequency_response(self, omega: np.ndarray | float) -> np.ndarray | complex:
        """L(jω)·e^{-jωT} at ω in rad/s."""
        w = np.asarray(omega, dtype=float)
        return self.open_loop(1j * w) * np.exp(-1j * w * self.delay)

    def describe(self) -> str:
        """One line: the label, L(s) and T."""
        head = f"{self.label}: " if self.label else ""
        return f"{head}L(s) = {self.open_loop.describe()}, T = {self.delay:g} s"
