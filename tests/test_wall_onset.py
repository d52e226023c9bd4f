"""The wall-mode onset's orchestration, on a synthetic loop (no processes): pilot, search, result.

``run_at_delay`` is replaced by a synthetic σ(τ) = β·(τ − τ₀) with Gaussian noise of known
size, and ``predict_as_run`` by a constant prediction, so that the assembly can be checked
exactly: the pilot goes first at 0.98·τ*_h, the search starts from the pilot's prediction,
every run is kept, and the interval and the as-run prediction are reported consistently.
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from ncs_testbed.experiments import wall_onset
from ncs_testbed.experiments.modefit import ModeFit
from ncs_testbed.experiments.onset import OnsetError, predictions
from ncs_testbed.experiments.runner import RunOutcome, RunSettings

SETTINGS = RunSettings(kp=0.3, ki=1.0, motor="ayasun", rate_hz=1000.0, time_mode="wall")
TAU_H = predictions(SETTINGS)["tau_star_sampled"]
# Per-run noise and slope as measured in wall mode near the default loop's onset.
NOISE, SLOPE = 0.2, 140.0  # 1/s, and 1/s per s (0.14 1/s per ms)


def _fake_run(truth: float, rng: np.random.Generator):
    def run(settings, delay, folder):
        sigma = SLOPE * (delay - truth) + rng.normal(0.0, NOISE)
        fit = ModeFit(sigma, 18.9, 1.0, 0.0, 0.99, 2, 1.0, 4.0, True, "", NOISE, 0.05)
        as_run = SimpleNamespace(total=object(), window_start_ns=0, to_dict=dict)
        return RunOutcome(delay, str(folder), fit, None, 1e-3, 0.0, None,
                          np.zeros(1), np.zeros(1), as_run)  # fmt: skip

    return run


def _prediction(value: float):
    def predict(motor, kp, ki, integrator, as_run):
        return SimpleNamespace(
            predicted_onset_s=value, h_effective_s=1e-3, latency_extra_mean_s=1e-3,
            tau_star_h_effective_s=TAU_H, left_out=(),
        )  # fmt: skip

    return predict


@pytest.fixture
def synthetic(monkeypatch):
    truth = TAU_H - 1e-3
    monkeypatch.setattr(wall_onset, "run_at_delay", _fake_run(truth, np.random.default_rng(7)))
    monkeypatch.setattr(wall_onset, "predict_as_run", _prediction(truth))
    return truth


def test_pilot_search_and_result(synthetic, tmp_path):
    result = wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=40, target=0.01)
    c = result.crossing
    # The pilot first, then the search's runs: all kept, none beyond the budget.
    assert result.runs[0].delay == pytest.approx(0.98 * TAU_H, abs=1e-9)
    assert len(result.runs) == 1 + len(c.evaluations) <= 40
    assert c.bounded
    # The interval's coverage is checked over many seeds in test_noisy_search; here, one seed,
    # the root lies within 1.5 half-widths (about 3 standard errors: 0.3 % to fail by chance)
    # of the truth, and the constant prediction is the truth.
    assert abs(c.root - synthetic) <= 1.5 * c.halfwidth
    assert result.predicted_as_run == synthetic
    assert result.prediction_inside == (c.ci_low <= synthetic <= c.ci_high)
    d = result.as_dict()
    assert d["tau_observed_ci"] == [c.ci_low, c.ci_high]
    assert d["relative_halfwidth"] == pytest.approx(c.halfwidth / TAU_H)
    assert math.isfinite(d["omega_observed"])


def test_lockstep_settings_are_refused(tmp_path):
    with pytest.raises(OnsetError, match="wall"):
        wall_onset.find_wall_onset(replace(SETTINGS, time_mode="lockstep"), tmp_path)


def test_a_tiny_budget_is_refused(tmp_path):
    with pytest.raises(OnsetError, match="at least 6"):
        wall_onset.find_wall_onset(SETTINGS, tmp_path, budget_runs=3)
