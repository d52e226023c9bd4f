"""Bode gain, phase and delay margins of the delayed loop L(jω)·e^{-jωT}, exact or approximated.

Source document 002 (Liang 1971), ch. II: the gain margin G_m = 1/|L(jω_m)| at a phase
crossover ω_m (eq. 2.1, 2.3) and the phase margin 180° + ∠L(jω_c) at a gain crossover ω_c
(eq. 2.2, written there with the phase lag as a positive angle), evaluated

* with the actual delay: the phase is ∠L(jω) − ωT, the magnitude |L(jω)| (eq. 2.9); or
* with e^{-sT} replaced by a Padé approximand (eqs. 1.4–1.8, 2.10–2.11), which changes only the
  phase, or by a cascaded lag 1/(1 + sT/n)^n (eqs. 1.9–1.14), which also attenuates the gain by
  1/(1 + (ωT/n)²)^{n/2} (text after eq. 1.12).

The phase is continuous in ω, built from the factored roots of L as in
:mod:`ncs_testbed.margins.frequency`, and normalised so that its limit as ω → 0⁺ lies in
(−180°, 180°]; "phase crossover" means a frequency at which it equals −180° + k·360° for some
integer k. The gain crossovers are those of :func:`~ncs_testbed.margins.frequency.
frequency_margins` (|L| does not depend on the delay, and that search handles rounding near
|L| = 1); the phase crossovers are searched here, since with a delay there are infinitely many.

The delay margin of a gain crossover is the extra delay that brings its phase to −180°,
mod(PM in rad, 2π)/ω_c. When T lies in the first stability interval, T plus the smallest of them
is the exact delay margin τ* of :func:`~ncs_testbed.margins.direct_method.delay_margin`: a root
reaches s = jω exactly at a gain crossover whose phase is −180° (document 000, eq. 14).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.polynomial import polynomial as npp

from ncs_testbed.margins.approximations import cascaded_lag, pade
from ncs_testbed.margins.frequency import frequency_margins
from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial, horner
from ncs_testbed.margins.rational import DelayedLoop, Rational

__all__ = [
    "BodeMargins",
    "BodeTableRow",
    "GainCrossing",
    "PhaseCrossing",
    "approximate_bode_margins",
    "bode_margins",
    "bode_table",
    "loop_response",
]

Kind = Literal["exact", "pade", "lag"]

# Phase crossovers of a delayed loop go on for ever, each with a larger gain margin once |L|
# decreases monotonically: the search stops when 1/|L| exceeds this multiple of the smallest
# gain margin found, since no later crossover can then matter for the headline value.
GAIN_STOP_RATIO = 1e6
# At most this many phase crossovers are listed (a loop of relative degree one with a long
# delay would otherwise need millions before the gain rule stops the search).
MAX_PHASE_CROSSOVERS = 1000
# Default frequency bound of the phase-crossover search, as a multiple of the largest of the
# root moduli of L, its gain crossovers and 1/T.
FREQUENCY_BOUND_FACTOR = 1e4
# Without a delay the phase of a rational L is within about 10⁻³ rad per root of its
# asymptote beyond 10³ times the largest root modulus (and gain crossover): the search stops
# there, as in frequency.py.
RATIONAL_EXTENSION = 1e3
# The search starts this factor below the smallest root modulus, gain crossover and 1/T: below
# it the phase differs from its limit at ω → 0⁺ by about 10⁻³ rad per root.
LOW_FACTOR = 1e-3

# Grid: 500 points per decade (neighbours 0.46 % apart), and at most π/4 of delay phase ωT per
# step, so that one step passes at most one multiple of 360° away from resonances.
_POINTS_PER_DECADE = 500
_DELAY_STEP = math.pi / 4.0
# Extra points across a lightly damped root σ ± jω₀, whose phase turns within ~|σ| of ω₀.
_RESONANCE_HALF_WIDTHS = 10.0
_RESONANCE_POINTS = 81
# A root with |Re z| ≤ this fraction of |z| is on the imaginary axis (as in frequency.py).
_AXIS_TOL = 1e-10
# Half-width (relative) of the gap left around an imaginary-axis root, where the phase jumps.
_AXIS_GAP = 1e-9
# Phase crossovers are refined to this relative width in ω (bisection; 64 steps always reach
# it from a grid bracket).
_RTOL = 1e-14
_BISECTION_STEPS = 64
# A low-frequency phase within this of ±180° is taken as ±180° (a negative DC gain).
_PHASE_TOL = 1e-9


@dataclass(frozen=True)
class GainCrossing:
    """A gain crossover: |L(jω)| = 1.

    Parameters
    ----------
    omega : float
        ω_gc, rad/s.
    phase : float
        Continuous phase of the loop at ω_gc (delay or approximand included), degrees.
    phase_margin : float
        180° + phase, wrapped into (−180°, 180°], degrees (document 002, eq. 2.2).
    delay_margin : float
        Extra delay that brings the phase to −180°: mod(PM in rad, 2π)/ω_gc, s.
    """

    omega: float
    phase: float
    phase_margin: float
    delay_margin: float

    def to_dict(self) -> dict[str, float]:
        """Plain floats (rad/s, degrees, s) for JSON."""
        return {
            "omega": float(self.omega),
            "phase": float(self.phase),
            "phase_margin": float(self.phase_margin),
            "delay_margin": float(self.delay_margin),
        }


@dataclass(frozen=True)
class PhaseCrossing:
    """A phase crossover: the phase equals −180° + k·360°.

    Parameters
    ----------
    omega : float
        ω_pc, rad/s.
    turn : int
        k: the phase there is −180° + k·360° (k = 0 for −180°, −1 for −540°, ...).
    direction : int
        −1 if the phase decreases through the crossover as ω grows, +1 if it increases.
    gain : float
        |L(jω_pc)|, an absolute ratio.
    gain_margin : float
        1/|L(jω_pc)| (document 002, eq. 2.1), an absolute ratio.
    """

    omega: float
    turn: int
    direction: int
    gain: float
    gain_margin: float

    @property
    def gain_margin_db(self) -> float:
        """The gain margin in dB, 20·log10(1/|L|)."""
        return _db(self.gain_margin)

    def to_dict(self) -> dict[str, float | int]:
        """Plain numbers (rad/s, ratios, dB) for JSON."""
        return {
            "omega": float(self.omega),
            "turn": int(self.turn),
            "direction": int(self.direction),
            "gain": float(self.gain),
            "gain_margin": float(self.gain_margin),
            "gain_margin_db": float(self.gain_margin_db),
        }


@dataclass(frozen=True)
class BodeMargins:
    """Gain, phase and delay margins of L(jω)·F(jω), F = e^{-jωT} or an approximand of it.

    Parameters
    ----------
    kind : {"exact", "pade", "lag"}
        F: the actual delay, a Padé approximand or a cascaded lag.
    order : int
        The approximand's order n; 0 for the actual delay.
    delay : float
        T, s.
    gain_crossovers : tuple of GainCrossing
        Every gain crossover, by frequency.
    phase_crossovers : tuple of PhaseCrossing
        Every phase crossover found in [search_start, search_limit], by frequency.
    gain_margin : float
        The smallest gain margin over the phase crossovers, a ratio; ``inf`` if there is none.
    phase_crossover : float
        Its frequency ω_pc, rad/s; ``nan`` if none.
    phase_margin : float
        The smallest phase margin over the gain crossovers, degrees; ``inf`` if |L| never
        crosses 1.
    gain_crossover : float
        Its frequency ω_gc, rad/s; ``nan`` if none.
    delay_margin : float
        The smallest delay margin over the gain crossovers: the extra delay, beyond T, that the
        loop (as approximated) tolerates, s; ``inf`` if there is no gain crossover.
    delay_margin_omega : float
        The gain crossover that gives it, rad/s; ``nan`` if none.
    search_start, search_limit : float
        The frequency range searched for phase crossovers, rad/s.
    search_stop : str
        Why the search ended: ``"range"`` (no delay term: 10³ beyond the root moduli),
        ``"gain"`` (1/|L| exceeded 10⁶ times the smallest gain margin, or |L| fell below
        10⁻¹⁵⁰, where |L| decreases monotonically), ``"frequency"`` (the frequency bound) or
        ``"count"``
        (:data:`MAX_PHASE_CROSSOVERS` found).
    gain_margin_is_smallest : bool
        Whether no phase crossover beyond search_limit can have a smaller gain margin: the
        stop was ``"range"`` or ``"gain"``, or the search passed the frequency above which |L|
        decreases monotonically with |L(search_limit)| ≤ 1/gain_margin.
    stable_by_bode : bool
        The simple Bode criterion: gain_margin > 1 and phase_margin > 0.
    conclusive : bool
        Whether that verdict is proven right by the Nyquist criterion for this loop (see
        :func:`bode_margins` for the conditions).
    reason : str
        Why the verdict is or is not conclusive.
    """

    kind: Kind
    order: int
    delay: float
    gain_crossovers: tuple[GainCrossing, ...]
    phase_crossovers: tuple[PhaseCrossing, ...]
    gain_margin: float
    phase_crossover: float
    phase_margin: float
    gain_crossover: float
    delay_margin: float
    delay_margin_omega: float
    search_start: float
    search_limit: float
    search_stop: str
    gain_margin_is_smallest: bool
    stable_by_bode: bool
    conclusive: bool
    reason: str

    @property
    def gain_margin_db(self) -> float:
        """The headline gain margin in dB, 20·log10(gain_margin)."""
        return _db(self.gain_margin)

    @property
    def delay_limit(self) -> float:
        """T + delay_margin: the total delay at which the loop (as approximated) reaches −1, s."""
        return self.delay + self.delay_margin

    def to_dict(self) -> dict[str, object]:
        """Dictionary for JSON (``inf``/``nan`` stay floats: ``Infinity``/``NaN`` in json)."""
        return {
            "kind": self.kind,
            "order": int(self.order),
            "delay": float(self.delay),
            "gain_margin": float(self.gain_margin),
            "gain_margin_db": float(self.gain_margin_db),
            "phase_crossover": float(self.phase_crossover),
            "phase_margin": float(self.phase_margin),
            "gain_crossover": float(self.gain_crossover),
            "delay_margin": float(self.delay_margin),
            "delay_margin_omega": float(self.delay_margin_omega),
            "delay_limit": float(self.delay_limit),
            "gain_crossovers": [c.to_dict() for c in self.gain_crossovers],
            "phase_crossovers": [c.to_dict() for c in self.phase_crossovers],
            "search_start": float(self.search_start),
            "search_limit": float(self.search_limit),
            "search_stop": self.search_stop,
            "gain_margin_is_smallest": bool(self.gain_margin_is_smallest),
            "stable_by_bode": bool(self.stable_by_bode),
            "conclusive": bool(self.conclusive),
            "reason": self.reason,
        }


@dataclass(frozen=True)
class BodeTableRow:
    """Headline margins under one form of the delay, and their errors against the actual delay.

    Parameters
    ----------
    kind : {"exact", "pade", "lag"}
        The form of e^{-sT}.
    order : int
        Its order (0 for the actual delay).
    gain_margin, gain_margin_db : float
        Headline gain margin, ratio and dB.
    phase_crossover : float
        Its ω_pc, rad/s.
    phase_margin : float
        Headline phase margin, degrees.
    gain_crossover : float
        Its ω_gc, rad/s.
    delay_margin : float
        The extra delay implied, mod(PM, 2π)/ω_gc minimised over the gain crossovers, s.
    stable_by_bode, conclusive : bool
        The simple Bode verdict and whether it is proven (see :class:`BodeMargins`).
    gain_margin_db_error, phase_crossover_error, phase_margin_error, gain_crossover_error, \
delay_margin_error : float
        This row minus the actual-delay row, in dB, rad/s, degrees, rad/s and s (0 when both
        are the same infinity, ``nan`` when only one is finite or either is ``nan``).
    delay_margin_relative_error : float
        delay_margin_error / (actual-delay delay margin), dimensionless.
    """

    kind: Kind
    order: int
    gain_margin: float
    gain_margin_db: float
    phase_crossover: float
    phase_margin: float
    gain_crossover: float
    delay_margin: float
    stable_by_bode: bool
    conclusive: bool
    gain_margin_db_error: float
    phase_crossover_error: float
    phase_margin_error: float
    gain_crossover_error: float
    delay_margin_error: float
    delay_margin_relative_error: float

    def to_dict(self) -> dict[str, object]:
        """Dictionary for JSON (units as the fields)."""
        out: dict[str, object] = {"kind": self.kind, "order": int(self.order)}
        for name in (
            "gain_margin",
            "gain_margin_db",
            "phase_crossover",
            "phase_margin",
            "gain_crossover",
            "delay_margin",
        ):
            out[name] = float(getattr(self, name))
        out["stable_by_bode"] = bool(self.stable_by_bode)
        out["conclusive"] = bool(self.conclusive)
        for name in (
            "gain_margin_db_error",
            "phase_crossover_error",
            "phase_margin_error",
            "gain_crossover_error",
            "delay_margin_error",
            "delay_margin_relative_error",
        ):
            out[name] = float(getattr(self, name))
        return out


def loop_response(
    loop: DelayedLoop,
    omega: np.ndarray | float,
    kind: Kind = "exact",
    order: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Magnitude and continuous phase of L(jω)·F(jω), F = e^{-jωT} or its approximand.

    Parameters
    ----------
    loop : DelayedLoop
        The loop; T = loop.delay.
    omega : array_like
        Frequencies, rad/s (> 0, off any imaginary-axis root of L).
    kind : {"exact", "pade", "lag"}
        The actual delay, :func:`~ncs_testbed.margins.approximations.pade` or
        :func:`~ncs_testbed.margins.approximations.cascaded_lag`.
    order : int
        The approximand's order (ignored for ``"exact"``).

    Returns
    -------
    magnitude : numpy.ndarray
        |L(jω)·F(jω)|, an absolute ratio.
    phase : numpy.ndarray
        Its phase, degrees, continuous in ω with limit in (−180°, 180°] as ω → 0⁺.

    Raises
    ------
    MarginError
        On a bad kind or order, a non-positive or non-finite frequency, or a loop that is not
        strictly proper.
    """
    w = np.asarray(omega, dtype=float)
    if not np.all(np.isfinite(w)) or np.any(w <= 0.0):
        raise MarginError("frequencies must be finite and > 0 rad/s")
    response = _Response.build(loop, kind, order)
    return response.magnitude(w), np.degrees(response.phase(w))


def bode_margins(loop: DelayedLoop, *, omega_max: float | None = None) -> BodeMargins:
    """Gain, phase and delay margins of L(jω)·e^{-jωT} with the exact delay phase −ωT.

    Parameters
    ----------
    loop : DelayedLoop
        The loop L = C·G with delay T = loop.delay; L must be strictly proper.
    omega_max : float, optional
        Frequency bound of the phase-crossover search, rad/s. Default:
        :data:`FREQUENCY_BOUND_FACTOR` times the largest of the root moduli of L, its gain
        crossovers and 1/T, and at least twice the frequency beyond which |L| decreases
        monotonically.

    Returns
    -------
    BodeMargins
        Frequencies in rad/s, phases in degrees, delays in s, gain margins as ratios.

    Raises
    ------
    MarginError
        If L is not strictly proper, or `omega_max` is not a positive finite frequency.

    Notes
    -----
    *Phase crossovers.* With T > 0 there are infinitely many. They are searched upwards from
    :data:`LOW_FACTOR` times the smallest root modulus, gain crossover and 1/T, in doubling
    segments, until 1/|L| exceeds :data:`GAIN_STOP_RATIO` times the smallest gain margin found
    (once past the frequency beyond which |L| is monotone, so no later crossover can have a
    smaller margin), or `omega_max`, or :data:`MAX_PHASE_CROSSOVERS` crossovers. Without a
    delay the search ends :data:`RATIONAL_EXTENSION` beyond the largest root modulus.
    |L(jω)| decreases for ω > 2ρ/x with ρ the largest root modulus and x = (c − 1)/(c + 1),
    c = (n/m)^{1/3} for m zeros and n poles: each root contributes to d log|L|/d log ω a term
    between (1 − x)/(1 + x)² and (1 + x)/(1 − x)² when ω ≥ ρ/x (for m = 0, ω > 2ρ suffices).

    *When the simple criterion is conclusive.* The closed loop is stable iff the Nyquist curve
    of L(jω)e^{-jωT} does not encircle −1 (document 002, ch. II, before eq. 2.1) when L has no
    pole in the right half-plane. The verdict "GM > 1 and PM > 0" is proven here when

    1. L has no pole with Re s > 0 and none on the imaginary axis except at most one at s = 0;
    2. there is exactly one gain crossover (|L| > 1 below it and < 1 above it), and the
       low-frequency gain (L(0), or lim s·L(s) for one integrator) is positive, so that the
       indentation around s = 0 does not cross the negative real axis and the phase starts in
       (−180°, 180°);
    3. no phase crossover below ω_gc is passed with the phase increasing, and the phase at
       ω_gc is below 0°.

    Then the encirclements of −1 are the net phase crossovers below ω_gc (where |L| > 1), and
    under 3 there is none iff GM > 1, when the phase at ω_gc lies in (−180°, 0°) and PM > 0.
    Condition 3 excludes a conditionally stable loop (phase dipping below −180° and back),
    for which GM < 1 does not mean instability. With no gain crossover and condition 1 (no
    integrator), |L| < 1 everywhere and the loop is stable for every delay (small gain).
    Anything else is reported as inconclusive, with the failed condition as the reason.
    """
    return _margins(_Response.build(loop, "exact", 0), omega_max)


def approximate_bode_margins(
    loop: DelayedLoop, kind: Kind, order: int, *, omega_max: float | None = None
) -> BodeMargins:
    """The margins of :func:`bode_margins` with e^{-sT} replaced by an approximand.

    Parameters
    ----------
    loop : DelayedLoop
        The loop; T = loop.delay is the delay approximated.
    kind : {"pade", "lag"}
        Padé approximand of order n (document 002, eqs. 1.4–1.8) or cascaded lag
        1/(1 + sT/n)^n (eq. 1.14). The lag attenuates |L| by 1/(1 + (ωT/n)²)^{n/2} (text
        after eq. 1.12), so its gain crossovers move; the Padé approximand keeps |L|.
    order : int
        n ≥ 1. Beyond about 10 the Padé polynomials become badly conditioned in floating
        point (see :func:`~ncs_testbed.margins.approximations.pade`).
    omega_max : float, optional
        Frequency bound of the phase-crossover search, rad/s (as :func:`bode_margins`).

    Returns
    -------
    BodeMargins
        With ``kind`` and ``order`` set; the delay margin is the extra delay the approximated
        phase implies.

    Raises
    ------
    MarginError
        On a bad kind or order, a loop that is not strictly proper, or a bad `omega_max`.
    """
    if kind not in ("pade", "lag"):
        raise MarginError(f"kind must be 'pade' or 'lag', got {kind!r}")
    return _margins(_Response.build(loop, kind, order), omega_max)


def bode_table(
    loop: DelayedLoop,
    pade_orders: Iterable[int] = range(1, 7),
    lag_orders: Iterable[int] = range(1, 11),
) -> tuple[BodeTableRow, ...]:
    """Headline margins with the actual delay and under each approximand, with their errors.

    Parameters
    ----------
    loop : DelayedLoop
        The loop and its delay T.
    pade_orders, lag_orders : iterable of int
        Orders of the Padé approximands and cascaded lags; by default Padé 1–6 and lags 1–10,
        the orders of :func:`~ncs_testbed.margins.approximations.approximation_table`.

    Returns
    -------
    tuple of BodeTableRow
        The actual-delay row first (errors 0), then the Padé rows, then the lag rows.

    Raises
    ------
    MarginError
        As :func:`bode_margins` and :func:`approximate_bode_margins`.
    """
    exact = bode_margins(loop)
    rows = [_row(exact, exact)]
    for kind, orders in (("pade", pade_orders), ("lag", lag_orders)):
        rows += [_row(approximate_bode_margins(loop, kind, n), exact) for n in orders]
    return tuple(rows)


def _row(m: BodeMargins, ref: BodeMargins) -> BodeTableRow:
    """One table row: m's headline values and m minus ref."""
    dm_error = _difference(m.delay_margin, ref.delay_margin)
    relative = dm_error / ref.delay_margin if ref.delay_margin not in (0.0, math.inf) else math.nan
    return BodeTableRow(
        kind=m.kind,
        order=m.order,
        gain_margin=m.gain_margin,
        gain_margin_db=m.gain_margin_db,
        phase_crossover=m.phase_crossover,
        phase_margin=m.phase_margin,
        gain_crossover=m.gain_crossover,
        delay_margin=m.delay_margin,
        stable_by_bode=m.stable_by_bode,
        conclusive=m.conclusive,
        gain_margin_db_error=_difference(m.gain_margin_db, ref.gain_margin_db),
        phase_crossover_error=_difference(m.phase_crossover, ref.phase_crossover),
        phase_margin_error=_difference(m.phase_margin, ref.phase_margin),
        gain_crossover_error=_difference(m.gain_crossover, ref.gain_crossover),
        delay_margin_error=dm_error,
        delay_margin_relative_error=relative,
    )


def _difference(a: float, b: float) -> float:
    """The difference a − b, with 0 for two equal infinities (inf − inf is nan)."""
    if math.isinf(a) and a == b:
        return 0.0
    return a - b


def _db(ratio: float) -> float:
    """20·log10(ratio), inf for inf."""
    return 20.0 * math.log10(ratio) if ratio > 0.0 else -math.inf


@dataclass(frozen=True)
class _Factored:
    """A real polynomial as lead·s^origin·Π(s − z): its continuous phase on s = jω."""

    coef: np.ndarray
    lead: float
    origin: int
    roots: np.ndarray

    @classmethod
    def of(cls, coef: np.ndarray) -> _Factored:
        # Exact zero low-order coefficients are roots at s = 0 (an integrator): counted, not
        # computed, so that the indentation and the type of the loop are exact.
        origin = int(np.flatnonzero(coef)[0])
        rest = coef[origin:]
        roots = npp.polyroots(rest).astype(complex) if rest.size > 1 else np.zeros(0, complex)
        on_axis = np.abs(roots.real) <= _AXIS_TOL * np.abs(roots)
        roots = np.where(on_axis, 1j * roots.imag, roots)
        return cls(coef, float(coef[-1]), origin, roots)

    def low_gain(self) -> float:
        """The lowest nonzero coefficient: the sign of R(s)/s^origin as s → 0."""
        return float(self.coef[self.origin])

    def branch(self, w: np.ndarray) -> np.ndarray:
        """Σ of continuous factor angles at s = jω (rad), before snapping to angle(R(jω)).

        A root z contributes atan2(ω − Im z, −Re z) ∈ (−π/2, π/2) if Re z ≤ 0 and
        π − atan2(ω − Im z, Re z) ∈ (π/2, 3π/2) if Re z > 0, continuous in ω except for a root
        on the axis (a jump of π at ω = Im z, the indentation to its right). At ω = 0 this is
        also the limit ω → 0⁺, since a root at the origin is counted in `origin` (+π/2 each).
        """
        out = np.full(w.shape, (0.0 if self.lead > 0 else math.pi) + self.origin * math.pi / 2)
        for z in self.roots:
            if z.real <= 0.0:
                out = out + np.arctan2(w - z.imag, -z.real)
            else:
                out = out + (math.pi - np.arctan2(w - z.imag, z.real))
        return out

    def phase(self, w: np.ndarray) -> np.ndarray:
        """Continuous ∠R(jω), rad: the branch sum corrected by the evaluated angle of R(jω).

        The branch sum fixes the multiple of 2π; the directly evaluated angle removes the
        rounding of the computed roots from the value.
        """
        branch = self.branch(w)
        exact = np.angle(horner(self.coef, 1j * w))
        return branch + (np.mod(exact - branch + math.pi, 2.0 * math.pi) - math.pi)


@dataclass(frozen=True)
class _Response:
    """L(jω)·F(jω) as a rational part num/den and a pure delay (T for "exact", else 0).

    `nominal_delay` is the loop's T, which an approximand stands for; `delay` is the pure
    delay left in the response. `gain_part` has the magnitude of the response: L itself for
    the delay and for a Padé approximand, whose numerator is its denominator at −s, so that
    |N(jω)/D(jω)| = 1 exactly (document 002, text before eq. 2.5); L times the lag otherwise.
    """

    kind: Kind
    order: int
    nominal_delay: float
    delay: float
    rational: Rational
    gain_part: Rational
    num: _Factored
    den: _Factored
    shift: float

    @classmethod
    def build(cls, loop: DelayedLoop, kind: Kind, order: int) -> _Response:
        """The response of `loop` with the delay in the form `kind` (MarginError if bad)."""
        if not isinstance(loop, DelayedLoop):
            raise MarginError(f"expected a DelayedLoop, got {type(loop).__name__}")
        loop.equation()  # refuses a loop that is not strictly proper, with the reason
        lo = loop.open_loop
        if kind == "exact":
            rational, delay, n = lo, loop.delay, 0
        elif kind in ("pade", "lag"):
            approximand = pade if kind == "pade" else cascaded_lag
            big_n, big_d = approximand(order, loop.delay)
            rational = Rational(npp.polymul(lo.num, big_n.coef), npp.polymul(lo.den, big_d.coef))
            delay, n = 0.0, int(order)
        else:
            raise MarginError(f"kind must be 'exact', 'pade' or 'lag', got {kind!r}")
        num, den = _Factored.of(rational.num), _Factored.of(rational.den)
        # Shift by a multiple of 2π so that the phase at ω → 0⁺ lies in (−π, π].
        start = float(num.branch(np.zeros(1))[0] - den.branch(np.zeros(1))[0])
        shift = -2.0 * math.pi * math.ceil((start - math.pi) / (2.0 * math.pi))
        gain_part = rational if kind == "lag" else lo
        return cls(kind, n, loop.delay, delay, rational, gain_part, num, den, shift)

    def magnitude(self, w: np.ndarray) -> np.ndarray:
        """|L(jω)·F(jω)| (F's magnitude is 1 for the delay and Padé)."""
        s = 1j * w
        return np.abs(horner(self.rational.num, s)) / np.abs(horner(self.rational.den, s))

    def phase(self, w: np.ndarray) -> np.ndarray:
        """Continuous phase, rad, including −ωT."""
        return self.num.phase(w) - self.den.phase(w) + self.shift - w * self.delay

    @property
    def phase_at_zero(self) -> float:
        """The limit of the phase as ω → 0⁺, rad, in (−π, π]."""
        w0 = np.zeros(1)
        return float(self.num.branch(w0)[0] - self.den.branch(w0)[0] + self.shift)

    @property
    def loop_type(self) -> int:
        """Poles minus zeros at s = 0."""
        return self.den.origin - self.num.origin

    def moduli(self) -> np.ndarray:
        """Moduli of the nonzero roots of num and den, rad/s."""
        return np.abs(np.concatenate([self.num.roots, self.den.roots]))

    def axis_frequencies(self) -> np.ndarray:
        """Positive ω of the imaginary-axis roots, where the phase jumps by π."""
        roots = np.concatenate([self.num.roots, self.den.roots])
        axis = np.abs(roots[roots.real == 0.0].imag)
        return np.unique(axis[axis > 0.0])

    def monotone_from(self) -> float:
        """A frequency beyond which |L(jω)| strictly decreases (see :func:`bode_margins`)."""
        moduli = self.moduli()
        rho = float(moduli.max()) if moduli.size else 0.0
        m = self.rational.num.size - 1
        n = self.rational.den.size - 1
        if m == 0:
            return 2.0 * rho
        c = (n / m) ** (1.0 / 3.0)
        return 2.0 * rho * (c + 1.0) / (c - 1.0)


def _margins(resp: _Response, omega_max: float | None) -> BodeMargins:
    """All margins of one response."""
    if omega_max is not None and not (math.isfinite(omega_max) and omega_max > 0.0):
        raise MarginError(
            f"omega_max must be a positive finite frequency in rad/s, got {omega_max}"
        )
    qp = QuasiPolynomial.from_ascending(resp.gain_part.den, resp.gain_part.num)
    gain_freqs = [c.omega for c in frequency_margins(qp).crossovers]
    gains = tuple(_gain_crossing(resp, w) for w in gain_freqs)

    moduli = resp.moduli()
    scales = [*moduli[moduli > 0.0].tolist(), *gain_freqs]
    if resp.delay > 0.0:
        scales.append(1.0 / resp.delay)
    start = LOW_FACTOR * min(scales, default=1.0)
    mono = resp.monotone_from()
    if resp.delay > 0.0:
        bound = FREQUENCY_BOUND_FACTOR * max(scales, default=1.0)
        bound = max(bound, 2.0 * mono) if omega_max is None else float(omega_max)
    else:
        bound = max(RATIONAL_EXTENSION * max(scales, default=1.0), 2.0 * mono)
        if omega_max is not None:
            bound = float(omega_max)
    phases, limit, stop = _phase_crossings(resp, start, bound, mono)

    gm, w_pc = min(((p.gain_margin, p.omega) for p in phases), default=(math.inf, math.nan))
    pm, w_gc = min(((g.phase_margin, g.omega) for g in gains), default=(math.inf, math.nan))
    dm, w_dm = min(((g.delay_margin, g.omega) for g in gains), default=(math.inf, math.nan))
    tail = float(resp.magnitude(np.array([limit]))[0])
    smallest = stop in ("range", "gain") or (limit >= mono and gm * tail <= 1.0)
    stable = gm > 1.0 and pm > 0.0
    conclusive, reason = _verdict(resp, gains, phases, stable)
    return BodeMargins(
        kind=resp.kind,
        order=resp.order,
        delay=resp.nominal_delay,
        gain_crossovers=gains,
        phase_crossovers=phases,
        gain_margin=gm,
        phase_crossover=w_pc,
        phase_margin=pm,
        gain_crossover=w_gc,
        delay_margin=dm,
        delay_margin_omega=w_dm,
        search_start=start,
        search_limit=limit,
        search_stop=stop,
        gain_margin_is_smallest=bool(smallest),
        stable_by_bode=stable,
        conclusive=conclusive,
        reason=reason,
    )


def _gain_crossing(resp: _Response, omega: float) -> GainCrossing:
    """Phase, wrapped phase margin and delay margin at a gain crossover."""
    phase = float(resp.phase(np.array([omega]))[0])
    margin = math.pi + phase
    margin_deg = math.degrees(margin)
    margin_deg -= 360.0 * math.ceil((margin_deg - 180.0) / 360.0)
    return GainCrossing(
        omega=omega,
        phase=math.degrees(phase),
        phase_margin=margin_deg,
        delay_margin=float(np.mod(margin, 2.0 * math.pi)) / omega,
    )


def _segment_grid(resp: _Response, a: float, b: float) -> np.ndarray:
    """Frequencies in [a, b]: log-spaced, ≤ π/4 of delay phase per step, refined at resonances."""
    count = math.ceil(_POINTS_PER_DECADE * math.log10(b / a))
    count = max(count, math.ceil(b * resp.delay * math.log(b / a) / _DELAY_STEP)) + 1
    parts = [np.geomspace(a, b, max(count, 2))]
    for z in np.concatenate([resp.num.roots, resp.den.roots]):
        if z.imag > 0.0 and z.real != 0.0 and a < z.imag < b:
            offsets = np.linspace(-1.0, 1.0, _RESONANCE_POINTS) * _RESONANCE_HALF_WIDTHS
            parts.append(z.imag + abs(z.real) * offsets)
    grid = np.concatenate(parts)
    grid = grid[(grid >= a) & (grid <= b)]
    for w0 in resp.axis_frequencies():
        if a < w0 < b:
            grid = grid[np.abs(grid - w0) > _AXIS_GAP * w0]
            grid = np.concatenate([grid, [w0 * (1 - _AXIS_GAP), w0 * (1 + _AXIS_GAP)]])
    return np.unique(grid)


# |L| below which the phase search stops even before a crossover is found (see above).
_NEGLIGIBLE_GAIN = 1e-150


def _phase_crossings(
    resp: _Response, start: float, bound: float, mono: float
) -> tuple[tuple[PhaseCrossing, ...], float, str]:
    """Phase crossovers from `start` upwards; the list, the frequency reached and why it ended."""

    def turns(w: np.ndarray) -> np.ndarray:
        return (resp.phase(w) + math.pi) / (2.0 * math.pi)

    found: list[PhaseCrossing] = []
    a = start
    while True:
        b = min(2.0 * a, bound) if a < bound else a
        grid = _segment_grid(resp, a, b) if b > a else np.array([a])
        found += _crossings_on(resp, grid, turns)
        found.sort(key=lambda c: c.omega)
        if len(found) >= MAX_PHASE_CROSSOVERS:
            kept = found[:MAX_PHASE_CROSSOVERS]
            return tuple(kept), kept[-1].omega, "count"
        if resp.delay == 0.0 and b >= bound:
            return tuple(found), b, "range"
        if resp.delay > 0.0 and b >= mono:
            smallest = min((c.gain_margin for c in found), default=math.inf)
            tail = float(resp.magnitude(np.array([b]))[0])
            # A crossover where |L| is below _NEGLIGIBLE_GAIN has a gain margin beyond any
            # that matters, and searching on towards a tiny delay's π/T would overflow.
            if tail < _NEGLIGIBLE_GAIN or tail * GAIN_STOP_RATIO * smallest < 1.0:
                return tuple(found), b, "gain"
        if b >= bound:
            return tuple(found), b, "frequency"
        a = b


def _crossings_on(
    resp: _Response, grid: np.ndarray, turns: Callable[[np.ndarray], np.ndarray]
) -> list[PhaseCrossing]:
    """The phase crossovers between the points of `grid`, refined.

    An interval holds one where floor(turns) differs at its ends, turns = (phase + π)/2π; one
    that straddles an imaginary-axis root holds a jump of π instead, not a crossing.
    """
    values = turns(grid)
    passed = np.floor(values[:-1]) != np.floor(values[1:])
    for w0 in resp.axis_frequencies():
        passed &= ~((grid[:-1] < w0) & (grid[1:] > w0))
    lows, highs, levels, directions = [], [], [], []
    for i in np.flatnonzero(passed):
        t0, t1 = float(values[i]), float(values[i + 1])
        for k in range(math.floor(min(t0, t1)) + 1, math.floor(max(t0, t1)) + 1):
            lows.append(grid[i])
            highs.append(grid[i + 1])
            levels.append(k)
            directions.append(1 if t1 > t0 else -1)
    if not levels:
        return []
    omegas = _bisect(turns, np.array(levels, dtype=float), np.array(lows), np.array(highs))
    gains = resp.magnitude(omegas)
    return [
        PhaseCrossing(float(w), k, d, float(g), math.inf if g == 0.0 else float(1.0 / g))
        for w, k, d, g in zip(omegas, levels, directions, gains, strict=True)
    ]


def _bisect(
    func: Callable[[np.ndarray], np.ndarray],
    target: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """Solutions of func(ω) = target in the brackets [low, high], all at once.

    Bisection halves every bracket per step; a grid bracket is at most 0.46 % wide, so about
    40 steps reach the relative width _RTOL. Vectorised over the brackets, it is much faster
    than one brentq per crossover when a delay gives hundreds of them.
    """
    f_low = func(low) - target
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (low + high)
        f_mid = func(mid) - target
        left = np.sign(f_mid) == np.sign(f_low)
        low = np.where(left, mid, low)
        f_low = np.where(left, f_mid, f_low)
        high = np.where(left, high, mid)
        if np.all(high - low <= _RTOL * low):
            break
    return 0.5 * (low + high)


def _verdict(
    resp: _Response,
    gains: tuple[GainCrossing, ...],
    phases: tuple[PhaseCrossing, ...],
    stable: bool,
) -> tuple[bool, str]:
    """Whether the simple Bode verdict is proven (conditions of :func:`bode_margins`)."""
    poles = resp.den.roots
    rhp = int(np.count_nonzero(poles.real > 0.0))
    axis = int(np.count_nonzero(poles.real == 0.0))
    if rhp:
        return False, (
            f"L has {rhp} pole(s) in the right half-plane: the Nyquist curve must encircle −1 "
            "that many times anticlockwise, which the margins do not show"
        )
    if axis or resp.den.origin > 1:
        return False, (
            "L has poles on the imaginary axis other than a single one at s = 0: the Nyquist "
            "indentation there can cross the negative real axis at infinite radius"
        )
    if not gains:
        if resp.den.origin:
            return False, "no gain crossover found although L has an integrator"
        return True, "no gain crossover: |L| < 1 at every frequency, stable for every delay"
    if len(gains) > 1:
        return False, (
            f"{len(gains)} gain crossovers: the simple criterion assumes one (use the Nyquist "
            "criterion or the direct method)"
        )
    sign = resp.num.low_gain() * resp.den.low_gain()
    if resp.loop_type < 0 or sign <= 0.0 or abs(resp.phase_at_zero) >= math.pi - _PHASE_TOL:
        return False, (
            "the low-frequency gain of L is not positive (or L has a zero at s = 0): the phase "
            "does not start inside (−180°, 180°)"
        )
    (gc,) = gains
    if any(p.direction > 0 and p.omega < gc.omega for p in phases):
        return False, (
            "the phase rises through −180° (mod 360°) below the gain crossover: a "
            "conditionally stable pattern, for which GM < 1 does not mean instability"
        )
    if gc.phase >= 0.0:
        return False, (
            "the phase at the gain crossover is ≥ 0°: the wrapped phase margin is negative "
            "although the curve need not encircle −1"
        )
    verdict = "stable" if stable else "unstable"
    return True, (
        f"{verdict}: L is open-loop stable (type {resp.loop_type}, positive low-frequency gain) "
        "with one gain crossover and no rising phase crossover below it, so the simple Bode "
        "criterion is the Nyquist criterion"
    )
