"""The delay at which a noisy growth rate crosses zero, with a confidence interval (pure Python).

In wall mode one run's σ scatters by about ±0.2 1/s while σ(τ) rises by about 0.14 1/s per ms
near the onset, so a secant step through two runs (:mod:`ncs_testbed.experiments.search`) moves
the root by ±1.5 ms. Here the root is estimated statistically: the runs near it are fitted by a
line, and the root is reported with a confidence interval.

Model. Near the root τ_obs, σ_i = α + β·(τ_i − c) + ε_i with ε_i ~ N(0, se_i² + s²): se_i is the
run's own standard error (from the mode fit) and s an extra scatter common to the runs, for
what the per-run se does not see (middleware jitter from run to run). s² is the Paule–Mandel
estimate, the random-effects estimator of meta-regression: the value at which the weighted
residual χ² equals its n − 2 degrees of freedom, zero when χ² is below that already. It rests on
a moment equation that holds exactly with the right weights, and when the se are too small by a
common factor k it recovers s² ≈ (k² − 1)·se². (α, β) and their covariance come from weighted
least squares with weights 1/(se_i² + s²), and intervals use Student's t with n − 2 degrees of
freedom (the Hartung–Knapp–Sidik–Jonkman rule, the variance never scaled below the one the se
imply): with s² estimated from a few tens of runs the normal quantile would under-cover.

Root and interval. τ̂ = c − α/β. Its interval is Fieller's: the delays τ at which the t test of
α + β·(τ − c) = 0 does not reject, i.e. where the pointwise band of the line
(:func:`confidence_band`) contains zero. Unlike the delta method it treats the ratio exactly;
it is a finite interval only when β differs from zero at the same level (t²·Var β < β²), and
otherwise the data do not locate the root: the interval is then reported as unbounded (±inf,
null in :meth:`NoisyCrossing.to_dict`), never as a number.

Window. σ(τ) is curved (σ'' ≈ −4600 1/s³ at the onset of the reference motor loop, from its
rightmost characteristic root), so runs far from the root would bias the line. Once the slope is
significant, only the runs within ``window_factor``·d of τ̂ are fitted (d is the design spread
below), iterating with τ̂ until the selection is stable, and halving the window while the runs
in it show a quadratic term beyond 4 standard errors (a kink or a plateau, far stronger than the
curvature of σ(τ) over a few ms): the early, exploratory runs then drop out. The runs used are
reported, with the quadratic coefficient as a check of the line.

Design. For n runs about the root with rms distance D from it and noise s_r per run (the
root of the harmonic mean of the runs' se² + s², the noise of the run the weighted fit
effectively has), the
interval's half-width is t·(s_r/|β|)/√(n − t²·(s_r/(|β|·D))²): centring the runs on τ̂ removes
the term in (τ̂ − τ̄)², and D ≳ s_r/|β| makes the Fieller penalty small, while the curvature
bias σ''·D²/(2β) grows as D². Each batch therefore goes to τ̂ ± d, d = κ·s_r/β_low
(κ = ``spread_factor``), the side of each run chosen to minimise the predicted half-width, which
keeps the runs centred on τ̂. β_low is the lower two-standard-error bound of |β̂| (at least
|β̂|/3) rather than |β̂|: a slope overestimated by chance would otherwise shrink d, give the next
runs little leverage on the slope and so preserve the overestimate, and with it a too narrow
interval (simulated, β̂ came out 10–30 % high at the stop with d from |β̂|, 3–15 % with β_low).
Until the slope is significant the batches go to ±span about the estimate, the span doubling
each time.

Stopping. The search stops when the interval is bounded, at least ``min_runs`` runs are fitted
and the half-width is at most the target, or when the budget is spent. A stop on the width
favours the searches whose slope came out high and whose scatter came out low, and the earlier
the stop the stronger the effect: with se 2× too small and no minimum, the searches that stopped
before 26 runs had β̂ 33 % high and s 30 % low, and only 79 % of their intervals covered. Hence
``min_runs`` = 30 by default (the median search needs 42 anyway), and the s² of the first
``min_runs`` runs in the window is a floor for s² (a pilot, in the spirit of Stein's two-stage
procedure: the later runs, which decide the stop, cannot lower it). Over 1000 searches the floor
raised the coverage from 92.6 % to 95.0 % with the se right and left it at 93.1 % with the se
2× too small (the rest of that shortfall is the selection on β̂ and the curvature bias, about
0.2 standard errors); its price is 2 more runs at the median and 6 at the 95th percentile.

Runs needed. :func:`expected_runs` solves the half-width formula for n, n = (t·s_r/(|β|·h))² +
t²/κ². For s_r = 0.2 1/s, β = 0.14 1/s per ms and h = 0.47 ms (1 % of 46.5 ms) that is 42 runs.
Simulated (1000 searches, σ'' = −4600 1/s³, guess off by 1.5 ms rms, batches of 2, se right)
the median was 42 runs, 30–62 from the 5th to the 95th percentile, and the interval covered the
root in 95.0 % of the searches (93.1–93.5 % with the se 2× too small; ω: 93.3–94.9 %). At
5–10 s per run, 2 in parallel, the median search takes 1.8–3.5 min and the 95th percentile
2.6–5.2 min: a budget of 60 runs keeps it within 5 minutes, at the price of a budget stop (an
interval somewhat wider than the target) in about 1 search in 15.

The delay a run really had. In wall mode the middleware adds a latency to the configured
delay that differs from run to run (by about 0.1–0.2 ms here), so σ regressed on the
configured delay carries that spread as scatter, and its root is the configured delay at the
runs' average latency. With ``achieved`` each run reports the delay it really had, measured
from its stamps, and σ is regressed on that: the scatter is then what the fit of σ itself
leaves, and the root is the delay at which the loop as it ran goes unstable. The design still
asks for delays about τ̂; the caller turns them into the settings it runs.

ω. The runs' ω in the window are regressed on τ the same way and the line read at τ̂; its
variance adds the ω slope squared times the variance of τ̂ (delta method), taking the errors of
σ and ω of one run as independent (they are the real and imaginary parts of the logarithm of the
fitted pole, uncorrelated at first order for a damped sinusoid in white noise).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from scipy import stats

from ncs_testbed.jsonable import finite_or_none

__all__ = [
    "NoisyCrossing",
    "NoisySearchInputError",
    "confidence_band",
    "expected_runs",
    "find_noisy_crossing",
]

MIN_RUNS = 4  # two parameters and two degrees of freedom for the extra scatter and the t test
_MIN_SPREAD = 0.05  # smallest design spread, times initial_span: keeps the runs distinct
_MAX_SPREAD = 2.0  # largest design spread, times initial_span: the caller's linear scale
_MAX_EXPLORE = 16.0  # largest exploration span, times initial_span
# A straight σ(τ) shows a curvature beyond 4 standard errors in about 1 analysis in 10⁴.
_CURVATURE_Z = 4.0
_V_FLOOR = 1e-24  # variance floor (unit of y squared): a zero se still gives a finite weight

Evaluation = tuple[float, float, float, float, float]  # τ s, σ 1/s, σ_se 1/s, ω rad/s, ω_se


class NoisySearchInputError(ValueError):
    """Arguments or evaluations the search cannot use; ``reason`` says which and why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class NoisyCrossing:
    """Where a noisy σ(τ) crosses zero, with its confidence interval.

    Attributes
    ----------
    root : float
        τ_obs = c − α/β, s (NaN when no line could be fitted or its slope is zero).
    ci_low, ci_high : float
        Fieller confidence interval of the root, s; −inf and +inf when not bounded.
    halfwidth : float
        (ci_high − ci_low)/2, s; inf when not bounded.
    bounded : bool
        True when the interval is a finite interval.
    confidence : float
        Confidence level of every interval, e.g. 0.95.
    slope, slope_se : float
        β and its standard error, 1/s per s.
    omega : float
        ω_obs, the ω line read at the root, rad/s (NaN without a root or with fewer than 3
        usable runs).
    omega_ci_low, omega_ci_high : float
        Its confidence interval, rad/s; ±inf when the root's interval is not bounded, NaN
        when ω is.
    runs_used : tuple of int
        Indices into ``evaluations`` of the runs in the fit.
    runs_total : int
        Runs evaluated.
    stopped_by : {"width", "budget"}
        Whether the half-width reached the target or the budget ran out.
    evaluations : tuple
        Every run as (τ s, σ 1/s, σ_se 1/s, ω rad/s, ω_se rad/s), in evaluation order.
    line_center : float
        c, the delay the line is referred to, s.
    intercept : float
        α, the line at c, 1/s.
    covariance : tuple
        2×2 covariance of (α, β), in (1/s)² and (1/s)·(1/s per s), (1/s per s)².
    s_extra : float
        Extra scatter per run s, 1/s.
    s_extra_pilot : float
        The same, from the first ``min_runs`` runs used only: a floor for ``s_extra``
        (1/s; NaN with fewer runs).
    dof : int
        Degrees of freedom n − 2 of the t quantile.
    quantile : float
        That t quantile (inf with no degree of freedom).
    window : float
        Half-width about the root of the runs fitted, s; inf while the slope is not
        significant (every usable run is then fitted).
    curvature, curvature_se : float
        Quadratic coefficient of σ(τ) over the runs used and its standard error, 1/s per s²
        (NaN with fewer than 4 runs): a check of the linear model, not used in the root.
    """

    root: float
    ci_low: float
    ci_high: float
    halfwidth: float
    bounded: bool
    confidence: float
    slope: float
    slope_se: float
    omega: float
    omega_ci_low: float
    omega_ci_high: float
    runs_used: tuple[int, ...]
    runs_total: int
    stopped_by: Literal["width", "budget"]
    evaluations: tuple[Evaluation, ...]
    line_center: float
    intercept: float
    covariance: tuple[tuple[float, float], tuple[float, float]]
    s_extra: float
    s_extra_pilot: float
    dof: int
    quantile: float
    window: float
    curvature: float
    curvature_se: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields: tuples become lists, inf and NaN become None."""
        return finite_or_none(asdict(self))


@dataclass(frozen=True)
class _Line:
    """Weighted line y = a + b·(x − center) with its random-effects variance."""

    center: float
    a: float
    b: float
    cov: np.ndarray  # 2×2, of (a, b)
    s2: float  # extra variance per run
    dof: int
    q: float  # t quantile

    def at(self, x: float) -> tuple[float, float]:
        """Value and variance of the line at x."""
        u = x - self.center
        var = self.cov[0, 0] + 2 * u * self.cov[0, 1] + u * u * self.cov[1, 1]
        return self.a + self.b * u, float(var)


def find_noisy_crossing(
    evaluate: Callable[[Sequence[float]], Sequence[Sequence[float]]],
    guess: float,
    *,
    budget_runs: int,
    target_halfwidth: float,
    batch: int = 2,
    initial_span: float,
    confidence: float = 0.95,
    min_runs: int = 30,
    spread_factor: float = 1.0,
    window_factor: float = 3.0,
    bounds: tuple[float, float] = (0.0, math.inf),
    resolution: float | None = 1e-9,
    achieved: bool = False,
    min_window: float = 0.0,
) -> NoisyCrossing:
    """Locate τ where a noisy σ(τ) crosses zero, to a confidence interval (see the module doc).

    Parameters
    ----------
    evaluate : callable
        Batch of delays (s) → one (σ 1/s, σ_se 1/s, ω rad/s, ω_se rad/s) per delay, in order;
        with ``achieved``, one (τ_run s, σ, σ_se, ω, ω_se) per delay. A run whose σ or σ_se
        is not finite or whose σ_se is negative (a rejected fit) is kept in the record but not
        fitted; likewise for ω and ω_se in the ω fit.
    guess : float
        Predicted root, s (e.g. τ*_h corrected for the measured latency).
    budget_runs : int
        Most runs to evaluate, ≥ 4.
    target_halfwidth : float
        Stop once the interval's half-width is at most this, s.
    batch : int
        Runs per batch (evaluated side by side); the first batch has at least 2.
    initial_span : float
        Half-width of the first batch about ``guess``, s: a distance over which σ is close to
        linear. Once the slope is significant the runs stay within twice it of τ̂.
    confidence : float
        Level of the intervals, in (0, 1).
    min_runs : int
        No stop on the width with fewer runs fitted (≥ 4); the extra scatter of the first
        this many runs in the window is a floor for the line's (module doc).
    spread_factor : float
        Design spread d in units of s_r/β_low (module doc).
    window_factor : float
        Runs within window_factor·d of τ̂ are fitted (≥ 1).
    bounds : (float, float)
        Delays outside this interval are never evaluated, s.
    resolution : float or None
        Delays are evaluated on this grid, s (1 ns: the loop's own resolution).
    min_window : float
        The window is never narrower than this, s (unless a kink halves it): with
        ``achieved`` the runs land about their requested delays with a spread of their own,
        and a window of a few design spreads would leave most of them out.
    achieved : bool
        The delay a run really had is measured, and differs from the one asked for (in wall
        mode, by the middleware's latency): ``evaluate`` returns it first in each row, and σ
        is regressed on it. A run whose τ_run is not finite is kept but not fitted.

    Returns
    -------
    NoisyCrossing

    Raises
    ------
    NoisySearchInputError
        For unusable arguments, or an ``evaluate`` that returns the wrong shape.
    """
    _check_arguments(
        guess, budget_runs, target_halfwidth, batch, initial_span, confidence, min_runs,
        spread_factor, window_factor, bounds, min_window,
    )  # fmt: skip
    lo_bound, hi_bound = bounds
    points: list[Evaluation] = []

    def run(taus: Sequence[float]) -> None:
        taus = [min(max(float(t), lo_bound), hi_bound) for t in taus]
        if resolution:
            taus = [round(t / resolution) * resolution for t in taus]
        out = list(evaluate(taus))
        if len(out) != len(taus):
            raise NoisySearchInputError(
                f"evaluate returned {len(out)} results for {len(taus)} delays"
            )
        width = 5 if achieved else 4
        for t, row in zip(taus, out, strict=True):
            try:
                values = tuple(float(v) for v in row)
            except (TypeError, ValueError):
                values = ()
            if len(values) != width:
                shape = "(τ_run, σ, σ_se, ω, ω_se)" if achieved else "(σ, σ_se, ω, ω_se)"
                raise NoisySearchInputError(f"evaluate must return {shape} per delay, got {row!r}")
            if achieved:
                tau_run, *rest = values
                if not math.isfinite(tau_run):
                    tau_run, rest = t, [math.nan] * 4
                points.append((tau_run, *rest))  # type: ignore[arg-type]
            else:
                points.append((t, *values))  # type: ignore[arg-type]

    fit = _Fitter(confidence, initial_span, spread_factor, window_factor, min_window)
    run(np.linspace(guess - initial_span, guess + initial_span, max(batch, 2))[:budget_runs])
    explore = initial_span
    while True:
        data = np.array(points, dtype=float)
        line, used, window, floor = fit.analyse(data, min_runs)
        low, high, bounded = _root_interval(line)
        if bounded and used.size >= min_runs and (high - low) / 2 <= target_halfwidth:
            stopped: Literal["width", "budget"] = "width"
            break
        if len(points) >= budget_runs:
            stopped = "budget"
            break
        size = min(batch, budget_runs - len(points))
        taus, explore = fit.design(data, line, used, size, guess, explore)
        run(taus)
    return _result(data, line, used, window, floor, confidence, stopped)


def confidence_band(result: NoisyCrossing, taus: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Pointwise confidence band of the fitted line σ(τ), at the search's confidence level.

    The band crosses zero exactly at the ends of the root's Fieller interval.

    Parameters
    ----------
    result : NoisyCrossing
        A search result.
    taus : sequence of float
        Delays, s.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Lower and upper band, 1/s (±inf without a degree of freedom).
    """
    u = np.asarray(taus, dtype=float) - result.line_center
    (vaa, vab), (_, vbb) = result.covariance
    fit = result.intercept + result.slope * u
    half = result.quantile * np.sqrt(np.maximum(vaa + 2 * u * vab + u * u * vbb, 0.0))
    return fit - half, fit + half


def expected_runs(
    noise: float,
    slope: float,
    target_halfwidth: float,
    *,
    confidence: float = 0.95,
    spread_factor: float = 1.0,
) -> int:
    """Runs needed for a Fieller half-width of ``target_halfwidth``, from the variance formula.

    n = (t·s_r/(|β|·h))² + t²/κ², t the quantile at n − 2 degrees of freedom (iterated), for
    runs centred on the root at ±κ·s_r/|β| (module doc). The search needs a few more: its first
    batches explore, and the stopping rule reacts to the scatter of the estimated width.

    Parameters
    ----------
    noise : float
        Per-run scatter of σ, s_r, 1/s.
    slope : float
        dσ/dτ at the root, 1/s per s.
    target_halfwidth : float
        h, s.
    confidence : float
        Level of the interval.
    spread_factor : float
        κ.

    Returns
    -------
    int
        Runs, at least 4.
    """
    if not (noise > 0 and slope != 0 and target_halfwidth > 0 and spread_factor > 0):
        raise NoisySearchInputError(
            "noise, |slope|, target_halfwidth and spread_factor must be > 0"
        )
    ratio = noise / (abs(slope) * target_halfwidth)
    n = float(MIN_RUNS)
    for _ in range(50):
        q = _t_quantile(confidence, max(round(n) - 2, 1))
        n_new = (q * ratio) ** 2 + (q / spread_factor) ** 2
        if abs(n_new - n) < 1e-9:
            break
        n = n_new
    return max(MIN_RUNS, math.ceil(n - 1e-9))


def _check_arguments(
    guess: float,
    budget_runs: int,
    target_halfwidth: float,
    batch: int,
    initial_span: float,
    confidence: float,
    min_runs: int,
    spread_factor: float,
    window_factor: float,
    bounds: tuple[float, float],
    min_window: float,
) -> None:
    def bad(reason: str) -> None:
        raise NoisySearchInputError(reason)

    if not (isinstance(guess, (int, float)) and math.isfinite(guess) and guess > 0):
        bad(f"guess must be a finite positive delay in s, got {guess!r}")
    if not (isinstance(budget_runs, int) and budget_runs >= MIN_RUNS):
        bad(f"budget_runs must be an integer ≥ {MIN_RUNS} (a line and two degrees of freedom "
            f"for the scatter and the t test), got {budget_runs!r}")  # fmt: skip
    if not (math.isfinite(target_halfwidth) and target_halfwidth > 0):
        bad(f"target_halfwidth must be a finite positive delay in s, got {target_halfwidth!r}")
    if not (isinstance(batch, int) and batch >= 1):
        bad(f"batch must be an integer ≥ 1, got {batch!r}")
    if not (math.isfinite(initial_span) and initial_span > 0):
        bad(f"initial_span must be a finite positive delay in s, got {initial_span!r}")
    if not 0 < confidence < 1:
        bad(f"confidence must lie strictly between 0 and 1, got {confidence!r}")
    if not (isinstance(min_runs, int) and min_runs >= MIN_RUNS):
        bad(f"min_runs must be an integer ≥ {MIN_RUNS}, got {min_runs!r}")
    if not (math.isfinite(spread_factor) and spread_factor > 0):
        bad(f"spread_factor must be finite and > 0, got {spread_factor!r}")
    if not (math.isfinite(window_factor) and window_factor >= 1):
        bad(f"window_factor must be finite and ≥ 1 (the window holds the design), "
            f"got {window_factor!r}")  # fmt: skip
    if not (math.isfinite(min_window) and min_window >= 0):
        bad(f"min_window must be a finite number of s ≥ 0, got {min_window!r}")
    lo, hi = bounds
    if not lo < hi:
        bad(f"bounds must be (low, high) with low < high, got {bounds!r}")
    if not lo <= guess <= hi:
        bad(f"guess {guess!r} s lies outside bounds {bounds!r}")


@lru_cache(maxsize=512)
def _t_quantile(confidence: float, dof: int) -> float:
    if dof < 1:
        return math.inf
    return float(stats.t.ppf(0.5 + confidence / 2, dof))


@lru_cache(maxsize=16)
def _normal_quantile(confidence: float) -> float:
    return float(stats.norm.ppf(0.5 + confidence / 2))


def _wls(x: np.ndarray, y: np.ndarray, v: np.ndarray) -> tuple[float, float, np.ndarray, float]:
    """Weighted least-squares line a + b·x (weights 1/v): a, b, their covariance, χ²."""
    w = 1.0 / np.maximum(v, _V_FLOOR)
    sw, sx, sy = w.sum(), w @ x, w @ y
    sxx, sxy = w @ (x * x), w @ (x * y)
    det = sw * sxx - sx * sx
    b = (sw * sxy - sx * sy) / det
    a = (sxx * sy - sx * sxy) / det
    r = y - a - b * x
    cov = np.array([[sxx, -sx], [-sx, sw]]) / det
    return float(a), float(b), cov, float(w @ (r * r))


def _extra_variance(x: np.ndarray, y: np.ndarray, se2: np.ndarray, dof: int) -> float:
    """Paule–Mandel s²: χ²(s²) = dof, or 0 when χ²(0) ≤ dof already.

    χ²(s²) of the weighted line decreases with s², with derivative −Σ w²·r² (the coefficients
    are stationary); Newton steps kept inside a shrinking bracket converge in 3–4 steps.
    """
    if dof < 1:
        return 0.0
    if not se2.any():
        # No run has an se of its own: χ²(s²) = RSS/s², so s² is the residual variance.
        return max(_wls(x, y, np.ones_like(x))[3] / dof, 0.0)

    def excess(s2: float) -> tuple[float, float]:
        w = 1.0 / np.maximum(se2 + s2, _V_FLOOR)
        sw, sx, sy, sxx, sxy = w.sum(), w @ x, w @ y, w @ (x * x), w @ (x * y)
        b = (sw * sxy - sx * sy) / (sw * sxx - sx * sx)
        wr = w * (y - (sy - b * sx) / sw - b * x)
        return float(wr @ (y - (sy - b * sx) / sw - b * x)) - dof, -float(wr @ wr)

    f, slope = excess(0.0)
    if f <= 0:
        return 0.0
    # χ²(s²) ≤ Σ r_ols²/(se² + s²) ≤ RSS_ols/s², so the excess is ≤ 0 at RSS_ols/dof.
    lo, hi = 0.0, max(_wls(x, y, np.ones_like(x))[3] / dof, _V_FLOOR)
    s2 = 0.0
    for _ in range(60):
        if f > 0:
            lo = s2
        else:
            hi = s2
        step = s2 - f / slope if slope < 0 else math.nan
        nxt = step if lo < step < hi else (lo + hi) / 2
        if abs(nxt - s2) <= 1e-9 * hi or abs(f) <= 1e-9 * dof:
            return nxt
        s2 = nxt
        f, slope = excess(s2)
    return s2


def _regress(
    x: np.ndarray,
    y: np.ndarray,
    se2: np.ndarray,
    confidence: float,
    s2: float | None = None,
) -> _Line | None:
    """Random-effects line through (x, y); its extra variance ``s2`` if given, else estimated."""
    if x.size < 2 or np.ptp(x) == 0:
        return None
    center = float(x.sum()) / x.size
    u = x - center
    dof = x.size - 2
    if s2 is None:
        s2 = _extra_variance(u, y, se2, dof)
    a, b, cov, _ = _wls(u, y, se2 + s2)
    return _Line(center, a, b, cov, s2, dof, _t_quantile(confidence, dof))


def _fieller(line: _Line, q: float) -> tuple[float, float, bool]:
    """Set of x at which |a + b·u|/sd ≤ q: (low, high, bounded)."""
    if not math.isfinite(q):
        return -math.inf, math.inf, False
    (vaa, vab), (_, vbb) = line.cov
    a, b = line.a, line.b
    qa = a * b - q * q * vab
    big = b * b - q * q * vbb
    if not big > 0:
        return -math.inf, math.inf, False
    # The quadratic is ≤ 0 at u = −a/b, so its discriminant is ≥ 0 when big > 0.
    root = math.sqrt(max(qa * qa - big * (a * a - q * q * vaa), 0.0))
    return line.center + (-qa - root) / big, line.center + (-qa + root) / big, True


def _root_interval(line: _Line | None) -> tuple[float, float, bool]:
    return (-math.inf, math.inf, False) if line is None else _fieller(line, line.q)


def _root(line: _Line) -> float:
    return line.center - line.a / line.b if line.b != 0 else math.nan


def _usable(data: np.ndarray, value: int) -> np.ndarray:
    """Indices of the runs whose column ``value`` and its se are finite, se ≥ 0."""
    se = data[:, value + 1]
    return np.flatnonzero(np.isfinite(data[:, value]) & np.isfinite(se) & (se >= 0))


@dataclass(frozen=True)
class _Fitter:
    """The fit and the design of one search, with its settings."""

    confidence: float
    span: float  # initial_span, s
    spread_factor: float
    window_factor: float
    min_window: float = 0.0  # s

    def spread(self, line: _Line, se2: np.ndarray) -> tuple[float, float]:
        """Design spread d (s) and per-run noise s_r (1/s), from the runs fitted."""
        noise = _typical_noise(se2, line.s2)
        slope = abs(line.b)
        low = max(slope - 2.0 * math.sqrt(line.cov[1, 1]), slope / 3)
        d = self.spread_factor * noise / low if low > 0 else math.inf
        return min(max(d, _MIN_SPREAD * self.span), _MAX_SPREAD * self.span), noise

    def analyse(
        self, data: np.ndarray, pilot: int
    ) -> tuple[_Line | None, np.ndarray, float, float]:
        """The line fitted to the runs within the window about its own root.

        The window is window_factor·d about τ̂, iterated with τ̂ until the selection is stable,
        and halved while the runs in it show a curvature beyond ``_CURVATURE_Z`` standard errors
        (a kink or a plateau that the line cannot follow). Once ``pilot`` runs are in it, the
        extra variance of the first ``pilot`` of them (in evaluation order) is a floor for the
        line's. Returns the line, the runs used, the window (s) and that floor ((1/s)², NaN
        before).
        """
        tau, sigma, se2 = data[:, 0], data[:, 1], data[:, 2] ** 2
        ok = _usable(data, 1)
        used = ok
        line = _regress(tau[used], sigma[used], se2[used], self.confidence)
        window = cap = math.inf
        for _ in range(12):  # the selection settles in two or three rounds
            if line is None or not _root_interval(line)[2]:
                break
            w = min(max(self.window_factor * self.spread(line, se2[used])[0], self.min_window), cap)
            inside = ok[np.abs(tau[ok] - _root(line)) <= w]
            if inside.size < MIN_RUNS:
                break
            if not np.array_equal(inside, used):
                candidate = _regress(tau[inside], sigma[inside], se2[inside], self.confidence)
                if candidate is None or not _root_interval(candidate)[2]:
                    break
                used, line, window = inside, candidate, w
                continue
            window = w
            c, c_se = _curvature(tau[used], sigma[used], se2[used] + line.s2)
            if not (used.size >= 2 * MIN_RUNS and abs(c) > _CURVATURE_Z * c_se):
                break
            cap = w / 2
        floor = math.nan
        if line is not None and used.size >= pilot:
            first = used[:pilot]
            floor = _extra_variance(tau[first] - line.center, sigma[first], se2[first], pilot - 2)
            if floor > line.s2:
                line = _regress(tau[used], sigma[used], se2[used], self.confidence, s2=floor)
        return line, used, window, floor

    def design(
        self,
        data: np.ndarray,
        line: _Line | None,
        used: np.ndarray,
        size: int,
        guess: float,
        explore: float,
    ) -> tuple[list[float], float]:
        """Delays of the next batch, and the exploration span after it."""
        tau, se2 = data[:, 0], data[:, 2] ** 2
        z = _normal_quantile(self.confidence)
        # The design only ranks candidates, and the first batch has no degree of freedom for a
        # t quantile: the slope's significance is judged with the normal quantile here.
        if line is None or not _fieller(line, z)[2]:
            explore = min(2 * explore, _MAX_EXPLORE * self.span)
            if line is None or line.b == 0:
                centre = float(np.mean(tau)) if tau.size else guess
            else:
                centre = min(max(_root(line), tau.min() - explore), tau.max() + explore)
            if line is None:
                return [centre + explore * (-1) ** k for k in range(size)], explore
            d, score = explore, "slope"
            noise = _typical_noise(se2[used], line.s2)
        else:
            (d, noise), score = self.spread(line, se2[used]), "width"
            centre = _root(line)
        # Information matrix of (line at centre, slope), to which the chosen runs are added.
        shift = np.array([[1.0, centre - line.center], [0.0, 1.0]])
        info = _inverse(shift @ line.cov @ shift.T)
        weight = 1.0 / max(noise * noise, _V_FLOOR)
        chosen = []
        for _ in range(size):
            u = min((-d, d), key=lambda u: _predicted(info, weight, u, line.b, z, score))
            info = info + weight * np.array([[1.0, u], [u, u * u]])
            chosen.append(centre + u)
        return chosen, explore


def _typical_noise(se2: np.ndarray, s2: float) -> float:
    """Per-run noise s_r of the runs fitted, 1/s: the root of the harmonic mean of se² + s².

    1/s_r² is the mean weight of a run, so s_r is the noise of the run the fit effectively
    has. An arithmetic mean would let one poorly fitted run (se of 10–100 1/s, which happens
    in wall mode and gets no weight in the fit) widen the design to its cap.
    """
    weights = 1.0 / np.maximum(se2 + s2, _V_FLOOR)
    return float(1.0 / math.sqrt(float(np.mean(weights))))


def _inverse(m: np.ndarray) -> np.ndarray:
    """Inverse of a 2×2 matrix (numpy.linalg.inv costs more than the whole formula)."""
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    return np.array([[m[1, 1], -m[0, 1]], [-m[1, 0], m[0, 0]]]) / det


def _predicted(info: np.ndarray, weight: float, u: float, b: float, q: float, score: str) -> float:
    """Slope variance, or Fieller half-width about a root at 0, once a run at u is added."""
    cov = _inverse(info + weight * np.array([[1.0, u], [u, u * u]]))
    if score == "slope":
        return float(cov[1, 1])
    big = b * b - q * q * cov[1, 1]
    if not big > 0:
        return math.inf
    return math.sqrt(q**4 * cov[0, 1] ** 2 + big * q * q * cov[0, 0]) / big


def _result(
    data: np.ndarray,
    line: _Line | None,
    used: np.ndarray,
    window: float,
    floor: float,
    confidence: float,
    stopped: Literal["width", "budget"],
) -> NoisyCrossing:
    tau, sigma, se2 = data[:, 0], data[:, 1], data[:, 2] ** 2
    nan, inf = math.nan, math.inf
    if line is None:
        line = _Line(nan, nan, nan, np.full((2, 2), nan), nan, 0, inf)
    lo, hi, bounded = _root_interval(line)
    root = _root(line)
    omega, w_lo, w_hi = _omega(data[used], line, root, bounded, confidence)
    curvature, curvature_se = _curvature(tau[used], sigma[used], se2[used] + line.s2)
    return NoisyCrossing(
        root=root,
        ci_low=lo,
        ci_high=hi,
        halfwidth=(hi - lo) / 2 if bounded else inf,
        bounded=bounded,
        confidence=confidence,
        slope=line.b,
        slope_se=math.sqrt(line.cov[1, 1]) if line.cov[1, 1] >= 0 else nan,
        omega=omega,
        omega_ci_low=w_lo,
        omega_ci_high=w_hi,
        runs_used=tuple(int(i) for i in used),
        runs_total=data.shape[0],
        stopped_by=stopped,
        evaluations=tuple(tuple(float(v) for v in row) for row in data),  # type: ignore[misc]
        line_center=line.center,
        intercept=line.a,
        covariance=(
            (float(line.cov[0, 0]), float(line.cov[0, 1])),
            (float(line.cov[1, 0]), float(line.cov[1, 1])),
        ),
        s_extra=math.sqrt(line.s2) if line.s2 >= 0 else nan,
        s_extra_pilot=math.sqrt(floor) if floor >= 0 else nan,
        dof=line.dof,
        quantile=line.q,
        window=window,
        curvature=curvature,
        curvature_se=curvature_se,
    )


def _omega(
    data: np.ndarray,
    line: _Line,
    root: float,
    bounded: bool,
    confidence: float,
) -> tuple[float, float, float]:
    """ω line read at the root, with its interval widened for the root's uncertainty."""
    data = data[_usable(data, 3)]
    if data.shape[0] < 3 or not math.isfinite(root):
        return math.nan, math.nan, math.nan
    fit = _regress(data[:, 0], data[:, 3], data[:, 4] ** 2, confidence)
    if fit is None:
        return math.nan, math.nan, math.nan
    value, var_fit = fit.at(root)
    if not bounded:
        return value, -math.inf, math.inf
    var_root = line.at(root)[1] / (line.b * line.b)  # delta method for τ̂
    half = fit.q * math.sqrt(var_fit + fit.b**2 * var_root)
    return value, value - half, value + half


def _curvature(x: np.ndarray, y: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """Quadratic coefficient of a weighted quadratic through (x, y) (weights 1/v), and its se.

    The weights are the line's; the covariance is scaled by the quadratic's reduced χ² when
    that exceeds 1. A line that cannot follow the data has inflated variances, so the check is
    conservative: it is meant for kinks and plateaus, not for the gentle curvature of σ(τ).
    """
    dof = x.size - 3
    if dof < 1 or np.unique(x).size < 3:
        return math.nan, math.nan
    u = x - np.mean(x)
    design = np.column_stack([np.ones_like(u), u, u * u])
    w = 1.0 / np.maximum(v, _V_FLOOR)
    normal = design.T @ (design * w[:, None])
    coef = np.linalg.solve(normal, design.T @ (w * y))
    r = y - design @ coef
    scale = max(1.0, float(w @ (r * r)) / dof)
    return float(coef[2]), float(math.sqrt(max(np.linalg.inv(normal)[2, 2] * scale, 0.0)))
