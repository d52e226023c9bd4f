"""The observed onset in wall mode, as a measurement: τ_obs with a confidence interval.

In real time one run's growth rate σ scatters, so the onset is not solved from two runs as in
lockstep (:mod:`ncs_testbed.experiments.search`): runs are repeated near the crossing and σ is
regressed on the delay (:func:`ncs_testbed.experiments.noisy_search.find_noisy_crossing`),
which gives the onset with a 95 % interval, and ω_obs with one.

Every run is also measured as it ran (:mod:`ncs_testbed.experiments.as_run`): its mean sample
interval and the extra delay the middleware added on each path. That latency differs from run
to run (by about 0.1–0.2 ms here), and σ follows the delay the loop really had, so σ is
regressed on each run's *loop delay*, its configured delay plus its own measured mean extra
latency. The root is the loop delay at the onset, τ_loop. Theory predicts it as τ*_h at the
runs' mean sample interval, for the loop at mean timing, moved by the rest of the runs'
timing: each run's recorded sample instants and command arrivals are replayed through the
loop's model, and again at ideal timing (:mod:`ncs_testbed.experiments.timing_replay`), and
−mean(σ_recorded − σ_ideal)/β is the shift. The prediction must lie in the interval. The
configured delay at the onset, τ_obs, is τ_loop less the mean extra latency of the runs used,
its interval widened by that mean's own standard error; the matching prediction is the loop's
less the latency.

The runs are weighted equally. Measured on this machine (six onsets, 149 runs under
SCHED_FIFO), runs whose fit has σ_se < 1 1/s scatter about a quadratic in the loop delay by
0.006–0.02 1/s rms whatever their σ_se (0.0064 1/s for σ_se < 0.01, 0.011 for 0.1–1): the
fit's standard error, right for noise on the signal (:mod:`ncs_testbed.experiments.modefit`),
does not measure what perturbs a wall run, so it is no weight. Runs with σ_se ≥ 1 1/s missed
it by 0.01–8 1/s: failed fits, kept in the record but not fitted. So the search gets no
per-run se, and estimates the scatter from the runs themselves (its residual variance), with
Student's t. The search may stop on the width once ``_MIN_RUNS`` = 12 runs are in the
window, which is at least ``_MIN_WINDOW`` wide. Here the interval is then mostly well inside
the 1 % target (0.07–0.95 % measured over 30 onsets, 26 of them under 0.5 %), so the stop
mostly comes at a fixed number of runs and does not select the searches whose slope came out
high (the bias of an early stop on the width, :mod:`ncs_testbed.experiments.noisy_search`).
Over 200 onsets of a synthetic loop with what wall runs show (scatter 0.008 and 0.02 1/s,
σ(τ) curved, latencies with Student-t(3) tails, one run in ten a failed fit; test_wall_onset)
the interval covered the root in 95.5 % and 94.5 % (97 % and 95 % with a minimum of 20, at 8
more runs per onset).

A first run at 0.98·τ*_h measures the latency, and the search starts at the prediction; each
run is configured for the loop delay the search asks for, less the median extra latency of
the runs fitted so far. The first run is kept in the record and the report, but not in the
regression (which places its own runs).
"""

from __future__ import annotations

import itertools
import math
import statistics
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dc_motor_sim.presets import get_motor
from ncs_testbed.experiments.as_run import AsRunPrediction, predict_as_run
from ncs_testbed.experiments.noisy_search import NoisyCrossing, find_noisy_crossing
from ncs_testbed.experiments.onset import OnsetError, predictions
from ncs_testbed.experiments.runner import RunOutcome, RunSettings, run_at_delay
from ncs_testbed.experiments.timing_replay import TimingReplay, replay_timing

__all__ = ["WallOnsetResult", "find_wall_onset"]

# The first run, below the onset so that it is stable and short of clipping.
_PILOT = 0.98
# Half-width of the first design about the prediction, as a fraction of τ*_h: σ(τ) is close to
# linear over it (its curvature moves the root by well under the target over ±3 %).
_INITIAL_SPAN = 0.03
# A fit with a larger σ standard error (1/s) failed (module docstring).
_FAILED_FIT_SE = 1.0
# Runs in the window before the search may stop on the width (module docstring).
_MIN_RUNS = 12
# Narrowest window about the root, as a fraction of τ*_h. The runs land about the loop delay
# asked for with the spread of their latency (0.1–0.3 ms here), so a window of a few design
# spreads (0.07 ms at the least) would leave most of them out. Over ±w the curvature of σ(τ)
# (σ''/2 ≈ −2300 1/s³, test_noisy_search) moves the root by about |σ''/2|·w²/(3β): 0.005 ms
# at w = 2 % of τ*_h (0.93 ms), a tenth of the half-widths measured.
_MIN_WINDOW = 0.02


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
        The regression of σ on the loop delay: its root τ_loop and interval (s), ω_obs and its
        interval (rad/s). Evaluation i of the crossing is run i + 1 (run 0 is the pilot).
    runs : list of RunOutcome
        Every run, the first (the latency pilot) included.
    as_run : list of AsRunPrediction or None
        The prediction for each run as it ran, None where its latency was not measured.
    wall_time_s : float
        The search's wall time, s.
    restarts : list of dict
        Runs that failed to run (``folder``, ``error``) and were started again.
    replays : list of TimingReplay or None
        For each run in the regression (in ``crossing.runs_used`` order), its recorded timing
        replayed through the loop's model (:mod:`~ncs_testbed.experiments.timing_replay`).
    """

    settings: RunSettings
    prediction: dict[str, float]
    crossing: NoisyCrossing
    runs: list[RunOutcome]
    as_run: list[AsRunPrediction | None]
    wall_time_s: float
    restarts: list[dict[str, str]] = field(default_factory=list)
    replays: list[TimingReplay | None] = field(default_factory=list)

    def _used(self) -> list[AsRunPrediction]:
        """The as-run predictions of the runs in the regression (all measured runs if none)."""
        used = [self.as_run[i + 1] for i in self.crossing.runs_used]
        measured = [p for p in used if p is not None]
        return measured or [p for p in self.as_run if p is not None]

    def mean_of(self, name: str) -> float:
        """Mean over the runs used of one AsRunPrediction field (``latency_extra_mean_s`` …)."""
        return statistics.fmean(float(getattr(p, name)) for p in self._used())

    @property
    def latency(self) -> float:
        """Mean extra latency of the runs in the regression, s."""
        return self.mean_of("latency_extra_mean_s")

    @property
    def latency_se(self) -> float:
        """Standard error of that mean, s (0 with one run)."""
        values = [p.latency_extra_mean_s for p in self._used()]
        return statistics.stdev(values) / math.sqrt(len(values)) if len(values) > 1 else 0.0

    @property
    def predicted_mean_timing(self) -> float:
        """τ*_h at the runs' mean sample interval, s: the onset of the loop at mean timing."""
        return self.mean_of("tau_star_h_effective_s")

    def _shift(self, values: list[float]) -> tuple[float, float]:
        """(−mean/β, its standard error), s, for σ differences (1/s) of the runs used."""
        slope = self.crossing.slope
        if not values or not (math.isfinite(slope) and slope != 0):
            return 0.0, math.nan
        se = statistics.stdev(values) / math.sqrt(len(values)) if len(values) > 1 else math.nan
        return -statistics.fmean(values) / slope, se / abs(slope)

    @property
    def timing_shift(self) -> tuple[float, float]:
        """The recorded timing's shift of the onset and its standard error, s.

        −mean(σ_recorded − σ_ideal)/β over the runs used, β the regression's slope: where σ
        of the model, on the timing the runs had, crosses zero, against τ*_h(h̄).
        """
        return self._shift(
            [r.effect for r in self.replays if r is not None and math.isfinite(r.effect)]
        )

    @property
    def model_residual_shift(self) -> tuple[float, float]:
        """What the model on the recorded timing leaves out, as a shift of the onset, s.

        −mean(σ_run − σ_recorded)/β: the real nodes and their recording against the model
        replayed on the same timing.
        """
        values = []
        for i, r in zip(self.crossing.runs_used, self.replays, strict=False):
            run = self.runs[i + 1]
            if r is not None and math.isfinite(r.sigma_recorded) and run.fit.accepted:
                values.append(run.fit.sigma - r.sigma_recorded)
        return self._shift(values)

    @property
    def predicted_loop(self) -> float:
        """τ*_h(h̄) plus the recorded timing's shift, s: the loop delay at which it should go."""
        return self.predicted_mean_timing + self.timing_shift[0]

    @property
    def predicted_as_run(self) -> float:
        """The prediction less the latency, s: the configured delay at which it should go."""
        return self.predicted_loop - self.latency

    def _inside(self, tau: float) -> bool:
        c = self.crossing
        return c.bounded and c.ci_low <= tau <= c.ci_high

    @property
    def prediction_inside(self) -> bool:
        """Whether the prediction lies in the interval on the loop delay at the onset."""
        return self._inside(self.predicted_loop)

    @property
    def mean_timing_inside(self) -> bool:
        """Whether τ*_h(h̄), the onset at mean timing, lies in that interval."""
        return self._inside(self.predicted_mean_timing)

    @property
    def configured(self) -> tuple[float, float, float]:
        """τ_obs, the configured delay at the onset, and its interval (s).

        τ_loop less the mean latency; each side of the interval is widened, in quadrature, by
        the t quantile times the latency's standard error.
        """
        c = self.crossing
        root = c.root - self.latency
        if not c.bounded:
            return root, -math.inf, math.inf
        extra = (c.quantile * self.latency_se) ** 2
        return (
            root,
            root - math.sqrt((c.root - c.ci_low) ** 2 + extra),
            root + math.sqrt((c.ci_high - c.root) ** 2 + extra),
        )

    def as_dict(self) -> dict[str, Any]:
        """The JSON object of ``ncs-testbed onset --time-mode wall --json``."""
        p, c = self.prediction, self.crossing
        tau_h = p["tau_star_sampled"]
        used = self._used()
        first_order: dict[str, float] = {}
        for pred in used:
            for e in pred.left_out:
                first_order[e.name] = first_order.get(e.name, 0.0) + e.shift_s / len(used)
        timing, timing_se = self.timing_shift
        residual, residual_se = self.model_residual_shift
        tau_obs, lo, hi = self.configured
        return {
            "kp": self.settings.kp,
            "ki": self.settings.ki,
            "motor": self.settings.motor,
            "time_mode": "wall",
            "sample_period": 1.0 / self.settings.rate_hz,
            "integrator": self.settings.integrator,
            "tau_loop_observed": c.root,
            "tau_loop_observed_ci": [c.ci_low, c.ci_high],
            "tau_loop_halfwidth": c.halfwidth,
            "relative_halfwidth": c.halfwidth / tau_h,
            "tau_observed": tau_obs,
            "tau_observed_ci": [lo, hi],
            "tau_observed_halfwidth": (hi - lo) / 2,
            "relative_halfwidth_configured": (hi - lo) / 2 / tau_h,
            "confidence": c.confidence,
            "omega_observed": c.omega,
            "omega_observed_ci": [c.omega_ci_low, c.omega_ci_high],
            "stopped_by": c.stopped_by,
            "runs_used": len(c.runs_used),
            "predicted_loop": self.predicted_loop,
            "predicted_as_run": self.predicted_as_run,
            "prediction_inside": self.prediction_inside,
            "predicted_mean_timing": self.predicted_mean_timing,
            "mean_timing_inside": self.mean_timing_inside,
            "timing_shift_s": timing,
            "timing_shift_se_s": timing_se,
            "timing_replays": [None if r is None else asdict(r) for r in self.replays],
            "h_effective_s": self.mean_of("h_effective_s"),
            "latency_extra_s": self.latency,
            "latency_extra_se_s": self.latency_se,
            "tau_star_sampled_effective": self.predicted_mean_timing,
            "left_out": {"the nodes against the model on their timing": residual},
            "left_out_se": {"the nodes against the model on their timing": residual_se},
            "first_order_timing_estimates": first_order,
            "tau_star": p["tau_star"],
            "omega_c": p["omega_c"],
            "tau_star_sampled": tau_h,
            "omega_sampled": p["omega_sampled"],
            "rel_diff_tau_star_sampled": (c.root - tau_h) / tau_h,
            "rel_diff_predicted_loop": (c.root - self.predicted_loop) / tau_h,
            "crossing": c.to_dict(),
            "runs": [r.as_dict() for r in self.runs],
            "extra_runs": [],
            "restarted_runs": list(self.restarts),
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
    """Find the wall-mode onset, in the loop delay and the configured one, with intervals.

    Parameters
    ----------
    settings : RunSettings
        The loop; ``time_mode`` must be ``"wall"``.
    out_dir : pathlib.Path
        Every run is recorded under ``out_dir/runs/``.
    budget_runs : int
        Most runs, the pilot included (≥ 6).
    target : float
        Stop once the half-width of the interval on the loop delay is at most this fraction
        of τ*_h.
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
    as_run: list[AsRunPrediction | None] = []

    restarts: list[dict[str, str]] = []

    def started(delay: float) -> RunOutcome:
        """One run, started again once (in a new folder, the event kept) if it fails to run.

        A failure to run is a start-up or set-point failure, or a node that exits.
        """

        def folder() -> Path:
            return out_dir / "runs" / f"{next(numbers):03d}_tau_{round(delay * 1e9)}ns"

        first = folder()
        try:
            return run_at_delay(settings, delay, first)
        except (RuntimeError, TimeoutError) as exc:
            restarts.append({"folder": str(first), "error": str(exc)})
        return run_at_delay(settings, delay, folder())

    def one(delay: float) -> RunOutcome:
        # A rejected fit is not run again: it stays in the record with σ = NaN, the regression
        # skips it and the search places its next run. (A rerun twice as long, as in lockstep,
        # cost 14 s each, six times in one onset, for a run no better than the next one.)
        out = started(delay)
        runs.append(out)
        measured = out.as_run is not None and out.as_run.total is not None
        as_run.append(
            predict_as_run(motor, settings.kp, settings.ki, settings.integrator, out.as_run)
            if measured
            else None
        )
        return out

    pilot = one(_PILOT * tau_h)
    if as_run[0] is None:
        raise OnsetError(f"the first run's latency could not be measured; recording {pilot.mcap}")
    guess = as_run[0].tau_star_h_effective_s

    def fitted(r: RunOutcome, p: AsRunPrediction | None) -> bool:
        return p is not None and r.fit.accepted and r.fit.sigma_se < _FAILED_FIT_SE

    def evaluate(loop_delays: list[float]) -> list[tuple[float, ...]]:
        # The latency of the runs that reach the regression, and its median: a run disturbed
        # by the host (latencies of 3–7 ms against about 1 ms, and hundreds of missed ticks,
        # seen here) is mostly a failed fit, and its latency would put every later fitted run
        # off the delay asked for, all on one side of the root.
        pairs = list(zip(runs, as_run, strict=True))
        latencies = [p.latency_extra_mean_s for r, p in pairs if fitted(r, p)]
        if not latencies:
            latencies = [p.latency_extra_mean_s for p in as_run if p is not None]
        shift = statistics.median(latencies)
        rows: list[tuple[float, ...]] = []
        for x in loop_delays:  # one at a time: side by side they load each other
            r = one(max(x - shift, 0.0))
            p = as_run[-1]
            if p is None or not fitted(r, p):
                rows.append((math.nan,) * 5)
                continue
            # No per-run se: equal weights, the scatter estimated from the runs.
            rows.append((r.delay + p.latency_extra_mean_s, r.fit.sigma, 0.0, r.fit.omega, 0.0))
        return rows

    crossing = find_noisy_crossing(
        evaluate,
        guess,
        budget_runs=budget_runs - 1,
        target_halfwidth=target * tau_h,
        initial_span=_INITIAL_SPAN * tau_h,
        confidence=confidence,
        bounds=(0.5 * tau_h, 1.5 * tau_h),
        min_runs=_MIN_RUNS,
        min_window=_MIN_WINDOW * tau_h,
        resolution=None,
        achieved=True,
    )
    replays = [_replay(settings, runs[i + 1]) for i in crossing.runs_used]
    return WallOnsetResult(
        settings, prediction, crossing, runs, as_run, time.monotonic() - t0, restarts, replays
    )


def _replay(settings: RunSettings, run: RunOutcome) -> TimingReplay | None:
    """One run's recorded timing through the loop's model, at its own loop delay."""
    if run.as_run is None or run.latency_extra_s is None or not run.fit.accepted:
        return None
    return replay_timing(
        Path(run.mcap),
        run.as_run.window_start_ns,
        run.delay + run.latency_extra_s,
        motor=get_motor(settings.motor),
        kp=settings.kp,
        ki=settings.ki,
        integrator=settings.integrator,
        setpoint=settings.setpoint,
        rate_hz=settings.rate_hz,
        fit_start=settings.fit_start,
        omega_band=settings.omega_band,
        v_max=settings.spec(run.delay, Path(run.mcap)).v_max_applied(),
    )
