"""The structure onset end to end: ``ncs-testbed onset --system structure`` in lockstep.

Real node processes over DDS (plant, controller, the sensor channel's relay, the command relay,
recorder, time owner), every run recorded. Document 001 Ex. 6.1 on the damped frame (force and
sensor on storey 4, velocity feedback, T4 = 0.018 s) at h = 1 ms: the observed μ_obs must be
within 0.1 % of the exact sampled-data margin μ*_h of the loop as run, and η_obs within 0.5 % of
its crossing frequency η_h. Lockstep recordings are noise-free, so the joint modal fit resolves
σ to about 1e-8 1/s and μ_obs lands within about 1e-9 of μ*_h: the tolerances have a wide
margin, but a command applied one sample late or a delay rounded to the grid moves the onset by
several % (μ* falls by about 8300 per s of delay here) and fails them. Short runs (2 s) and a
looser search tolerance keep this in the CI budget; the full runs are in docs/results/structure.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ncs_testbed.recording.arrays import load

pytestmark = pytest.mark.integration

EXE = str(Path(sys.executable).parent / "ncs-testbed")


def test_the_gain_onset_of_example_6_1_matches_mu_star_h(tmp_path):
    out = tmp_path / "onset"
    done = subprocess.run(
        [EXE, "onset", "--system", "structure", "--actuator", "4", "--sensor", "4:1:0.018",
         "--K1", "1", "--duration", "2", "--rtol", "1e-4", "--max-runs", "8", "--no-figures",
         "--json", "--out", str(out)],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    d = json.loads(done.stdout)
    p = d["predictions"]
    assert d["over"] == "mu"
    assert d["search"]["converged"]
    assert abs(d["value"] - p["mu_star_sampled"]) <= 1e-3 * p["mu_star_sampled"]
    assert abs(d["omega"] - p["eta_sampled"]) <= 5e-3 * p["eta_sampled"]
    # The references: μ*_h at h = 1 ms (ncs_testbed.margins.structure.sampled_margin), μ* of the
    # damped frame (gain_margin), and the paper's eq. 33 bound of the undamped frame, document
    # 001 Ex. 6.1 / Fig. 3: 37.9 at 87.27 rad/s.
    assert p["mu_star_sampled"] == pytest.approx(38.8874, abs=1e-4)
    assert p["mu_star"] == pytest.approx(42.9504, abs=1e-4)
    assert p["paper_bound"] == pytest.approx(37.9, abs=0.05)
    assert "eq. 33" in p["paper_bound_label"]
    # A bracket of opposite signs around the answer, from real runs.
    lo, hi = d["search"]["bracket"]
    assert lo <= d["value"] <= hi
    sigma = {r["p"]: r["sigma"] for r in d["search"]["runs"]}
    assert sigma[lo] < 0 < sigma[hi]
    # Every run is a readable recording of the loop: 2 s at 1 kHz, both ends.
    for r in d["runs"]:
        rec = load(r["mcap"], ["/structure/state"])
        assert rec.report.complete
        assert len(rec.topics["/structure/state"]) == 2001
    for name in ("report.md", "onset.json", "runs.csv"):
        assert (out / name).is_file(), name
