"""The main job end to end: ``ncs-testbed onset`` in lockstep, as the README's first command.

Real node processes over DDS, every run recorded; the observed onset must match the exact
sampled-data margin τ*_h of the loop as run to 0.05 %, and its frequency the crossing frequency
ω_c of document 000 to 0.5 % (the issue's tolerances). In lockstep the recordings are
noise-free and deterministic, so the mode fit resolves σ to about 1e-6 1/s, which puts τ_obs
within about 1e-8 s of the true crossing: the tolerances have a wide margin, but a loop that ran
the wrong timing (a delay rounded to the 1 ms grid, a command applied one sample late) moves the
onset by 0.5–2 % and fails them.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ncs_testbed.experiments.quality_runs import STEADY, model_speed
from ncs_testbed.experiments.response import DEFAULT_TAIL
from ncs_testbed.experiments.runner import RunSettings
from ncs_testbed.recording.arrays import load

pytestmark = pytest.mark.integration

EXE = str(Path(sys.executable).parent / "ncs-testbed")


def test_lockstep_onset_matches_tau_star_h(tmp_path):
    out = tmp_path / "onset"
    done = subprocess.run(
        [EXE, "onset", "--json", "--out", str(out)],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    d = json.loads(done.stdout)
    assert d["time_mode"] == "lockstep"
    assert d["sample_period"] == 1e-3
    assert d["integrator"] == "backward"
    assert d["converged"]
    assert abs(d["tau_observed"] - d["tau_star_sampled"]) <= 5e-4 * d["tau_star_sampled"]
    assert abs(d["omega_observed"] - d["omega_c"]) <= 5e-3 * d["omega_c"]
    # The references themselves, to one unit of the last digit given: document 000 §4.1's
    # τ* and ω_c (0.04713 s and 18.944 rad/s; 0.047123 s with the physical constants), and τ*_h
    # at h = 1 ms, backward PI (ncs_testbed.margins.sampled).
    assert d["tau_star"] == pytest.approx(0.047123, abs=1e-6)
    assert d["omega_c"] == pytest.approx(18.944, abs=1e-3)
    assert d["tau_star_sampled"] == pytest.approx(0.046556, abs=1e-6)
    # A bracket of opposite signs around the answer, from real runs.
    lo, hi = d["bracket"]
    assert lo <= d["tau_observed"] <= hi
    sigmas = {round(r["delay"] * 1e9): r["sigma"] for r in d["runs"]}  # delays are whole ns
    assert sigmas[round(lo * 1e9)] < 0 < sigmas[round(hi * 1e9)]
    # Every run is a readable recording of the loop.
    for r in d["runs"]:
        rec = load(r["mcap"], ["/motor/state"])
        assert rec.report.complete
        assert len(rec.topics["/motor/state"]) > 3000
    # The quality figure's runs end one judging tail after the loop's model is steady to 0.1 %
    # of the step. In lockstep the model is the loop (the nodes' own cores, each command
    # applied exactly τ after its sample), so every such recording equals the model's
    # response sample for sample, bit for bit (a command applied one sample late moves the
    # speed by about 0.1 rad/s). None of them had to be made again at the full length: 2
    # search runs and 7 figure runs, 9 recordings in all.
    shortened = [r for r in d["extra_runs"] if r["duration"] < d["duration"]]
    assert len(shortened) == 4  # 0.1, 0.3, 0.5 and 0.7·τ_obs for this loop
    assert len(list((out / "runs").iterdir())) == 9
    for r in shortened:
        state = load(r["mcap"], ["/motor/state"]).topics["/motor/state"]
        speed = state.fields["velocity"]
        settings = replace(RunSettings(), duration=r["duration"])
        t, model = model_speed(settings, r["delay"])
        assert len(speed) == len(model)
        assert np.array_equal(speed, model)
        assert np.array_equal(state.stamp_ns, np.round(t * 1e9).astype(np.int64))
        # Steady over the whole judging tail (step_quality's: every sample from 0.5 s before
        # the last one on).
        tail = t >= t[-1] - DEFAULT_TAIL
        assert np.all(np.abs(speed[tail] - settings.setpoint) <= STEADY * settings.setpoint)
    # The report and its figures.
    for name in ("report.md", "onset.json", "three_delays.png", "sigma.png", "quality.png"):
        assert (out / name).is_file(), name
    assert "τ*_h" in (out / "report.md").read_text()


@pytest.mark.slow
def test_wall_onset_interval_holds_the_prediction_as_run(tmp_path):
    """Real time, the full search: the onset ± its 95 % interval, and the loop as it ran.

    The prediction for the loop as it ran (τ*_h at its mean sample interval, moved by the
    replay of its recorded timing) must lie in the
    interval on the loop delay at the onset (configured + measured latency), and the interval
    must be bounded. A correct 95 %
    interval misses a true value 1 time in 20, so this test alone can fail by chance at that
    rate; the repeated measurement is in benchmarks/bench_wall_onset.py. Slow (a few minutes of
    real time): run with ``-m slow``.
    """
    done = subprocess.run(
        [EXE, "onset", "--time-mode", "wall", "--json", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=1200, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    d = json.loads(done.stdout)
    assert d["time_mode"] == "wall"
    assert d["latency_extra_s"] > 0  # the middleware adds, never subtracts
    lo, hi = d["tau_loop_observed_ci"]
    assert lo is not None
    assert hi is not None
    assert lo <= d["predicted_loop"] <= hi
    assert d["prediction_inside"]
