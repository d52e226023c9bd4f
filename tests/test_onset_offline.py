"""The onset's pieces that need no ROS: predictions, delay split, grid, reports, CLI refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ncs_testbed.cli import main
from ncs_testbed.experiments.modefit import fit_dominant_mode
from ncs_testbed.experiments.onset import (
    THREE_DELAYS,
    OnsetResult,
    default_duration,
    predictions,
)
from ncs_testbed.experiments.report import write_onset_report, write_sweep_report
from ncs_testbed.experiments.response import step_quality
from ncs_testbed.experiments.runner import RunOutcome, RunSettings, split_delay_ns
from ncs_testbed.experiments.search import ZeroCrossing
from ncs_testbed.experiments.sweep import COLUMNS, load_grid, point_key
from ncs_testbed.margins.paper import PAPER_ONSET


def test_predictions_of_the_reference_loop():
    p = predictions(RunSettings())
    # Document 000 §4.1: τ* = 0.04713 s, ω_c = 18.944 rad/s (physical constants: 0.047123).
    assert p["tau_star"] == pytest.approx(0.047123, abs=1e-6)
    assert p["omega_c"] == pytest.approx(18.944, abs=1e-3)
    # ncs_testbed.margins.sampled at h = 1 ms, backward form: 0.046556 s (docs/theory.md).
    assert p["tau_star_sampled"] == pytest.approx(0.046556, abs=1e-6)


def test_three_delays_are_document_000_figures_5_and_6():
    # §4.2: Fig. 5 at 0.046 s and Fig. 6 at 0.048 s, for τ* = 0.04713 s.
    assert [f * PAPER_ONSET["tau_star"] for f in THREE_DELAYS] == pytest.approx([0.046, 0.048])


@pytest.mark.parametrize("tau", [0.0, 1e-9, 0.046556356, 0.0470219185, 1.0])
def test_delay_split_is_exact_in_the_sum(tau):
    b, f = split_delay_ns(tau)
    assert b + f == round(tau * 1e9)
    assert abs(b - f) <= 1
    # And survives the trip through the relays' float parameter (seconds, rounded back to ns).
    assert round(b * 1e-9 * 1e9) + round(f * 1e-9 * 1e9) == round(tau * 1e9)


def test_run_settings_build_the_loop_spec(tmp_path):
    spec = RunSettings(kp=0.5, ki=2.0).spec(0.0305, tmp_path / "r.mcap")
    spec.validate()
    assert spec.lockstep
    assert spec.kp == 0.5
    assert spec.feedback.delay + spec.feedforward.delay == pytest.approx(0.0305, abs=1e-12)


def test_default_duration_covers_the_periods():
    duration, start = default_duration(18.944, periods=10)
    assert start == 1.0
    assert duration == pytest.approx(1.0 + 10 * 2 * np.pi / 18.944)
    assert default_duration(100.0, periods=6) == (3.0, 1.0)  # the 3 s floor
    # An exact (lockstep, constant-delay, loss-free) record: from two periods, no floors.
    period = 2 * np.pi / 18.944
    assert default_duration(18.944, periods=10, exact=True) == pytest.approx(
        (12 * period, 2 * period)
    )


def test_paper_grid_and_csv_grids(tmp_path):
    grid = load_grid("paper")
    assert len(grid) == 150
    assert grid[0] == (0.1, 0.1)
    assert grid[-1] == (0.9, 3.0)
    f = tmp_path / "g.csv"
    f.write_text("kp,ki\n0.3,1.0\n0.5,0.2\n")
    assert load_grid(str(f)) == [(0.3, 1.0), (0.5, 0.2)]
    f.write_text("kp,ki\n0.3,nan\n")
    with pytest.raises(ValueError, match="finite"):
        load_grid(str(f))
    f.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="kp and ki"):
        load_grid(str(f))
    with pytest.raises(ValueError, match="not found"):
        load_grid(str(tmp_path / "missing.csv"))
    assert point_key(0.3, 1.0) == "kp0.3_ki1"


def _synthetic_run(delay: float, sigma: float, omega: float = 18.97) -> RunOutcome:
    t = np.arange(0, 4.0, 1e-3)
    y = 10 + 8 * np.exp(sigma * t) * np.cos(omega * t) - 8 * np.exp(-20 * t)
    fit = fit_dominant_mode(t, y, t_start=1.0)
    q = step_quality(t, y, reference=10.0)
    return RunOutcome(
        delay, f"/x/tau_{round(delay * 1e9)}ns/run.mcap", fit, q, None, 1.0, 4.0, t, y
    )


def test_onset_report_files_and_json(tmp_path):
    runs = [_synthetic_run(0.0461, -0.06), _synthetic_run(0.0470, 0.06)]
    extra = [_synthetic_run(0.0460, -0.07), _synthetic_run(0.0480, 0.08), _synthetic_run(0.02, -2)]
    crossing = ZeroCrossing(0.04655, (0.0461, 0.0470), True, [(0.0461, -0.06), (0.047, 0.06)])
    result = OnsetResult(
        RunSettings(), predictions(RunSettings()), crossing, 18.97, runs, extra, 12.0
    )
    files = write_onset_report(result, tmp_path)
    assert {"json", "sigma", "three_delays", "quality", "report"} <= set(files)
    d = json.loads(files["json"].read_text())
    for key in ("tau_observed", "omega_observed", "tau_star", "omega_c", "tau_star_sampled",
                "sample_period", "integrator", "time_mode", "runs", "wall_time_s"):  # fmt: skip
        assert key in d, key
    assert d["runs"][0].keys() >= {"delay", "sigma", "omega", "mcap"}
    tau_h = d["tau_star_sampled"]
    assert d["rel_diff_tau_star_sampled"] == pytest.approx((0.04655 - tau_h) / tau_h, rel=1e-12)
    text = files["report"].read_text()
    assert "46.550000 ms" in text
    assert "![three_delays](three_delays.png)" in text
    rows = [{**{c: None for c in COLUMNS}, **d, "runs": 2}]
    sweep = write_sweep_report(rows, tmp_path / "sweep")
    assert (tmp_path / "sweep" / "margin_table.png").stat().st_size > 1000
    assert "Largest |τ_obs − τ*_h|" in sweep["report"].read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["onset", "--kp", "nan"], "kp"),
        (["onset", "--sample-period", "2"], "sample-period"),
        (["onset", "--workers", "0"], "workers"),
        (["onset", "--duration", "0.5"], "duration"),
        (["sweep", "--grid", "/nonexistent.csv"], "not found"),
    ],
)
def test_bad_options_are_refused_before_any_run(argv, message, capsys, tmp_path):
    # Refused by the option's own type (argparse exits with 2) or by the command (returns 2).
    try:
        code = main([*argv, "--out", str(tmp_path / "o")])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_sweep_skips_points_already_done_and_keeps_going_after_a_failure(tmp_path, monkeypatch):
    """Resume and robustness of the sweep's bookkeeping (the runs themselves are replaced)."""
    import ncs_testbed.experiments.sweep as sweep

    done = tmp_path / "points" / point_key(0.3, 1.0) / "onset.json"
    done.parent.mkdir(parents=True)
    done.write_text(json.dumps({"kp": 0.3, "ki": 1.0, "tau_observed": 0.0465}))
    cut = tmp_path / "points" / point_key(0.5, 1.0) / "onset.json"
    cut.parent.mkdir(parents=True)
    cut.write_text('{"kp": 0.5, "ki"')  # cut short by a crash: run again
    calls = []

    def fake(base, kp, ki, out, rtol):
        calls.append((kp, ki))
        if ki == 2.0:
            return {"kp": kp, "ki": ki, "error": "σ did not change sign"}
        return {"kp": kp, "ki": ki, "tau_observed": 0.03}

    monkeypatch.setattr(sweep, "_run_point", fake)
    seen = []
    rows = sweep.run_sweep(
        [(0.3, 1.0), (0.5, 1.0), (0.5, 2.0), (0.3, 1.0)], tmp_path, workers=2, progress=seen.append
    )
    assert sorted(calls) == [(0.5, 1.0), (0.5, 2.0)]  # the done point is skipped, once
    assert [(r["kp"], r["ki"]) for r in rows] == [(0.3, 1.0), (0.5, 1.0), (0.5, 2.0)]
    assert sorted(seen) == [point_key(0.5, 1.0), point_key(0.5, 2.0)]
    table = (tmp_path / "sweep.csv").read_text().splitlines()
    assert table[0].split(",") == list(COLUMNS)
    assert len(table) == 4
    assert "σ did not change sign" in table[3]


def test_every_run_has_its_own_folder_even_at_the_same_delay(tmp_path, monkeypatch):
    # With --rtol 0 the search may ask for one delay twice; the runs must not share a folder
    # (they did, and the second overwrote the first's recording while it was read).
    import ncs_testbed.experiments.onset as onset

    folders: list[Path] = []
    tau_h = 0.046556

    def fake(settings, delay, folder):
        folders.append(folder)
        return _synthetic_run(delay, sigma=80.0 * (delay - tau_h))

    monkeypatch.setattr(onset, "run_at_delay", fake)
    settings = RunSettings(duration=4.0, fit_start=1.0)
    onset.find_onset(settings, tmp_path, workers=2, rtol=0.0, max_runs=6, extras=False)
    assert len(folders) >= 3
    assert len(set(folders)) == len(folders), folders
