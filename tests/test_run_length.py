"""The run length of an exact record: the onset resolved over the grids, by the loop's model.

A lockstep recording with constant delays and no loss equals the loop's exact model sample
for sample (``tests/integration/test_onset.py``), so the search can be run here on the
model's speed, through the real search (:func:`ncs_testbed.experiments.onset.find_onset`)
and the runner's own mode fit, with no ROS. The exact rule (fit from two periods of the
onset mode, six of them after that for a sweep point) must find every point's onset as a run
of the real loop would: in the two runs of the confirming pair, within 1e-7 of τ*_h. The
worst over every point of the two grids (this search, run once on all of them, with the
floors and without) is 2.1e-9 (paper; its real sweep gave 2.1e-9 too) and 4.6e-9 (lab
motors) either way. The tolerance leaves a factor of 20, and fails a fit that takes in the
step's transient: from the step on, Kp = 0.1, Ki = 0.1 (the first point here) comes out
2.3e-6 off. (The window's length matters far less on a noise-free record: two periods of it
still give 3.1e-9.)
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import ncs_testbed.experiments.onset as onset
from ncs_testbed.experiments.grid import load_points
from ncs_testbed.experiments.modefit import fit_dominant_mode
from ncs_testbed.experiments.onset import predictions, with_duration
from ncs_testbed.experiments.quality_runs import model_speed, quality_run_length
from ncs_testbed.experiments.response import step_quality
from ncs_testbed.experiments.runner import RunOutcome, RunSettings, split_delay_ns

ROOT = Path(__file__).resolve().parents[1]
# Every fifth point of the paper grid (document 000's Table: Kp 0.1–0.9, Ki 0.1–3.0), and
# every third of the lab-motor grid (document 003's 12 motors at three gain pairs).
POINTS = load_points("paper")[::5] + load_points(str(ROOT / "config/grids/lab_motors.yaml"))[::3]


def _model_run(settings: RunSettings, delay: float, folder: Path) -> RunOutcome:
    """A run as :func:`ncs_testbed.experiments.runner.run_at_delay` measures it, on the model."""
    t, y = model_speed(settings, delay)
    saturated = np.abs(y) >= 0.9 * settings.omega_trip
    fit = fit_dominant_mode(
        t, y, t_start=settings.fit_start, saturated=saturated, omega_band=settings.omega_band
    )
    quality = step_quality(t, y, reference=settings.setpoint)
    b, f = split_delay_ns(delay)
    return RunOutcome(
        (b + f) * 1e-9, "", fit, quality, None, 0.0, None, t, y, None, settings.duration
    )


@pytest.mark.parametrize("point", POINTS, ids=lambda p: p.key)
def test_the_exact_rule_resolves_every_onset(point, monkeypatch, tmp_path):
    monkeypatch.setattr(onset, "run_at_delay", _model_run)
    settings = point.settings(RunSettings())
    pred = predictions(settings)
    settings = with_duration(settings, pred["omega_sampled"], periods=6)  # as a sweep point
    period = 2 * np.pi / pred["omega_sampled"]
    assert settings.fit_start == pytest.approx(2 * period)
    assert settings.duration == pytest.approx(8 * period)
    result = onset.find_onset(settings, tmp_path, workers=1, rtol=1e-4, extras=False, reuse=False)
    tau_h = pred["tau_star_sampled"]
    assert result.crossing.converged
    assert len(result.runs) == 2
    assert abs(result.tau_observed - tau_h) <= 1e-7 * tau_h


def test_records_that_are_not_exact_keep_the_floors():
    # Wall mode, random delays and loss: the fit starts at 1 s at the earliest, and a run
    # lasts 3 s at least (default_duration's own floors: tests/test_onset_offline.py).
    omega = 100.0
    base = RunSettings()
    for other in (
        replace(base, time_mode="wall"),
        replace(base, delay_model="uniform", jitter=1e-3),
        replace(base, loss_model="bernoulli", loss_p=0.01),
    ):
        s = with_duration(other, omega, periods=6)
        assert (s.duration, s.fit_start) == (3.0, 1.0)
    s = with_duration(base, omega, periods=6)
    assert s.fit_start == pytest.approx(2 * 2 * np.pi / omega)
    assert s.duration == pytest.approx(8 * 2 * np.pi / omega)


def test_a_quality_run_shorter_than_the_fit_start_is_measured(monkeypatch, tmp_path):
    # A well-damped response can settle before two periods of a slow onset mode: here the
    # fit would start at 2 s and the run at 0.1·τ*_h ends at 1.6 s. Its mode fit (for the
    # record only) then starts within the run instead of failing on an empty window.
    monkeypatch.setattr(onset, "run_at_delay", _model_run)
    base = RunSettings()
    pred = predictions(base)
    settings = replace(with_duration(base, pred["omega_sampled"]), fit_start=2.0, duration=6.0)
    tau_h = pred["tau_star_sampled"]
    assert quality_run_length(settings, 0.1 * tau_h) < settings.fit_start
    result = onset.find_onset(settings, tmp_path, workers=1, rtol=1e-5, reuse=False)
    short = [r for r in result.extra_runs if r.duration < settings.fit_start]
    assert short
    for r in short:
        assert r.quality.settled
        assert r.fit.t_start < r.duration
