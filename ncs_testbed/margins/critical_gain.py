"""Critical gain of a delayed loop at a fixed delay, exact and under each delay approximation.

Source document 002 (Liang 1971), ch. IV §2 compares the stability limits of K/(s+1),
K/s(s+1), K/(s+1)² and K/(s+1)(s+5) when the delay e^{-sT} is simulated by a Padé approximand
(eqs. 1.4–1.8) or a cascaded lag (eq. 1.14) instead of being exact. The limit computed here is
the critical gain: for the loop k·L(s)·e^{-sT} under negative unity feedback, with L = C·G the
delay-free open loop of a :class:`~ncs_testbed.margins.rational.DelayedLoop` and T its delay,

    K* = the smallest k > 0 at which the loop is not stable, where it is stable on 0 < k < K*.

A characteristic root is at s = jω exactly when k·L(jω)·e^{-jωT} = −1, i.e. when
k·|L(jω)| = 1 and ∠L(jω) − ωT = −π (mod 2π): ω is a phase crossover of L(s)e^{-sT}
(document 002, eq. 2.3) and k its gain margin 1/|L(jω)| (eq. 2.1). Since the roots move
continuously with k, and none can enter the right half-plane from infinity (the equation is
retarded; the approximated polynomial keeps its degree), K* is the smallest of these gain
margins over all phase crossovers ω ≥ 0, ω = 0 included when L(0) is real and negative. This
module finds them all:

* exactly (:func:`critical_gain`), by bracketing the level crossings of a continuous phase
  between its turning points and refining them with :func:`scipy.optimize.brentq`, up to a
  proven frequency bound beyond which no crossover can have a smaller gain margin;
* under an approximation e^{-sT} ≈ N(s)/D(s) (:func:`approximate_critical_gain`), where the
  characteristic equation is the polynomial den_L·D + k·num_L·N = 0, from the positive roots of
  the polynomial Im[L(jω)·N(jω)/D(jω)] = 0, then confirmed by the roots of that polynomial.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import numpy.polynomial.polynomial as npp
from scipy.optimize import brentq

from ncs_testbed.margins.approximations import cascaded_lag, pade
from ncs_testbed.margins.quasipoly import MarginError, horner
from ncs_testbed.margins.rational import DelayedLoop

__all__ = [
    "CriticalGain",
    "CriticalGainRow",
    "CriticalGainTable",
    "approximate_critical_gain",
    "critical_gain",
    "critical_gain_table",
]

# A root z with |Re z| ≤ this fraction of |z| lies on the imaginary axis (as in frequency.py).
_AXIS_TOL = 1e-10
# Relative inward step from a cell end at an imaginary-axis zero of L, where ∠L jumps by π
# and |L| = 0 (the crossovers given up there have gain margins near infinity).
_NUDGE = 1e-12
# A computed polynomial root with |Im x| ≤ this fraction of |x| counts as real (the companion
# matrix splits a double root by about sqrt(eps) ≈ 1.5e-8; as in direct_method.py).
_REAL_TOL = 1e-6
# Roots of the turning-point polynomial with |Im| up to this fraction of their modulus also
# cut the frequency axis into cells: an extra cut never breaks the monotonicity of a cell, and
# it keeps a pair of close turning points that rounding made complex.
_CUT_TOL = 1e-2
# A turning point whose phase lies within this many turns of a level is a tangency: a root
# touches the imaginary axis there, so its gain margin is a candidate too.
_TANGENT_TOL = 1e-9
# Relative gain step of the check by the characteristic roots: Hurwitz at K*(1 − δ), not at
# K*(1 + δ). A root on the axis moves by about δ·|k·ds/dk|, far above the ~1e-12 relative
# rounding of companion-matrix roots of the degrees used here (≤ 20).
_CHECK_STEP = 1e-6
# Gains at which an approximated loop with no finite K* is checked to be stable.
_INF_CHECK_GAINS = np.geomspace(1e-3, 1e6, 10)
# brentq tolerances: relative ~1e-14 in ω (rtol may not be below 4·machine epsilon).
_RTOL = 1e-14
_EPS = float(np.finfo(float).eps)
# The first search range is doubled at most this many times while no crossover is found.
_MAX_DOUBLINGS = 64


@dataclass(frozen=True)
class CriticalGain:
    """The critical gain K* of a loop at its delay, by one method.

    Parameters
    ----------
    k : float
        K*, the factor on the loop gain at the stability limit, dimensionless; ``math.inf``
        if the loop is stable for every k > 0.
    omega : float
        Frequency of the characteristic roots on the imaginary axis at K*, rad/s: 0.0 for a
        real root at s = 0; ``nan`` if there is no finite K*.
    method : str
        ``"exact"`` (with e^{-sT}), or ``"pade-n"`` / ``"lag-n"`` for the approximation of
        order n that replaced it.
    """

    k: float
    omega: float
    method: str

    def to_dict(self) -> dict[str, float | str]:
        """``{"k", "omega", "method"}``; ``inf``/``nan`` stay floats (JSON Infinity/NaN)."""
        return {"k": float(self.k), "omega": float(self.omega), "method": self.method}


@dataclass(frozen=True)
class CriticalGainRow:
    """One approximation's critical gain against the exact one.

    Parameters
    ----------
    gain : CriticalGain
        The approximation's K* and crossing frequency.
    error : float
        K*_approx − K*_exact, dimensionless (positive: the approximation over-estimates the
        gain the loop tolerates); 0 when both are infinite.
    relative_error : float
        K*_approx / K*_exact − 1, dimensionless: ``inf`` for an infinite K*_approx against a
        finite exact one, −1 for a finite one against an infinite exact one, 0 when both are
        infinite.
    """

    gain: CriticalGain
    error: float
    relative_error: float

    def to_dict(self) -> dict[str, float | str]:
        """The gain's fields with ``error`` and ``relative_error``."""
        return {
            **self.gain.to_dict(),
            "error": float(self.error),
            "relative_error": float(self.relative_error),
        }


@dataclass(frozen=True)
class CriticalGainTable:
    """Exact critical gain of a loop and that of each delay approximation, with their errors.

    Parameters
    ----------
    delay : float
        T, the loop's delay, s.
    label : str
        The loop's label.
    exact : CriticalGain
        K* with the exact delay e^{-sT}.
    rows : tuple of CriticalGainRow
        One row per approximation: the Padé orders first, then the cascaded-lag orders.
    """

    delay: float
    label: str
    exact: CriticalGain
    rows: tuple[CriticalGainRow, ...]

    def row(self, method: str) -> CriticalGainRow:
        """The row of ``method`` (e.g. ``"pade-3"``).

        Raises
        ------
        KeyError
            If the table has no such row.
        """
        for r in self.rows:
            if r.gain.method == method:
                return r
        raise KeyError(f"no row {method!r}; the table has {[r.gain.method for r in self.rows]}")

    def to_dict(self) -> dict[str, object]:
        """Dictionary for JSON: delay (s), label, exact gain and the rows."""
        return {
            "delay": float(self.delay),
            "label": self.label,
            "exact": self.exact.to_dict(),
            "rows": [r.to_dict() for r in self.rows],
        }


def critical_gain(loop: DelayedLoop) -> CriticalGain:
    """Exact critical gain K* of ``loop`` at its delay T, with the true delay e^{-sT}.

    Parameters
    ----------
    loop : DelayedLoop
        L(s)·e^{-sT}; L must be strictly proper and k·L(s)e^{-sT} stable for small k > 0.

    Returns
    -------
    CriticalGain
        ``method == "exact"``; K* is ``inf`` only when T = 0 and the delay-free loop is stable
        for every gain (with T > 0 the phase falls without bound, so K* is finite).

    Raises
    ------
    MarginError
        If L is not strictly proper, or the loop is not stable as k → 0⁺: a pole of L in the
        closed right half-plane other than one simple pole at s = 0, a pole and a zero both at
        s = 0, or an integrator whose loop gain is negative (the root leaving s = 0 moves
        right).

    Notes
    -----
    With P = den L and Q = num L (degrees n > m), the phase φ(ω) = ∠L(jω) − ωT is made
    continuous from the roots of P and Q (each factor on its continuous branch, then snapped
    to the directly evaluated angle, as in :func:`~ncs_testbed.margins.frequency.
    frequency_margins`). Its derivative is φ'(ω) = Re[Q'(jω)/Q(jω) − P'(jω)/P(jω)] − T, whose
    numerator Re[Q'(jω)Q(−jω)]·|P(jω)|² − Re[P'(jω)P(−jω)]·|Q(jω)|² − T·|P(jω)|²·|Q(jω)|² is
    a polynomial in ω: its positive real roots (and the imaginary-axis zeros of Q, where φ
    jumps by π) cut [0, Ω] into cells on which φ is strictly monotone. On such a cell each
    integer level (φ + π)/2π = j between the values at its ends is crossed exactly once, and
    brentq finds it to ~1e-14 relative; a turning point lying on a level (a tangency) is a
    crossover too. The turning points are companion-matrix roots; a pair of close ones that
    rounding made complex is kept as a cut too (|Im| up to 1 % of the modulus), so what could
    be missed is only a level touched within the rounding of a turning point's position.

    The bound Ω: with h(ω) = |p_n| − Σ_{k<n} |p_k|·ω^{k−n} (increasing, so |P(jω)| ≥ ω^n·h(ω)
    wherever h > 0) and a(ω) = Σ_k |q_k|·ω^{k−n} (decreasing, |Q(jω)| ≤ ω^n·a(ω)),
    |L(jω)| ≤ a(ω)/h(ω), which decreases from ∞ to 0 beyond the root of h. Given the smallest
    gain margin K found so far, Ω is where a/h = 1/K: no crossover beyond Ω can have a gain
    margin below K. The search starts on [0, Ω₀] (Ω₀ beyond every root modulus, the root of h
    and two periods 2π/T of the delay's phase), doubled until a crossover is found, and is then
    extended to Ω.
    """
    p, q = _checked_loop(loop)
    if loop.delay == 0.0:
        # Without a delay the characteristic polynomial P + kQ is rational: the same exact
        # computation as for an approximation with N = D = 1.
        return _rational_critical_gain(p, q, np.ones(1), np.ones(1), "exact")
    return _Phase(p, q, loop.delay).critical_gain()


def approximate_critical_gain(loop: DelayedLoop, kind: str, order: int) -> CriticalGain:
    """Critical gain of ``loop`` when e^{-sT} is replaced by an approximation of the delay.

    Parameters
    ----------
    loop : DelayedLoop
        L(s)·e^{-sT}, under the conditions of :func:`critical_gain`.
    kind : {"pade", "lag"}
        The diagonal Padé approximand of document 002, eqs. 1.4–1.8 (u = v = order), or the
        cascaded lag 1/(1 + sT/n)^n of eq. 1.14.
    order : int
        n ≥ 1.

    Returns
    -------
    CriticalGain
        ``method == f"{kind}-{order}"``; ``k == inf`` if den_L·D + k·num_L·N is Hurwitz for
        every k > 0.

    Raises
    ------
    MarginError
        On a bad kind or order, under the conditions of :func:`critical_gain`, or if the check
        by the characteristic roots fails (a numerical failure, reported rather than hidden).

    Notes
    -----
    With F(jω) = num_L·N(jω)·den_L·D(−jω) = A(ω²) + jω·B(ω²) (real coefficients make the real
    part even and the imaginary part odd in ω), the phase crossovers ω > 0 of L·N/D are the
    √x for the positive real roots x of the polynomial B with A(x) < 0 (the crossing of the
    negative real axis), each polished by Newton's method on B; ω = 0 is one when
    L(0)·N(0)/D(0) < 0. Each gives k = |den_L·D(jω)|/|num_L·N(jω)|, and K* is the smallest.
    It is then confirmed on the characteristic polynomial itself: Hurwitz at K*(1 − 10⁻⁶),
    not at K*(1 + 10⁻⁶) (or, for K* = inf, Hurwitz at ten gains from 10⁻³ to 10⁶).
    """
    p, q = _checked_loop(loop)
    if kind == "pade":
        num, den = pade(order, loop.delay)
    elif kind == "lag":
        num, den = cascaded_lag(order, loop.delay)
    else:
        raise MarginError(f"kind must be 'pade' or 'lag', got {kind!r}")
    return _rational_critical_gain(p, q, num.coef, den.coef, f"{kind}-{int(order)}")


def critical_gain_table(
    loop: DelayedLoop,
    pade_orders: range | list[int] = range(1, 7),
    lag_orders: range | list[int] = range(1, 11),
) -> CriticalGainTable:
    """Exact K* of ``loop`` and that of each Padé and cascaded-lag approximation.

    Parameters
    ----------
    loop : DelayedLoop
        L(s)·e^{-sT}, under the conditions of :func:`critical_gain`.
    pade_orders, lag_orders : range or list of int
        Orders of the Padé approximands and of the cascaded lags (document 002, ch. IV
        compares such sets; the defaults are Padé 1–6 and lag 1–10).

    Returns
    -------
    CriticalGainTable

    Raises
    ------
    MarginError
        As :func:`critical_gain` and :func:`approximate_critical_gain`.
    """
    exact = critical_gain(loop)
    rows = []
    for kind, orders in (("pade", pade_orders), ("lag", lag_orders)):
        for order in orders:
            gain = approximate_critical_gain(loop, kind, order)
            error, relative = _errors(gain.k, exact.k)
            rows.append(CriticalGainRow(gain, error, relative))
    return CriticalGainTable(loop.delay, loop.label, exact, tuple(rows))


# ---------------------------------------------------------------- checks shared by both


def _checked_loop(loop: object) -> tuple[np.ndarray, np.ndarray]:
    """(P, Q) = (den L, num L), ascending, after checking the loop is stable as k → 0⁺."""
    if not isinstance(loop, DelayedLoop):
        raise MarginError(f"expected a DelayedLoop, got {type(loop).__name__}")
    lo = loop.open_loop
    if lo.relative_degree <= 0:
        raise MarginError(
            f"L(s) = {lo.describe()} is not strictly proper (relative degree "
            f"{lo.relative_degree}): with a delay the characteristic equation is neutral, and "
            "its critical gain is not computed here"
        )
    p, q = lo.den, lo.num
    # Poles at s = 0 are exact zeros of the low coefficients (an integrator enters as [0, 1]).
    origin = int(np.argmax(p != 0.0))
    if origin >= 2:
        raise MarginError(
            f"L(s) = {lo.describe()} has {origin} poles at s = 0: with a multiple integrator the "
            "loop's stability at small gain depends on its zeros and the delay, which is not "
            "handled; the critical gain is defined here only for loops stable as k → 0⁺"
        )
    if origin == 1 and q[0] == 0.0:
        raise MarginError(
            f"L(s) = {lo.describe()} has a pole and a zero at s = 0: the closed loop has the "
            "root s = 0 for every gain, so it is never asymptotically stable"
        )
    rest = p[origin:]
    poles = npp.polyroots(rest) if rest.size > 1 else np.zeros(0, complex)
    bad = poles[poles.real >= -_AXIS_TOL * np.abs(poles)]
    if bad.size:
        where = "on the imaginary axis" if np.all(bad.real <= 0.0) else "in the right half-plane"
        raise MarginError(
            f"L(s) = {lo.describe()} has poles {np.round(bad, 6).tolist()} {where}: the loop is "
            "not stable as the gain k → 0⁺, so it has no critical gain"
        )
    if origin == 1 and q[0] / p[1] < 0.0:
        raise MarginError(
            f"L(s) = {lo.describe()} is an integrator with a negative loop gain (lim s·L(s) = "
            f"{q[0] / p[1]:g} < 0): the root leaving s = 0 moves into the right half-plane as k "
            "grows from 0, so the loop has no critical gain"
        )
    return p, q


def _errors(k: float, exact: float) -> tuple[float, float]:
    """(k − exact, k/exact − 1), with both 0 when the two are infinite."""
    if math.isinf(k) and math.isinf(exact):
        return 0.0, 0.0
    return k - exact, k / exact - 1.0


# ---------------------------------------------------------------- the rational case


def _jw(coef: np.ndarray, sign: float = 1.0) -> np.ndarray:
    """Coefficients in real ω of R(±jω) = Σ c_k (±j)^k ω^k (``sign`` is ±1)."""
    return np.asarray(coef, dtype=float) * (sign * 1j) ** np.arange(len(coef))


def _hurwitz(coef: np.ndarray) -> bool:
    """Whether every root of the polynomial (ascending coefficients) has Re < 0."""
    roots = npp.polyroots(coef)
    return bool(np.all(roots.real < 0.0))


def _positive_real_roots(coef: np.ndarray) -> list[float]:
    """Positive real roots of a real polynomial (ascending), each polished by Newton."""
    coef = np.trim_zeros(np.asarray(coef, dtype=float), "b")
    if coef.size < 2:
        return []
    deriv = npp.polyder(coef)
    out = []
    for r in npp.polyroots(coef):
        if r.real <= 0.0 or abs(r.imag) > _REAL_TOL * abs(r):
            continue
        x = float(r.real)
        for _ in range(8):
            d = float(horner(deriv, x))
            if d == 0.0:
                break
            step = float(horner(coef, x)) / d
            # Newton may not leave the root it started at (a step to a neighbour is refused).
            if not math.isfinite(step) or abs(step) > 1e-3 * x:
                break
            x -= step
            if abs(step) <= 4.0 * _EPS * x:
                break
        out.append(x)
    return out


def _rational_critical_gain(
    p: np.ndarray, q: np.ndarray, num: np.ndarray, den: np.ndarray, method: str
) -> CriticalGain:
    """K* of den_L·D + k·num_L·N (see :func:`approximate_critical_gain`)."""
    pd = npp.polymul(p, den)
    qn = npp.polymul(q, num)
    candidates: list[tuple[float, float]] = []
    if pd[0] != 0.0 and qn[0] / pd[0] < 0.0:
        candidates.append((-pd[0] / qn[0], 0.0))
    f = npp.polymul(_jw(qn), _jw(pd, -1.0))
    odd = f.imag[1::2]  # Im F = ω·B(ω²): the odd powers, B's coefficients in x = ω²
    for x in _positive_real_roots(odd):
        w = math.sqrt(x)
        lr = horner(qn, 1j * w) / horner(pd, 1j * w)
        if lr.real < 0.0:
            candidates.append((1.0 / abs(lr), w))
    if not candidates:
        for k in _INF_CHECK_GAINS:
            if not _hurwitz(npp.polyadd(pd, k * qn)):
                raise MarginError(
                    f"{method}: no phase crossover, yet the characteristic polynomial is not "
                    f"Hurwitz at k = {k:g}: a numerical failure of the root finding"
                )
        return CriticalGain(math.inf, math.nan, method)
    k, w = min(candidates)
    below = _hurwitz(npp.polyadd(pd, k * (1.0 - _CHECK_STEP) * qn))
    above = _hurwitz(npp.polyadd(pd, k * (1.0 + _CHECK_STEP) * qn))
    if not below or above:
        raise MarginError(
            f"{method}: the characteristic polynomial is {'' if below else 'not '}Hurwitz just "
            f"below the computed K* = {k:.12g} (omega = {w:.12g} rad/s) and "
            f"{'' if above else 'not '}Hurwitz just above it: a numerical failure, or a root "
            "that only touches the imaginary axis there"
        )
    return CriticalGain(float(k), float(w), method)


# ---------------------------------------------------------------- the exact delay


class _Phase:
    """φ(ω) = ∠L(jω) − ωT on its continuous branch, and the search for its crossovers."""

    def __init__(self, p: np.ndarray, q: np.ndarray, delay: float) -> None:
        self.p, self.q, self.delay = p, q, delay
        self.p_roots = _snapped_roots(p)
        self.q_roots = _snapped_roots(q)
        # Imaginary-axis zeros of Q at ω > 0: φ jumps by π there (P has no such root).
        axis = self.q_roots[(self.q_roots.real == 0.0) & (self.q_roots.imag > 0.0)]
        self.jumps = np.unique(axis.imag)
        # A zero of Q on the axis is also a root of the numerator of φ': keep it once, as a jump.
        turning = [
            t for t in self._turning_points() if not np.any(np.abs(t - self.jumps) <= 1e-9 * t)
        ]
        self.cuts = np.unique(np.concatenate([turning, self.jumps]))

    # ------------------------------------------------------------ evaluation

    def phase(self, w: float) -> float:
        """φ(ω), rad, continuous in ω on each cell (ω ≥ 0, ω not at a jump)."""
        branch = _branch(self.q, self.q_roots, w) - _branch(self.p, self.p_roots, w)
        s = 1j * w
        value = horner(self.q, s) / horner(self.p, s) if w > 0.0 else complex(math.nan)
        if np.isfinite(value) and value != 0.0:
            # The exact angle differs from the branch sum only by root rounding (and 2π turns).
            branch += (float(np.angle(value)) - branch + math.pi) % (2.0 * math.pi) - math.pi
        return branch - w * self.delay

    def turns(self, w: float) -> float:
        """(φ(ω) + π)/2π: a crossover where this is an integer."""
        return (self.phase(w) + math.pi) / (2.0 * math.pi)

    def gain_margin(self, w: float) -> float:
        """1/|L(jω)| = |P(jω)|/|Q(jω)|, dimensionless."""
        s = 1j * w
        qv = abs(horner(self.q, s))
        return abs(horner(self.p, s)) / qv if qv > 0.0 else math.inf

    # ------------------------------------------------------------ the search

    def critical_gain(self) -> CriticalGain:
        """K* = min over the crossovers ω ≥ 0 of 1/|L(jω)| (see :func:`critical_gain`)."""
        p, q = self.p, self.q
        best = (math.inf, math.nan)
        if p[0] != 0.0 and q[0] / p[0] < 0.0:
            best = (-p[0] / q[0], 0.0)  # L(0) < 0: a real root reaches s = 0
        moduli = np.abs(np.concatenate([self.p_roots, self.q_roots]))
        top = max(
            2.0 * float(moduli.max(initial=0.0)),
            _h_root(p),
            2.0 * (2.0 * math.pi / self.delay),
        )
        lo = 0.0
        for _ in range(_MAX_DOUBLINGS):
            best = min(best, self._search(lo, top))
            if math.isfinite(best[0]):
                break
            lo, top = top, 2.0 * top
        else:
            raise MarginError(
                f"no phase crossover of L(s)e^(-sT) below {top:g} rad/s: the coefficients are "
                "too disparate for the search"
            )
        while (bound := _frequency_bound(p, q, best[0])) > top:
            best = min(best, self._search(top, bound))
            top = bound
        k, w = best
        return CriticalGain(float(k), float(w), "exact")

    def _search(self, lo: float, hi: float) -> tuple[float, float]:
        """(smallest gain margin, its ω) over the crossovers in (lo, hi]; (inf, nan) if none."""
        inner = self.cuts[(self.cuts > lo) & (self.cuts < hi)]
        edges = np.concatenate([[lo], inner, [hi]])
        best = (math.inf, math.nan)
        for a, b in itertools.pairwise(edges):
            a_in = a * (1.0 + _NUDGE) if np.any(self.jumps == a) else a
            b_in = b * (1.0 - _NUDGE) if np.any(self.jumps == b) else b
            ua, ub = self.turns(a_in), self.turns(b_in)
            for level in range(math.floor(min(ua, ub)) + 1, math.ceil(max(ua, ub))):
                w = brentq(
                    lambda x, level=level: self.turns(x) - level,
                    a_in,
                    b_in,
                    xtol=_RTOL * b_in,
                    rtol=4.0 * _EPS,
                )
                best = min(best, (self.gain_margin(w), float(w)))
            # An inner cut that is not a jump is a turning point: a tangency if on a level.
            inner_turn = 0.0 < b < hi and not np.any(self.jumps == b)
            if inner_turn and abs(ub - round(ub)) <= _TANGENT_TOL:
                best = min(best, (self.gain_margin(b), float(b)))
        return best

    def _turning_points(self) -> np.ndarray:
        """Positive real (and nearly real) roots of the numerator of φ'(ω), rad/s."""
        p, q, t = self.p, self.q, self.delay
        pp = npp.polymul(_jw(p), _jw(p, -1.0)).real  # |P(jω)|²
        qq = npp.polymul(_jw(q), _jw(q, -1.0)).real  # |Q(jω)|²
        dp = npp.polymul(_jw(npp.polyder(p)), _jw(p, -1.0)).real  # Re P'(jω)P(−jω)
        dq = npp.polymul(_jw(npp.polyder(q)), _jw(q, -1.0)).real if q.size > 1 else np.zeros(1)
        numerator = npp.polysub(
            npp.polysub(npp.polymul(dq, pp), npp.polymul(dp, qq)),
            t * npp.polymul(pp, qq),
        )
        numerator = np.trim_zeros(numerator, "b")
        if numerator.size < 2:
            return np.zeros(0)
        roots = npp.polyroots(numerator)
        keep = (roots.real > 0.0) & (np.abs(roots.imag) <= _CUT_TOL * np.abs(roots))
        return np.sort(roots[keep].real)


def _snapped_roots(coef: np.ndarray) -> np.ndarray:
    """Roots of a polynomial, Re set to 0 when |Re z| ≤ 1e-10·|z| (exact zeros at s = 0 kept)."""
    origin = int(np.argmax(coef != 0.0))
    rest = coef[origin:]
    roots = npp.polyroots(rest).astype(complex) if rest.size > 1 else np.zeros(0, complex)
    roots = np.where(np.abs(roots.real) <= _AXIS_TOL * np.abs(roots), 1j * roots.imag, roots)
    return np.concatenate([np.zeros(origin, complex), roots])


def _branch(coef: np.ndarray, roots: np.ndarray, w: float) -> float:
    """∠R(jω) as ∠r_n + Σ_i ∠(jω − z_i), each term on its branch continuous in ω ≥ 0.

    atan2(ω − Im z, −Re z) ∈ (−π/2, π/2) for Re z < 0 and π − atan2(ω − Im z, Re z) ∈
    (π/2, 3π/2) for Re z > 0; a root jb on the axis gives ±π/2 on either side of ω = b (at
    b = 0 the value for ω > 0, so that ω = 0 gives the limit from the right).
    """
    total = 0.0 if coef[-1] > 0.0 else math.pi
    for z in roots:
        if z.real < 0.0:
            total += math.atan2(w - z.imag, -z.real)
        elif z.real > 0.0:
            total += math.pi - math.atan2(w - z.imag, z.real)
        else:
            total += math.pi / 2.0 if w >= z.imag else -math.pi / 2.0
    return total


def _h_root(p: np.ndarray) -> float:
    """The ω > 0 where h(ω) = |p_n| − Σ_{k<n} |p_k|ω^{k−n} changes sign (0 if P = p_n·s^n)."""
    n = p.size - 1
    low = np.abs(p[:n])
    if not np.any(low):
        return 0.0

    def h(w: float) -> float:
        return abs(p[n]) - float(np.sum(low * w ** (np.arange(n) - n)))

    hi = 1.0
    while h(hi) <= 0.0:
        hi *= 2.0
    lo = hi / 2.0
    while h(lo) > 0.0:
        lo /= 2.0
    return float(brentq(h, lo, hi, xtol=_RTOL * lo, rtol=4.0 * _EPS))


def _frequency_bound(p: np.ndarray, q: np.ndarray, k: float) -> float:
    """Ω with k·|L(jω)| ≤ 1 for every ω ≥ Ω, from the triangle inequality (see critical_gain)."""
    n = p.size - 1
    low = np.abs(p[:n])
    qa = np.abs(q)

    def excess(w: float) -> float:
        # k·a(ω) − h(ω): decreasing in ω, so it has one root beyond the root of h.
        a = float(np.sum(qa * w ** (np.arange(q.size) - n)))
        h = abs(p[n]) - float(np.sum(low * w ** (np.arange(n) - n)))
        return k * a - h

    # At the root of h, excess = k·a > 0 (h = 0 there, or P = p_n·s^n and a → ∞ as ω → 0).
    lo = max(_h_root(p), 1e-300)
    if excess(lo) <= 0.0:  # only by rounding of h at its root; excess decreases beyond it
        return lo
    hi = max(2.0 * lo, 1.0)
    while excess(hi) > 0.0:
        hi *= 2.0
    return float(brentq(excess, lo, hi, xtol=_RTOL * hi, rtol=4.0 * _EPS))
