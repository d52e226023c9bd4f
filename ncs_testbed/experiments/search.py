"""The delay at which the growth rate crosses zero: bracketing, then secant steps (pure Python).

Each evaluation of σ(τ) is a whole run of the loop, so the search is built to need few, and to
use the workers it is given: evaluations come in batches that run side by side.

0. **Confirm** (with ``confirm``). Where the guess is an exact prediction of the loop as it
   runs (lockstep), evaluate σ at guess·(1 ∓ 0.4·rtol) first: if the signs differ, the root
   lies in a bracket narrower than rtol (with room for the rounding to ``resolution``), and two
   runs settle it. If they do not, the search goes
   on from step 1 with those two points kept.
1. **Bracket.** Evaluate σ at guess·(1 ∓ spread). If both have the same sign, step away from the
   guess geometrically (the spread doubles each time) on the side the sign points to, until the
   signs differ or the bounds are reached.
2. **Secant.** Between the closest pair of opposite signs, the secant (linear interpolation of σ)
   gives the next τ. With two or more workers, two points astride it are evaluated instead, a
   tenth of the last step apart and both inside the bracket, so that the next bracket is tight
   whichever way it errs.
3. **Stop** when two successive estimates agree to ``rtol`` (relative) across a round that
   narrowed the bracket, when the bracket is no wider than ``rtol`` times the estimate, when a
   run lands on σ = 0 exactly, or when the evaluations run out. The answer is
   the secant root of the final bracket; its bracket is reported with it.

σ(τ) is smooth near the crossing (a simple root pair crossing the axis), so once bracketed the
secant converges superlinearly: at ±1 % the first step is already within about 1e-4 relative.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

__all__ = ["SearchError", "ZeroCrossing", "find_zero_crossing"]


class SearchError(RuntimeError):
    """No sign change of σ was found (the message says where it looked)."""


@dataclass
class ZeroCrossing:
    """Where σ(τ) = 0, and every evaluation that led there."""

    root: float  # s
    bracket: tuple[float, float]  # (τ with σ < 0, τ with σ > 0), s
    converged: bool
    evaluations: list[tuple[float, float]] = field(default_factory=list)  # (τ s, σ 1/s)


def _secant(a: tuple[float, float], b: tuple[float, float]) -> float:
    (x0, y0), (x1, y1) = a, b
    return x1 - y1 * (x1 - x0) / (y1 - y0)


def find_zero_crossing(
    evaluate: Callable[[Sequence[float]], Sequence[float]],
    guess: float,
    *,
    spread: float = 0.01,
    rtol: float = 1e-5,
    workers: int = 2,
    max_evaluations: int = 12,
    bounds: tuple[float, float] = (0.0, math.inf),
    resolution: float | None = 1e-9,
    confirm: bool = False,
) -> ZeroCrossing:
    """Find τ where σ(τ) changes sign from negative (stable, below) to positive (above).

    Parameters
    ----------
    evaluate : callable
        Batch of delays (s) → their growth rates σ (1/s), in the same order.
    guess : float
        Predicted crossing, s (for example τ*_h).
    spread : float
        Relative half-width of the first bracket.
    rtol : float
        Stop when successive estimates differ by less than this, relative.
    workers : int
        Evaluations per batch after the bracket (1: plain secant; ≥ 2: secant plus a guard).
    max_evaluations : int
        Budget of σ evaluations.
    bounds : (float, float)
        Delays outside this interval are never evaluated, s.
    resolution : float or None
        Delays are evaluated on this grid, s (default 1 ns, the loop's own resolution: the
        evaluated delay is then exactly the one the runs report).
    confirm : bool
        First evaluate the two ends of a bracket of relative width 0.8·``rtol`` about ``guess``
        (step 0 above): for a guess that predicts the crossing to better than 0.4·``rtol``.

    Raises
    ------
    SearchError
        If no sign change is found within the bounds and the budget.
    """
    if not (guess > 0 and math.isfinite(guess)):
        raise ValueError(f"guess must be a positive delay in s, got {guess!r}")
    lo_bound, hi_bound = bounds
    points: list[tuple[float, float]] = []

    def run(taus: list[float]) -> None:
        taus = [min(max(t, lo_bound), hi_bound) for t in taus]
        if resolution:
            taus = [round(t / resolution) * resolution for t in taus]
        sigmas = evaluate(taus)
        points.extend((float(t), float(s)) for t, s in zip(taus, sigmas, strict=True))

    def bracket() -> tuple[tuple[float, float], tuple[float, float]] | None:
        neg = [p for p in points if p[1] < 0]
        pos = [p for p in points if p[1] > 0]
        pairs = [(a, b) for a in neg for b in pos if a[0] < b[0]]
        return min(pairs, key=lambda ab: ab[1][0] - ab[0][0]) if pairs else None

    def narrow(estimate: float) -> bool:
        pair = bracket()
        return pair is not None and pair[1][0] - pair[0][0] <= rtol * abs(estimate)

    if confirm and max_evaluations >= 4:
        run([guess * (1 - 0.4 * rtol), guess * (1 + 0.4 * rtol)])
        if bracket() is not None and narrow(estimate := _secant(*bracket())):
            a, b = bracket()
            return ZeroCrossing(estimate, (a[0], b[0]), True, points)
    run([guess * (1 - spread), guess * (1 + spread)])
    width = spread
    while bracket() is None:
        if len(points) >= max_evaluations:
            raise SearchError(_no_sign_change(points))
        width *= 2
        if all(s < 0 for _, s in points):  # stable everywhere so far: look above
            nxt = max(t for t, _ in points) * (1 + width)
            if nxt > hi_bound:
                raise SearchError(_no_sign_change(points))
        else:  # unstable everywhere so far (σ >= 0): look below
            nxt = min(t for t, _ in points) * (1 - min(width, 0.5))
            if nxt <= lo_bound:
                raise SearchError(_no_sign_change(points))
        run([nxt])
    estimate = _secant(*bracket())
    moved = abs(estimate - guess)
    converged = False
    frac = 0.1
    kept = (None, 0)  # the bracket end that survived the last rounds, and how many times
    while len(points) < max_evaluations:
        before = bracket()
        if workers >= 2:
            # Two points astride the estimate, a fraction of the last move apart: the next
            # bracket is then tight whichever way the estimate errs. Points outside the
            # bracket tell nothing new, so the pair stays inside it.
            lo0, hi0 = before[0][0], before[1][0]
            step = max(frac * moved, 2 * rtol * estimate)
            step = min(step, 0.5 * (estimate - lo0), 0.5 * (hi0 - estimate))
            batch = [estimate - step, estimate + step] if step > 0 else [estimate]
        else:
            batch = [estimate]
        evaluated = len(points)
        run(batch[: max_evaluations - len(points)])
        after = bracket()
        if zero := [t for t, s in points[evaluated:] if s == 0]:  # landed on the root
            estimate, converged = zero[0], True
            break
        if after is None:  # a non-monotone σ: keep what is known
            break
        lo, hi = after
        if workers >= 2 and not batch[0] <= lo[0] < hi[0] <= batch[-1]:
            frac = min(4 * frac, 0.5)  # the pair missed the root: widen the next one
        # Illinois: an end kept twice in a row has its σ halved in the secant, so that a
        # curved σ cannot pin one end and slow the convergence to linear.
        same = lo if lo == before[0] else hi if hi == before[1] else None
        kept = (same, kept[1] + 1) if same is not None and same == kept[0] else (same, 1)
        scale = 0.5 ** max(0, kept[1] - 1) if kept[0] is not None else 1.0
        lo_w = (lo[0], lo[1] * scale) if kept[0] == lo else lo
        hi_w = (hi[0], hi[1] * scale) if kept[0] == hi else hi
        new = _secant(lo_w, hi_w)
        moved = abs(new - estimate)
        estimate = new
        # Successive estimates agreeing mean something only if the bracket moved in between.
        if (moved <= rtol * abs(new) and after != before) or narrow(new):
            converged = True
            break
    a, b = bracket() or (None, None)
    return ZeroCrossing(
        root=estimate,
        bracket=(a[0], b[0]) if a and b else (math.nan, math.nan),
        converged=converged,
        evaluations=points,
    )


def _no_sign_change(points: list[tuple[float, float]]) -> str:
    seen = ", ".join(f"σ({t * 1e3:.4g} ms) = {s:+.3g} 1/s" for t, s in sorted(points))
    return f"σ did not change sign: {seen}"
