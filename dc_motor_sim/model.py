"""Linear model of a separately excited (permanent-field) DC motor.

The motor is the plant of Ayasun (2013), source document 000, eq. (1)::

    J·dω/dt  = −B·ω + K·i_a − T_l
    La·di_a/dt = u − Ka·ω − Ra·i_a
    dθ/dt    = ω

with the transfer function from armature voltage u to speed ω of eq. (2)::

    G(s) = (K/(J·La)) / (s² + (Ra/La + B/J)·s + (Ra·B + K·Ka)/(J·La))

Everything here is plain numpy/scipy; no ROS import, so the node shell and the
theory code can both use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from numbers import Real
from typing import NamedTuple

import numpy as np

__all__ = [
    "AYASUN_2013",
    "DCMotorParams",
    "MotorParameterError",
    "StateSpace",
    "zoh_discretize",
]


class MotorParameterError(ValueError):
    """A motor parameter, preset name or integration interval is invalid."""


def _as_finite_real(name: str, value: object) -> float:
    """Return ``float(value)`` after refusing bools, non-reals, NaN and ±inf."""
    # bool is an int subclass, so True would silently become 1.0 without this check.
    if isinstance(value, bool | np.bool_) or not isinstance(value, Real):
        raise MotorParameterError(
            f"{name} must be a real number, got {value!r} of type {type(value).__name__}"
        )
    result = float(value)
    if not math.isfinite(result):
        raise MotorParameterError(f"{name} must be finite, got {result!r}")
    return result


def _require(name: str, value: object, *, allow_zero: bool) -> float:
    """Return ``value`` as a finite float that is > 0 (or >= 0 when ``allow_zero``)."""
    result = _as_finite_real(name, value)
    if allow_zero and result < 0.0:
        raise MotorParameterError(f"{name} must be >= 0, got {result!r}")
    if not allow_zero and result <= 0.0:
        raise MotorParameterError(f"{name} must be > 0, got {result!r}")
    return result


# Human-readable name and sign rule of each field, used in error messages.
_FIELD_RULES: dict[str, tuple[str, bool]] = {
    "J": ("J (rotor inertia, kg·m²)", False),
    "La": ("La (armature inductance, H)", False),
    "Ra": ("Ra (armature resistance, Ω)", False),
    "B": ("B (viscous friction, N·m·s/rad)", True),
    "K": ("K (torque constant, N·m/A)", False),
    "Ka": ("Ka (back-EMF constant, V·s/rad)", False),
}


class StateSpace(NamedTuple):
    """Continuous-time state-space matrices of the motor.

    ``dx/dt = A·x + B·u + E·T_l`` and ``ω = C·x``, with states
    ``x = [ω (rad/s), i_a (A)]`` (and ``θ (rad)`` appended when the position is
    included), input ``u`` the armature voltage (V) and disturbance ``T_l`` the
    load torque (N·m) opposing the motion.

    Attributes
    ----------
    A : numpy.ndarray
        State matrix, shape (n, n); each entry has the units that make
        ``A·x`` a time derivative of ``x`` (e.g. ``K/J`` in rad/(A·s²)).
    B : numpy.ndarray
        Voltage input column, shape (n, 1), per V.
    E : numpy.ndarray
        Load-torque disturbance column, shape (n, 1), per N·m (negative entry
        on dω/dt: the load opposes the motor torque).
    C : numpy.ndarray
        Output row selecting ω (rad/s), shape (1, n).
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray


@dataclass(frozen=True)
class DCMotorParams:
    """Physical constants of a DC motor with constant field, doc 000 eq. (1).

    All fields are stored as Python floats after validation.

    Parameters
    ----------
    J : float
        Combined inertia of rotor and load, kg·m², > 0.
    La : float
        Armature inductance, H, > 0.
    Ra : float
        Armature resistance, Ω, > 0.
    B : float
        Viscous friction coefficient, N·m·s/rad, >= 0.
    K : float
        Torque constant, N·m/A, > 0.
    Ka : float
        Back-EMF constant, V·s/rad, > 0 (equal to K in SI units for an ideal
        machine, but kept separate as in the paper).

    Raises
    ------
    MotorParameterError
        If a field is not a real number, is NaN or infinite, or breaks its
        sign rule; the message names the field, its value and the rule.
    """

    J: float
    La: float
    Ra: float
    B: float
    K: float
    Ka: float

    def __post_init__(self) -> None:
        for f in fields(self):
            label, allow_zero = _FIELD_RULES[f.name]
            # frozen=True forbids normal assignment; normalise to float once here.
            object.__setattr__(
                self, f.name, _require(label, getattr(self, f.name), allow_zero=allow_zero)
            )

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """Voltage-to-speed transfer function G(s) of doc 000 eq. (2).

        Returns
        -------
        num : numpy.ndarray
            Numerator ``[K/(J·La)]``, rad/(V·s³), descending powers of s.
        den : numpy.ndarray
            Monic denominator ``[1, Ra/La + B/J, (Ra·B + K·Ka)/(J·La)]`` in
            descending powers of s (units 1, 1/s, 1/s²).
        """
        jl = self.J * self.La
        num = np.array([self.K / jl])
        den = np.array([1.0, self.Ra / self.La + self.B / self.J, self._loop_gain() / jl])
        return num, den

    def state_space(self, with_position: bool = False) -> StateSpace:
        """State-space form of doc 000 eq. (1).

        Parameters
        ----------
        with_position : bool, optional
            Append the shaft angle θ (rad), ``dθ/dt = ω``, as a third state.

        Returns
        -------
        StateSpace
            ``(A, B, E, C)`` with states ``[ω (rad/s), i_a (A)]`` or
            ``[ω, i_a, θ (rad)]``, input armature voltage (V), disturbance load
            torque (N·m) and output ω (rad/s).
        """
        n = 3 if with_position else 2
        a = np.zeros((n, n))
        a[0, 0] = -self.B / self.J
        a[0, 1] = self.K / self.J
        a[1, 0] = -self.Ka / self.La
        a[1, 1] = -self.Ra / self.La
        if with_position:
            a[2, 0] = 1.0
        b = np.zeros((n, 1))
        b[1, 0] = 1.0 / self.La
        e = np.zeros((n, 1))
        e[0, 0] = -1.0 / self.J
        c = np.zeros((1, n))
        c[0, 0] = 1.0
        return StateSpace(a, b, e, c)

    def dc_gain(self) -> float:
        """Steady-state speed per volt, ``G(0) = K/(Ra·B + K·Ka)``, in (rad/s)/V."""
        return self.K / self._loop_gain()

    def steady_state(self, voltage: float, load_torque: float = 0.0) -> tuple[float, float]:
        """Equilibrium of eq. (1) under constant voltage and load torque.

        Parameters
        ----------
        voltage : float
            Armature voltage u, V.
        load_torque : float, optional
            Load torque T_l, N·m, opposing the motion (default 0).

        Returns
        -------
        omega : float
            Speed ``(K·u − Ra·T_l)/(Ra·B + K·Ka)``, rad/s.
        current : float
            Armature current ``(B·u + Ka·T_l)/(Ra·B + K·Ka)``, A.

        Raises
        ------
        MotorParameterError
            If ``voltage`` or ``load_torque`` is not a finite real number.
        """
        u = _as_finite_real("voltage (V)", voltage)
        t_l = _as_finite_real("load_torque (N·m)", load_torque)
        g = self._loop_gain()
        return (self.K * u - self.Ra * t_l) / g, (self.B * u + self.Ka * t_l) / g

    def _loop_gain(self) -> float:
        """Return ``Ra·B + K·Ka`` (N·m·V·s/(A·rad)), the determinant-like term of eq. (2)."""
        return self.Ra * self.B + self.K * self.Ka


# Constants of doc 000 §4.1 (Ayasun 2013, taken there from its ref. [5]).
# The paper prints B = 47.3×10⁻³ N·m·s/rad, a misprint: its own Step-1
# characteristic equation has p2 = Ra/La + B/J = 28.583, which needs
# B ≈ 47.3×10⁻⁶ (B = 47.3×10⁻³ would give p2 ≈ 1137.8).  Note that the printed
# p2 = 28.583, p1 = 60.404, the τ = 0 roots and τ* = 0.04713 s are all reproduced
# to the printed digits by B = 47.4×10⁻⁶; with 47.3×10⁻⁶ the listed constants
# give p2 = 28.5809, p1 = 60.340 and τ* = 0.047123 s.
AYASUN_2013 = DCMotorParams(J=42.6e-6, La=0.170, Ra=4.67, B=47.3e-6, K=14.7e-3, Ka=14.7e-3)
"""DC motor of Ayasun (2013), doc 000 §4.1.

J = 42.6×10⁻⁶ kg·m², La = 170 mH, Ra = 4.67 Ω, B = 47.3×10⁻⁶ N·m·s/rad,
K = Ka = 14.7×10⁻³ (N·m/A, V·s/rad).  The paper prints B = 47.3×10⁻³, but its
own characteristic equation (p2 = 28.583 in Step 1 of §4.1) needs a B of order
10⁻⁶; 47.3×10⁻³ would give p2 ≈ 1137.8.  (The printed p2, p1 = 60.404 and roots
are matched to all printed digits by B = 47.4×10⁻⁶; the listed 47.3×10⁻⁶ gives
p2 = 28.5809, p1 = 60.340.)
"""


def zoh_discretize(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization over one interval.

    ``Φ = e^{A·h}`` and ``Γ = ∫₀ʰ e^{A·s} ds · B``, both read off
    ``expm([[A, B], [0, 0]]·h) = [[Φ, Γ], [0, I]]``.  With the input held
    constant over ``[t, t+h)``, ``x(t+h) = Φ·x(t) + Γ·u(t)`` exactly, for any
    ``h`` (so irregular event times can be integrated without error).

    Parameters
    ----------
    a : array_like
        State matrix, shape (n, n), 1/s.
    b : array_like
        Input matrix, shape (n,) or (n, m); several columns (e.g. voltage and
        load torque) are discretized together.
    h : float
        Interval length, s, finite and >= 0.

    Returns
    -------
    phi : numpy.ndarray
        State transition matrix, shape (n, n), dimensionless.
    gamma : numpy.ndarray
        Input matrix of the discrete system, same shape as ``b`` (units of
        ``b`` times s).

    Raises
    ------
    MotorParameterError
        If ``h`` is negative, NaN or infinite, or the shapes do not match.
    """
    h = _require("h (interval, s)", h, allow_zero=True)
    a = np.asarray(a, dtype=float)
    b_in = np.asarray(b, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise MotorParameterError(f"a must be a square matrix, got shape {a.shape}")
    n = a.shape[0]
    b2 = b_in.reshape(n, 1) if b_in.ndim == 1 else b_in
    if b2.ndim != 2 or b2.shape[0] != n:
        raise MotorParameterError(f"b must have {n} rows to match a, got shape {b_in.shape}")
    m = b2.shape[1]
    if h == 0.0:
        # expm(0) is exactly I anyway; return early so callers get exact zeros for Γ.
        return np.eye(n), np.zeros_like(b_in)
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a * h
    block[:n, n:] = b2 * h
    import scipy.linalg  # here, not at the top: it costs the node processes 0.2 s to start

    exp_block = scipy.linalg.expm(block)
    phi = exp_block[:n, :n]
    gamma = exp_block[:n, n:]
    return phi, gamma.reshape(b_in.shape)
