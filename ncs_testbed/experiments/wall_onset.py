"""The observed onset in wall mode, as a measurement: τ_obs with a confidence interval.

In real time one run's growth rate σ scatters (middleware and timer jitter), so the onset is
not solved from two runs as in lockstep (:mod:`ncs_testbed.experiments.search`): runs are
repeated near the crossing and σ is regressed on τ
(:func:`ncs_testbed.experiments.noisy_search.find_noisy_crossing`), which gives τ_obs with a
95 % interval, and ω_obs with one.

Every run is also measured as it ran (:mod:`ncs_testbed.experiments.as_run`): its mean sample
interval and the extra delay the middleware added on each path. The prediction for the loop as
it ran is τ*_h at the mean interval minus the mean extra latency, per run, averaged over the
runs: the configured delay at which that loop should go unstable. It must lie in the interval.

A first run at 0.98·τ*_h measures the latency, and the search starts at its prediction; that
run is kept in the record and the report, but not in the regression (which places its own).
"""

from __future__ import annotations

import itertools
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dc_motor_sim.presets import get_motor
from ncs_testbed.experiments.as_run import AsRunPrediction, predict_as_run
from ncs_testbed.experiments.noisy_search import NoisyCrossing, find_noisy_crossing
from ncs_testbed.experiments.onset import OnsetError, predictions
from ncs_testbed.experiments.runner import RunOutcome, RunSettings, run_at_delay

__all__ = ["WallOnsetResult", "find_wall_onset"]

# The first run, below the onset so that it is stable and short of clipping.
_PILOT = 0.98
# Half-width of the first design about the prediction, as a fraction of τ*_h: σ(τ) is close to
# linear over it (its curvature moves the root by well under the target over ±3 %).
_INITIAL_SPAN = 0.03


@dataclass
class WallOnsetResult:
    """What :func:`find_wall_onset` found, and every run it made.

    Attributes
    ----------
    settings : RunSettings
        The loop.
    prediction : dict
        τ*, ω_c, τ*_h and ω_h at the nominal sampling (:func:`~.onset.predictions`).
    crossing : NoisyCrossing
        The regression, the root and its interval (s), ω_obs and its interval (rad/s).
    runs : list of RunOutcome
        Every run, the first (the latency pilot) included.
    as_run : list of AsRunPrediction
        The prediction for each run as it ran.
    wall_time_s : float
        The search's wall time, s.
    """

    settings: RunSettings
    prediction: dict[str, float]
    crossing: NoisyCrossing
    runs: list[RunOutcome]
    as_run: list[AsRunPrediction]
    wall_time_s: float

    @property
    def predicted_as_run(self) -> float:
        """Mean over the runs of τ*_h(h̄) − L̄, s: the onset the loop as it ran should have."""
        return statistics.fmean(p.predicted_onset_s for p in self.as_run)

    @property
    def predicted_as_run_spread(self) -> float:
        """Standard deviation of that prediction over the runs, s (0 with one run)."""
        values = [p.predicted_onset_s for p in self.as_run]
        return statistics.stdev(values) if len(values) > 1 else 0.0

    @property
    def prediction_inside(self) -> bool:
        """Whether the prediction for the loop as it ran lies in the interval on τ_obs."""
        c = self.crossing
        return c.bounded and c.ci_low <= self.predicted_as_run <= c.ci_high

    def mean_of(self, name: str) -> float:
        """Mean over the runs of one AsRunPrediction field (e.g. ``latency_extra_mean_s``)."""
        return statistics.fmean(float(getattr(p, name)) for p in self.as_run)

    def as_dict(self) -> dict[str, Any]:
        """The JSON object of ``ncs-testbed onset --time-mode wall --json``."""
        p, c = self.prediction, self.crossing
        tau_h = p["tau_star_sampled"]
        left_out: dict[str, float] = {}
        for pred in self.as_run:
            for e in pred.left_out:
                left_out[e.name] = left_out.get(e.name, 0.0) + e.shift_s / len(self.as_run)
        return {
            "kp": self.settings.kp,
            "ki": self.settings.ki,
            "motor": self.settings.motor,
            "time_mode": "wall",
            "sample_period": 1.0 / self.settings.rate_hz,
            "integrator": self.settings.integrator,
            "tau_observed": c.root,
            "tau_observed_ci": [c.ci_low, c.ci_high],
            "tau_observed_halfwidth": c.halfwidth,
            "relative_halfwidth": c.halfwidth / tau_h,
            "confidence": c.confidence,
            "omega_observed": c.omega,
            "omega_observed_ci": [c.omega_ci_low, c.omega_ci_high],
            "stopped_by": c.stopped_by,
            "runs_used": len(c.runs_used),
            "predicted_as_run": self.predicted_as_run,
            "predicted_as_run_spread": self.predicted_as_run_spread,
            "prediction_inside": self.prediction_inside,
            "h_effective_s": self.mean_of("h_effective_s"),
            "latency_extra_s": self.mean_of("latency_extra_mean_s"),
            "tau_star_sampled_effective": self.mean_of("tau_star_h_effective_s"),
            "left_out": left_out,
            "tau_star": p["tau_star"],
            "omega_c": p["omega_c"],
            "tau_star_sampled": tau_h,
            "omega_sampled": p["omega_sampled"],
            "rel_diff_tau_star_sampled": (c.root - tau_h) / tau_h,
            "rel_diff_predicted_as_run": (c.root - self.predicted_as_run) / tau_h,
            "crossing": c.to_dict(),
            "runs": [r.as_dict() for r in self.runs],
            "extra_runs": [],
            "wall_time_s": self.wall_time_s,
            "duration": self.settings.duration,
        }


def find_wall_onset(
    settings: RunSettings,
    out_dir: Path,
    *,
    budget_runs: int = 40,
    target: float = 0.01,
    confidence: float = 0.95,
) -> WallOnsetResult:
    """Find τ_obs in wall mode, with its confidence interval.

    Parameters
    ----------
    settings : RunSettings
        The loop; ``time_mode`` must be ``"wall"``.
    out_dir : pathlib.Path
        Every run is recorded under ``out_dir/runs/``.
    budget_runs : int
        Most runs, the pilot included (≥ 6).
    target : float
        Stop once the interval's half-width is at most this fraction of τ*_h.
    confidence : float
        Level of the intervals.

    Raises
    ------
    OnsetError
        If the loop has no finite margin, a run fails, or the pilot cannot be measured.
    """
    if settings.time_mode != "wall":
        raise OnsetError("find_wall_onset measures wall-mode runs; use find_onset in lockstep")
    if budget_runs < 6:
        raise OnsetError(f"a wall-mode onset needs at least 6 runs, got a budget of {budget_runs}")
    t0 = time.monotonic()
    prediction = predictions(settings)
    tau_h = prediction["tau_star_sampled"]
    if not (math.isfinite(tau_h) and tau_h > 0):
        raise OnsetError(
            f"the loop has no finite sampled-data margin to look near (τ*_h = {tau_h})"
        )
    motor = get_motor(settings.motor)
    numbers = itertools.count(1)
    runs: list[RunOutcome] = []
    as_run: list[AsRunPrediction] = []

    def one(delay: float) -> RunOutcome:
        folder = out_dir / "runs" / f"{next(numbers):03d}_tau_{round(delay * 1e9)}ns"
        out = run_at_delay(settings, delay, folder)
        if not out.fit.accepted:
            # A rejected fit stays in the record with σ = NaN: the regression skips it.
            folder = out_dir / "runs" / f"{next(numbers):03d}_tau_{round(delay * 1e9)}ns_x2"
            out = run_at_delay(settings.longer(2.0), delay, folder)
        runs.append(out)
        if out.as_run is not None and out.as_run.total is not None:
            as_run.append(
                predict_as_run(motor, settings.kp, settings.ki, settings.integrator, out.as_run)
            )
        return out

    pilot = one(_PILOT * tau_h)
    if not as_run:
        raise OnsetError(f"the first run's latency could not be measured; recording {pilot.mcap}")
    guess = as_run[0].predicted_onset_s

    def evaluate(delays: list[float]) -> list[tuple[float, float, float, float]]:
        batch = [one(d) for d in delays]  # one at a time: side by side they load each other
        return [
            (r.fit.sigma, r.fit.sigma_se, r.fit.omega, r.fit.omega_se)
            if r.fit.accepted
            else (math.nan, math.nan, math.nan, math.nan)
            for r in batch
        ]

    crossing = find_noisy_crossing(
        evaluate,
        guess,
        budget_runs=budget_runs - 1,
        target_halfwidth=target * tau_h,
        initial_span=_INITIAL_SPAN * tau_h,
        confidence=confidence,
        bounds=(0.5 * tau_h, 1.5 * tau_h),
    )
    return WallOnsetResult(settings, prediction, crossing, runs, as_run, time.monotonic() - t0)
