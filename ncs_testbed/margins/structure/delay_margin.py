"""Delay margins of the frame's loop at a fixed gain: all delays scaled, or one delay (pure).

At gain μ the closed-loop roots are the zeros of Δ(s) = P0(s) + μ Σ_k a_k P_k(s) e^{−sT_k}
(:mod:`.characteristic`, document 001 eqs. 9–18). On the imaginary axis, s = iη, each delay
enters only through e^{−iηT_k}; the crossings are solved from that exactly.

**Scaled delays** T_k = α·T_k0. For a fixed phase ψ = ηα the exponentials e^{−iψT_k0} are
constants, so Δ(iη) is the value at s = iη of the polynomial

    F_ψ(s) = P0(s) + μ Σ_k a_k e^{−iψT_k0} P_k(s)

(complex coefficients, monic of degree deg P0, so it never loses a root). A crossing (η, α) is a
root of F_ψ on the positive imaginary axis with ψ = ηα. The roots of F_ψ are computed exactly
(companion-matrix eigenvalues) on a grid in ψ, followed from one grid point to the next by
matching (the step is halved until every root's move is small against its distance to the
others), and every change of sign of a root's real part is refined by Newton's method on
Re, Im F_ψ(iη) = 0 in (η, ψ). A root on the axis at a gain μ has |η| < R(μ), the bound of
:meth:`Characteristic.rhp_bound` (it holds for any delays), so ψ ≤ R·α_max covers α ≤ α_max.
The direction of a crossing as α grows is the sign of Re ds/dα = Re(−Δ_α/Δ_s),
Δ_α = −s μ Σ_k a_k T_k0 P_k(s) e^{−sαT_k0}. (With Δ_s = ∂F/∂s − iα ∂F/∂ψ at the crossing,
ds/dα = η v/(1 + iαv), v = ds/dψ of F_ψ's root, so Re ds/dα has the sign of Re v: a root of
F_ψ moving right as ψ grows is a closed-loop root moving right as α grows.)

**One delay** T_m, the others fixed: Δ(iη) = A(η) + B(η) e^{−iηT_m} with
A = P0 + μ Σ_{k≠m} a_k P_k e^{−iηT_k} and B = μ a_m P_m at iη. A root is on the axis at iη for
some T_m exactly where |A| = |B|, the zeros of h(η) = (|A|² − |B|²)/(|A|² + |B|²) on (0, R],
found by sampling (steps of at most min(0.25 rad/s, π/(16 T_other)), dense near every natural
frequency) and Brent's method; there e^{−iηT_m} = −A/B, so T_m = (θ + 2πr)/η,
θ = arg(−B/A) ∈ [0, 2π). The direction is the sign of Re ds/dT_m = Re(s B e^{−sT_m} / Δ_s).
A root that only touches the axis (a double zero of h) is not a crossing and is not listed.

**Stability.** Between consecutive crossings the number of right-half-plane roots is
constant; it is computed on every segment by the argument principle
(:func:`~ncs_testbed.margins.structure.counting.rhp_count`) at the segment's midpoint, and it
must equal the count before it plus 2·(the directions of the crossings between): a crossing
missed or misjudged is reported (:class:`DelayMarginError`), not hidden. s = 0 is a root for
every delay when Δ(0) = P0(0) + μ Σ_k a_k P_k(0) = 0; that is refused.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize
from numpy.polynomial import polynomial as npoly

from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.quasipoly import horner
from ncs_testbed.margins.structure.characteristic import Characteristic, characteristic
from ncs_testbed.margins.structure.counting import RootOnAxisError, rhp_count
from ncs_testbed.margins.structure.layout import LayoutError, StructureLayout

__all__ = [
    "DelayCrossing",
    "DelayMarginError",
    "ScaledDelayMargin",
    "StabilityIntervals",
    "scaled_delay_margin",
    "stability_intervals",
]

# Two crossings closer than this (relative, in delay and in frequency) are the same one.
_SAME = 1e-9
# A root's move in one ψ step must stay below this fraction of its distance to the others.
_MOVE = 0.3
_MAX_HALVINGS = 40


class DelayMarginError(LayoutError):
    """The crossings and the root counts disagree (a numerical failure, reported)."""


@dataclass(frozen=True)
class DelayCrossing:
    """A closed-loop root on the imaginary axis, at ±iη, at one delay.

    Attributes
    ----------
    delay : float
        The delay T_m (s), or the scale α (dimensionless) for scaled delays.
    eta : float
        Frequency of the root on the axis, rad/s (> 0).
    direction : int
        +1 when the pair moves into the right half plane as the delay grows, −1 when it
        leaves it, 0 when it only touches the axis (to rounding).
    """

    delay: float
    eta: float
    direction: int

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return {"delay": self.delay, "eta": self.eta, "direction": self.direction}


@dataclass(frozen=True)
class StabilityIntervals:
    """Where the loop is stable as one channel's delay T_m runs over [0, t_max] at gain μ.

    Attributes
    ----------
    mu : float
        The gain.
    channel : int
        The channel m (1-based index into the layout's sensors) whose delay varies.
    t_max : float
        End of the delay range, s.
    crossings : tuple of DelayCrossing
        Every crossing with 0 ≤ T_m ≤ t_max, by increasing delay.
    segments : tuple of (float, float, int)
        (start, end, number of right-half-plane roots) between consecutive crossings,
        covering [0, t_max]; each count is the argument principle's at the midpoint.
    intervals : tuple of (float, float)
        The segments with no right-half-plane root (the loop is stable inside each).
    """

    mu: float
    channel: int
    t_max: float
    crossings: tuple[DelayCrossing, ...]
    segments: tuple[tuple[float, float, int], ...]
    intervals: tuple[tuple[float, float], ...]

    def stable_at(self, delay: float) -> bool:
        """Whether the loop is stable with T_m = ``delay`` (s), inside [0, t_max]."""
        if not 0.0 <= delay <= self.t_max:
            raise LayoutError(f"delay {delay} s is outside the range [0, {self.t_max}] s")
        if any(abs(delay - c.delay) <= _SAME * max(c.delay, 1e-300) for c in self.crossings):
            return False  # a root on the axis
        return any(a <= delay <= b for a, b in self.intervals)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields (no inf or NaN)."""
        return finite_or_none(
            {
                "mu": self.mu,
                "channel": self.channel,
                "t_max": self.t_max,
                "crossings": [c.as_dict() for c in self.crossings],
                "segments": [list(s) for s in self.segments],
                "intervals": [list(i) for i in self.intervals],
            }
        )


@dataclass(frozen=True)
class ScaledDelayMargin:
    """The scaled-delay margin: every delay T_k = α·T_k0 at a fixed gain μ.

    Attributes
    ----------
    mu : float
        The gain.
    base_delays : tuple of float
        T_k0 (s), one per channel.
    alpha_star : float
        The smallest α ≥ 0 with a closed-loop root on the imaginary axis; 0 when one is there
        with no delay; ``inf`` when there is none for α ≤ alpha_max. When ``unstable_at_zero``
        it is the first α at which a root reaches the axis, not a margin.
    eta : float
        Frequency of that root, rad/s (NaN when alpha_star is inf).
    unstable_at_zero : bool
        Whether the loop without delay (α = 0) has a root in the open right half plane.
    count_at_zero : int
        Number of right-half-plane roots at α = 0 (roots of the polynomial P0 + μ Σ a_k P_k).
    crossings : tuple of DelayCrossing
        Every crossing with 0 < α ≤ alpha_max (``delay`` holds α), by increasing α.
    segments : tuple of (float, float, int)
        (start, end, right-half-plane count) in α between crossings, covering [0, alpha_max].
    intervals : tuple of (float, float)
        The α-ranges where the loop is stable.
    alpha_max : float
        End of the range searched.
    """

    mu: float
    base_delays: tuple[float, ...]
    alpha_star: float
    eta: float
    unstable_at_zero: bool
    count_at_zero: int
    crossings: tuple[DelayCrossing, ...]
    segments: tuple[tuple[float, float, int], ...]
    intervals: tuple[tuple[float, float], ...]
    alpha_max: float

    @property
    def delays_star(self) -> tuple[float, ...]:
        """The delays α*·T_k0 (s) at the margin (inf where α* is inf and T_k0 > 0)."""
        return tuple(self.alpha_star * t if t > 0 else 0.0 for t in self.base_delays)

    def about_nominal(self) -> tuple[float, float, float] | None:
        """(α_lower, α_upper, η at α_upper) of the stable α-interval that holds α = 1.

        α_upper is how far every delay can be scaled up from the nominal delays before the loop
        loses stability (``inf`` if it stays stable to ``alpha_max``), α_lower how far down
        (0 when stable down to no delay); None when the loop is unstable at α = 1. These are the
        continuous counterparts of the sampled loop's α*_h and its lower end
        (:func:`ncs_testbed.margins.structure.sampled_margin.sampled_delay_margin_scaled`).
        """
        for a, b in self.intervals:
            if a <= 1.0 <= b:
                upper = math.inf if b >= self.alpha_max else b
                eta = next((c.eta for c in self.crossings if c.delay == b), math.nan)
                return a, upper, eta
        return None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields (no inf or NaN: they become None)."""
        nominal = self.about_nominal()
        return finite_or_none(
            {
                "mu": self.mu,
                "base_delays": list(self.base_delays),
                "alpha_lower": None if nominal is None else nominal[0],
                "alpha_upper": None if nominal is None else nominal[1],
                "eta_upper": None if nominal is None else nominal[2],
                "alpha_star": self.alpha_star,
                "eta": self.eta,
                "delays_star": list(self.delays_star),
                "unstable_at_zero": self.unstable_at_zero,
                "count_at_zero": self.count_at_zero,
                "crossings": [c.as_dict() for c in self.crossings],
                "segments": [list(s) for s in self.segments],
                "intervals": [list(i) for i in self.intervals],
                "alpha_max": self.alpha_max,
            }
        )


# --- one delay -------------------------------------------------------------------------------


def stability_intervals(
    layout: StructureLayout, mu: float, channel: int, *, t_max: float
) -> StabilityIntervals:
    """The delays T_m in [0, t_max] at which the loop is stable, the others fixed, at gain μ.

    Parameters
    ----------
    layout : StructureLayout
        The loop; the delays of the channels other than ``channel`` are kept.
    mu : float
        Gain μ > 0.
    channel : int
        Which channel's delay varies: 1-based index into ``layout.sensors``.
    t_max : float
        End of the delay range, s (> 0).

    Returns
    -------
    StabilityIntervals

    Raises
    ------
    LayoutError
        For a bad gain, channel or range, or a channel with weight 0 (its delay does not
        enter); :class:`RootOnAxisError` when s = 0, or an unreachable mode, is a root for
        every delay; :class:`DelayMarginError` when the crossings and counts disagree.
    """
    _check_gain(mu)
    if not (math.isfinite(t_max) and t_max > 0):
        raise LayoutError(f"t_max must be a finite delay > 0 s, got {t_max!r}")
    if isinstance(channel, bool) or not isinstance(channel, int):
        raise LayoutError(f"channel must be an integer, got {channel!r}")
    if not 1 <= channel <= len(layout.sensors):
        raise LayoutError(f"channel {channel} is not one of 1 … {len(layout.sensors)}")
    m = channel - 1
    if layout.sensors[m].weight == 0:
        raise LayoutError(f"channel {channel} has weight 0: its delay does not enter the loop")
    char = characteristic(layout)
    _check_origin(char, mu)
    delays = char.delays.copy()

    def with_delay(t: float) -> StructureLayout:
        d = delays.copy()
        d[m] = t
        return layout.with_delays(tuple(float(x) for x in d))

    crossings = _single_delay_crossings(char, mu, m, t_max, with_delay)
    segments = _segments(crossings, t_max, lambda t: rhp_count(characteristic(with_delay(t)), mu))
    intervals = tuple((a, b) for a, b, n in segments if n == 0)
    return StabilityIntervals(float(mu), channel, float(t_max), crossings, segments, intervals)


def _single_delay_crossings(
    char: Characteristic,
    mu: float,
    m: int,
    t_max: float,
    with_delay: Callable[[float], StructureLayout],
) -> tuple[DelayCrossing, ...]:
    """Every (T_m, η) in [0, t_max] × (0, R] with Δ(iη) = 0, and its direction."""
    others = [k for k in range(len(char.weights)) if k != m]

    def parts(eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = 1j * np.asarray(eta, dtype=float)
        a = np.asarray(char.p0_at(s), dtype=complex)
        for k in others:
            a = a + mu * char.weights[k] * horner(char.pk[k], s) * np.exp(-s * char.delays[k])
        return a, mu * char.weights[m] * horner(char.pk[m], s)

    def h(eta: float | np.ndarray) -> float | np.ndarray:
        a, b = parts(np.asarray(eta))
        aa, bb = np.abs(a) ** 2, np.abs(b) ** 2
        return (aa - bb) / (aa + bb)

    t_other = max((float(char.delays[k]) for k in others), default=0.0)
    grid = _frequency_grid(char, mu, t_other)
    hv = h(grid)
    out: list[DelayCrossing] = []
    for i in np.flatnonzero(np.sign(hv[:-1]) * np.sign(hv[1:]) <= 0):
        lo, hi = grid[i], grid[i + 1]
        if hv[i + 1] == 0:
            continue  # found as the left end of the next interval
        eta = lo if hv[i] == 0 else _brent(h, lo, hi)
        a, b = parts(np.array(eta))
        a, b = complex(a), complex(b)
        if b == 0 or a == 0:
            continue
        theta = math.atan2((-b / a).imag, (-b / a).real) % (2.0 * math.pi)
        r = 0
        while (t := (theta + r * 2.0 * math.pi) / eta) <= t_max:
            s = 1j * eta
            lay = with_delay(t)
            ch = characteristic(lay)
            value = ch(s, mu)
            if abs(value) > 1e-6 * (abs(a) + abs(b)):
                break  # a sign change of h that is not a root (|A| = |B| = 0 nearby)
            rate = s * b * np.exp(-s * t) / ch.ds(s, mu)
            out.append(DelayCrossing(float(t), float(eta), _direction(rate)))
            r += 1
    out.sort(key=lambda c: (c.delay, c.eta))
    return tuple(out)


# --- delays scaled together ------------------------------------------------------------------


def scaled_delay_margin(
    layout: StructureLayout, mu: float, *, alpha_max: float = 10.0
) -> ScaledDelayMargin:
    """The smallest α ≥ 0 at which the loop with delays α·T_k0 has a root on the axis, at μ.

    Parameters
    ----------
    layout : StructureLayout
        The loop; its delays are the base delays T_k0 (s), not all 0.
    mu : float
        Gain μ > 0.
    alpha_max : float
        Largest scale searched (> 0).

    Returns
    -------
    ScaledDelayMargin

    Raises
    ------
    LayoutError
        For a bad gain or range, or when every base delay is 0;
        :class:`RootOnAxisError` when s = 0 is a root for every α; :class:`DelayMarginError`
        when the crossings and counts disagree.
    """
    _check_gain(mu)
    if not (math.isfinite(alpha_max) and alpha_max > 0):
        raise LayoutError(f"alpha_max must be finite and > 0, got {alpha_max!r}")
    char = characteristic(layout)
    base = char.delays.copy()
    if not np.any(base > 0):
        raise LayoutError("every base delay is 0: scaling them changes nothing")
    _check_origin(char, mu)

    def scaled(alpha: float) -> StructureLayout:
        return layout.with_delays(tuple(float(alpha * t) for t in base))

    # α = 0: a polynomial, whose roots are exact.
    roots0 = _frozen_roots(char, mu)(0.0)
    scale0 = np.maximum(np.abs(roots0), 1.0)
    on_axis0 = np.abs(roots0.real) <= 1e-10 * scale0
    count0 = int(np.sum((roots0.real > 0) & ~on_axis0))
    crossings = _scaled_crossings(char, mu, alpha_max)
    segments = _segments(crossings, alpha_max, lambda a: rhp_count(characteristic(scaled(a)), mu))
    intervals = tuple((a, b) for a, b, n in segments if n == 0)
    if np.any(on_axis0):
        eta0 = float(np.abs(roots0[on_axis0].imag).min())
        alpha_star, eta_star = 0.0, eta0
    elif crossings:
        alpha_star, eta_star = crossings[0].delay, crossings[0].eta
    else:
        alpha_star, eta_star = math.inf, math.nan
    if not np.any(on_axis0) and segments[0][2] != count0:
        raise DelayMarginError(
            f"{count0} right-half-plane roots at α = 0 but {segments[0][2]} just after"
        )
    return ScaledDelayMargin(
        mu=float(mu),
        base_delays=tuple(float(t) for t in base),
        alpha_star=float(alpha_star),
        eta=float(eta_star),
        unstable_at_zero=count0 > 0,
        count_at_zero=count0,
        crossings=crossings,
        segments=segments,
        intervals=intervals,
        alpha_max=float(alpha_max),
    )


def _frozen_roots(char: Characteristic, mu: float) -> Callable[[float], np.ndarray]:
    """ψ ↦ the roots (rad/s) of F_ψ(s) = P0(s) + μ Σ_k a_k e^{−iψT_k0} P_k(s).

    The polynomial is taken in z = s/w, w the highest natural frequency, and made monic, so
    that its companion matrix is well scaled.
    """
    w = float(max(char.layout.frame.modes.frequencies.max(), 1.0))
    n = char.degree
    powers = w ** (np.arange(n + 1) - n)
    p0z = char.p0 * powers
    pkz = [
        mu * a * np.pad(pk, (0, n + 1 - len(pk))) * powers
        for a, pk in zip(char.weights, char.pk, strict=True)
    ]

    def roots_at(psi: float) -> np.ndarray:
        c = p0z.astype(complex)
        for t, pk in zip(char.delays, pkz, strict=True):
            c = c + np.exp(-1j * psi * t) * pk
        return w * npoly.polyroots(c)

    return roots_at


def _scaled_crossings(
    char: Characteristic, mu: float, alpha_max: float
) -> tuple[DelayCrossing, ...]:
    """Every crossing (α, η) with 0 < α ≤ alpha_max, by following the roots of F_ψ in ψ."""
    r = char.rhp_bound(mu)
    psi_end = r * alpha_max
    t0 = char.delays
    step = math.pi / (16.0 * float(t0.max()))  # each e^{−iψT_k0} turns by at most π/16
    roots_at = _frozen_roots(char, mu)
    found: list[tuple[float, float]] = []  # (η, ψ)
    psi, z = 0.0, roots_at(0.0)
    while psi < psi_end:
        h = min(step, psi_end - psi)
        for _ in range(_MAX_HALVINGS):
            z_next = roots_at(psi + h)
            order = _match(z, z_next)
            if order is not None:
                break
            h *= 0.5
        else:
            order = scipy.optimize.linear_sum_assignment(np.abs(z[:, None] - z_next[None, :]))[1]
        z_next = z_next[order]
        flip = np.flatnonzero((z.real < 0) != (z_next.real < 0))
        for i in flip:
            f = z[i].real / (z[i].real - z_next[i].real)
            guess = z[i] + f * (z_next[i] - z[i])
            if guess.imag <= 0:
                continue  # a negative frequency: α < 0
            sol = _newton_eta_psi(char, mu, guess.imag, psi + f * h)
            if sol is not None and sol[0] > 0 and psi - h <= sol[1] <= psi + 2 * h:
                found.append(sol)
        psi, z = psi + h, z_next
    out: list[DelayCrossing] = []
    for eta, ps in sorted(found, key=lambda p: p[1] / p[0]):
        alpha = ps / eta
        if not 0 < alpha <= alpha_max:
            continue
        if any(_same(alpha, c.delay) and _same(eta, c.eta) for c in out):
            continue
        s = 1j * eta
        ch = _with_delays(char, alpha * t0)
        d_alpha = (
            -s
            * mu
            * sum(
                a * t * horner(pk, s) * np.exp(-s * alpha * t)
                for a, t, pk in zip(char.weights, t0, char.pk, strict=True)
            )
        )
        out.append(DelayCrossing(float(alpha), float(eta), _direction(-d_alpha / ch.ds(s, mu))))
    out.sort(key=lambda c: (c.delay, c.eta))
    return tuple(out)


def _match(z: np.ndarray, z_next: np.ndarray) -> np.ndarray | None:
    """The permutation taking z_next onto z, or None if some root moved too far to be sure."""
    cost = np.abs(z[:, None] - z_next[None, :])
    order = scipy.optimize.linear_sum_assignment(cost)[1]
    moved = cost[np.arange(z.size), order]
    gaps = np.abs(z[:, None] - z[None, :]) + np.diag(np.full(z.size, np.inf))
    near = gaps.min(axis=1) if z.size > 1 else np.array([np.inf])
    return order if np.all(moved <= _MOVE * near) else None


def _newton_eta_psi(
    char: Characteristic, mu: float, eta: float, psi: float
) -> tuple[float, float] | None:
    """Newton's method on Re, Im F_ψ(iη) = 0 in the real unknowns (η, ψ); None if it fails."""
    dp0 = npoly.polyder(char.p0)
    dpk = [npoly.polyder(c) for c in char.pk]
    for _ in range(50):
        s = 1j * eta
        e = np.exp(-1j * psi * char.delays)
        f = char.p0_at(s) + mu * sum(
            a * ek * horner(pk, s) for a, ek, pk in zip(char.weights, e, char.pk, strict=True)
        )
        fs = horner(dp0, s) + mu * sum(
            a * ek * horner(d, s) for a, ek, d in zip(char.weights, e, dpk, strict=True)
        )
        fpsi = (
            -1j
            * mu
            * sum(
                a * t * ek * horner(pk, s)
                for a, t, ek, pk in zip(char.weights, char.delays, e, char.pk, strict=True)
            )
        )
        d_eta, d_psi = 1j * fs, fpsi  # ∂F/∂η = i ∂F/∂s
        det = d_eta.real * d_psi.imag - d_psi.real * d_eta.imag
        if det == 0 or not math.isfinite(det):
            return None
        step_eta = (-f.real * d_psi.imag + f.imag * d_psi.real) / det
        step_psi = (-f.imag * d_eta.real + f.real * d_eta.imag) / det
        eta, psi = eta + step_eta, psi + step_psi
        if not (math.isfinite(eta) and math.isfinite(psi)):
            return None
        if abs(step_eta) <= 1e-13 * max(abs(eta), 1.0) and abs(step_psi) <= 1e-13 * max(
            abs(psi), 1.0
        ):
            return float(eta), float(psi)
    return None


# --- shared ----------------------------------------------------------------------------------


def _check_gain(mu: float) -> None:
    if not (math.isfinite(mu) and mu > 0):
        raise LayoutError(f"gain mu must be finite and > 0, got {mu!r}")


def _check_origin(char: Characteristic, mu: float) -> None:
    """Refuse a loop with the root s = 0 for every delay (Δ(0) does not depend on them)."""
    terms = [abs(char.p0[0])] + [
        abs(mu * a * pk[0]) for a, pk in zip(char.weights, char.pk, strict=True)
    ]
    value = char.p0[0] + mu * sum(a * pk[0] for a, pk in zip(char.weights, char.pk, strict=True))
    if abs(value) <= 1e-12 * max(terms):
        raise RootOnAxisError("s = 0 is a closed-loop root for every delay at this gain")


def _with_delays(char: Characteristic, delays: np.ndarray) -> Characteristic:
    return characteristic(char.layout.with_delays(tuple(float(d) for d in delays)))


def _frequency_grid(char: Characteristic, mu: float, t_other: float) -> np.ndarray:
    """Samples of (0, R(μ)]: uniform, and dense near every natural frequency."""
    r = char.rhp_bound(mu)
    step = min(0.25, math.pi / (16.0 * t_other)) if t_other > 0 else 0.25
    lam = char.layout.frame.modes.frequencies
    local = np.geomspace(1e-7, 0.2, 60)
    eta = np.concatenate(
        (
            np.linspace(0.0, r, int(r / step) + 2)[1:],
            (lam[:, None] * (1.0 + np.concatenate((-local, local))[None, :])).ravel(),
        )
    )
    return np.unique(eta[(eta > 0) & (eta <= r)])


def _brent(f: Callable[[float], float], lo: float, hi: float) -> float:
    return float(scipy.optimize.brentq(f, lo, hi, xtol=1e-13 * hi, rtol=1e-15, maxiter=200))


def _direction(rate: complex) -> int:
    """+1, −1, or 0 for a real part of ``rate`` that is rounding against its modulus."""
    rate = complex(rate)
    if abs(rate.real) <= 1e-9 * abs(rate):
        return 0
    return 1 if rate.real > 0 else -1


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= _SAME * max(abs(a), abs(b), 1e-300)


def _segments(
    crossings: tuple[DelayCrossing, ...], end: float, count_at: Callable[[float], int]
) -> tuple[tuple[float, float, int], ...]:
    """(start, end, count) between consecutive crossing delays in (0, end), counts checked."""
    cuts: list[float] = []
    for c in crossings:
        if 0 < c.delay < end and not (cuts and _same(cuts[-1], c.delay)):
            cuts.append(c.delay)
    edges = [0.0, *cuts, float(end)]
    out: list[tuple[float, float, int]] = []
    for lo, hi in itertools.pairwise(edges):
        try:
            n = count_at(0.5 * (lo + hi))
        except RootOnAxisError as exc:
            raise RootOnAxisError(
                f"a root is on the axis inside ({lo:.6g}, {hi:.6g}) without a crossing there: {exc}"
            ) from None
        if out:
            change = 2 * sum(c.direction for c in crossings if _same(c.delay, lo))
            if n != out[-1][2] + change:
                raise DelayMarginError(
                    f"{out[-1][2]} right-half-plane roots before {lo:.9g} and {n} after, but "
                    f"the crossings there change the count by {change}"
                )
        out.append((lo, hi, n))
    return tuple(out)
