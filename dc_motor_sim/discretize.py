"""Exact zero-order-hold discretization of the DC motor, in closed form (pure).

Over an interval Δ in which the armature voltage u and the load torque T_l are
held, the linear model of
:meth:`~dc_motor_sim.model.DCMotorParams.state_space` (states
``x = [ω rad/s, i_a A, θ rad]``) has the exact solution::

    x(t+Δ) = Φ(Δ)·x(t) + Γ_u(Δ)·u + Γ_T(Δ)·T_l

with ``Φ = e^{AΔ}`` and ``[Γ_u Γ_T] = ∫₀^Δ e^{As} ds·[B E]``.  This module
computes Φ and Γ; :class:`dc_motor_sim.simulator.MotorSimulator` applies them
from event to event.

Integration method
------------------
``A`` is lower block-triangular: the (ω, i_a) block ``A₂`` is 2×2 and θ is
the integral of ω.  With ``M = e^{A₂Δ}``, ``W₁ = ∫₀^Δ e^{A₂r} dr`` and
``W₂ = ∫₀^Δ (Δ−r)·e^{A₂r} dr``::

    Φ   = [[M, 0], [c·W₁, 1]],   Γ = [[W₁·[b e]], [c·W₂·[b e]]],   c = [1, 0],

where ``b, e`` are the (ω, i_a) parts of B and E.  Each 2×2 function
``f(A₂)`` is written as ``f(A₂) = E_f·I + O_f·N`` with ``m = tr(A₂)/2``,
``N = A₂ − m·I`` and ``N² = δ·I`` (Cayley–Hamilton), where
``E_f = (f(λ₁)+f(λ₂))/2`` and ``O_f = (f(λ₁)−f(λ₂))/(λ₁−λ₂)`` for the
eigenvalues ``λ = m ± √δ`` and ``f`` one of ``e^{zΔ}``, ``Δ·φ₁(zΔ)``,
``Δ²·φ₂(zΔ)`` (``φ₁(w) = (e^w−1)/w``, ``φ₂(w) = (e^w−1−w)/w²``).  Three
branches keep this accurate to a few ulps everywhere:

1. ``ρΔ <= 0.1`` (ρ bounds the spectral radius): Taylor series in ``A₂Δ``,
   carried in the ``(I, N)`` basis (scalar recurrences, no cancellation).
2. otherwise, eigenvalues well separated on the scale of Δ
   (``√|δ|·Δ >= 0.025``): the closed form above, with ``expm1`` and series for
   small ``φ`` arguments; real or complex-conjugate eigenvalues.  For real ones
   the slow eigenvalue is ``det/λ_fast`` and the diagonal entries use the
   spectral projectors, so a stiff motor (``|λ₁| ≪ |λ₂|``) loses no digits.
3. otherwise (nearly repeated eigenvalues, near-critical damping, a long
   interval): scaling and squaring of branch 1, with the doubling formulas
   ``M(2h) = M²``, ``W₁(2h) = (I+M)·W₁``, ``W₂(2h) = h·W₁ + (I+M)·W₂``.

The result agrees with :func:`~dc_motor_sim.model.zoh_discretize` (scipy's
``expm`` of the augmented matrix) to within 4e-13 of each column's largest
entry over 1 ns..10 s on all presets (measured; against an extended-precision
reference the closed form is usually the more accurate of the two), at a
fraction of its cost (about 3 µs against 20 µs).
"""

from __future__ import annotations

import cmath
import math
from numbers import Real
from typing import NamedTuple

import numpy as np

from .model import DCMotorParams, MotorParameterError

__all__ = ["discretize_motor"]

# Reciprocal factorials 1/n!, n = 0..39, for the Taylor series.
_RFACT: tuple[float, ...] = tuple(1.0 / math.factorial(n) for n in range(40))

# Branch thresholds (see the module docstring).  ρΔ <= 0.1 keeps the Taylor
# series to <= 11 terms; √|δ|Δ >= 0.025 bounds the divided-difference
# cancellation of branch 2 to a factor of about 1/(2·0.025) = 20 ulps.
_TAYLOR_MAX = 0.1
_SEPARATION_MIN = 0.025
# Below this |w| the φ functions are summed as series (cancellation-free), above
# it computed from exp/expm1 (cancellation then costs at most a factor ~16).
_PHI_SERIES_MAX = 0.25
_SERIES_TOL = 2e-17


# ---------------------------------------------------------------- 2×2 functions


class _MotorCoefficients(NamedTuple):
    """Scalars of the (ω, i_a) block ``A₂`` and of b, e (SI units) that every interval needs."""

    m: float  # tr(A₂)/2 < 0, 1/s
    n: float  # (A₂[0,0] − A₂[1,1])/2, 1/s
    a01: float  # K/J
    a10: float  # −Ka/La
    delta: float  # n² + a01·a10 (eigenvalues m ± √δ), 1/s²
    det: float  # det A₂ = (Ra·B + K·Ka)/(J·La) > 0, 1/s², free of cancellation
    rho: float  # |m| + √|δ| >= spectral radius, 1/s
    s: float  # √δ if δ > 0 else 0, 1/s
    omega_d: float  # √−δ if δ < 0 else 0 (damped frequency), rad/s
    s_plus_n: float  # s + n, without cancellation (real case)
    s_minus_n: float  # s − n, without cancellation (real case)
    lam_fast: float  # m − s (real case), 1/s
    lam_slow: float  # det/(m − s) (real case; m + s would cancel when stiff), 1/s
    b1: float  # 1/La, the only non-zero entry of b
    e0: float  # −1/J, the only non-zero entry of e


def _coefficients(params: DCMotorParams) -> _MotorCoefficients:
    """Precompute the scalars that every discretization of ``params`` needs."""
    a00 = -params.B / params.J
    a01 = params.K / params.J
    a10 = -params.Ka / params.La
    a11 = -params.Ra / params.La
    m = 0.5 * (a00 + a11)
    n = 0.5 * (a00 - a11)
    delta = n * n + a01 * a10
    det = (params.Ra * params.B + params.K * params.Ka) / (params.J * params.La)
    s = math.sqrt(delta) if delta > 0.0 else 0.0
    sp = sm = fast = slow = 0.0
    if s > 0.0:
        # (s + n)(s − n) = s² − n² = a01·a10: form the larger-magnitude one directly
        # and divide for the other, so neither cancels.
        if n >= 0.0:
            sp = s + n
            sm = a01 * a10 / sp
        else:
            sm = s - n
            sp = a01 * a10 / sm
        fast = m - s  # m < 0: no cancellation
        slow = det / fast
    return _MotorCoefficients(
        m=m,
        n=n,
        a01=a01,
        a10=a10,
        delta=delta,
        det=det,
        rho=abs(m) + math.sqrt(abs(delta)),
        s=s,
        omega_d=math.sqrt(-delta) if delta < 0.0 else 0.0,
        s_plus_n=sp,
        s_minus_n=sm,
        lam_fast=fast,
        lam_slow=slow,
        b1=1.0 / params.La,
        e0=-1.0 / params.J,
    )


def _phi12(w: complex | float) -> tuple[complex | float, complex | float]:
    """Return ``(φ₁(w), φ₂(w))`` for a real or complex w, accurate for all |w|."""
    if abs(w) < _PHI_SERIES_MAX:
        # Horner on φ₁ = Σ w^k/(k+1)!, φ₂ = Σ w^k/(k+2)!; 12 terms reach 1e-18 at |w| = 0.25.
        p1 = _RFACT[13]
        p2 = _RFACT[14]
        for k in range(11, -1, -1):
            p1 = p1 * w + _RFACT[k + 1]
            p2 = p2 * w + _RFACT[k + 2]
        return p1, p2
    # expm1 keeps φ₁ accurate near 0 for real w; complex w only occurs with |w| >= 0.07 here.
    p1 = (cmath.exp(w) - 1.0) / w if isinstance(w, complex) else math.expm1(w) / w
    return p1, (p1 - 1.0) / w


def _taylor(
    m: float, delta: float, h: float, rho_h: float
) -> tuple[float, float, float, float, float, float]:
    """Branch 1: ``(E0, O0, E1, O1, E2, O2)`` of M, W₁, W₂ by Taylor series (ρh <= ~0.1)."""
    mh = m * h
    dh = delta * h
    # X^n = (A₂h)^n = p·I + q·N; start at X^0 = I.
    p, q = 1.0, 0.0
    e0 = o0 = e1 = o1 = e2 = o2 = 0.0
    # |q_n|/n! <= h·(ρh)^(n-1)/(n-1)! bounds the next term of O0 relative to O0 ≈ h (the
    # slowest-converging of the six sums); `bound` tracks (ρh)^(n-1)/(n-1)!.
    bound = 1.0
    n = 0
    while True:
        r0, r1, r2 = _RFACT[n], _RFACT[n + 1], _RFACT[n + 2]
        e0 += r0 * p
        o0 += r0 * q
        e1 += r1 * p
        o1 += r1 * q
        e2 += r2 * p
        o2 += r2 * q
        n += 1
        if n > 1:
            bound *= rho_h / (n - 1)
        if bound < _SERIES_TOL or n >= 36:
            break
        p, q = mh * p + dh * q, h * p + mh * q
    return e0, o0, h * e1, h * o1, h * h * e2, h * h * o2


def _closed_form_real(
    co: _MotorCoefficients, h: float
) -> tuple[float, float, float, float, float, float, float, float, float, float]:
    """Branch 2, real eigenvalues: the 2×2 entries of M, W₁ and row 0 of W₂.

    The diagonal entries use the spectral projectors, e.g.
    ``f(A₂)[1,1] = (f(λ₁)·(s−n) + f(λ₂)·(s+n))/(2s)``, with ``s ± n`` computed
    without cancellation: the N-basis form ``E − n·O`` would cancel for a stiff
    motor, where it is a tiny difference of two terms of the size of ``f(λ₁)``.
    """
    s, sp, sm = co.s, co.s_plus_n, co.s_minus_n
    w1 = co.lam_slow * h
    w2 = co.lam_fast * h
    x1 = math.exp(w1)
    x2 = math.exp(w2)
    a1, b1 = _phi12(w1)
    a2, b2 = _phi12(w2)
    a1 *= h
    a2 *= h
    hh = h * h
    b1 *= hh
    b2 *= hh
    inv = 0.5 / s
    o0 = inv * (x1 - x2)
    o1 = inv * (a1 - a2)
    return (
        inv * (x1 * sp + x2 * sm),
        co.a01 * o0,
        co.a10 * o0,
        inv * (x1 * sm + x2 * sp),
        inv * (a1 * sp + a2 * sm),
        co.a01 * o1,
        co.a10 * o1,
        inv * (a1 * sm + a2 * sp),
        inv * (b1 * sp + b2 * sm),
        co.a01 * inv * (b1 - b2),
    )


def _closed_form_complex(
    m: float, om: float, h: float
) -> tuple[float, float, float, float, float, float]:
    """Branch 2, complex pair ``m ± iω``: ``(E0, O0, E1, O1, E2, O2)``.

    ``E_f = Re f(λ)`` and ``O_f = Im f(λ)/ω``.
    """
    w = complex(m * h, om * h)
    x = cmath.exp(w)
    a, b = _phi12(w)
    return (
        x.real,
        x.imag / om,
        h * a.real,
        h * a.imag / om,
        h * h * b.real,
        h * h * b.imag / om,
    )


def _scaled(
    m: float, delta: float, h: float, rho_h: float
) -> tuple[float, float, float, float, float, float]:
    """Branch 3: Taylor at ``h/2^k``, then k doublings (nearly repeated eigenvalues)."""
    k = max(0, math.ceil(math.log2(rho_h / _TAYLOR_MAX)))
    h0 = h / 2.0**k
    e0, o0, e1, o1, e2, o2 = _taylor(m, delta, h0, rho_h / 2.0**k)
    # Products in the (I, N) basis: (x0 + x1·N)(y0 + y1·N) = (x0y0 + δ·x1y1) + (x0y1 + x1y0)·N.
    for _ in range(k):
        p0 = 1.0 + e0  # I + M
        e2, o2 = (
            h0 * e1 + p0 * e2 + delta * o0 * o2,
            h0 * o1 + p0 * o2 + o0 * e2,
        )
        e1, o1 = p0 * e1 + delta * o0 * o1, p0 * o1 + o0 * e1
        e0, o0 = e0 * e0 + delta * o0 * o0, 2.0 * e0 * o0
        h0 *= 2.0
    return e0, o0, e1, o1, e2, o2


def _discretize(co: _MotorCoefficients, h: float) -> tuple[float, ...]:
    """Return the 12 non-trivial entries of Φ, Γ_u, Γ_T over ``h`` seconds.

    Order: ``Φ00, Φ01, Φ10, Φ11, Φ20, Φ21, Γu0, Γu1, Γu2, ΓT0, ΓT1, ΓT2``
    (Φ02 = Φ12 = 0 and Φ22 = 1 exactly).
    """
    if h == 0.0:
        return (1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    rho_h = co.rho * h
    if rho_h > _TAYLOR_MAX and co.s > 0.0 and co.s * h >= _SEPARATION_MIN:
        m00, m01, m10, m11, w00, w01, w10, w11, v00, v01 = _closed_form_real(co, h)
    else:
        if rho_h <= _TAYLOR_MAX:
            e0, o0, e1, o1, e2, o2 = _taylor(co.m, co.delta, h, rho_h)
        elif co.omega_d * h >= _SEPARATION_MIN:
            e0, o0, e1, o1, e2, o2 = _closed_form_complex(co.m, co.omega_d, h)
        else:
            e0, o0, e1, o1, e2, o2 = _scaled(co.m, co.delta, h, rho_h)
        # f(A₂) = E·I + O·N with N = [[n, a01], [a10, −n]].
        n, a01, a10 = co.n, co.a01, co.a10
        m00, m01, m10, m11 = e0 + n * o0, a01 * o0, a10 * o0, e0 - n * o0
        w00, w01, w10, w11 = e1 + n * o1, a01 * o1, a10 * o1, e1 - n * o1
        v00, v01 = e2 + n * o2, a01 * o2
    b1, e_0 = co.b1, co.e0
    # Φ = [[M, 0], [c·W₁, 1]], Γ = [[W₁·[b e]], [c·W₂·[b e]]], b = [0, b1], e = [e0, 0].
    return (
        m00,
        m01,
        m10,
        m11,
        w00,
        w01,
        w01 * b1,
        w11 * b1,
        v01 * b1,
        w00 * e_0,
        w10 * e_0,
        v00 * e_0,
    )


def discretize_motor(params: DCMotorParams, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of the motor with position, closed form.

    Same result as ``zoh_discretize(A, [B E], h)`` on
    ``params.state_space(with_position=True)`` (to a few 1e-13 of each column's
    largest entry), by the method of the module docstring.

    Parameters
    ----------
    params : DCMotorParams
        Motor constants.
    h : float
        Interval, s, finite and >= 0.

    Returns
    -------
    phi : numpy.ndarray
        ``e^{A·h}``, shape (3, 3), states ``[ω, i_a, θ]``.
    gamma : numpy.ndarray
        ``∫₀ʰ e^{As} ds·[B E]``, shape (3, 2): column 0 per V of armature
        voltage, column 1 per N·m of load torque.

    Raises
    ------
    MotorParameterError
        If ``params`` is not a DCMotorParams or ``h`` is negative or not finite.
    """
    if not isinstance(params, DCMotorParams):
        raise MotorParameterError(f"params must be a DCMotorParams, got {type(params).__name__}")
    if isinstance(h, bool) or not isinstance(h, Real) or not math.isfinite(h) or h < 0.0:
        raise MotorParameterError(f"h (interval, s) must be finite and >= 0, got {h!r}")
    c = _discretize(_coefficients(params), float(h))
    phi = np.array([[c[0], c[1], 0.0], [c[2], c[3], 0.0], [c[4], c[5], 1.0]])
    gamma = np.array([[c[6], c[9]], [c[7], c[10]], [c[8], c[11]]])
    return phi, gamma
