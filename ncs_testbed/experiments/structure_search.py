"""The gain or delay scale at which a frame's loop loses stability, from fitted runs (pure).

Each evaluation is a run of the structure loop at one value of a scalar parameter p, the gain μ
(``over="mu"``) or the scale α of every channel's delay (``over="delay"``, delays α·T_k), whose
record is fitted (:func:`ncs_testbed.experiments.structure_fit.fit_crossing_mode`, or any object
with ``sigma``, ``omega``, ``accepted`` and ``reason``). :func:`find_onset` finds the p where
the growth rate σ of the crossing mode is 0 with the motor onset's search
(:func:`ncs_testbed.experiments.search.find_zero_crossing`: bracket, then secant steps with the
Illinois rule, i.e. regula falsi that cannot stall on a curved σ), started on the two ends of
the given interval [lo, hi]. The runs at lo and hi are made first and tell which way σ crosses
(unless the caller says): upwards as p grows (a loop that loses stability, the gain margin) or
downwards (one that gains it, the lower end of a stability interval in the delay, document 001
Ex. 6.2 whose T_5 = 0 is unstable and T_5 = 0.04 s stable).

σ(p) is smooth at a simple crossing, so a few secant steps from a bracket of ±1 % reach 1e-6
relative: with the exact sampled loop of the tests (Ex. 6.1 and 6.2 at 1 and 1.5 ms), started at
the continuous prediction ±1 %, the observed onset matches that loop's own margin to 4e-7 or
better (mostly 1e-13) in 5–9 runs, walking 2–10 % down to it where the prediction missed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Protocol

from ncs_testbed.experiments.search import SearchError, find_zero_crossing

__all__ = ["FitLike", "OnsetSearchError", "StructureOnset", "find_onset"]

_OVER = {"mu": "gain μ", "delay": "delay scale α"}


class FitLike(Protocol):
    """What a run must give back: the fitted mode's σ (1/s), ω (rad/s) and its verdict."""

    sigma: float
    omega: float
    accepted: bool
    reason: str


class OnsetSearchError(RuntimeError):
    """No onset: σ did not change sign, or a run's fit was rejected (the message says which)."""


@dataclass
class StructureOnset:
    """What :func:`find_onset` found, and every run it made.

    Attributes
    ----------
    over : str
        ``"mu"`` (p is the gain μ) or ``"delay"`` (p is the delay scale α, dimensionless).
    p_obs : float
        The observed onset: where σ(p) = 0.
    omega_obs : float
        The crossing mode's frequency there (rad/s), interpolated between the bracket's runs.
    bracket : tuple of float
        (lower p, higher p) of the final bracket; σ has opposite signs at its ends.
    rising : bool
        True when σ grows through 0 as p increases (stable below p_obs).
    converged : bool
        Whether successive estimates met the relative tolerance.
    runs : list of (float, float, float)
        Every run as (p, σ 1/s, ω rad/s), in the order made.
    fits : list
        The fit of each run, same order.
    references, omega_references : dict of str to float
        Values to compare p_obs and ω_obs with (e.g. μ*_h, μ*, the paper's bound; η).
    """

    over: str
    p_obs: float
    omega_obs: float
    bracket: tuple[float, float]
    rising: bool
    converged: bool
    runs: list[tuple[float, float, float]]
    fits: list[Any]
    references: dict[str, float] = field(default_factory=dict)
    omega_references: dict[str, float] = field(default_factory=dict)

    @property
    def rel_diff(self) -> dict[str, float]:
        """(p_obs − ref)/ref for each reference."""
        return {k: (self.p_obs - r) / r for k, r in self.references.items()}

    @property
    def omega_rel_diff(self) -> dict[str, float]:
        """(ω_obs − ref)/ref for each frequency reference."""
        return {k: (self.omega_obs - r) / r for k, r in self.omega_references.items()}

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, the fits by their ``as_dict()`` when they have one."""
        return {
            "over": self.over,
            "p_obs": self.p_obs,
            "omega_obs": self.omega_obs,
            "bracket": list(self.bracket),
            "rising": self.rising,
            "converged": self.converged,
            "runs": [{"p": p, "sigma": s, "omega": w} for p, s, w in self.runs],
            "fits": [f.as_dict() if hasattr(f, "as_dict") else None for f in self.fits],
            "references": dict(self.references),
            "rel_diff": self.rel_diff,
            "omega_references": dict(self.omega_references),
            "omega_rel_diff": self.omega_rel_diff,
        }


def find_onset(
    run: Callable[[float], FitLike],
    lo: float,
    hi: float,
    *,
    over: str = "mu",
    rising: bool | None = None,
    rtol: float = 1e-6,
    max_runs: int = 12,
    workers: int = 1,
    bounds: tuple[float, float] = (0.0, math.inf),
    references: Mapping[str, float] | None = None,
    omega_references: Mapping[str, float] | None = None,
) -> StructureOnset:
    """Find p in or near [lo, hi] where σ of the crossing mode changes sign.

    Parameters
    ----------
    run : callable
        p → the fit of a run at p (μ, or the delay scale α). Called from worker threads when
        ``workers`` > 1.
    lo, hi : float
        The first two runs, 0 < lo < hi (e.g. 0.99 and 1.01 times the predicted margin). If σ
        has one sign at both, the bracket is widened geometrically (within ``bounds``).
    over : {"mu", "delay"}
        What p is, for the report.
    rising : bool, optional
        Whether σ grows through 0 as p increases. By default decided from the runs at lo and
        hi (opposite signs), and taken as rising when they agree in sign.
    rtol : float
        Stop when successive estimates differ by less than this, relative.
    max_runs : int
        Budget of runs, lo and hi included (≥ 2).
    workers : int
        Runs side by side: 1 is plain regula falsi; ≥ 2 runs two points astride each estimate.
    bounds : (float, float)
        p outside this interval is never run.
    references, omega_references : mapping of str to float, optional
        Predictions to report p_obs and ω_obs against (non-zero, finite).

    Returns
    -------
    StructureOnset

    Raises
    ------
    ValueError
        On an invalid interval, ``over``, budget or reference.
    OnsetSearchError
        If σ does not change sign within the bounds and budget, or a run's fit is rejected.
    """
    if over not in _OVER:
        raise ValueError(f"over must be one of {sorted(_OVER)}, got {over!r}")
    if not (0 < lo < hi and math.isfinite(hi)):
        raise ValueError(f"need 0 < lo < hi < inf, got lo={lo!r}, hi={hi!r}")
    if max_runs < 2:
        raise ValueError(f"max_runs must be >= 2 (lo and hi), got {max_runs}")
    refs = _references("references", references)
    omega_refs = _references("omega_references", omega_references)
    made: list[tuple[float, FitLike]] = []
    pool = ThreadPoolExecutor(workers) if workers > 1 else None

    def one(p: float) -> FitLike:
        fit = run(p)
        if not fit.accepted:
            raise OnsetSearchError(
                f"the fit of the run at {_OVER[over]} = {p:.9g} was rejected: {fit.reason}"
            )
        return fit

    def batch(ps: Sequence[float]) -> list[FitLike]:
        fits = list(pool.map(one, ps)) if pool is not None and len(ps) > 1 else [one(p) for p in ps]
        made.extend(zip(ps, fits, strict=True))
        return fits

    def cached(p: float) -> FitLike | None:
        for q, f in made:
            if math.isclose(p, q, rel_tol=1e-12):
                return f
        return None

    try:
        ends = batch([lo, hi])
        if rising is None:
            rising = not (ends[0].sigma > 0 > ends[1].sigma)
        sign = 1.0 if rising else -1.0

        def evaluate(ps: Sequence[float]) -> list[float]:
            todo = [p for p in ps if cached(p) is None]
            if todo:
                batch(todo)
            return [sign * cached(p).sigma for p in ps]

        # guess·(1 ∓ spread) is (lo, hi): the search's first two evaluations are the runs made.
        crossing = find_zero_crossing(
            evaluate,
            0.5 * (lo + hi),
            spread=(hi - lo) / (hi + lo),
            rtol=rtol,
            workers=max(1, workers),
            max_evaluations=max_runs,
            bounds=bounds,
            resolution=None,
        )
    except SearchError:
        seen = ", ".join(f"σ({p:.9g}) = {f.sigma:+.3g} 1/s" for p, f in sorted(made, key=_p))
        raise OnsetSearchError(f"σ did not change sign over the {_OVER[over]}: {seen}") from None
    finally:
        if pool is not None:
            pool.shutdown(wait=True)
    # The search's own copies of lo and hi may differ from them in the last bit: report the
    # parameter values as run.
    a, b = sorted(_as_run(e, made) for e in crossing.bracket)
    return StructureOnset(
        over=over,
        p_obs=crossing.root,
        omega_obs=_omega_at(crossing.root, (a, b), made),
        bracket=(a, b),
        rising=rising,
        converged=crossing.converged,
        runs=[(p, float(f.sigma), float(f.omega)) for p, f in made],
        fits=[f for _, f in made],
        references=refs,
        omega_references=omega_refs,
    )


def _as_run(p: float, made: list[tuple[float, Any]]) -> float:
    """The parameter value of the run nearest p (p itself when it is NaN)."""
    if not math.isfinite(p):
        return p
    return min(made, key=lambda m: abs(m[0] - p))[0]


def _p(item: tuple[float, Any]) -> float:
    return item[0]


def _references(name: str, values: Mapping[str, float] | None) -> dict[str, float]:
    """The references as floats, each finite and non-zero (ValueError otherwise)."""
    out = {str(k): float(v) for k, v in (values or {}).items()}
    for k, v in out.items():
        if not (math.isfinite(v) and v != 0):
            raise ValueError(f"{name}[{k!r}] must be finite and non-zero, got {v!r}")
    return out


def _omega_at(root: float, bracket: tuple[float, float], made: list[tuple[float, Any]]) -> float:
    """ω at the root: linear between the runs at the bracket's ends (else the nearest run's)."""
    a, b = bracket
    if math.isfinite(a) and math.isfinite(b) and b != a:
        fa = min(made, key=lambda m: abs(m[0] - a))[1]
        fb = min(made, key=lambda m: abs(m[0] - b))[1]
        w = (root - a) / (b - a)
        return (1 - w) * float(fa.omega) + w * float(fb.omega)
    return float(min(made, key=lambda m: abs(m[0] - root))[1].omega)
