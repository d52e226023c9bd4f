"""Exact delay margin of P(s) + Q(s)·e^{-sτ} = 0 by the direct method.

The method is that of Walton & Marshall as used by Ayasun (2013), source document 000, §3:

1. W(ω²) = P(jω)P(−jω) − Q(jω)Q(−jω), eq. (11): its positive real roots ω_k are exactly the
   frequencies at which a characteristic root can sit on the imaginary axis.
2. For each ω_k, the delays at which it does: τ_{k,r} = (θ_k + 2πr)/ω_k, eq. (14), with
   θ_k = arg(−Q(jω_k)/P(jω_k)) taken in [0, 2π).
3. The root tendency RT = sgn W'(ω_k²), eq. (26): +1 means the pair crosses into the right
   half-plane as τ increases through τ_{k,r}, −1 the reverse; it is the same for every r.

Beyond the paper this module also solves the "delay interval problem" that document 000 §5 leaves
as future work: starting from the number of right-half-plane roots at τ = 0, each crossing changes
the count by 2·RT, and every interval of [0, τ_max] in which the count is zero is listed.

Multiple roots of W are handled by their multiplicity m: a root of odd m is a crossing whose RT
is the sign of the m-th derivative of W; a root of even m is a tangency (RT = 0, no change of
count). The ω = 0 case, P(0) + Q(0) = 0, means s = 0 is a root for every τ and is reported as
classification ``"zero-root"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as npoly

from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial, horner

__all__ = [
    "CLASSIFICATIONS",
    "Crossing",
    "CrossingFrequency",
    "DelayMarginResult",
    "delay_margin",
    "w_polynomial",
]

CLASSIFICATIONS = ("delay-dependent", "delay-independent", "unstable-at-zero", "zero-root")

# Relative size of the imaginary part below which a computed root of W counts as real, and the
# relative distance below which two roots of W are one multiple root. numpy's companion-matrix
# roots of a double root split by about sqrt(eps) ≈ 1.5e-8, so 1e-6 keeps them together while
# separating any roots that differ in the sixth significant digit.
_REAL_TOL = 1e-6
_CLUSTER_TOL = 1e-6
# How far (relative) Newton may move a crossing frequency from the root of W it started at.
_POLISH_REACH = 1e-2
# A delay-free root with |Re s| below this (relative to |s|) is on the imaginary axis.
_AXIS_TOL = 1e-9


@dataclass(frozen=True)
class CrossingFrequency:
    """A positive root ω_k of W(ω²): a frequency at which roots reach the imaginary axis.

    Attributes
    ----------
    omega : float
        Crossing frequency ω_k (rad/s).
    theta : float
        Phase θ_k in [0, 2π) (rad); the crossing delays are (θ_k + 2πr)/ω_k.
    root_tendency : int
        +1 (destabilising), −1 (stabilising), 0 (tangency: W has an even-multiplicity root).
    multiplicity : int
        Multiplicity of ω_k² as a root of W.
    """

    omega: float
    theta: float
    root_tendency: int
    multiplicity: int

    @property
    def period(self) -> float:
        """Spacing 2π/ω_k between successive crossing delays (s), eq. (16)."""
        return 2.0 * math.pi / self.omega

    @property
    def tau0(self) -> float:
        """Smallest crossing delay θ_k/ω_k (s)."""
        return self.theta / self.omega


@dataclass(frozen=True)
class Crossing:
    """One crossing τ_{k,r}: a pair of roots at ±jω when the delay equals τ.

    Attributes
    ----------
    omega : float
        Frequency of the root on the axis (rad/s).
    tau : float
        Delay at which it is there (s).
    root_tendency : int
        Direction of the crossing as τ increases (+1 into the right half-plane).
    branch : int
        r in τ_{k,r} = (θ_k + 2πr)/ω_k.
    """

    omega: float
    tau: float
    root_tendency: int
    branch: int


@dataclass(frozen=True)
class DelayMarginResult:
    """Everything the direct method says about one characteristic equation.

    Attributes
    ----------
    equation : QuasiPolynomial
        The analysed equation.
    delay_free_roots : numpy.ndarray
        Roots of P + Q, the characteristic roots at τ = 0 (rad/s).
    unstable_at_zero : int
        Number of roots in the open right half-plane just after τ = 0.
    w_coefficients : numpy.ndarray
        W as a polynomial in x = ω², ascending coefficients (eq. 12: t0, t2, t4, ...).
    frequencies : tuple of CrossingFrequency
        The positive roots of W, ascending.
    crossings : tuple of Crossing
        Every crossing with τ ≤ tau_max, by increasing τ.
    classification : str
        One of :data:`CLASSIFICATIONS`.
    tau_star : float
        Delay margin τ* (s): the first destabilising crossing. ``inf`` when delay-independent,
        0 when unstable at τ = 0, nan for a zero root.
    omega_c : float
        Frequency of the crossing at τ* (rad/s), nan when there is none.
    root_tendency : int
        RT at τ* (+1), or 0 when there is no τ*.
    intervals : tuple of (float, float)
        Every interval of [0, tau_max] on which all roots are in the open left half-plane. An
        interval that no crossing ever ends has ``inf`` as its end.
    tau_max : float
        End of the analysed delay range (s).
    """

    equation: QuasiPolynomial
    delay_free_roots: np.ndarray
    unstable_at_zero: int
    w_coefficients: np.ndarray
    frequencies: tuple[CrossingFrequency, ...]
    crossings: tuple[Crossing, ...]
    classification: str
    tau_star: float
    omega_c: float
    root_tendency: int
    intervals: tuple[tuple[float, float], ...]
    tau_max: float

    def stable_at(self, tau: float) -> bool:
        """Whether the loop is asymptotically stable at delay ``tau`` (s), within tau_max."""
        if not 0.0 <= tau <= self.tau_max:
            raise MarginError(f"tau = {tau} s is outside the analysed range [0, {self.tau_max}]")
        return any(a < tau < b or (a == tau == 0.0) for a, b in self.intervals)


def w_polynomial(equation: QuasiPolynomial) -> np.ndarray:
    """Ascending coefficients of W(x), x = ω², eq. (11)–(13) of document 000.

    P(s)P(−s) − Q(s)Q(−s) is even in s; with s² = −x its coefficient of s^{2k} multiplies (−x)^k.
    """
    p = equation.p.coef
    q = equation.q.coef
    pp = np.convolve(p, _mirror(p))
    pp[: 2 * len(q) - 1] -= np.convolve(q, _mirror(q))  # deg Q < deg P, so it fits
    even = np.pad(pp, (0, (-len(pp)) % 2))[0::2]
    return even * (-1.0) ** np.arange(len(even))


def delay_margin(equation: QuasiPolynomial, tau_max: float | None = None) -> DelayMarginResult:
    """Delay margin, crossings, root tendencies and stability intervals of an equation.

    Parameters
    ----------
    equation : QuasiPolynomial
        P(s) + Q(s)·e^{-sτ}, retarded.
    tau_max : float, optional
        End of the delay range (s) for the crossing list and stability intervals. By default
        the largest first crossing plus three periods of the slowest crossing frequency.

    Returns
    -------
    DelayMarginResult

    Raises
    ------
    MarginError
        If P and Q share a root on the imaginary axis (a root there for every τ), or the
        crossing count becomes inconsistent (a numerical failure that is reported, not hidden).
    """
    p, q = equation.p.coef, equation.q.coef
    roots0 = np.sort_complex(npoly.polyroots(npoly.polyadd(p, q)))
    w = w_polynomial(equation)
    zero_root = abs(p[0] + q[0]) <= 1e-14 * max(abs(p[0]), abs(q[0]), 1.0)
    frequencies = tuple(_crossing_frequencies(equation, w))

    if tau_max is None:
        tau_max = max((f.tau0 + 3.0 * f.period for f in frequencies), default=1.0)
    if not (math.isfinite(tau_max) and tau_max > 0):
        raise MarginError(f"tau_max must be a finite positive delay in s, got {tau_max}")

    crossings = _enumerate_crossings(frequencies, tau_max)
    scale = np.maximum(np.abs(roots0), 1.0)
    on_axis = np.abs(roots0.real) <= _AXIS_TOL * scale
    unstable0 = int(np.count_nonzero((roots0.real > 0) & ~on_axis))
    count = unstable0
    # Roots on the axis at τ = 0 leave it at τ = 0+ in the direction of their root tendency.
    for c in crossings:
        if c.tau == 0.0 and c.root_tendency > 0:
            count += 2
    unstable_at_zero_plus = count
    intervals = _stability_intervals(count, crossings, tau_max, zero_root)

    if zero_root:
        classification, tau_star, omega_c, rt = "zero-root", math.nan, math.nan, 0
    elif unstable_at_zero_plus > 0:
        classification, tau_star, omega_c, rt = "unstable-at-zero", 0.0, math.nan, 0
    else:
        first = next((c for c in crossings if c.root_tendency != 0), None)
        if first is None:
            classification, tau_star, omega_c, rt = "delay-independent", math.inf, math.nan, 0
        else:
            if first.root_tendency < 0:
                raise MarginError(
                    "inconsistent crossings: the first crossing of a stable loop is stabilising "
                    f"(omega = {first.omega} rad/s, tau = {first.tau} s)"
                )
            classification, tau_star = "delay-dependent", first.tau
            omega_c, rt = first.omega, first.root_tendency
    return DelayMarginResult(
        equation=equation,
        delay_free_roots=roots0,
        unstable_at_zero=unstable_at_zero_plus,
        w_coefficients=w,
        frequencies=frequencies,
        crossings=tuple(crossings),
        classification=classification,
        tau_star=tau_star,
        omega_c=omega_c,
        root_tendency=rt,
        intervals=tuple(intervals),
        tau_max=float(tau_max),
    )


def _mirror(c: np.ndarray) -> np.ndarray:
    """Coefficients of f(−s) from those of f(s)."""
    return c * (-1.0) ** np.arange(len(c))


def _crossing_frequencies(equation: QuasiPolynomial, w: np.ndarray) -> list[CrossingFrequency]:
    """Positive roots of W with their multiplicity, phase and root tendency."""
    raw = npoly.polyroots(w) if len(w) > 1 else np.array([])
    real = [r.real for r in raw if abs(r.imag) <= _REAL_TOL * max(abs(r), 1e-300) and r.real > 0.0]
    out: list[CrossingFrequency] = []
    dw = _derivative(w)
    for cluster in _clusters(sorted(real)):
        m = len(cluster)
        x = float(np.mean(cluster))
        # The m-th derivative of W is the first that does not vanish at an m-fold root.
        rt = int(np.sign(horner(_derivative(w, m), x))) if m % 2 == 1 else 0
        omega = math.sqrt(x)
        theta = _phase(equation, omega)
        if m == 1:
            omega, theta = _newton_polish(equation, omega, theta)
            rt = int(np.sign(horner(dw, omega * omega).real))
        out.append(CrossingFrequency(omega, theta, rt, m))
    return out


def _derivative(c: np.ndarray, m: int = 1) -> np.ndarray:
    """Ascending coefficients of the m-th derivative."""
    for _ in range(m):
        c = c[1:] * np.arange(1, len(c)) if len(c) > 1 else np.zeros(1)
    return c


def _clusters(values: list[float]) -> list[list[float]]:
    """Group sorted values whose neighbours differ by less than _CLUSTER_TOL relative."""
    groups: list[list[float]] = []
    for v in values:
        if groups and abs(v - groups[-1][-1]) <= _CLUSTER_TOL * v:
            groups[-1].append(v)
        else:
            groups.append([v])
    return groups


def _phase(equation: QuasiPolynomial, omega: float) -> float:
    """θ in [0, 2π) with e^{−jωτ} = −P(jω)/Q(jω) at τ = θ/ω, i.e. θ = arg(−Q(jω)/P(jω))."""
    s = 1j * omega
    pv, qv = equation.p_at(s), equation.q_at(s)
    if abs(pv) <= 1e-12 * (abs(qv) + 1.0) and abs(qv) <= 1e-12 * (abs(pv) + 1.0):
        raise MarginError(
            f"P and Q share the root s = j{omega}: that root is on the imaginary axis for every "
            "delay, so there is no delay margin"
        )
    theta = float(np.angle(-qv / pv)) % (2.0 * math.pi)
    # A phase that rounds to 2π is a crossing at τ = 0.
    return 0.0 if theta > 2.0 * math.pi - 1e-12 else theta


def _newton_polish(equation: QuasiPolynomial, omega: float, theta: float) -> tuple[float, float]:
    """Refine (ω, τ) by Newton on Re/Im of Δ(jω, τ) = 0; returns (ω, θ = ωτ mod 2π).

    ∂Δ/∂ω = j·∂Δ/∂s and ∂Δ/∂τ = −jω·Q(jω)·e^{−jωτ}. The companion-matrix root of W can be
    inaccurate in relative terms for a root far smaller than the others (its absolute error
    scales with the largest root), so up to 30 steps are allowed. The refined point is kept only
    if Newton converged and stayed within _POLISH_REACH of the start; otherwise the unpolished
    root is returned rather than a root of another branch.
    """
    tau = theta / omega
    w0 = omega
    converged = False
    for _ in range(30):
        s = 1j * omega
        f = equation(s, tau)
        d_omega = 1j * equation.ds(s, tau)
        d_tau = -s * equation.q_at(s) * np.exp(-s * tau)
        # Cramer's rule on the real 2×2 system [Re; Im] of d_omega·δω + d_tau·δτ = −f.
        det = d_omega.real * d_tau.imag - d_tau.real * d_omega.imag
        if det == 0.0 or not math.isfinite(det):
            break
        step_omega = (-f.real * d_tau.imag + f.imag * d_tau.real) / det
        step_tau = (-f.imag * d_omega.real + f.real * d_omega.imag) / det
        omega, tau = omega + step_omega, tau + step_tau
        if not (math.isfinite(omega) and omega > 0.0):
            break
        # Rounding can keep the last steps at ~1e-15 relative instead of 0: stop there, and call
        # anything below 1e-12 relative converged.
        small = max(abs(step_omega) / omega, abs(step_tau) / max(abs(tau), 1e-300))
        converged = small <= 1e-12
        if small <= 1e-15:
            break
    if not (converged and abs(omega - w0) <= _POLISH_REACH * w0):
        return w0, theta
    theta = (omega * tau) % (2.0 * math.pi)
    return omega, (0.0 if theta > 2.0 * math.pi - 1e-12 else theta)


def _enumerate_crossings(
    frequencies: tuple[CrossingFrequency, ...], tau_max: float
) -> list[Crossing]:
    """All τ_{k,r} = τ_{k,0} + r·2π/ω_k ≤ tau_max, sorted by τ."""
    out = []
    for f in frequencies:
        r = 0
        while (tau := f.tau0 + r * f.period) <= tau_max:
            out.append(Crossing(f.omega, tau, f.root_tendency, r))
            r += 1
    out.sort(key=lambda c: (c.tau, c.omega))
    return out


def _stability_intervals(
    count0: int, crossings: list[Crossing], tau_max: float, zero_root: bool
) -> list[tuple[float, float]]:
    """Intervals of [0, tau_max] where the right-half-plane root count is zero.

    The count starts at count0 just after τ = 0 and changes by 2·RT at each crossing τ > 0.
    """
    if zero_root:
        return []
    intervals = []
    count, start = count0, 0.0
    moving = [c for c in crossings if c.tau > 0.0 and c.root_tendency != 0]
    for c in moving:
        if count == 0 and c.tau > start:
            intervals.append((start, c.tau))
        count += 2 * c.root_tendency
        if count < 0:
            raise MarginError(
                f"inconsistent crossings: the unstable-root count became negative at "
                f"tau = {c.tau} s (omega = {c.omega} rad/s)"
            )
        start = c.tau
    if count == 0:
        intervals.append((start, math.inf if not moving else tau_max))
    return intervals
