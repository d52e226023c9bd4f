"""Frequency-domain margins of the open loop L(s) = Q(s)/P(s) of a single-delay loop.

The characteristic equation P(s) + Q(s)·e^{-sτ} = 0 of :class:`~ncs_testbed.margins.quasipoly.
QuasiPolynomial` is 1 + L(s)·e^{-sτ} = 0 with L = Q/P, so the classical Nyquist margins of L
(source document 002, ch. II, eqs. 2.1–2.3) give the delay margin: a root reaches s = jω exactly
when |L(jω)| = 1 (a gain crossover) and the delay has used up the phase margin,
ωτ = ∠L(jω) + π (mod 2π). This is the same result as the direct method of document 000
(eqs. 11–18) but found a different way, so that the two can check each other:

* the gain crossovers are bracketed as sign changes of log|Q(jω)| − log|P(jω)| on a dense
  log-spaced frequency grid and refined with :func:`scipy.optimize.brentq`; the polynomial
  |P(jω)|² − |Q(jω)|² = W(ω²) of the direct method is never formed;
* the phase of L is made continuous in ω from the factored roots (see :func:`frequency_margins`)
  instead of being read from the roots of W.

Known limitations, all of the bracketing kind: a crossover at which |L| only touches 1 without
crossing it (a tangency, a double root of W) is not found; two crossovers closer together than
one grid cell (0.46 % in ω, refined near lightly damped roots) are not found; where |L| − 1 is
within the rounding error of its evaluation over a range, crossings inside that range merge
into at most one; the same holds for phase crossovers. Phase crossovers are searched only up to
10³ beyond the extreme root moduli of P and Q.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from numpy.polynomial import Polynomial
from scipy.optimize import brentq

from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial

__all__ = ["FrequencyMargins", "GainCrossover", "frequency_margins"]

# Grid density: 500 points per decade is a ratio of 10^(1/500) ≈ 1.0046 between neighbours.
_POINTS_PER_DECADE = 500
# Extra points across each lightly damped root s = σ ± jω₀: |L| and ∠L change over a band of
# width ~|σ| around ω₀, which a log grid alone could step over when |σ| ≪ ω₀.
_RESONANCE_HALF_WIDTHS = 10.0
_RESONANCE_POINTS = 81
# A computed root with |Re z| ≤ this fraction of |z| is taken to lie on the imaginary axis.
_AXIS_TOL = 1e-10
# Half-width (relative) of the gap left around an imaginary-axis root, where ∠L jumps by π.
_AXIS_GAP = 1e-9
# The searched range is widened past the nonzero root moduli by these factors so that phase
# crossovers far from every corner frequency are searched too.
_PHASE_EXTENSION = 1e3
# More decades than this means coefficients so disparate that the margins are meaningless.
_MAX_DECADES = 40.0
# brentq tolerances: ~1e-14 relative in ω (rtol may not go below 4·machine epsilon).
_RTOL = 1e-14
_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class GainCrossover:
    """One gain crossover of L(s) = Q(s)/P(s): a frequency with |L(jω)| = 1.

    Parameters
    ----------
    omega : float
        Crossover frequency ω_c, rad/s.
    phase_margin : float
        180° + ∠L(jω_c), degrees, wrapped into (−180, 180].
    delay_margin : float
        Smallest τ ≥ 0 that brings the phase of L(jω_c)·e^{-jω_cτ} to −180°, i.e.
        mod(phase margin in rad, 2π)/ω_c, s. The characteristic equation then has the roots
        ±jω_c (document 000, eq. 14 with r = 0).
    """

    omega: float
    phase_margin: float
    delay_margin: float

    def to_dict(self) -> dict[str, float]:
        """Plain-float dictionary (rad/s, degrees, s) for JSON."""
        return {k: float(v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class FrequencyMargins:
    """Gain, phase and delay margins of L(s) = Q(s)/P(s).

    Parameters
    ----------
    gain_margin : float
        1/|L(jω_pc)| at the phase crossover ω_pc (document 002, eq. 2.1), an absolute ratio
        (not dB); ``math.inf`` if the phase never crosses −180° (mod 360°).
    phase_crossover : float
        ω_pc, rad/s: the phase crossover with the smallest gain margin if there are several;
        ``nan`` if there is none.
    crossovers : tuple of GainCrossover
        All gain crossovers found, sorted by frequency.
    delay_margin : float
        Minimum of the crossovers' delay margins, s; ``math.inf`` if |L(jω)| never crosses 1
        (then the loop is stable for every delay if it is stable at τ = 0).

    Notes
    -----
    :meth:`to_dict` keeps ``inf`` and ``nan`` as floats, which :func:`json.dumps` writes as
    ``Infinity`` and ``NaN`` (read back by :func:`json.loads`, but not strict JSON).
    """

    gain_margin: float
    phase_crossover: float
    crossovers: tuple[GainCrossover, ...]
    delay_margin: float

    def to_dict(self) -> dict[str, object]:
        """Dictionary of plain floats and lists for JSON (units as the fields)."""
        return {
            "gain_margin": float(self.gain_margin),
            "phase_crossover": float(self.phase_crossover),
            "crossovers": [c.to_dict() for c in self.crossovers],
            "delay_margin": float(self.delay_margin),
        }


def frequency_margins(qp: QuasiPolynomial) -> FrequencyMargins:
    """Gain crossovers, phase margins, gain margin and delay margin of L = Q/P.

    Parameters
    ----------
    qp : QuasiPolynomial
        Δ(s, τ) = P(s) + Q(s)·e^{-sτ}; the open loop is L(s) = Q(s)/P(s).

    Returns
    -------
    FrequencyMargins
        Frequencies in rad/s, phase margins in degrees, delay margins in s.

    Raises
    ------
    MarginError
        If `qp` is not a QuasiPolynomial, or its coefficients are so disparate that no finite
        frequency range (at most 40 decades) contains the crossovers.

    Notes
    -----
    *Frequency range.* With P = Σ p_k s^k (degree n) and Q = Σ q_k s^k, the triangle inequality
    gives |P(jω)| − |Q(jω)| ≥ |p_n|ω^n − Σ_{k<n} (|p_k| + |q_k|) ω^k, which is positive for
    ω > B = max_k (N·c_k)^{1/(n−k)}, c_k = (|p_k| + |q_k|)/|p_n| over the N nonzero c_k (each
    term is then below ω^n/N). At the low end, let m be the lowest power present in P or Q
    (m ≥ 1 when P(0) = Q(0) = 0; P(0) = 0 alone, an integrator, makes m the lowest power of
    Q) and c = ||p_m| − |q_m||. Then ||P| − |Q|| ≥ c·ω^m − Σ_{k>m} (|p_k| + |q_k|) ω^k > 0 for
    ω < A = min_j (c/(N·d_j))^{1/j}, d_j = |p_{m+j}| + |q_{m+j}|, so every crossover lies in
    [A, B]. If c = 0 (|L(0⁺)| = 1, e.g. unity DC loop gain) there is no such bound; the search
    then starts 10⁻³ below the smallest nonzero root modulus and lower crossovers would be
    missed. The grid spans [A/2, 2B], widened to 10³ beyond the extreme nonzero root moduli
    for the phase crossovers.

    *Phase.* ∠L = ∠Q − ∠P, and for a polynomial R with leading coefficient r and roots z_i,
    ∠R(jω) = ∠r + Σ_i ∠(jω − z_i), each factor's angle taken on the branch that is
    continuous in ω: atan2(ω − Im z, −Re z) ∈ (−π/2, π/2) for Re z ≤ 0 and
    π − atan2(ω − Im z, Re z) ∈ (π/2, 3π/2) for Re z > 0. Only a root on the imaginary axis
    makes ∠L jump (by ±π, where |L| is 0 or ∞); such a root is treated as lying just left of
    the axis (the usual Nyquist indentation to its right), and the jump interval is excluded
    from both searches. The branch sum is then corrected by the directly evaluated angle of
    P(jω) and Q(jω), so rounding in the roots does not enter the value, only the branch.
    """
    if not isinstance(qp, QuasiPolynomial):
        raise MarginError(f"expected a QuasiPolynomial, got {type(qp).__name__}")
    p, q = qp.p, qp.q
    p_roots, p_axis = _snapped_roots(p)
    q_roots, q_axis = _snapped_roots(q)
    axis_freqs = np.unique(np.concatenate([p_axis, q_axis]))

    grid = _frequency_grid(p, q, np.concatenate([p_roots, q_roots]), axis_freqs)
    # Interval [grid[i], grid[i+1]] is excluded when it straddles an imaginary-axis root.
    skip = np.zeros(grid.size - 1, dtype=bool)
    for w0 in axis_freqs:
        skip |= (grid[:-1] < w0) & (grid[1:] > w0)

    def log_gain(w: np.ndarray | float) -> np.ndarray:
        return _log_abs_jw(q.coef, w) - _log_abs_jw(p.coef, w)

    def phase(w: np.ndarray | float) -> np.ndarray:
        return _phase_jw(q.coef, q_roots, w) - _phase_jw(p.coef, p_roots, w)

    noise = _rounding_jw(p.coef, grid) + _rounding_jw(q.coef, grid)
    gain_freqs = _level_crossings(lambda w: float(log_gain(w)), grid, log_gain(grid), noise, skip)
    crossovers = tuple(_crossover(w, float(phase(w))) for w in gain_freqs)

    # Phase crossovers: (∠L + π)/2π passes through an integer k.
    turns = (phase(grid) + math.pi) / (2.0 * math.pi)
    phase_freqs: list[float] = []
    for k in range(math.floor(turns.min()), math.ceil(turns.max()) + 1):
        phase_freqs += _level_crossings(
            lambda w, k=k: float((phase(w) + math.pi) / (2.0 * math.pi) - k),
            grid,
            turns - k,
            noise / (2.0 * math.pi),
            skip,
        )

    gain_margin, phase_crossover = math.inf, math.nan
    for w in _unique_sorted(phase_freqs):
        margin = float(np.exp(-log_gain(w)))
        if margin < gain_margin:
            gain_margin, phase_crossover = margin, w

    delay_margin = min((c.delay_margin for c in crossovers), default=math.inf)
    return FrequencyMargins(gain_margin, phase_crossover, crossovers, delay_margin)


def _crossover(omega: float, phase_l: float) -> GainCrossover:
    """Phase margin 180° + ∠L wrapped into (−180°, 180°], and τ = mod(π + ∠L, 2π)/ω."""
    margin_rad = phase_l + math.pi
    margin_deg = math.degrees(margin_rad)
    margin_deg -= 360.0 * math.ceil((margin_deg - 180.0) / 360.0)
    return GainCrossover(
        omega=omega,
        phase_margin=margin_deg,
        delay_margin=float(np.mod(margin_rad, 2.0 * math.pi)) / omega,
    )


def _snapped_roots(poly: Polynomial) -> tuple[np.ndarray, np.ndarray]:
    """Roots of `poly`, with Re set to 0 when |Re z| ≤ 1e-10·|z|, and the axis frequencies > 0."""
    roots = poly.roots().astype(complex) if poly.degree() > 0 else np.zeros(0, complex)
    on_axis = np.abs(roots.real) <= _AXIS_TOL * np.abs(roots)
    roots = np.where(on_axis, 1j * roots.imag, roots)
    axis = np.abs(roots[on_axis].imag)
    return roots, np.unique(axis[axis > 0])


def _jw_coefficients(coef: np.ndarray) -> np.ndarray:
    """Coefficients a_k = c_k·j^k of R(jω) = Σ a_k ω^k as a polynomial in real ω."""
    return np.asarray(coef, dtype=float) * (1j ** np.arange(len(coef)))


def _scaled_eval(a: np.ndarray, w: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """(log s, v) with Σ a_k ω^k = s·v: s = ω^n above ω = 1 (no overflow), else s = 1."""
    w = np.asarray(w, dtype=float)
    n = len(a) - 1
    big = w > 1.0
    # Above ω = 1: Σ a_k ω^k / ω^n = Σ a_k ω^{k−n} is a polynomial in 1/ω, reversed coefficients.
    inverse = np.polynomial.polynomial.polyval(1.0 / np.where(big, w, 1.0), a[::-1])
    direct = np.polynomial.polynomial.polyval(np.where(big, 1.0, w), a)
    return np.where(big, n * np.log(np.where(big, w, 1.0)), 0.0), np.where(big, inverse, direct)


def _log_abs_jw(coef: np.ndarray, w: np.ndarray | float) -> np.ndarray:
    """log|R(jω)|, evaluated by Horner's rule with the scaling of :func:`_scaled_eval`."""
    log_scale, value = _scaled_eval(_jw_coefficients(coef), w)
    with np.errstate(divide="ignore"):
        return log_scale + np.log(np.abs(value))


def _rounding_jw(coef: np.ndarray, w: np.ndarray | float) -> np.ndarray:
    """Bound on the rounding error of log|R(jω)| and ∠R(jω): 4(n+1)·ε·Σ|c_k|ω^k / |R(jω)|."""
    _, absolute = _scaled_eval(np.abs(np.asarray(coef, dtype=float)), w)
    _, value = _scaled_eval(_jw_coefficients(coef), w)
    with np.errstate(divide="ignore"):
        return 4.0 * len(coef) * _EPS * np.abs(absolute) / np.abs(value)


def _phase_jw(coef: np.ndarray, roots: np.ndarray, w: np.ndarray | float) -> np.ndarray:
    """∠R(jω) continuous in ω: ∠r_n + Σ ∠(jω − z_i) per branch, snapped to angle(R(jω))."""
    w = np.asarray(w, dtype=float)
    lead = float(coef[-1])
    branch = np.full(w.shape, 0.0 if lead > 0 else math.pi)
    for z in roots:
        if z.real <= 0.0:
            branch = branch + np.arctan2(w - z.imag, -z.real)
        else:
            branch = branch + (math.pi - np.arctan2(w - z.imag, z.real))
    _, value = _scaled_eval(_jw_coefficients(coef), w)
    # The exact angle differs from the branch sum only by root rounding (and multiples of 2π).
    return branch + _wrap_pi(np.angle(value) - branch)


def _wrap_pi(x: np.ndarray) -> np.ndarray:
    """X reduced modulo 2π into [−π, π)."""
    return np.mod(x + math.pi, 2.0 * math.pi) - math.pi


def _upper_bound(p: np.ndarray, q: np.ndarray) -> float:
    """B with |P(jω)| > |Q(jω)| for all ω > B: max (N·c_k)^{1/(n−k)}, c_k = (|p_k|+|q_k|)/|p_n|."""
    n = len(p) - 1
    qq = np.zeros(n + 1)
    qq[: len(q)] = np.abs(q)
    c = (np.abs(p[:n]) + qq[:n]) / abs(p[n])
    k = np.nonzero(c)[0]
    return float(np.max((k.size * c[k]) ** (1.0 / (n - k))))


def _lower_bound(p: np.ndarray, q: np.ndarray) -> float | None:
    """A with |P(jω)| ≠ |Q(jω)| for 0 < ω < A from the lowest-order terms; None on a tie."""
    size = max(len(p), len(q))
    pp, qq = np.zeros(size), np.zeros(size)
    pp[: len(p)], qq[: len(q)] = np.abs(p), np.abs(q)
    m = int(np.nonzero(pp + qq)[0][0])
    c = abs(pp[m] - qq[m])
    if c == 0.0:
        return None
    d = (pp + qq)[m + 1 :]
    j = np.nonzero(d)[0]
    if j.size == 0:  # cannot happen for a retarded pair (deg Q < deg P), kept for safety
        return None
    return float(np.min((c / (j.size * d[j])) ** (1.0 / (j + 1))))


def _frequency_grid(
    p: Polynomial, q: Polynomial, roots: np.ndarray, axis_freqs: np.ndarray
) -> np.ndarray:
    """Sorted log-spaced grid (rad/s) over the searched range, refined at lightly damped roots."""
    hi = 2.0 * _upper_bound(p.coef, q.coef)
    moduli = np.abs(roots)
    moduli = moduli[moduli > 0]
    lower = _lower_bound(p.coef, q.coef)
    lo = (moduli.min() if moduli.size else hi) / _PHASE_EXTENSION if lower is None else 0.5 * lower
    if moduli.size:
        lo = min(lo, moduli.min() / _PHASE_EXTENSION)
        hi = max(hi, moduli.max() * _PHASE_EXTENSION)
    decades = math.log10(hi / lo) if (lo > 0 and math.isfinite(hi / lo)) else math.inf
    if not decades <= _MAX_DECADES:
        raise MarginError(
            f"no usable frequency range: the crossovers may lie anywhere in [{lo:g}, {hi:g}] "
            f"rad/s ({decades:g} decades > {_MAX_DECADES:g}); rescale the coefficients"
        )
    parts = [np.geomspace(lo, hi, math.ceil(decades * _POINTS_PER_DECADE) + 1)]
    for z in roots:
        if z.imag > 0 and z.real != 0:
            offsets = np.linspace(-1.0, 1.0, _RESONANCE_POINTS) * _RESONANCE_HALF_WIDTHS
            parts.append(z.imag + abs(z.real) * offsets)
    grid = np.concatenate(parts)
    grid = grid[(grid >= lo) & (grid <= hi)]
    # No grid point on an axis root (where log|L| = ±inf); a tight pair around it instead.
    for w0 in axis_freqs:
        grid = grid[np.abs(grid - w0) > _AXIS_GAP * w0]
        grid = np.concatenate([grid, [w0 * (1 - _AXIS_GAP), w0 * (1 + _AXIS_GAP)]])
    return np.unique(grid)


def _level_crossings(
    func: Callable[[float], float],
    grid: np.ndarray,
    values: np.ndarray,
    noise: np.ndarray,
    skip: np.ndarray,
) -> list[float]:
    """Sign changes of `values` on `grid`, each refined by brentq.

    Only nodes with |value| > `noise` (the rounding bound) carry a sign: a crossing is bracketed
    between consecutive such nodes of opposite sign, so rounding noise where |L| ≈ 1 over a
    range (e.g. a high-order tie |L(0⁺)| = 1) does not create spurious crossings. Brackets that
    contain a `skip` interval (a jump at an imaginary-axis root) are not searched.
    """
    reliable = np.nonzero(np.abs(values) > noise)[0]
    # Number of skip intervals below each node, to tell whether a bracket spans one.
    jumps = np.concatenate([[0], np.cumsum(skip)])
    found: list[float] = []
    for i, j in itertools.pairwise(reliable):
        if values[i] * values[j] < 0 and jumps[j] == jumps[i]:
            a, b = float(grid[i]), float(grid[j])
            found.append(float(brentq(func, a, b, xtol=_RTOL * a, rtol=_RTOL)))
    return _unique_sorted(found)


def _unique_sorted(values: list[float]) -> list[float]:
    """Sorted values with near-duplicates (relative gap ≤ 1e-12) merged."""
    out: list[float] = []
    for v in sorted(values):
        if not out or v - out[-1] > 1e-12 * abs(v):
            out.append(v)
    return out
