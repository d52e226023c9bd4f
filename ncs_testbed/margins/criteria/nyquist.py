"""The Nyquist criterion with the delay: Z = N + P₊ for the loop L(s)·e^{−sT} (pure).

For the loop of :class:`~ncs_testbed.margins.rational.DelayedLoop`, 1 + L(s)e^{−sT} = Δ(s)/P(s)
with Δ(s) = P(s) + Q(s)e^{−sT}, P = den L and Q = num L. The Nyquist contour (the imaginary axis
and a large right half-circle, indented to the right around the poles of L on the axis, so that
those are outside it) is mapped by L(s)e^{−sT} into a curve that encircles −1 clockwise
N = Z − P₊ times, where Z counts the roots of Δ with Re s > 0 and P₊ the poles of L there.

Z is not read off the curve. It is counted by the argument principle on Δ itself along the
imaginary axis: Δ is retarded (deg Q < deg P = n), so on the large half-circle Δ behaves like P
and contributes n·π, and by conjugate symmetry

    Z = n/2 − Δarg_{ω∈[0,∞)} Δ(jω) / π.

Both ends of that phase change are made rigorous rather than sampled at random:

* Tail. With g(ω) = |p_n|ω^n − Σ_{k<n}(|p_k| + |q_k|)ω^k (one sign change, so one positive root
  ω̄ by Descartes' rule), every ω ≥ Ω > ω̄ has Δ(jω) = p_n(jω)^n·(1 + r) with |r| < 1, so the
  phase of Δ follows that of p_n(jω)^n to within less than π/2 from Ω on, and the tail
  contributes exactly −Arg(Δ(jΩ)/(p_n(jΩ)^n)) (principal value).
* [0, Ω]. |dΔ(jω)/dω| ≤ M(ω) = Σ k|p_k|ω^{k−1} + Σ k|q_k|ω^{k−1} + T·Σ|q_k|ω^k, increasing in
  ω. On an interval [a, b] with min(|Δ(ja)|, |Δ(jb)|) > M(b)·(b − a)/2 the path stays in two
  overlapping discs that exclude 0, so its phase change is the principal Arg(Δ(jb)/Δ(ja)). Every
  other interval is bisected until it is accepted.

An interval can fail for ever only if Δ vanishes on it: when a sample has |Δ(jω)| ≤ rtol times
the size of its terms, Σ|p_k|ω^k + Σ|q_k|ω^k, a characteristic root is on the imaginary axis
within the tolerance, the loop is on the stability boundary and :class:`StabilityBoundaryError`
is raised; there Z is not defined.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npp

from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial, horner
from ncs_testbed.margins.rational import DelayedLoop

__all__ = [
    "ArgumentCount",
    "NyquistResult",
    "StabilityBoundaryError",
    "nyquist",
    "nyquist_curve",
    "rhp_root_count",
]

# |Δ(jω)| ≤ this × (the sum of the moduli of its terms) is a root on the axis. Evaluating Δ
# rounds at about 1e-16 of that sum, so 1e-9 is well above rounding.
DEFAULT_RTOL = 1e-9
# A pole of L with |Re p| ≤ this × max(|p|, largest pole modulus) is on the imaginary axis.
_AXIS_TOL = 1e-9
# The bisection stops with an error past these (a safeguard; the tolerance test ends it first).
_MAX_ROUNDS = 200
_MAX_SAMPLES = 5_000_000
# Initial grid: at least this many points, and enough for ωT to step by at most π/8.
_GRID = 256


class StabilityBoundaryError(MarginError):
    """A closed-loop root on the imaginary axis (within tolerance): on the stability boundary.

    Attributes
    ----------
    omega : float
        Frequency (rad/s) near which Δ(jω) vanishes.
    """

    def __init__(self, message: str, omega: float) -> None:
        super().__init__(message)
        self.omega = float(omega)


@dataclass(frozen=True)
class ArgumentCount:
    """The argument-principle count of the roots of Δ(s) = P(s) + Q(s)e^{−sT} in Re s > 0.

    Attributes
    ----------
    count : int
        Z, roots with Re s > 0, with multiplicity.
    phase_change : float
        Δarg Δ(jω) over ω ∈ [0, ∞), rad.
    omega_tail : float
        Ω, rad/s: beyond it the phase is given by the tail bound, not by samples.
    samples : int
        Evaluations of Δ(jω) used.
    """

    count: int
    phase_change: float
    omega_tail: float
    samples: int


def rhp_root_count(
    equation: QuasiPolynomial, delay: float, *, rtol: float = DEFAULT_RTOL
) -> ArgumentCount:
    """Z for P(s) + Q(s)e^{−sT} = 0 by the argument principle along the imaginary axis.

    Parameters
    ----------
    equation : QuasiPolynomial
        The retarded characteristic quasi-polynomial.
    delay : float
        T, s (≥ 0).
    rtol : float, optional
        Relative tolerance for a root on the axis (see the module notes).

    Returns
    -------
    ArgumentCount

    Raises
    ------
    StabilityBoundaryError
        If a characteristic root lies on the imaginary axis within the tolerance.
    MarginError
        If the delay is negative or not finite, ``rtol`` is not in (0, 1), or the count does not
        come out an integer (a numerical failure, reported rather than rounded away).
    """
    t = float(delay)
    if not (math.isfinite(t) and t >= 0.0):
        raise MarginError(f"the delay must be finite and >= 0 s, got {delay!r}")
    if not (isinstance(rtol, (int, float)) and 0.0 < rtol < 1.0):
        raise MarginError(f"rtol must be a number in (0, 1), got {rtol!r}")
    p, q = equation.p.coef, equation.q.coef
    n = p.size - 1
    ap, aq = np.abs(p), np.abs(q)
    aq_full = np.pad(aq, (0, n + 1 - aq.size))
    size = ap + aq_full  # moduli of the terms of Δ(jω) at ω = 1, scaled by ω^k below
    bound = _derivative_bound(ap, aq, t)

    def delta(w: np.ndarray) -> np.ndarray:
        s = 1j * w
        return horner(p, s) + horner(q, s) * np.exp(-s * t)

    def check(w: np.ndarray, d: np.ndarray) -> None:
        small = np.abs(d) <= rtol * horner(size, w).real
        if np.any(small):
            w0 = float(w[np.argmax(small)])
            raise StabilityBoundaryError(
                f"a characteristic root is on the imaginary axis near s = j{w0:.9g} rad/s "
                f"(T = {t:g} s): the loop is on the stability boundary and Z is not defined",
                w0,
            )

    omega_tail = _tail_frequency(ap, aq_full)
    steps = max(_GRID, min(math.ceil(omega_tail * t / (math.pi / 8.0)), 200_000))
    grid = np.unique(
        np.concatenate(
            (
                np.linspace(0.0, omega_tail, steps + 1),
                omega_tail * np.geomspace(1e-6, 1.0, _GRID),
            )
        )
    )
    values = delta(grid)
    check(grid, values)
    a, b, fa, fb = grid[:-1], grid[1:], values[:-1], values[1:]
    samples = grid.size
    total = 0.0
    for _ in range(_MAX_ROUNDS):
        ok = np.minimum(np.abs(fa), np.abs(fb)) > 0.5 * bound(b) * (b - a)
        total += float(np.sum(np.angle(fb[ok] / fa[ok])))
        a, b, fa, fb = a[~ok], b[~ok], fa[~ok], fb[~ok]
        if a.size == 0:
            break
        mid = 0.5 * (a + b)
        fm = delta(mid)
        check(mid, fm)
        samples += mid.size
        if samples > _MAX_SAMPLES:
            raise MarginError(
                f"the phase of Δ(jω) needed more than {_MAX_SAMPLES} samples (T = {t:g} s)"
            )
        a, b = np.concatenate((a, mid)), np.concatenate((mid, b))
        fa, fb = np.concatenate((fa, fm)), np.concatenate((fm, fb))
    else:
        raise MarginError(f"the phase of Δ(jω) was not resolved in {_MAX_ROUNDS} bisections")
    end = complex(values[-1]) / (p[-1] * (1j * omega_tail) ** n)
    total -= math.atan2(end.imag, end.real)
    z = n / 2.0 - total / math.pi
    count = round(z)
    if abs(z - count) > 1e-6 or count < 0:
        raise MarginError(f"the argument principle gave Z = {z!r}, not a count (T = {t:g} s)")
    return ArgumentCount(int(count), total, omega_tail, int(samples))


def _derivative_bound(
    ap: np.ndarray, aq: np.ndarray, t: float
) -> Callable[[np.ndarray], np.ndarray]:
    """M(ω) ≥ |dΔ(jω)/dω| on [0, ω], increasing in ω (coefficient moduli, ascending)."""
    dp = ap[1:] * np.arange(1, ap.size)
    dq = aq[1:] * np.arange(1, aq.size) if aq.size > 1 else np.zeros(1)

    def m(w: np.ndarray) -> np.ndarray:
        return (horner(dp, w) + horner(dq, w) + t * horner(aq, w)).real

    return m


def _tail_frequency(ap: np.ndarray, aq: np.ndarray) -> float:
    """Ω > ω̄, the positive root of |p_n|ω^n − Σ_{k<n}(|p_k| + |q_k|)ω^k (1 when there is none)."""
    n = ap.size - 1
    g = -(ap + aq)
    g[n] = ap[n]
    if not np.any(g[:n]):
        return 1.0  # Δ = p_n·s^n: |r| = 0 for every ω > 0
    roots = npp.polyroots(g)
    real = roots.real[(np.abs(roots.imag) <= 1e-9 * np.abs(roots)) & (roots.real > 0.0)]
    omega = 1.01 * float(real.max()) if real.size else 1.0
    # The root is simple (one sign change); make sure rounding did not leave Ω below it.
    while npp.polyval(omega, g) <= 0.0:
        omega *= 1.1
    return omega


@dataclass(frozen=True, eq=False)
class NyquistResult:
    """The Nyquist criterion for one delayed loop.

    Attributes
    ----------
    loop : DelayedLoop
        The loop analysed.
    delay : float
        T, s.
    order : int
        n = deg P, the number of characteristic roots at T = 0.
    open_loop_poles : tuple of complex
        Poles of L(s) = C(s)G(s), rad/s.
    rhp_poles : int
        P₊: poles of L with Re s > 0. Poles on the imaginary axis are indented around (the
        contour passes them on the right) and are not counted.
    axis_poles : tuple of complex
        The poles of L on the imaginary axis, rad/s.
    unstable_roots : int
        Z: closed-loop characteristic roots with Re s > 0 (argument principle on Δ).
    encirclements : int
        N = Z − P₊: clockwise encirclements of −1 by L(jω)e^{−jωT}, ω from −∞ to ∞.
    stable : bool
        Z == 0.
    phase_change : float
        Δarg Δ(jω) over ω ∈ [0, ∞), rad.
    omega_tail : float
        Ω, rad/s (see the module notes).
    samples : int
        Evaluations of Δ(jω) used.
    verdict : str
        One line for reports.
    """

    loop: DelayedLoop
    delay: float
    order: int
    open_loop_poles: tuple[complex, ...]
    rhp_poles: int
    axis_poles: tuple[complex, ...]
    unstable_roots: int
    encirclements: int
    stable: bool
    phase_change: float
    omega_tail: float
    samples: int
    verdict: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary, with the units; complex poles as [re, im]."""
        return finite_or_none(
            {
                "criterion": "nyquist",
                "loop": self.loop.describe(),
                "delay": self.delay,
                "order": self.order,
                "open_loop_poles": [[z.real, z.imag] for z in self.open_loop_poles],
                "rhp_poles": self.rhp_poles,
                "axis_poles": [[z.real, z.imag] for z in self.axis_poles],
                "unstable_roots": self.unstable_roots,
                "encirclements": self.encirclements,
                "stable": self.stable,
                "phase_change": self.phase_change,
                "omega_tail": self.omega_tail,
                "samples": self.samples,
                "verdict": self.verdict,
                "units": {
                    "delay": "s",
                    "open_loop_poles": "rad/s",
                    "phase_change": "rad",
                    "omega_tail": "rad/s",
                    "encirclements": "clockwise, of -1",
                },
            }
        )


def nyquist(loop: DelayedLoop, *, rtol: float = DEFAULT_RTOL) -> NyquistResult:
    """The Nyquist criterion with the delay for a loop C(s)G(s)e^{−sT}.

    Parameters
    ----------
    loop : DelayedLoop
        The loop; its delay T (s) is the one analysed.
    rtol : float, optional
        Relative tolerance for a closed-loop root on the imaginary axis.

    Returns
    -------
    NyquistResult

    Raises
    ------
    StabilityBoundaryError
        If a closed-loop root lies on the imaginary axis: the loop is on the stability boundary.
    MarginError
        If ``loop`` is not a DelayedLoop, or its L(s) is not strictly proper (see
        :meth:`~ncs_testbed.margins.rational.DelayedLoop.equation`).
    """
    if not isinstance(loop, DelayedLoop):
        raise MarginError(f"nyquist needs a DelayedLoop, got {type(loop).__name__}")
    equation = loop.equation()
    counted = rhp_root_count(equation, loop.delay, rtol=rtol)
    poles, on_axis, rhp = _classify_poles(equation.p.coef)
    z = counted.count
    n_enc = z - rhp
    state = "stable" if z == 0 else "unstable"
    verdict = (
        f"{state}: Z = {z} closed-loop root{'s' if z != 1 else ''} in Re s > 0 at "
        f"T = {loop.delay:g} s; P₊ = {rhp} open-loop pole{'s' if rhp != 1 else ''} there, so "
        f"L(jω)e^(-jωT) encircles -1 N = {n_enc} time{'s' if abs(n_enc) != 1 else ''} "
        "clockwise"
    )
    if on_axis:
        verdict += f" ({len(on_axis)} pole{'s' if len(on_axis) != 1 else ''} on the axis indented)"
    return NyquistResult(
        loop=loop,
        delay=loop.delay,
        order=equation.order,
        open_loop_poles=poles,
        rhp_poles=rhp,
        axis_poles=on_axis,
        unstable_roots=z,
        encirclements=n_enc,
        stable=z == 0,
        phase_change=counted.phase_change,
        omega_tail=counted.omega_tail,
        samples=counted.samples,
        verdict=verdict,
    )


def _classify_poles(den: np.ndarray) -> tuple[tuple[complex, ...], tuple[complex, ...], int]:
    """All poles, the poles on the imaginary axis, and the count with Re s > 0.

    Exact factors s of the denominator (an integrator) are taken out before the roots are
    computed, so that a pole at the origin is never mistaken for a small right-half-plane one.
    """
    zeros_at_origin = int(np.flatnonzero(den)[0])
    rest = den[zeros_at_origin:]
    roots = npp.polyroots(rest) if rest.size > 1 else np.array([], dtype=complex)
    scale = max(float(np.max(np.abs(roots))) if roots.size else 0.0, 1e-300)
    axis = np.abs(roots.real) <= _AXIS_TOL * scale
    poles = tuple(complex(x) for x in [0.0] * zeros_at_origin) + tuple(
        complex(x) for x in np.sort_complex(roots)
    )
    on_axis = tuple(complex(x) for x in [0.0] * zeros_at_origin) + tuple(
        complex(x) for x in np.sort_complex(roots[axis])
    )
    rhp = int(np.count_nonzero((roots.real > 0.0) & ~axis))
    return poles, on_axis, rhp


def nyquist_curve(loop: DelayedLoop, points: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Plot points of L(jω)e^{−jωT} for ω > 0 (the mirror ω < 0 is their conjugate).

    The grid is logarithmic over two decades beyond the extreme nonzero pole and zero moduli,
    with uniform points added (at most 200 000) so that ωT steps by at most 0.05 rad wherever
    |L(jω)| ≥ 0.05 (the delay turns the curve into a spiral; inside radius 0.05 it cannot come
    near −1). The points are for drawing only: no count is read from them.

    Parameters
    ----------
    loop : DelayedLoop
        The loop.
    points : int, optional
        Points of the logarithmic grid (≥ 10).

    Returns
    -------
    omega : numpy.ndarray
        ω, rad/s, ascending.
    values : numpy.ndarray
        L(jω)e^{−jωT}, complex, dimensionless.

    Raises
    ------
    MarginError
        If ``loop`` is not a DelayedLoop or ``points`` is not an integer ≥ 10.
    """
    if not isinstance(loop, DelayedLoop):
        raise MarginError(f"nyquist_curve needs a DelayedLoop, got {type(loop).__name__}")
    if isinstance(points, bool) or not isinstance(points, int) or points < 10:
        raise MarginError(f"points must be an integer >= 10, got {points!r}")
    lo = loop.open_loop
    moduli = np.abs(np.concatenate((lo.poles(), lo.zeros())))
    moduli = moduli[moduli > 0.0]
    w_lo = 1e-2 * float(moduli.min()) if moduli.size else 1e-2
    w_hi = 1e2 * float(moduli.max()) if moduli.size else 1e2
    omega = np.geomspace(w_lo, w_hi, points)
    if loop.delay > 0.0:
        big = np.flatnonzero(np.abs(lo(1j * omega)) >= 0.05)
        if big.size:
            # Up to the first grid point past the last one with |L| ≥ 0.05.
            w_big = float(omega[min(big[-1] + 1, omega.size - 1)])
            step = 0.05 / loop.delay
            extra = np.arange(w_lo, w_big, step)[:200_000]
            omega = np.unique(np.concatenate((omega, extra)))
    return omega, np.asarray(loop.frequency_response(omega))
