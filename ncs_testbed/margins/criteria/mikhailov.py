"""The Mikhailov criterion: the hodograph D(jω) of the characteristic polynomial (document 003).

Document 003 (the Mikhailov criterion, Figs. 3.8–3.11): a system whose characteristic polynomial
D(s) has degree n is stable if and only if, as ω grows from 0 to ∞, D(jω) starts on the positive
real axis at [an, j0], passes n quadrants counter-clockwise in succession without ever going
through the origin, and goes to infinity in the n-th quadrant. Passing through the origin means a
root on the imaginary axis: the system is on the stability boundary.

The path is not sampled. With x = ω², Re D(jω) = U(x) and Im D(jω) = ω·V(x), where U and V are
real polynomials built from the even and the odd coefficients; their positive roots are exactly
the frequencies at which D(jω) meets the imaginary and the real axis. Between two consecutive
such frequencies the signs of Re and Im are constant, so one evaluation in each interval gives the
quadrant, and the sequence of quadrants follows. The same bookkeeping gives the total phase
change Δarg D(jω) over [0, ∞) in multiples of π/2, hence the number m of roots in Re s > 0 from
Δarg = (n − 2m)·π/2, which the verdict must agree with. When D(jω) goes through the origin the
roots on the axis (s = 0 or ±jω0) are divided out and the rest is counted, so that "on the
boundary" is reported only when no root lies in the open right half-plane.

As for Hurwitz, a leading coefficient a0 < 0 is handled by working on −D(s) (same roots), and a
loop with a delay T > 0 (a transcendental equation) is reported as not applicable.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npp

from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.criteria.hurwitz import delay_free_polynomial
from ncs_testbed.margins.quasipoly import MarginError, horner

__all__ = ["AxisCrossing", "MikhailovResult", "mikhailov"]

# A computed root x of U or V with |Im x| ≤ this × |x| is real: numpy's companion-matrix roots
# split a double root by about sqrt(machine epsilon) ≈ 1.5e-8 into a complex pair.
_REAL_TOL = 1e-6
# Two roots closer than this (relative) are one multiple root (same reason).
_CLUSTER_TOL = 1e-6
# D(jω) is zero when |D(jω)| ≤ this × Σ|c_k|·ω^k (the size of the terms, which sets the rounding
# error of the sum): a root on the imaginary axis within that tolerance.
DEFAULT_RTOL = 1e-9
_AXES = {("re", 1): "+Re", ("re", -1): "-Re", ("im", 1): "+Im", ("im", -1): "-Im"}


@dataclass(frozen=True)
class AxisCrossing:
    """A frequency at which the hodograph D(jω) meets an axis.

    Attributes
    ----------
    omega : float
        ω, rad/s.
    point : complex
        D(jω) there, in the units of the coefficients; the component that vanishes at the
        meeting (zero up to rounding) is stored as exactly 0.
    axis : str
        ``"+Re"``, ``"-Re"``, ``"+Im"`` or ``"-Im"``: the half-axis met; ``"0"`` when the path
        goes through the origin there.
    crossing : bool
        True when the path passes into another quadrant there, False when it only touches the
        axis and returns to the quadrant it came from.
    """

    omega: float
    point: complex
    axis: str
    crossing: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary: ω in rad/s, the point as [re, im]."""
        return {
            "omega": float(self.omega),
            "point": [float(self.point.real), float(self.point.imag)],
            "axis": self.axis,
            "crossing": self.crossing,
        }


@dataclass(frozen=True)
class MikhailovResult:
    """The Mikhailov hodograph of one characteristic polynomial and its verdict.

    Attributes
    ----------
    coefficients : tuple of float
        a0 … an as given, descending powers of s (rad/s); empty when not applicable.
    normalised : bool
        True when a0 < 0 and −D(s) was used (same roots).
    start : float
        D(j0) = an of the (normalised) polynomial, where the path starts.
    crossings : tuple of AxisCrossing
        Every meeting with an axis at ω > 0, by increasing ω.
    quadrants : tuple of int
        The quadrants (1–4) the path passes through, in order, repeats merged.
    through_origin : tuple of float
        Frequencies ω ≥ 0 (rad/s) at which D(jω) = 0 within the tolerance.
    phase_change : float
        Δarg D(jω) over ω ∈ [0, ∞), rad; nan when the path goes through the origin.
    unstable_roots : int or None
        Roots in Re s > 0 (from the phase change, after dividing out the roots on the axis);
        None when not applicable.
    stable : bool or None
        The document's rule: starts at an > 0, n successive quadrants counter-clockwise, never
        through 0. None when not applicable.
    boundary : bool
        Goes through the origin and no root lies in Re s > 0: on the stability boundary.
    applicable : bool
        False for a loop with a delay T > 0.
    reason : str
        Why the criterion does not apply (empty when it does).
    verdict : str
        One line for reports.
    """

    coefficients: tuple[float, ...]
    normalised: bool
    start: float
    crossings: tuple[AxisCrossing, ...]
    quadrants: tuple[int, ...]
    through_origin: tuple[float, ...]
    phase_change: float
    unstable_roots: int | None
    stable: bool | None
    boundary: bool
    applicable: bool
    reason: str
    verdict: str

    @property
    def order(self) -> int:
        """n, the degree of the characteristic polynomial (0 when not applicable)."""
        return max(len(self.coefficients) - 1, 0)

    def evaluate(self, omega: np.ndarray | float) -> np.ndarray:
        """D(jω) of the (normalised) polynomial at ω in rad/s.

        Raises
        ------
        MarginError
            If the criterion was not applicable (there is no polynomial).
        """
        if not self.applicable:
            raise MarginError(f"no hodograph: {self.reason}")
        c = np.asarray(self.coefficients[::-1], dtype=float) * (-1.0 if self.normalised else 1.0)
        return np.asarray(horner(c, 1j * np.asarray(omega, dtype=float)))

    def zoom_window(self, margin: float = 0.15) -> tuple[float, float, float, float]:
        """Axis limits near the origin showing the start and every axis meeting (Figs. 3.10/3.11).

        Parameters
        ----------
        margin : float, optional
            Padding on each side, as a fraction of the larger span (≥ 0).

        Returns
        -------
        tuple of float
            (re_min, re_max, im_min, im_max), in the units of the coefficients; always contains
            the origin.
        """
        if not self.applicable:
            raise MarginError(f"no hodograph: {self.reason}")
        if not (math.isfinite(margin) and margin >= 0.0):
            raise MarginError(f"margin must be a finite fraction >= 0, got {margin!r}")
        pts = [0j, complex(self.start), *(c.point for c in self.crossings)]
        re = [p.real for p in pts]
        im = [p.imag for p in pts]
        span = max(max(re) - min(re), max(im) - min(im))
        if span == 0.0:
            span = 1.0  # D = a0·s^n with an = 0: every point is the origin
        pad = margin * span
        # A span far smaller than the other would be drawn flat: give each at least a fifth.
        re_half = max(max(re) - min(re), 0.2 * span) / 2.0 + pad
        im_half = max(max(im) - min(im), 0.2 * span) / 2.0 + pad
        re_mid = (max(re) + min(re)) / 2.0
        im_mid = (max(im) + min(im)) / 2.0
        return (re_mid - re_half, re_mid + re_half, im_mid - im_half, im_mid + im_half)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (non-finite numbers become null), with the units."""
        return finite_or_none(
            {
                "criterion": "mikhailov",
                "applicable": self.applicable,
                "reason": self.reason,
                "coefficients_descending": list(self.coefficients),
                "normalised": self.normalised,
                "start": self.start,
                "crossings": [c.to_dict() for c in self.crossings],
                "quadrants": list(self.quadrants),
                "through_origin": list(self.through_origin),
                "phase_change": self.phase_change,
                "unstable_roots": self.unstable_roots,
                "stable": self.stable,
                "boundary": self.boundary,
                "verdict": self.verdict,
                "units": {
                    "omega": "rad/s",
                    "point": "units of the coefficients",
                    "phase_change": "rad",
                },
            }
        )


def mikhailov(system: object, *, rtol: float = DEFAULT_RTOL) -> MikhailovResult:
    """The Mikhailov criterion of document 003 for a characteristic polynomial.

    Parameters
    ----------
    system : sequence of float or DelayedLoop
        Coefficients a0 … an in descending powers of s (rad/s), or a loop (its polynomial
        P(s) + Q(s) when T = 0; not applicable when T > 0).
    rtol : float, optional
        D(jω) counts as zero when |D(jω)| ≤ rtol·Σ|c_k|ω^k.

    Returns
    -------
    MikhailovResult

    Raises
    ------
    MarginError
        If the coefficients are not a polynomial of degree ≥ 1 with finite values, or ``rtol``
        is not in (0, 1).
    """
    if not (isinstance(rtol, (int, float)) and 0.0 < rtol < 1.0):
        raise MarginError(f"rtol must be a number in (0, 1), got {rtol!r}")
    given, reason = delay_free_polynomial(system)
    if given is None:
        return MikhailovResult(
            (), False, math.nan, (), (), (), math.nan, None, None, False, False, reason,
            f"not applicable: {reason}",
        )  # fmt: skip
    normalised = bool(given[0] < 0.0)
    c = (-given if normalised else given)[::-1].copy()  # ascending
    n = c.size - 1
    path = _trace(c, rtol)
    if path.origin:
        m = _deflated_count(c, path.origin, rtol)
        phase = math.nan
    else:
        phase = path.phase_change
        m = _unstable_from_phase(n, phase)
    successive = tuple((k % 4) + 1 for k in range(n))
    stable = (not path.origin) and c[0] > 0.0 and path.quadrants == successive
    if stable != (m == 0 and not path.origin):
        raise MarginError(
            "inconsistent Mikhailov path: the quadrant rule and the phase count disagree "
            f"(quadrants {path.quadrants}, {m} right-half-plane roots)"
        )
    boundary = bool(path.origin) and m == 0
    note = " (a0 < 0: -D(s) used, same roots)" if normalised else ""
    seq = "–".join(str(q) for q in path.quadrants) or "none"
    if stable:
        verdict = f"stable: starts at {c[0]:.6g} > 0 and passes quadrants {seq} in turn{note}"
    elif path.origin:
        where = ", ".join(f"{w:.6g}" for w in path.origin)
        tail = (
            "on the stability boundary"
            if boundary
            else f"unstable ({m} root{'s' if m != 1 else ''} in Re s > 0 besides)"
        )
        verdict = f"passes through the origin at ω = {where} rad/s: {tail}{note}"
    else:
        verdict = (
            f"unstable: quadrants {seq} instead of {'–'.join(map(str, successive))}; "
            f"{m} root{'s' if m != 1 else ''} in Re s > 0{note}"
        )
    return MikhailovResult(
        coefficients=tuple(float(x) for x in given),
        normalised=normalised,
        start=float(c[0]),
        crossings=path.crossings,
        quadrants=path.quadrants,
        through_origin=path.origin,
        phase_change=phase,
        unstable_roots=m,
        stable=stable,
        boundary=boundary,
        applicable=True,
        reason="",
        verdict=verdict,
    )


@dataclass(frozen=True)
class _Path:
    """What :func:`_trace` finds: crossings, quadrants, origin passes, phase change (rad)."""

    crossings: tuple[AxisCrossing, ...]
    quadrants: tuple[int, ...]
    origin: tuple[float, ...]
    phase_change: float


def _trace(c: np.ndarray, rtol: float) -> _Path:
    """Follow D(jω) over [0, ∞) for ascending coefficients ``c`` with c[n] > 0."""
    n = c.size - 1
    u, v = _even_odd(c)
    scale = np.abs(c)
    origin: list[float] = []
    if c[0] == 0.0:
        origin.append(0.0)
    raw = [(w, "im") for w in _positive_roots(u)] + [(w, "re") for w in _positive_roots(v)]
    events: list[tuple[float, str]] = []
    for w, kind in sorted(raw):
        if abs(complex(horner(c, 1j * w))) > rtol * float(horner(scale, w)):
            events.append((w, kind))
        elif not (origin and abs(w - origin[-1]) <= _CLUSTER_TOL * w):
            # A root ±jω makes U and V vanish together: one passage through 0, not two events.
            events.append((w, "0"))
            origin.append(w)
    values = [complex(horner(c, 1j * w)) for w, _ in events]
    # The component that vanishes at a root of U or V is zero up to rounding: store it as 0.
    points = [
        0j if k == "0" else complex(0.0, d.imag) if k == "im" else complex(d.real, 0.0)
        for (_, k), d in zip(events, values, strict=True)
    ]
    # Segments between consecutive meeting frequencies; one evaluation each gives the quadrant.
    cuts = [0.0, *(w for w, _ in events)]
    tail = 2.0 * cuts[-1] if events else _root_scale(c)
    mids = [0.5 * (a + b) for a, b in itertools.pairwise(cuts)] + [tail]
    positions = [_position(complex(horner(c, 1j * w)), u, v) for w in mids]

    start = 0.0 if c[0] > 0.0 else 2.0
    unwrapped: list[float] = []
    prev = start
    for p in positions:
        k = round((prev - p) / 4.0)
        cur = p + 4.0 * k
        if abs(cur - prev) > 1.0 and not origin:
            raise MarginError(
                "the Mikhailov path jumps across the origin between two axis meetings "
                "(a root on the imaginary axis closer than the tolerance can resolve)"
            )
        unwrapped.append(cur)
        prev = cur
    crossings = tuple(
        AxisCrossing(w, d, _AXES.get((kind, _sign(d.imag + d.real)), "0"), a != b)
        for (w, kind), d, a, b in zip(events, points, unwrapped[:-1], unwrapped[1:], strict=True)
    )
    quadrants: list[int] = []
    for p in unwrapped:
        if p % 1.0 == 0.5:
            q = math.floor(p % 4.0) + 1
            if not quadrants or quadrants[-1] != q:
                quadrants.append(q)
    phase = math.nan
    if not origin:
        last = unwrapped[-1]
        # D(jω) → a0·(jω)^n: the path ends along the half-axis at angle n·π/2 (mod 2π), one of
        # the sides of the quadrant it is in last.
        ends = [e for e in (math.floor(last), math.ceil(last)) if (e - n) % 4 == 0]
        if not ends:
            raise MarginError(
                f"inconsistent Mikhailov path: it ends in position {last} but D(jω) tends to "
                f"the direction of (jω)^{n}"
            )
        phase = (ends[0] - start) * math.pi / 2.0
    return _Path(crossings, tuple(quadrants), tuple(origin), phase)


def _even_odd(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """U and V in x = ω², with Re D(jω) = U(ω²) and Im D(jω) = ω·V(ω²) (ascending)."""
    even = c[0::2] * (-1.0) ** np.arange(c[0::2].size)
    odd = c[1::2] * (-1.0) ** np.arange(c[1::2].size)
    return even, odd


def _positive_roots(coef: np.ndarray) -> list[float]:
    """Distinct ω > 0 with coef(ω²) = 0 (one entry per multiple root), ascending."""
    nz = np.flatnonzero(coef)
    if nz.size == 0 or nz[-1] == 0:
        return []  # a nonzero constant has no root; a zero polynomial is handled by the caller
    coef = coef[: nz[-1] + 1]
    raw = npp.polyroots(coef)
    xs = sorted(float(r.real) for r in raw if r.real > 0.0 and abs(r.imag) <= _REAL_TOL * abs(r))
    out: list[float] = []
    group: list[float] = []
    for x in xs:
        if group and x - group[-1] > _CLUSTER_TOL * x:
            out.append(_polish(coef, float(np.mean(group)), len(group)))
            group = []
        group.append(x)
    if group:
        out.append(_polish(coef, float(np.mean(group)), len(group)))
    return [math.sqrt(x) for x in out]


def _polish(coef: np.ndarray, x: float, multiplicity: int) -> float:
    """A few Newton steps on a simple root (kept only if they stay within 1e-6 relative)."""
    if multiplicity > 1:
        return x
    d = npp.polyder(coef)
    y = x
    for _ in range(3):
        slope = float(npp.polyval(y, d))
        if slope == 0.0:
            break
        y -= float(npp.polyval(y, coef)) / slope
    return y if abs(y - x) <= 1e-6 * abs(x) else x


def _position(d: complex, u: np.ndarray, v: np.ndarray) -> float:
    """The place of D(jω) in units of π/2: k on a half-axis at angle kπ/2, k + ½ in quadrant k+1.

    A component counts as zero only when its polynomial is identically zero (a segment between
    two axis meetings has no zero of either component inside it).
    """
    sr = 0 if not np.any(u) else _sign(d.real)
    si = 0 if not np.any(v) else _sign(d.imag)
    return {
        (1, 0): 0.0,
        (1, 1): 0.5,
        (0, 1): 1.0,
        (-1, 1): 1.5,
        (-1, 0): 2.0,
        (-1, -1): 2.5,
        (0, -1): 3.0,
        (1, -1): 3.5,
        (0, 0): 0.0,
    }[(sr, si)]


def _sign(x: float) -> int:
    """−1, 0 or +1."""
    return (x > 0.0) - (x < 0.0)


def _root_scale(c: np.ndarray) -> float:
    """max_k |c_(n−k)/c_n|^(1/k): all roots have modulus below twice this (Fujiwara)."""
    n = c.size - 1
    scale = max(abs(c[n - k] / c[n]) ** (1.0 / k) for k in range(1, n + 1))
    return scale if scale > 0.0 else 1.0


def _unstable_from_phase(n: int, phase: float) -> int:
    """The root count m from Δarg = (n − 2m)·π/2 (an integer by construction of the phase)."""
    quarter = round(phase / (math.pi / 2.0))
    m2 = n - quarter
    if m2 % 2 or not 0 <= m2 // 2 <= n:
        raise MarginError(
            f"inconsistent Mikhailov phase change {phase} rad for degree {n}: it must be "
            "(n - 2m)·π/2 with 0 <= m <= n"
        )
    return m2 // 2


def _deflated_count(c: np.ndarray, origin: Sequence[float], rtol: float) -> int:
    """Roots in Re s > 0 once the roots on the imaginary axis at ``origin`` are divided out."""
    rest = c.copy()
    for w in origin:
        factor = np.array([0.0, 1.0]) if w == 0.0 else np.array([w * w, 0.0, 1.0])
        if rest.size <= factor.size - 1:
            break
        rest, _ = npp.polydiv(rest, factor)
    rest = _trim(rest)
    if rest.size < 2:
        return 0
    path = _trace(rest, rtol)
    if path.origin:
        return _deflated_count(rest, path.origin, rtol)
    return _unstable_from_phase(rest.size - 1, path.phase_change)


def _trim(c: np.ndarray) -> np.ndarray:
    """Drop highest-power coefficients that rounding left at zero relative to the rest."""
    c = np.asarray(c, dtype=float)
    big = np.max(np.abs(c)) if c.size else 0.0
    keep = np.flatnonzero(np.abs(c) > 1e-13 * big)
    return c[: keep[-1] + 1] if keep.size else np.zeros(1)
