"""The wall-mode onset's orchestration, on a synthetic loop (no processes): pilot, search, result.

``run_at_delay`` is replaced by a synthetic loop whose runs each get their own extra latency
(mean 1 ms, spread 0.2 ms, as measured in wall mode) and whose σ follows the loop delay, the
configured delay plus that latency: σ = β·(τ + L − τ₀) with Gaussian noise of known size.
``predict_as_run`` reads the run's latency and predicts τ*_h. So the assembly can be checked
exactly: the pilot goes first at 0.98·τ*_h, each run is configured for the loop delay asked
for less the latency so far, every run is kept, and the two intervals and the predictions are
reported consistently.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from ncs_testbed.experiments import wall_onset
from ncs_testbed.experiments.modefit import ModeFit
from ncs_testbed.experiments.onset import OnsetError, predictions
from ncs_testbed.experiments.runner import RunOutcome, RunSettings
from ncs_testbed.experiments.timing_replay import TimingReplay

SETTINGS = RunSettings(kp=0.3, ki=1.0, motor="ayasun", rate_hz=1000.0, time_mode="wall")
TAU_H = predictions(SETTINGS)["tau_star_sampled"]
# Per-run noise and slope as measured in wall mode near the default loop's onset, once each
# run's own latency is accounted for; the latency's mean and spread from run to run.
NOISE, SLOPE = 0.02, 140.0  # 1/s, and 1/s per s (0.14 1/s per ms)
LATENCY, LATENCY_SPREAD = 1e-3, 0.2e-3  # s


def _fake_run(truth: float, rng: np.random.Generator):
    def run(settings, delay, folder):
        extra = rng.normal(LATENCY, LATENCY_SPREAD)
        sigma = SLOPE * (delay + extra - truth) + rng.normal(0.0, NOISE)
        fit = ModeFit(sigma, 18.9, 1.0, 0.0, 0.99, 2, 1.0, 4.0, True, "", NOISE, 0.05)
        as_run = SimpleNamespace(total=object(), window_start_ns=0, to_dict=dict, extra=extra)
        return RunOutcome(delay, str(folder), fit, None, extra, 0.0, None,
                          np.zeros(1), np.zeros(1), as_run)  # fmt: skip

    return run


def _predict(motor, kp, ki, integrator, as_run):
    return SimpleNamespace(
        predicted_onset_s=TAU_H - as_run.extra, h_effective_s=1e-3,
        latency_extra_mean_s=as_run.extra, tau_star_h_effective_s=TAU_H, left_out=(),
    )  # fmt: skip


# The recorded timing replayed through the model (timing_replay): here σ_ideal is the truth's
# line, and the recorded timing lowers σ by TIMING_EFFECT, which moves the onset by
# −TIMING_EFFECT/β, +0.1 ms at the true slope: the truth's offset from τ*_h.
TIMING_EFFECT = -0.014  # 1/s


def _fake_replay():
    def replay(mcap, start_ns, loop_delay_s, **loop):
        ideal = SLOPE * (loop_delay_s - TAU_H)
        return TimingReplay(ideal + TIMING_EFFECT, ideal, 1e-3, loop_delay_s, 0)

    return replay


@pytest.fixture(autouse=True)
def replayed(monkeypatch):
    monkeypatch.setattr(wall_onset, "replay_timing", _fake_replay())


@pytest.fixture
def synthetic(monkeypatch):
    truth = TAU_H + 0.1e-3  # the loop delay at which σ crosses zero
    monkeypatch.setattr(wall_onset, "run_at_delay", _fake_run(truth, np.random.default_rng(7)))
    monkeypatch.setattr(wall_onset, "predict_as_run", _predict)
    return truth


def test_pilot_search_and_result(synthetic, tmp_path):
    result = wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=40, target=0.01)
    c = result.crossing
    # The pilot first, then the search's runs: all kept, none beyond the budget.
    assert result.runs[0].delay == pytest.approx(0.98 * TAU_H, abs=1e-9)
    assert len(result.runs) == 1 + len(c.evaluations) <= 40
    assert c.bounded
    # The regression is on the loop delay each run had: its abscissae are configured + latency.
    for (x, *_), run in zip(c.evaluations, result.runs[1:], strict=True):
        assert x == pytest.approx(run.delay + run.as_run.extra, abs=1e-15)
    # The interval's coverage is checked over many seeds in test_noisy_search; here, one seed,
    # the root lies within 1.5 half-widths (about 3 standard errors: 0.3 % to fail by chance)
    # of the truth.
    assert abs(c.root - synthetic) <= 1.5 * c.halfwidth
    used = [result.runs[i + 1].as_run.extra for i in c.runs_used]
    assert result.latency == pytest.approx(statistics.fmean(used), rel=1e-12)
    # The prediction is τ*_h(h̄) moved by the replayed timing: −mean effect / the line's slope.
    assert result.predicted_mean_timing == TAU_H
    assert len(result.replays) == len(c.runs_used)
    shift, shift_se = result.timing_shift
    assert shift == pytest.approx(-TIMING_EFFECT / c.slope, rel=1e-12)
    assert shift_se == pytest.approx(0.0, abs=1e-12)  # the same effect in every run
    assert result.predicted_loop == pytest.approx(TAU_H + shift, abs=1e-15)
    assert result.predicted_as_run == pytest.approx(result.predicted_loop - result.latency)
    assert result.prediction_inside == (c.ci_low <= result.predicted_loop <= c.ci_high)
    assert result.mean_timing_inside == (c.ci_low <= TAU_H <= c.ci_high)
    # What the model on the timing leaves out: the runs' own noise about it, NOISE/β/√n.
    residual, residual_se = result.model_residual_shift
    assert abs(residual) <= 4 * residual_se
    assert residual_se == pytest.approx(NOISE / c.slope / math.sqrt(len(c.runs_used)), rel=0.5)
    d = result.as_dict()
    assert d["tau_loop_observed_ci"] == [c.ci_low, c.ci_high]
    assert d["relative_halfwidth"] == pytest.approx(c.halfwidth / TAU_H)
    # The configured onset is the loop's less the latency, its interval wider by the
    # latency's standard error on each side.
    lo, hi = d["tau_observed_ci"]
    assert d["tau_observed"] == pytest.approx(c.root - result.latency, abs=1e-15)
    assert lo < c.ci_low - result.latency
    assert hi > c.ci_high - result.latency
    se = statistics.stdev(used) / math.sqrt(len(used))
    assert d["tau_observed"] - lo == pytest.approx(
        math.hypot(c.root - c.ci_low, c.quantile * se), rel=1e-12
    )
    assert math.isfinite(d["omega_observed"])


def _wall_like_run(truth: float, rng: np.random.Generator, noise: float):
    """A synthetic run with what wall runs show beside their noise.

    As in the module docstring of wall_onset: σ(τ) curved (σ''/2 = −2300 1/s³), latencies
    with Student-t(3) tails, and one run in ten a failed fit (σ_se ≥ 1 1/s).
    """

    def run(settings, delay, folder):
        extra = LATENCY + 0.15e-3 * rng.standard_t(3) / math.sqrt(3)
        u = delay + extra - truth
        sigma = SLOPE * u - 2300.0 * u * u + rng.normal(0.0, noise)
        se = 5.0 if rng.random() < 0.1 else 0.05
        fit = ModeFit(sigma, 18.9, 1.0, 0.0, 0.99, 2, 1.0, 4.0, True, "", se, 0.05)
        as_run = SimpleNamespace(total=object(), window_start_ns=0, to_dict=dict, extra=extra)
        return RunOutcome(delay, str(folder), fit, None, extra, 0.0, None,
                          np.zeros(1), np.zeros(1), as_run)  # fmt: skip

    return run


@pytest.mark.parametrize("noise", [0.008, 0.02])
def test_the_interval_covers_the_root_in_repeated_onsets(monkeypatch, tmp_path, noise):
    # 200 onsets of the synthetic loop at the two ends of the scatter measured about the
    # quadratic (0.006–0.02 1/s rms). Each stops at its minimum of runs, its half-width far
    # below the 1 % target, so the stop does not select the lucky searches. Binomial spread
    # of the count at 95 %: 1.5 % over 200, so 90–99 % is more than 2.5 of it each way.
    monkeypatch.setattr(wall_onset, "predict_as_run", _predict)
    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(200):
        truth = TAU_H + rng.normal(0.0, 0.3e-3)
        monkeypatch.setattr(wall_onset, "run_at_delay", _wall_like_run(truth, rng, noise))
        c = wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=40, target=0.01).crossing
        hits += c.bounded and c.ci_low <= truth <= c.ci_high
        assert len(c.runs_used) >= wall_onset._MIN_RUNS
    assert 0.90 <= hits / 200 <= 0.99, hits


def test_runs_are_configured_for_the_latency_so_far(synthetic, tmp_path):
    result = wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=8, target=0.01)
    runs = result.runs
    # The first batch asks for the loop delays τ*_h ∓ 3 % about the pilot's prediction
    # (τ*_h here); the pilot's latency is the only one known then.
    pilot = runs[0].as_run.extra
    assert runs[1].delay == pytest.approx(0.97 * TAU_H - pilot, abs=1e-15)
    assert runs[2].delay == pytest.approx(1.03 * TAU_H - pilot, abs=1e-15)
    # Later runs are configured with the median latency of the fitted runs before them.
    x = [e[0] for e in result.crossing.evaluations]
    assert x[0] == pytest.approx(runs[1].delay + runs[1].as_run.extra, abs=1e-15)
    assert len(x) == len(runs) - 1 == 7


def test_disturbed_runs_do_not_move_the_design(monkeypatch, tmp_path):
    # A disturbed host: three runs in five get 5 ms of extra latency and fail their fit, as
    # runs with hundreds of missed ticks do. Were they counted in the latency that each run
    # is configured for, the fitted runs would land about 4 ms below the delay asked for, all
    # on one side of the root; configured for the fitted runs' latency, they straddle it.
    truth = TAU_H + 0.1e-3
    base = _fake_run(truth, np.random.default_rng(5))
    count = iter(range(10_000))

    def run(settings, delay, folder):
        out = base(settings, delay, folder)
        if next(count) % 5 in (1, 2, 4):
            extra = 5e-3
            out.as_run = SimpleNamespace(**{**vars(out.as_run), "extra": extra})
            out = replace(out, latency_extra_s=extra)
            out.fit = replace(out.fit, sigma=0.5, sigma_se=30.0)
        return out

    monkeypatch.setattr(wall_onset, "run_at_delay", run)
    monkeypatch.setattr(wall_onset, "predict_as_run", _predict)
    result = wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=40, target=0.01)
    c = result.crossing
    x = np.array([c.evaluations[i][0] for i in c.runs_used])
    # The design spreads the runs by about 2 % of τ*_h (0.9 ms) about the root.
    assert (x < truth).any(), (x - truth) * 1e3
    assert (x > truth).any(), (x - truth) * 1e3
    assert abs(np.median(x) - truth) < 0.5e-3, (x - truth) * 1e3


def test_runs_are_weighted_equally_and_failed_fits_left_out(monkeypatch, tmp_path):
    truth = TAU_H + 0.1e-3
    base = _fake_run(truth, np.random.default_rng(11))
    count = iter(range(10_000))

    def run(settings, delay, folder):
        out = base(settings, delay, folder)
        if next(count) % 5 == 3:  # every fifth run a failed fit: σ far off, se ≥ 1 1/s
            out.fit = replace(out.fit, sigma=out.fit.sigma + 5.0, sigma_se=30.0)
        return out

    monkeypatch.setattr(wall_onset, "run_at_delay", run)
    monkeypatch.setattr(wall_onset, "predict_as_run", _predict)
    result = wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=40, target=0.01)
    c = result.crossing
    failed = [i for i, r in enumerate(result.runs[1:]) if r.fit.sigma_se >= 1.0]
    assert failed
    assert not set(failed) & set(c.runs_used)
    assert all(math.isnan(c.evaluations[i][1]) for i in failed)
    # The others reach the search with no se of their own: it estimates their scatter, about
    # NOISE (0.02 1/s; ±50 % is over 2 standard errors of s for the 12 or more runs in the
    # window).
    assert all(c.evaluations[i][2] == 0.0 for i in c.runs_used)
    assert 0.5 * NOISE < c.s_extra < 1.5 * NOISE
    assert abs(c.root - truth) <= 1.5 * c.halfwidth
    assert len(c.runs_used) >= wall_onset._MIN_RUNS


def test_a_rejected_fit_is_kept_and_not_run_again(monkeypatch, tmp_path):
    base = _fake_run(TAU_H + 0.1e-3, np.random.default_rng(9))
    calls = iter(range(10_000))

    def run(settings, delay, folder):
        out = base(settings, delay, folder)
        if next(calls) == 4:
            out.fit = replace(out.fit, accepted=False, sigma=math.nan, sigma_se=math.nan)
        return out

    monkeypatch.setattr(wall_onset, "run_at_delay", run)
    monkeypatch.setattr(wall_onset, "predict_as_run", _predict)
    result = wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=8, target=0.01)
    # One run per evaluation, the rejected one included (evaluation 3 is run 4), not fitted.
    assert len(result.runs) == 8
    assert not result.runs[4].fit.accepted
    assert math.isnan(result.crossing.evaluations[3][1])
    assert 3 not in result.crossing.runs_used


def test_a_run_that_fails_to_run_is_started_again_once(monkeypatch, tmp_path):
    base = _fake_run(TAU_H + 0.1e-3, np.random.default_rng(5))
    calls = iter(range(10_000))

    def run(settings, delay, folder):
        k = next(calls)
        if k == 3:
            raise RuntimeError("the controller did not take the set-point 10 rad/s within 10 s")
        return base(settings, delay, folder)

    monkeypatch.setattr(wall_onset, "run_at_delay", run)
    monkeypatch.setattr(wall_onset, "predict_as_run", _predict)
    result = wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=8, target=0.01)
    assert len(result.runs) == 8
    (event,) = result.as_dict()["restarted_runs"]
    assert "set-point" in event["error"]
    # The failed attempt's folder is not one of the runs kept (the fake's mcap is its folder).
    assert event["folder"] not in {r.mcap for r in result.runs}


def test_a_run_that_fails_twice_aborts_the_onset(monkeypatch, tmp_path):
    def run(settings, delay, folder):
        raise RuntimeError("feedback exited during the run")

    monkeypatch.setattr(wall_onset, "run_at_delay", run)
    with pytest.raises(RuntimeError, match="feedback exited"):
        wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=8, target=0.01)


def test_lockstep_settings_are_refused(tmp_path):
    with pytest.raises(OnsetError, match="wall"):
        wall_onset.find_wall_onset(replace(SETTINGS, time_mode="lockstep"), tmp_path)


def test_a_tiny_budget_is_refused(tmp_path):
    with pytest.raises(OnsetError, match="at least 6"):
        wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=3)
