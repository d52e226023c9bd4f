"""Event-driven exact simulator of the DC motor (the pure core of the motor node).

Between two events (a sample, a command, a load step) the armature voltage and
the load torque are constant, so the linear model of
:meth:`~dc_motor_sim.model.DCMotorParams.state_space` (states
``x = [ω rad/s, i_a A, θ rad]``) has the exact solution::

    x(t+Δ) = Φ(Δ)·x(t) + Γ_u(Δ)·u + Γ_T(Δ)·T_l

with ``Φ = e^{AΔ}`` and ``[Γ_u Γ_T] = ∫₀^Δ e^{As} ds·[B E]``.  The simulator
applies it from event to event, so the result does not depend on how an
interval is split (no step size, no integration error beyond rounding).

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
fraction of its cost (about 3 µs against 20 µs).  Coefficients are also
cached per interval length (ns) in a small LRU, because in lockstep runs the
same intervals recur.

Time is integer nanoseconds throughout; load-step instants (s since the
simulator's start) are rounded to the nearest ns.
"""

from __future__ import annotations

import cmath
import math
import operator
from collections import OrderedDict
from collections.abc import Sequence
from numbers import Integral, Real
from typing import NamedTuple

import numpy as np

from .load import LoadSchedule
from .model import DCMotorParams, MotorParameterError

__all__ = [
    "MotorSimulator",
    "Sample",
    "discretize_motor",
]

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

_NS = 1e-9  # s per ns


class Sample(NamedTuple):
    """One measurement of the simulated motor.

    Attributes
    ----------
    t_ns : int
        Time of the sample, ns.
    position : float
        Shaft angle θ, rad (true value).
    velocity : float
        Shaft speed ω, rad/s, with the measurement noise added (the only
        noisy field).
    current : float
        Armature current i_a, A (true value).
    voltage : float
        Armature voltage applied from ``t_ns`` on, V (after saturation, trip
        or safe state).
    load_torque : float
        Load torque at ``t_ns``, N·m (right-continuous at load steps).
    """

    t_ns: int
    position: float
    velocity: float
    current: float
    voltage: float
    load_torque: float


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


# ---------------------------------------------------------------- validation


def _check_v_max(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or math.isnan(value) or value <= 0:
        raise MotorParameterError(f"v_max (V) must be > 0 (inf: no saturation), got {value!r}")
    return float(value)


def _check_noise_std(value: object) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, Real)
        or not math.isfinite(value)
        or value < 0
    ):
        raise MotorParameterError(
            f"noise_std (velocity noise, rad/s) must be finite and >= 0, got {value!r}"
        )
    return float(value)


def _check_omega_trip(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or math.isnan(value) or value <= 0:
        raise MotorParameterError(
            f"omega_trip (rad/s) must be > 0 (inf: never trips), got {value!r}"
        )
    return float(value)


def _check_seed(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or value < 0:
        raise MotorParameterError(f"seed must be an int >= 0, got {value!r}")
    return int(value)


def _check_params(value: object) -> DCMotorParams:
    if not isinstance(value, DCMotorParams):
        raise MotorParameterError(
            f"params must be a DCMotorParams, got {value!r} of type {type(value).__name__}"
        )
    return value


def _check_load(value: object) -> LoadSchedule:
    if not isinstance(value, LoadSchedule):
        raise MotorParameterError(
            f"load must be a LoadSchedule, got {value!r} of type {type(value).__name__}"
        )
    return value


def _as_ns(t_ns: object, name: str = "t_ns") -> int:
    """Return ``t_ns`` as an int, refusing floats and bools (times are integer ns)."""
    if type(t_ns) is int:
        return t_ns
    if not isinstance(t_ns, bool):
        try:
            return operator.index(t_ns)  # numpy integers are fine
        except TypeError:
            pass
    raise TypeError(
        f"{name} must be an integer number of ns, got {t_ns!r} of type {type(t_ns).__name__}"
    )


# Noise is drawn in blocks: one numpy call per sample would cost more than the integration.
_NOISE_BLOCK = 256


class MotorSimulator:
    """Event-driven exact simulation of the DC motor of doc 000 eq. (1).

    Between events the armature voltage is held and the load torque follows its
    piecewise-constant schedule; each :meth:`advance` applies the exact
    transition over the elapsed time (see the module docstring), split at
    load-step instants.  All times are integer ns on the node's clock.

    Parameters
    ----------
    params : DCMotorParams
        Motor constants.
    v_max : float, optional
        Voltage limit, V, > 0: commands are saturated to ±v_max.  ``inf``
        (default) means no limit.
    load : LoadSchedule, optional
        Load torque schedule, times in s since ``start_ns``.  Default no load.
    noise_std : float, optional
        Standard deviation of the white Gaussian noise added to the *reported*
        velocity only, rad/s, finite >= 0 (default 0).  Position and current
        are reported exactly; the true state never sees the noise.
    seed : int, optional
        Seed (>= 0) of ``numpy.random.default_rng`` for the noise: the same
        seed and the same call sequence give the same samples.  Default 0.
    omega_trip : float, optional
        Divergence guard, rad/s, > 0: when |ω| exceeds it after an advance the
        simulator trips (see :meth:`advance`).  ``inf`` (default) disables.
    start_ns : int, optional
        Time of the initial state, ns (the origin of the load schedule).
        Default 0.
    x0 : sequence of 3 floats, optional
        Initial state ``[ω rad/s, i_a A, θ rad]``; default zeros.
    cache_size : int, optional
        Number of interval lengths whose coefficients are kept (LRU), >= 1.
        Default 64.

    Raises
    ------
    MotorParameterError
        If a parameter is invalid; the message names it.
    """

    def __init__(
        self,
        params: DCMotorParams,
        *,
        v_max: float = math.inf,
        load: LoadSchedule = LoadSchedule(()),  # noqa: B008 - immutable (frozen) default
        noise_std: float = 0.0,
        seed: int = 0,
        omega_trip: float = math.inf,
        start_ns: int = 0,
        x0: Sequence[float] | None = None,
        cache_size: int = 64,
    ) -> None:
        self._params = _check_params(params)
        self._co = _coefficients(self._params)
        self._v_max = _check_v_max(v_max)
        self._noise_std = _check_noise_std(noise_std)
        self._omega_trip = _check_omega_trip(omega_trip)
        try:
            self._start_ns = _as_ns(start_ns, "start_ns")
        except TypeError as exc:
            raise MotorParameterError(str(exc)) from None
        if isinstance(cache_size, bool) or not isinstance(cache_size, Integral) or cache_size < 1:
            raise MotorParameterError(f"cache_size must be an int >= 1, got {cache_size!r}")
        self._cache_size = int(cache_size)
        self._cache: OrderedDict[int, tuple[float, ...]] = OrderedDict()
        self._t = self._start_ns
        self._w, self._i, self._th = self._parse_x0(x0)
        self._requested = 0.0  # last commanded voltage (before saturation), V
        self._u = 0.0  # applied voltage, V
        self._tripped = False
        self._trip_time_ns: int | None = None
        self._trip_count = 0
        self._rng = np.random.default_rng(_check_seed(seed))
        self._noise_buf: list[float] = []
        self._load = LoadSchedule(())
        self._load_ns: list[int] = []
        self._load_tq: list[float] = []
        self._load_k = 0  # number of load steps at or before the current time
        self._torque = 0.0
        self._install_load(_check_load(load))

    @staticmethod
    def _parse_x0(x0: Sequence[float] | None) -> tuple[float, float, float]:
        if x0 is None:
            return 0.0, 0.0, 0.0
        try:
            values = [float(v) for v in x0]
        except (TypeError, ValueError):
            raise MotorParameterError(
                f"x0 must be 3 finite numbers [ω rad/s, i_a A, θ rad], got {x0!r}"
            ) from None
        if len(values) != 3 or not all(math.isfinite(v) for v in values):
            raise MotorParameterError(
                f"x0 must be 3 finite numbers [ω rad/s, i_a A, θ rad], got {x0!r}"
            )
        return values[0], values[1], values[2]

    # ------------------------------------------------------------------ integration

    def _coeffs(self, dt_ns: int) -> tuple[float, ...]:
        """Coefficients over ``dt_ns`` from the LRU cache, computed on a miss."""
        cache = self._cache
        co = cache.get(dt_ns)
        if co is None:
            co = _discretize(self._co, dt_ns * _NS)
            cache[dt_ns] = co
            if len(cache) > self._cache_size:
                cache.popitem(last=False)
        else:
            cache.move_to_end(dt_ns)
        return co

    def _step(self, dt_ns: int, torque: float) -> None:
        """Apply the exact transition over ``dt_ns`` > 0 with the held voltage and ``torque``."""
        c = self._coeffs(dt_ns)
        w, i, u = self._w, self._i, self._u
        self._w = c[0] * w + c[1] * i + c[6] * u + c[9] * torque
        self._i = c[2] * w + c[3] * i + c[7] * u + c[10] * torque
        self._th += c[4] * w + c[5] * i + c[8] * u + c[11] * torque

    def advance(self, t_ns: int) -> None:
        """Integrate exactly from :attr:`time_ns` to ``t_ns``.

        The held voltage applies throughout; the interval is split at the
        load-step instants inside it.  Afterwards the divergence guard is
        checked: if |ω| > ``omega_trip`` the simulator trips, recording
        ``t_ns`` (the event time at which the trip is detected, not the exact
        crossing instant) as :attr:`trip_time_ns`, and holds 0 V until
        :meth:`reset_trip`.

        Parameters
        ----------
        t_ns : int
            Target time, ns, >= :attr:`time_ns` (equal: no-op).

        Raises
        ------
        ValueError
            If ``t_ns`` is earlier than the current time (time going backwards).
        TypeError
            If ``t_ns`` is not an integer.
        """
        if type(t_ns) is not int:
            t_ns = _as_ns(t_ns)
        t = self._t
        if t_ns <= t:
            if t_ns == t:
                return
            raise ValueError(f"time going backwards: advance to {t_ns} ns from the current {t} ns")
        times = self._load_ns
        k = self._load_k
        if k < len(times) and times[k] <= t_ns:
            # Split at every load step up to and including t_ns (right-continuous torque).
            torque = self._torque
            while k < len(times) and times[k] <= t_ns:
                if times[k] > t:
                    self._step(times[k] - t, torque)
                    t = times[k]
                torque = self._load_tq[k]
                k += 1
            self._load_k = k
            self._torque = torque
        if t_ns > t:
            self._step(t_ns - t, self._torque)
        self._t = t_ns
        if not self._tripped and abs(self._w) > self._omega_trip:
            self._tripped = True
            self._trip_time_ns = t_ns
            self._trip_count += 1
            self._u = 0.0

    def set_voltage(self, t_ns: int, volts: float) -> float:
        """Advance to ``t_ns``, then hold ``volts`` (saturated) from ``t_ns`` on.

        A command arriving between two samples thus takes effect at its
        arrival instant.

        Parameters
        ----------
        t_ns : int
            Arrival time of the command, ns.
        volts : float
            Requested armature voltage, V, finite.

        Returns
        -------
        float
            The applied voltage, V: ``volts`` clipped to ±v_max, or 0 while
            tripped.

        Raises
        ------
        ValueError
            If ``volts`` is NaN or infinite (the node counts and drops those
            before calling), or ``t_ns`` is in the past.
        TypeError
            If ``volts`` is not a real number or ``t_ns`` not an integer.
        """
        if type(volts) is not float:
            if isinstance(volts, bool) or not isinstance(volts, Real):
                raise TypeError(
                    f"voltage command must be a real number, got {volts!r} of type "
                    f"{type(volts).__name__}"
                )
            volts = float(volts)
        v = volts
        if not math.isfinite(v):
            raise ValueError(f"voltage command must be finite, got {v!r}")
        self.advance(t_ns)
        self._requested = v
        self._apply_voltage()
        return self._u

    def _apply_voltage(self) -> None:
        if self._tripped:
            self._u = 0.0
        else:
            v, lim = self._requested, self._v_max
            self._u = lim if v > lim else -lim if v < -lim else v

    def safe_state(self, t_ns: int) -> None:
        """Advance to ``t_ns`` and hold 0 V (watchdog expiry; not a trip).

        The next :meth:`set_voltage` restores control.
        """
        self.advance(t_ns)
        self._requested = 0.0
        self._u = 0.0

    def sample(self, t_ns: int) -> Sample:
        """Advance to ``t_ns`` and measure.

        Returns
        -------
        Sample
            True position and current, velocity plus ``N(0, noise_std²)``
            noise (drawn only while ``noise_std > 0``), the applied voltage and
            the load torque at ``t_ns``.
        """
        self.advance(t_ns)
        velocity = self._w
        if self._noise_std > 0.0:
            if not self._noise_buf:
                # Reversed so that pop() yields the block in generation order.
                self._noise_buf = self._rng.standard_normal(_NOISE_BLOCK).tolist()[::-1]
            velocity += self._noise_std * self._noise_buf.pop()
        return Sample(self._t, self._th, velocity, self._i, self._u, self._torque)

    def reset_trip(self) -> None:
        """Leave the tripped state; the voltage stays 0 until the next command.

        The stale command that was refused during the trip is not re-applied.
        If |ω| still exceeds ``omega_trip``, the next advance trips again.
        """
        if self._tripped:
            self._tripped = False
            self._trip_time_ns = None
            self._requested = 0.0
            self._u = 0.0

    # ------------------------------------------------------------------ runtime setters
    # They take effect at the current time (time_ns); call advance(t) first to
    # make them take effect at t.

    def set_v_max(self, v_max: float) -> None:
        """Change the voltage limit (V, > 0, inf ok); the held command is re-saturated."""
        self._v_max = _check_v_max(v_max)
        if self._u != 0.0 or self._requested != 0.0:
            self._apply_voltage()

    def set_noise(self, std: float, seed: int | None = None) -> None:
        """Change the velocity noise std (rad/s, finite >= 0); reseed if ``seed`` is given."""
        std = _check_noise_std(std)
        if seed is not None:
            self._rng = np.random.default_rng(_check_seed(seed))
            self._noise_buf = []
        self._noise_std = std

    def set_load(self, load: LoadSchedule) -> None:
        """Replace the load schedule (times still relative to ``start_ns``)."""
        self._install_load(_check_load(load))

    def _install_load(self, load: LoadSchedule) -> None:
        times = [self._start_ns + round(t * 1e9) for t in load.times]
        self._load = load
        self._load_ns = times
        self._load_tq = list(load.torques)
        k = 0
        while k < len(times) and times[k] <= self._t:
            k += 1
        self._load_k = k
        self._torque = self._load_tq[k - 1] if k else 0.0

    def set_omega_trip(self, omega_trip: float) -> None:
        """Change the divergence guard (rad/s, > 0, inf disables); checked at the next advance."""
        self._omega_trip = _check_omega_trip(omega_trip)

    def set_params(self, params: DCMotorParams) -> None:
        """Change the motor constants from the current time on (state kept, cache cleared)."""
        self._params = _check_params(params)
        self._co = _coefficients(self._params)
        self._cache.clear()

    # ------------------------------------------------------------------ properties

    @property
    def params(self) -> DCMotorParams:
        """Current motor constants."""
        return self._params

    @property
    def time_ns(self) -> int:
        """Time up to which the state has been integrated, ns."""
        return self._t

    @property
    def start_ns(self) -> int:
        """Time of the initial state and origin of the load schedule, ns."""
        return self._start_ns

    @property
    def state(self) -> np.ndarray:
        """Copy of the true state ``[ω rad/s, i_a A, θ rad]`` at :attr:`time_ns`."""
        return np.array([self._w, self._i, self._th])

    @property
    def voltage(self) -> float:
        """Armature voltage applied from :attr:`time_ns` on, V."""
        return self._u

    @property
    def requested_voltage(self) -> float:
        """Last commanded voltage before saturation, V (0 after a safe state or trip reset)."""
        return self._requested

    @property
    def load(self) -> LoadSchedule:
        """Current load schedule."""
        return self._load

    @property
    def load_torque(self) -> float:
        """Load torque at :attr:`time_ns`, N·m."""
        return self._torque

    @property
    def v_max(self) -> float:
        """Voltage limit, V (inf: none)."""
        return self._v_max

    @property
    def noise_std(self) -> float:
        """Velocity measurement noise std, rad/s."""
        return self._noise_std

    @property
    def omega_trip(self) -> float:
        """Divergence guard threshold, rad/s (inf: disabled)."""
        return self._omega_trip

    @property
    def tripped(self) -> bool:
        """Whether the divergence guard has tripped (voltage forced to 0)."""
        return self._tripped

    @property
    def trip_time_ns(self) -> int | None:
        """Event time at which the current trip was detected, ns (None if not tripped)."""
        return self._trip_time_ns

    @property
    def trip_count(self) -> int:
        """Number of trips so far."""
        return self._trip_count

    def cache_info(self) -> tuple[int, int]:
        """Return ``(entries, capacity)`` of the coefficient cache."""
        return len(self._cache), self._cache_size
