"""``ncs-testbed run --system structure`` as a user runs it: a subprocess, exit code, summary."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

EXE = str(Path(sys.executable).parent / "ncs-testbed")


def _run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [EXE, "run", "--system", "structure", *args],
        capture_output=True, text=True, timeout=timeout, check=False,
    )  # fmt: skip


def test_a_lockstep_structure_run_prints_its_summary(tmp_path):
    out = tmp_path / "run"
    done = _run("--time-mode", "lockstep", "--actuator", "4", "--sensor", "4:1.0:0.018",
                "--sensor", "2:0.5:0", "--mu", "20", "--K1", "1", "--ground", "synthetic",
                "--duration", "1", "--json", "--out", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr
    s = json.loads(done.stdout)
    assert s["system"] == "structure"
    assert s["samples"] == 1001  # t = 0 … 1 s at 1 kHz, both ends, exactly (simulated time)
    assert s["sensors"] == ["4:1:0.018", "2:0.5:0"]
    # The oldest measurement a command uses is channel 1's, 18 ms old, exactly.
    assert s["command_age_median_s"] == pytest.approx(0.018, abs=1e-9)
    # The synthetic record (PGA 3 m/s²) is still in its 2 s envelope rise: its first second
    # reaches about a tenth of the PGA.
    assert 0.1 < s["peak_ground_accel"] < 3.0
    assert set(s["exit_codes"].values()) == {0}
    assert {"channel_1", "channel_2", "feedforward"} <= set(s["nodes"])
    assert (out / "run.mcap").is_file()
    assert (out / "summary.json").is_file()


@pytest.mark.parametrize(
    ("args", "reason"),
    [
        (["--sensor", "6:1:0"], "sensor 1 storey 6 is not a storey of this frame"),
        (["--sensor", "4:1:-0.01"], "sensor delay must be a finite number >= 0 s"),
        (["--sensor", "4:1"], "must be storey:weight:delay"),
        (["--actuator", "7"], "actuator storey 7 is not a storey"),
        (["--kp", "0.5"], "--kp: the motor loop's option"),
        (["--K1", "0"], "at least one of K0, K1, K2"),
        (["--feedback-delay", "0.02"], "give each channel's delay in --sensor"),
    ],
)
def test_a_bad_layout_is_refused_before_anything_starts(tmp_path, args, reason):
    done = _run(*args, "--out", str(tmp_path / "r"), timeout=60.0)
    assert done.returncode == 2, done.stderr
    assert reason in done.stderr
    assert not (tmp_path / "r").exists()  # nothing started


def test_structure_options_without_the_structure_system_are_refused(tmp_path):
    done = subprocess.run(
        [EXE, "run", "--sensor", "4:1:0", "--out", str(tmp_path / "r")],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert done.returncode == 2
    assert "need --system structure" in done.stderr


def test_a_structure_run_under_a_namespace_reads_its_own_topics(tmp_path):
    kick = ["--initial-velocity", "0,0,0,0,0.1"]
    done = _run("--time-mode", "lockstep", "--duration", "0.5", "--namespace", "lab/a", *kick,
                "--json", "--out", str(tmp_path / "r"))  # fmt: skip
    assert done.returncode == 0, done.stderr
    s = json.loads(done.stdout)
    assert s["samples"] == 501  # /lab/a/structure/state: t = 0 … 0.5 s at 1 kHz
    assert s["peak_displacement_m"][4] > 0  # the kick of the top storey is in it
    assert s["nodes"]["channel_1"]["received"] is not None
