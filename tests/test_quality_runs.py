"""The quality runs' length: steady to 0.1 % of the step by the loop's model, then one tail."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import ncs_testbed.experiments.onset as onset
from ncs_testbed.experiments.modefit import fit_dominant_mode
from ncs_testbed.experiments.onset import QUALITY_DELAYS, predictions, with_duration
from ncs_testbed.experiments.quality_runs import STEADY, model_speed, quality_run_length
from ncs_testbed.experiments.response import DEFAULT_TAIL, StepQuality, step_quality
from ncs_testbed.experiments.runner import RunOutcome, RunSettings

# The reference loop as the main job runs it: Kp = 0.3, Ki = 1.0, ayasun, h = 1 ms, backward,
# each run twelve periods of the onset mode long (3.98 s).
PRED = predictions(RunSettings())
SETTINGS = with_duration(RunSettings(), PRED["omega_sampled"])
TAU_H = PRED["tau_star_sampled"]


def _model_quality(settings: RunSettings, delay: float) -> StepQuality:
    """The quality measures of the model's response (what the recorded run gives)."""
    return step_quality(*model_speed(settings, delay), reference=settings.setpoint)


@pytest.mark.parametrize("fraction", [0.1, 0.3, 0.5, 0.7])
def test_a_well_damped_run_ends_one_tail_after_it_is_steady(fraction):
    delay = fraction * TAU_H
    length = quality_run_length(SETTINGS, delay)
    assert length < SETTINGS.duration
    t, y = model_speed(SETTINGS, delay)
    off = np.abs(y - SETTINGS.setpoint) > STEADY * SETTINGS.setpoint
    steady_from = length - DEFAULT_TAIL
    # Steady from there on, and not one sample (1 ms) earlier: the shortest such record.
    assert not off[t >= steady_from - 1e-12].any()
    assert off[np.searchsorted(t, steady_from - 1e-12) - 1]
    # The record that long has settled, and its measures are those of the full record but
    # for the final value, which is resolved to STEADY of the step (0.01 rad/s here).
    short = _model_quality(replace(SETTINGS, duration=length), delay)
    full = _model_quality(SETTINGS, delay)
    assert short.settled
    assert full.settled
    assert short.settling_time == full.settling_time
    assert short.peak_time == full.peak_time
    assert abs(short.steady_state_error - full.steady_state_error) <= STEADY * SETTINGS.setpoint
    # Overshoot 100·(y_peak − y_f)/y_f (from rest): a final value moved by δ moves it by
    # 100·δ·y_peak/y_f² to first order, at most 100·STEADY·(1 + overshoot/100) for
    # |δ| <= STEADY·y_f; 5 % more for the second-order term (δ/y_f <= 1e-3).
    bound = 100 * STEADY * (1 + full.overshoot / 100) * 1.05
    assert abs(short.overshoot - full.overshoot) <= bound


def test_the_model_settles_as_the_recorded_runs_did():
    # Settling times that the reference loop's recorded lockstep runs at 0.1, 0.3 and 0.5·τ*_h
    # gave (ncs-testbed onset, the report's quality runs, 2026-12-24): 0.325, 0.504 and
    # 0.794 s. A change of the model (or of the cores it shares with the nodes) that moved the
    # settling shows here; that the model equals the recordings is tests/integration/
    # test_onset.py's check.
    got = [_model_quality(SETTINGS, f * TAU_H).settling_time for f in (0.1, 0.3, 0.5)]
    assert got == pytest.approx([0.325, 0.504, 0.794], abs=1e-3)


def test_runs_the_model_does_not_describe_keep_the_full_length():
    delay = 0.1 * TAU_H
    for other in (
        replace(SETTINGS, time_mode="wall"),
        replace(SETTINGS, delay_model="uniform", jitter=1e-3),
        replace(SETTINGS, loss_model="bernoulli", loss_p=0.01),
    ):
        assert model_speed(other, delay) is None
        assert quality_run_length(other, delay) == other.duration
    # Near the onset the response is not steady before the end: the full length.
    assert quality_run_length(SETTINGS, 0.9 * TAU_H) == SETTINGS.duration
    assert quality_run_length(SETTINGS, 1.1 * TAU_H) == SETTINGS.duration


def _outcome(settings: RunSettings, delay: float, settle: bool) -> RunOutcome:
    t = np.arange(0.0, settings.duration, 1e-3)
    y = 10 - 10 * np.exp(-8 * t) * np.cos(20 * t)
    if not settle:
        y = y + 0.5 * np.sin(20 * t)  # still oscillating beyond the band
    fit = fit_dominant_mode(t, y, t_start=min(1.0, t[-1] / 2))
    q = step_quality(t, y, reference=10.0)
    return RunOutcome(delay, "/x/run.mcap", fit, q, None, 1.0, 4.0, t, y, None, settings.duration)


@pytest.mark.parametrize("recorded_settles", [True, False])
def test_a_shortened_run_that_has_not_settled_is_run_again_in_full(
    tmp_path, monkeypatch, recorded_settles
):
    lengths: list[tuple[float, float]] = []

    def fake(settings, delay, folder: Path):
        lengths.append((delay, settings.duration))
        if abs(delay - TAU_H) < 1e-3 * TAU_H:  # the search: a crossing at τ*_h
            return _with_sigma(_outcome(settings, delay, settle=False), delay)
        settles = recorded_settles or settings.duration == SETTINGS.duration
        return _outcome(settings, delay, settle=settles)

    monkeypatch.setattr(onset, "run_at_delay", fake)
    result = onset.find_onset(SETTINGS, tmp_path, workers=1, max_runs=4)
    quality = {round(d * 1e9): [] for d in (f * result.tau_observed for f in QUALITY_DELAYS)}
    for delay, length in lengths:
        if round(delay * 1e9) in quality:
            quality[round(delay * 1e9)].append(length)
    for fraction, got in zip(QUALITY_DELAYS, quality.values(), strict=True):
        expected = quality_run_length(SETTINGS, fraction * result.tau_observed)
        if expected == SETTINGS.duration:
            assert got == [SETTINGS.duration]
        elif recorded_settles:
            assert got == [expected]
        else:
            assert got == [expected, SETTINGS.duration]
    shortened = [r for r in result.extra_runs if r.duration < SETTINGS.duration]
    assert bool(shortened) == recorded_settles
    assert all(r.quality.settled for r in result.extra_runs[2:] if r.duration < SETTINGS.duration)


def _with_sigma(self: RunOutcome, delay: float) -> RunOutcome:
    """The outcome with the fitted σ of a loop whose onset is τ*_h (80 1/s per s of delay)."""
    fit = replace(self.fit, sigma=80.0 * (delay - TAU_H), accepted=True)
    return replace(self, fit=fit)
