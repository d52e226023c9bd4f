"""A short wall-mode onset: the whole measurement chain on real middleware, in a minute.

Six real-time runs (the latency pilot and five near the predicted onset) give the onset, in
the loop delay each run had and in the configured delay, with 95 % intervals, the loop as it
ran and its prediction, and the report. The interval of so few runs
is wide, and its check here is made safe on purpose: the test asserts only what holds with
overwhelming probability when the chain is right,

- the interval contains τ_loop, and the prediction τ*_h(h̄) and τ_loop are within 10 % of
  τ*_h of each other (the configured onset is τ_loop less the measured latency): with five
  runs the root's standard error is about 1–2 ms (2–4 % of τ*_h), so an honest 10 % miss is
  more than 2.5 standard errors beyond any offset seen between prediction and observation on
  this machine (at most 3.5 ms, 7.5 %), while a broken chain (a wrong delay, a σ of the wrong
  sign, a latency that is not added) moves it by far more;
- the measured latency is positive and below 20 ms (a run that ran its loop at all).

The statistical claim itself (coverage, half-width) is measured in
benchmarks/bench_wall_onset.py and asserted in the slow test of test_onset.py.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

EXE = str(Path(sys.executable).parent / "ncs-testbed")


def test_short_wall_onset(tmp_path):
    out = tmp_path / "wall"
    done = subprocess.run(
        [EXE, "onset", "--time-mode", "wall", "--max-runs", "6", "--json", "--out", str(out)],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    d = json.loads(done.stdout)
    tau_h = d["tau_star_sampled"]
    assert len(d["runs"]) >= 6
    assert d["stopped_by"] == "budget"
    assert 0.0 < d["latency_extra_s"] < 0.02
    for key in ("tau_loop_observed", "tau_observed"):
        lo, hi = d[f"{key}_ci"]
        if lo is not None and hi is not None:
            assert lo <= d[key] <= hi
    assert abs(d["tau_loop_observed"] - d["predicted_loop"]) <= 0.1 * tau_h
    assert d["tau_observed"] == pytest.approx(
        d["tau_loop_observed"] - d["latency_extra_s"], abs=1e-12
    )
    assert math.isfinite(d["omega_observed"])
    assert abs(d["omega_observed"] - d["omega_sampled"]) <= 0.1 * d["omega_sampled"]
    for name in ("report.md", "onset.json", "sigma_vs_tau.png", "latency.png",
                 "sample_interval.png"):  # fmt: skip
        assert (out / name).is_file(), name
