"""The observed instability onset of the ROS loop, set beside τ* and τ*_h.

:func:`find_onset` runs the real loop (separate node processes over DDS, each run recorded to
MCAP) at several delays, fits the dominant mode of each recorded speed, and finds the delay where
the growth rate σ crosses zero (:func:`ncs_testbed.experiments.search.find_zero_crossing`,
starting from the sampled-data prediction τ*_h). In lockstep the loop is exactly the one τ*_h
describes (:mod:`ncs_testbed.margins.sampled`), so the two must agree to the fit's accuracy; in
wall mode
the middleware's latency adds to every configured delay, and is measured and reported.

Document 000 (§4.2, Figs. 4–6) verified one point by simulation: τ* = 0.04713 s against an
observed 0.04726 s (0.28 %); its figures show τ = 0.046 s (stable) and 0.048 s (unstable), which
:data:`THREE_DELAYS` reproduces as fractions of τ*.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from dc_motor_sim.presets import get_motor
from ncs_testbed.experiments.quality_runs import quality_run_length
from ncs_testbed.experiments.runner import RunOutcome, RunSettings, run_at_delay
from ncs_testbed.experiments.search import SearchError, ZeroCrossing, find_zero_crossing
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.sampled import sampled_delay_margin

__all__ = ["THREE_DELAYS", "OnsetError", "OnsetResult", "find_onset", "predictions"]

# Document 000 §4.2: Fig. 5 at τ = 0.046 s and Fig. 6 at 0.048 s, with τ* = 0.04713 s.
THREE_DELAYS = (0.046 / 0.04713, 0.048 / 0.04713)
# Delays (fractions of the onset) of the extra runs for the quality-of-response figure.
QUALITY_DELAYS = (0.1, 0.3, 0.5, 0.7, 0.9)


class OnsetError(RuntimeError):
    """The onset could not be found (no sign change, or a run whose fit was rejected)."""


def predictions(settings: RunSettings) -> dict[str, float]:
    """τ*, ω_c (continuous) and τ*_h, ω_h (sampled at the run's rate, its PI form)."""
    motor = get_motor(settings.motor)
    cont = delay_margin(loop_equation(motor, settings.kp, settings.ki))
    samp = sampled_delay_margin(
        motor,
        settings.kp,
        settings.ki,
        h=1.0 / settings.rate_hz,
        integrator=settings.integrator,
    )
    return {
        "tau_star": cont.tau_star,
        "omega_c": cont.omega_c,
        "tau_star_sampled": samp.tau_star_sampled,
        "omega_sampled": samp.omega,
    }


@dataclass
class OnsetResult:
    """What :func:`find_onset` found, and every run it made."""

    settings: RunSettings
    prediction: dict[str, float]
    crossing: ZeroCrossing
    omega_observed: float
    runs: list[RunOutcome]
    extra_runs: list[RunOutcome] = field(default_factory=list)
    wall_time_s: float = 0.0
    process_starts: int | None = None  # lockstep: how often the loop's processes were started
    loop_events: list[str] = field(default_factory=list)  # a node that died, the run repeated

    @property
    def tau_observed(self) -> float:
        """The observed onset, s."""
        return self.crossing.root

    def latency_extra_s(self) -> float | None:
        """Wall mode: the median middleware latency over the search runs, s."""
        values = sorted(r.latency_extra_s for r in self.runs if r.latency_extra_s is not None)
        return values[len(values) // 2] if values else None

    def as_dict(self) -> dict[str, Any]:
        """The JSON object of ``ncs-testbed onset --json``."""
        p = self.prediction
        tau, tau_h = self.tau_observed, p["tau_star_sampled"]
        out = {
            "kp": self.settings.kp,
            "ki": self.settings.ki,
            "motor": self.settings.motor,
            "time_mode": self.settings.time_mode,
            "sample_period": 1.0 / self.settings.rate_hz,
            "integrator": self.settings.integrator,
            "tau_observed": tau,
            "omega_observed": self.omega_observed,
            "tau_star": p["tau_star"],
            "omega_c": p["omega_c"],
            "tau_star_sampled": tau_h,
            "omega_sampled": p["omega_sampled"],
            "rel_diff_tau_star": (tau - p["tau_star"]) / p["tau_star"],
            "rel_diff_tau_star_sampled": (tau - tau_h) / tau_h,
            "rel_diff_omega_c": (self.omega_observed - p["omega_c"]) / p["omega_c"],
            "rel_diff_omega_sampled": (self.omega_observed - p["omega_sampled"])
            / p["omega_sampled"],
            "converged": self.crossing.converged,
            "bracket": list(self.crossing.bracket),
            "runs": [r.as_dict() for r in self.runs],
            "extra_runs": [r.as_dict() for r in self.extra_runs],
            "wall_time_s": self.wall_time_s,
            "duration": self.settings.duration,
            "process_starts": self.process_starts,
            "loop_events": list(self.loop_events),
        }
        latency = self.latency_extra_s()
        if self.settings.time_mode == "wall":
            out["latency_extra_s"] = latency
            if latency is not None:
                shifted = tau + latency
                out["tau_observed_plus_latency"] = shifted
                out["rel_diff_tau_plus_latency_sampled"] = (shifted - tau_h) / tau_h
        return out


def default_duration(
    omega: float, periods: int = 10, *, exact: bool = False
) -> tuple[float, float]:
    """(run length, fit start) in s: ``periods`` periods of the onset mode after the start.

    The fit starts after two periods of the mode, when the step's fast transient is gone, and
    a noise-free lockstep record resolves σ to about 1e-6 1/s over a few periods, so the sweep
    uses 6 and the single onset (whose runs are also the figures) 10.

    ``exact`` is for a record with nothing but the loop in it (lockstep, constant delays, no
    loss). Otherwise the fit also starts no earlier than 1 s and the run lasts at least 3 s:
    a wall-mode record carries the middleware's jitter, and one with random delays or loss a
    time-varying loop, and their rules (docs/experiments.md) were set with those floors. An
    exact record needs neither. The search run on the loop's exact model
    (:func:`ncs_testbed.experiments.quality_runs.model_speed`, which the reference loop's
    lockstep recordings equal bit for bit) found every onset of the paper grid and of the
    lab-motor grid within 2.1e-9 and 4.6e-9 of τ*_h, with the floors and without them;
    ``tests/test_run_length.py`` repeats that on a fifth and a third of their points. At high
    gains, whose laps are short, the floors would be a third of a point's cost.
    """
    period = 2 * math.pi / omega if omega > 0 else 1.0
    if exact:
        start = 2 * period
        return start + periods * period, start
    start = max(1.0, 2 * period)
    return max(3.0, start + periods * period), start


def find_onset(
    settings: RunSettings,
    out_dir: Path,
    *,
    workers: int = 2,
    rtol: float = 1e-5,
    max_runs: int = 10,
    extras: bool = True,
    reuse: bool = True,
) -> OnsetResult:
    """Find the observed onset τ_obs of the loop that ``settings`` describes.

    Parameters
    ----------
    settings : RunSettings
        The loop (its ``duration`` and ``fit_start`` are used as given).
    out_dir : pathlib.Path
        Every run is recorded under ``out_dir/runs/``.
    workers : int
        Runs side by side (each in its own ROS_DOMAIN_ID); wall-mode runs go one at a time.
    rtol : float
        Relative tolerance of the search.
    max_runs : int
        Budget of search runs.
    extras : bool
        Also run the delays of the three-delay and quality figures. The quality runs may be
        shorter than ``duration``: :func:`ncs_testbed.experiments.quality_runs.
        quality_run_length`.
    reuse : bool
        Lockstep: keep the loop's processes up between runs
        (:func:`ncs_testbed.ros.lockstep_loop.reusing_loops`); False starts them for every run.

    Raises
    ------
    OnsetError
        If σ does not change sign, or a run's mode fit is rejected even when run twice as long.
    """
    t0 = time.monotonic()
    prediction = predictions(settings)
    guess = prediction["tau_star_sampled"]
    if not math.isfinite(guess):
        guess = prediction["tau_star"]
    if not (math.isfinite(guess) and guess > 0):
        raise OnsetError(f"the loop has no finite delay margin to look near (τ* = {guess})")
    runs: list[RunOutcome] = []
    if settings.time_mode == "wall":
        # Real-time runs one at a time: side by side they would load each other's timing (and
        # the launcher's monitor joins each run's domain through the process environment).
        workers = 1
    pool = ThreadPoolExecutor(max(1, workers))

    # Every run gets its own folder, numbered in the order the runs are asked for: a search may
    # ask for the same delay twice (with --rtol 0, or a repeat twice as long).
    numbers = itertools.count(1)

    def plain(delay: float, suffix: str = "", run: RunSettings = settings) -> RunOutcome:
        folder = out_dir / "runs" / f"{next(numbers):03d}_tau_{round(delay * 1e9)}ns{suffix}"
        return run_at_delay(run, delay, folder)

    def for_quality(delay: float) -> RunOutcome:
        # As long as the model says the response takes to settle and be judged; a record
        # that has not settled after all is made again at the full length. The mode fit,
        # for the record only, starts within a shortened run (a well-damped response settles
        # well before two periods of a slow onset mode).
        length = quality_run_length(settings, delay)
        if length < settings.duration:
            short = replace(
                settings, duration=length, fit_start=min(settings.fit_start, length / 2)
            )
            out = plain(delay, run=short)
            if out.quality is not None and out.quality.settled:
                return out
        return plain(delay)

    def one(delay: float) -> RunOutcome:
        out = plain(delay)
        if not out.fit.accepted:
            out = plain(delay, "_x2", settings.longer(2.0))
            if not out.fit.accepted:
                raise OnsetError(
                    f"the mode fit of the run at τ = {delay * 1e3:.6g} ms was rejected "
                    f"(also at twice the length): {out.fit.reason}; recording {out.mcap}"
                )
        return out

    def evaluate(delays: Sequence[float]) -> list[float]:
        batch = list(pool.map(one, delays))
        runs.extend(batch)
        return [r.fit.sigma for r in batch]

    loops = contextlib.ExitStack()
    pool_of_loops = None
    if reuse and settings.time_mode == "lockstep":
        from ncs_testbed.ros.lockstep_loop import reusing_loops

        pool_of_loops = loops.enter_context(reusing_loops(out_dir / "loops"))
    # A sweep's pool serves every point: count what happened during this search only.
    starts0 = pool_of_loops.starts if pool_of_loops is not None else 0
    events0 = len(pool_of_loops.events) if pool_of_loops is not None else 0
    try:
        # In lockstep τ*_h describes the loop exactly as it runs: two runs astride it, 0.8·rtol
        # apart, settle the onset when it is right, and cost two runs when it is not.
        crossing = find_zero_crossing(
            evaluate, guess, rtol=rtol, workers=workers, max_evaluations=max_runs,
            confirm=settings.time_mode == "lockstep",
        )  # fmt: skip
        extra: list[RunOutcome] = []
        if extras:
            tau_star = prediction["tau_star"]
            # Runs for the figures only: their fit may be rejected (a well-damped response).
            jobs = [(plain, f * tau_star) for f in THREE_DELAYS]
            jobs += [(for_quality, f * crossing.root) for f in QUALITY_DELAYS]
            extra = list(pool.map(lambda job: job[0](job[1]), jobs))
    except SearchError as exc:
        raise OnsetError(str(exc)) from None
    finally:
        pool.shutdown(wait=True)
        starts = pool_of_loops.starts - starts0 if pool_of_loops is not None else None
        events = pool_of_loops.events[events0:] if pool_of_loops is not None else []
        loops.close()
    if starts is None and settings.time_mode == "lockstep":
        starts = len(runs) + len(extra)
    return OnsetResult(
        settings,
        prediction,
        crossing,
        _omega_at(crossing, runs),
        runs,
        extra,
        time.monotonic() - t0,
        starts,
        events,
    )


def _omega_at(crossing: ZeroCrossing, runs: list[RunOutcome]) -> float:
    """ω of the dominant mode at the root: interpolated between the bracketing runs."""
    a, b = crossing.bracket
    fits = {r.delay: r.fit for r in runs}
    if a in fits and b in fits and b != a:
        w = (crossing.root - a) / (b - a)
        return (1 - w) * fits[a].omega + w * fits[b].omega
    nearest = min(runs, key=lambda r: abs(r.delay - crossing.root))
    return nearest.fit.omega


def with_duration(settings: RunSettings, omega: float, periods: int = 10) -> RunSettings:
    """``settings`` with the run length and fit start of :func:`default_duration`.

    The record counts as exact when :attr:`RunSettings.exact` says so.

    The onset mode is looked for within 0.6–1.5 times the predicted crossing frequency: near the
    onset its frequency moves by well under 10 % (ω = 19.03 to 18.91 rad/s from 0.99 to 1.01·τ*_h
    for the reference loop), while a fit to wall-clock jitter can otherwise pick a spurious mode.
    """
    duration, start = default_duration(omega, periods, exact=settings.exact)
    band = (0.6 * omega, 1.5 * omega) if omega > 0 and math.isfinite(omega) else None
    return replace(settings, duration=duration, fit_start=start, omega_band=band)
