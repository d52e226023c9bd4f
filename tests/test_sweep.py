"""The sweep's bookkeeping over a YAML grid, here and through a Dask scheduler (runs replaced)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

import ncs_testbed.experiments.cluster as cluster
import ncs_testbed.experiments.sweep as sweep
from ncs_testbed.cli import main
from ncs_testbed.experiments.grid import load_points
from ncs_testbed.experiments.runner import RunSettings
from ncs_testbed.experiments.sweep import COLUMNS, columns, parse_scheduler, run_sweep

GRID = (
    "axes:\n"
    "  motor: [ayasun, lab-3]\n"
    "  gains: [{kp: 0.3, ki: 1.0}, {kp: 0.5, ki: 2.0}]\n"
    "fixed: {delay_model: normal, jitter: 0.0005, seed: 4}\n"
)


def _fake_point(settings: RunSettings, out: Path, rtol: float) -> dict:
    """A point's row as run_point gives it, from its settings alone (no runs)."""
    if settings.motor == "lab-3" and settings.kp == 0.5:
        return {"kp": settings.kp, "ki": settings.ki, "error": "σ did not change sign"}
    tau = 0.01 * settings.kp + 0.001 * settings.ki + (0.1 if settings.motor == "lab-3" else 0)
    return {
        "kp": settings.kp,
        "ki": settings.ki,
        "motor": settings.motor,
        "tau_observed": tau,
        # What the runs were given: checked below against the grid's values.
        "seen": [settings.delay_model, settings.jitter, settings.seed],
        "runs": 4,
    }


@pytest.fixture
def grid(tmp_path):
    f = tmp_path / "grid.yaml"
    f.write_text(GRID)
    return load_points(str(f))


def _table(out: Path) -> list[dict[str, str]]:
    with (out / "sweep.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def test_rows_carry_every_grid_parameter_and_a_point_resumes(tmp_path, grid, monkeypatch):
    calls = []

    def fake(settings, out, rtol):
        calls.append((settings.motor, settings.kp))
        return _fake_point(settings, out, rtol)

    monkeypatch.setattr(sweep, "run_point", fake)
    out = tmp_path / "out"
    seen: list[str] = []
    rows = run_sweep(grid, out, workers=2, progress=seen.append)
    assert len(calls) == 4
    assert len(rows) == 4
    assert sorted(seen) == sorted(p.key for p in grid)
    table = _table(out)
    assert list(table[0]) == list(columns(grid[0].names))
    assert list(table[0])[:6] == ["kp", "ki", "motor", "delay_model", "jitter", "seed"]
    assert [(r["motor"], r["kp"]) for r in table] == [
        ("ayasun", "0.3"), ("ayasun", "0.5"), ("lab-3", "0.3"), ("lab-3", "0.5"),
    ]  # fmt: skip
    fixed = {(r["delay_model"], r["jitter"], r["seed"]) for r in table}
    assert fixed == {("normal", "0.0005", "4")}
    assert "σ did not change sign" in table[3]["error"]
    # Each point's file has its row; the runs were given the grid's delay model and seed.
    d = json.loads((out / "points" / grid[0].key / "onset.json").read_text())
    assert d["seen"] == ["normal", 0.0005, 4]
    assert d["motor"] == "ayasun"
    assert d["tau_observed"] == pytest.approx(0.004)
    # Run again: every point is done, nothing runs, the same table comes back.
    calls.clear()
    again = run_sweep(grid, out, workers=2, progress=seen.append)
    assert calls == []
    assert again == rows
    # A point whose file is lost runs again, alone.
    (out / "points" / grid[2].key / "onset.json").unlink()
    run_sweep(grid, out, workers=2, progress=seen.append)
    assert calls == [("lab-3", 0.3)]
    assert _table(out) == table


def test_a_gain_grid_keeps_the_table_of_before():
    assert columns(["kp", "ki"]) == COLUMNS


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (None, ("local", None)),
        ("local", ("local", None)),
        ("local:3", ("local", 3)),
        ("tcp://10.0.0.1:8786", ("dask", "tcp://10.0.0.1:8786")),
    ],
)
def test_scheduler_option(text, expected):
    assert parse_scheduler(text) == expected


@pytest.mark.parametrize("text", ["local:0", "local:x", "local:"])
def test_a_bad_local_scheduler_is_refused(text):
    with pytest.raises(ValueError, match="local:N"):
        parse_scheduler(text)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scheduler", "local:0"], "local:N"),
        (["--grid", "GRID_WITH_BAD_KEY"], "unknown parameter 'motors'"),
        (["--grid", "GRID_WITH_LAYOUT"], "structure layouts are not a sweep axis yet"),
    ],
)
def test_the_command_refuses_a_bad_grid_or_scheduler_before_any_run(
    argv, message, tmp_path, capsys
):
    bad = tmp_path / "bad.yaml"
    bad.write_text("axes: {motors: [lab-1]}\n")
    layout = tmp_path / "layout.yaml"
    layout.write_text("axes: {kp: [1.0]}\nfixed: {layout: '1:1:0.01'}\n")
    files = {"GRID_WITH_BAD_KEY": str(bad), "GRID_WITH_LAYOUT": str(layout)}
    argv = [files.get(a, a) for a in argv]
    code = main(["sweep", *argv, "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err
    assert message in err
    assert not (tmp_path / "o").exists()


def test_a_dask_sweep_streams_into_the_same_table_and_resumes(tmp_path, grid, monkeypatch):
    """Through a real scheduler and worker (in this process, so the runs can be replaced)."""
    distributed = pytest.importorskip("distributed")
    local_out = tmp_path / "local"
    monkeypatch.setattr(sweep, "run_point", _fake_point)
    run_sweep(grid, local_out, workers=2, progress=lambda _: None)

    ran = []

    def fake(settings, out, rtol):
        ran.append(settings.domain)
        return _fake_point(settings, out, rtol)

    monkeypatch.setattr(cluster, "run_point", fake)
    out = tmp_path / "dask"
    # One point already done: the cluster must not run it again.
    done = out / "points" / grid[1].key / "onset.json"
    done.parent.mkdir(parents=True)
    done.write_text((local_out / "points" / grid[1].key / "onset.json").read_text())
    seen: list[str] = []
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as lc:
        rows = run_sweep(grid, out, scheduler=lc.scheduler_address, progress=seen.append)
    assert len(ran) == 3
    assert sorted(seen) == sorted(p.key for i, p in enumerate(grid) if i != 1)
    # The worker's points ran in its own domains (one per thread), reserved for its life.
    assert set(ran) <= set(cluster.worker_domains())
    assert len(cluster.worker_domains()) == 2
    assert _table(out) == _table(local_out)
    assert [r["motor"] for r in rows] == ["ayasun", "ayasun", "lab-3", "lab-3"]
    d = json.loads((out / "points" / grid[0].key / "onset.json").read_text())
    assert d["domain"] in cluster.worker_domains()


def test_an_unreachable_scheduler_is_an_error(tmp_path, grid, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(cluster, "_CONNECT_TIMEOUT_S", 2.0)  # refused at once, retried till then
    with pytest.raises(OSError, match="cannot reach the Dask scheduler"):
        # Port 9 (discard) on loopback: nothing listens, the connection is refused at once.
        run_sweep(grid[:1], tmp_path, scheduler="tcp://127.0.0.1:9")


def test_a_stopped_sweep_keeps_what_finished_and_resumes_the_rest(tmp_path, grid, monkeypatch):
    import threading

    stop = threading.Event()

    def fake(settings, out, rtol):
        stop.set()  # as if Ctrl-C came during the first point
        return _fake_point(settings, out, rtol)

    monkeypatch.setattr(sweep, "run_point", fake)
    rows = run_sweep(grid, tmp_path, workers=1, stop=stop, progress=lambda _: None)
    # One worker: the first point ran, the others were never started (and are not rows).
    assert len(rows) == 1
    assert len(list(tmp_path.glob("points/*/onset.json"))) == 1
    monkeypatch.setattr(sweep, "run_point", _fake_point)
    assert len(run_sweep(grid, tmp_path, workers=2, progress=lambda _: None)) == 4


def test_a_run_whose_domain_is_taken_falls_back_to_any_free_one(tmp_path, monkeypatch):
    import ncs_testbed.ros.lockstep_run as lockstep_run
    from ncs_testbed.experiments.runner import run_at_delay
    from ncs_testbed.ros.environment import DomainError

    asked = []

    class StartedError(Exception):
        """Where the fake run stops: the test needs only the domains asked for."""

    def fake(spec, out_dir, *, domain=None, **kwargs):
        asked.append(domain)
        if domain is not None:
            raise DomainError(f"ROS_DOMAIN_ID {domain} is held by another run")
        raise StartedError

    monkeypatch.setattr(lockstep_run, "run_lockstep", fake)
    with pytest.raises(StartedError):
        run_at_delay(RunSettings(domain=17), 0.04, tmp_path)
    assert asked == [17, None]
    asked.clear()
    with pytest.raises(StartedError):
        run_at_delay(RunSettings(), 0.04, tmp_path)
    assert asked == [None]
