"""``ncs-testbed run`` as a user runs it: a subprocess, its exit code, its summary, no orphans."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

EXE = str(Path(sys.executable).parent / "ncs-testbed")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); it is gone for our purposes once it is not running.
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


def test_run_prints_summary(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run(
        [EXE, "run", "--kp", "0.3", "--ki", "1.0", "--feedforward-delay", "0.02",
         "--rate-hz", "250", "--duration", "3", "--json", "--out", str(out)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    s = json.loads(done.stdout)
    # 3 s at 250 Hz: 750 samples. 250 Hz rather than the default 1 kHz, because six node
    # processes at 1 kHz saturate a slow 2-core host; the motor's Python timer still skips a few
    # ticks under load, so 600 is the bound.
    assert s["samples"] > 600
    assert s["response"]["final"] == pytest.approx(10.0, abs=0.1)
    assert s["delay_configured_s"] == 0.02
    assert s["command_age_median_s"] > 0.02  # the middleware adds, never subtracts
    assert s["exit_codes"] == {n: 0 for n in ("dc_motor_sim", "pi_controller", "feedback",
                                              "feedforward")}  # fmt: skip
    assert (out / "summary.json").is_file()
    assert (out / "logs" / "dc_motor_sim.log").is_file()
    pids = json.loads((out / "processes.json").read_text())
    assert not any(_alive(pid) for pid in pids.values())


def test_lockstep_run_prints_summary(tmp_path):
    out = tmp_path / "lockstep"
    done = subprocess.run(
        [EXE, "run", "--time-mode", "lockstep", "--feedforward-delay", "0.02",
         "--duration", "3", "--json", "--out", str(out)],
        capture_output=True, text=True, timeout=180, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    s = json.loads(done.stdout)
    # Sim time: every sample at 1 kHz from 0 to 3 s inclusive, none skipped, whatever the load.
    assert s["samples"] == 3001
    assert s["max_sample_gap_s"] == pytest.approx(1e-3, abs=1e-12)
    assert s["time_mode"] == "lockstep"
    # The configured delay exactly, with nothing added by the middleware.
    assert s["command_age_median_s"] == pytest.approx(0.02, abs=1e-12)
    assert s["command_age_p99_s"] == pytest.approx(0.02, abs=1e-12)
    assert s["response"]["final"] == pytest.approx(10.0, abs=1e-3)
    assert s["lockstep"]["sim_time_s"] == pytest.approx(3.0)
    assert s["lockstep"]["real_time_factor"] > 0
    assert set(s["exit_codes"]) == {"lockstep_clock", "recorder", "dc_motor_sim",
                                    "pi_controller", "feedback", "feedforward"}  # fmt: skip
    assert set(s["exit_codes"].values()) == {0}
    assert (out / "run.mcap").is_file()
    # The controller regression check works on a lockstep recording too: its set-point is the
    # run's from t = 0 (taken from the run metadata), so the replayed law gives the recorded
    # commands up to a constant offset (measurements the replay itself loses at its start) and
    # a spread bounded as for wall runs (tests/integration/test_recording.py).
    check = subprocess.run(
        [EXE, "replay", str(out / "run.mcap"), "--check-controller", "--json"],
        capture_output=True, text=True, timeout=180, check=False,
    )  # fmt: skip
    assert check.returncode == 0, check.stderr
    c = json.loads(check.stdout)
    assert c["matched"] >= 0.8 * c["recorded"]
    assert c["spread_outside_steps"] <= 0.05


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--feedforward-delay", "-0.1"], "delay"),
        # The deprecated alias still reaches the same validation, with its warning.
        (["--delay-feedforward", "-0.1"], "--delay-feedforward is deprecated"),
        (["--feedforward-loss", "bernoulli:p=1.5"], "p"),
        # Refused by the option's own type, before the spec is built.
        (["--kp", "nan"], "argument --kp: must be finite"),
        (["--feedback-delay", "uniform:low=0.03,high=0.01"], "low"),
        (["--feedback-delay", "warp:speed=9"], "unknown model"),
        (["--motor", "lab-13"], "lab-13"),
    ],
)
def test_bad_options_are_refused_before_anything_starts(tmp_path, option, message):
    out = tmp_path / "never"
    start = time.monotonic()
    done = subprocess.run(
        [EXE, "run", *option, "--out", str(out)], capture_output=True, text=True, timeout=60,
        check=False,
    )  # fmt: skip
    assert done.returncode == 2
    assert message in done.stderr
    assert "Traceback" not in done.stderr
    assert not out.exists()  # no process was started, no run folder made
    assert time.monotonic() - start < 30


def test_sigint_tears_everything_down(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [EXE, "run", "--duration", "60", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not (out / "processes.json").exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.1)
        pids = json.loads((out / "processes.json").read_text())
        assert all(_alive(pid) for pid in pids.values())
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "interrupted" in stdout + stderr  # the summary, or the start-up message
    assert not any(_alive(pid) for pid in pids.values())


def test_sigkill_of_launcher_leaves_no_orphans(tmp_path):
    # PR_SET_PDEATHSIG: the children get SIGTERM when the launcher dies, even by SIGKILL.
    out = tmp_path / "run"
    proc = subprocess.Popen([EXE, "run", "--duration", "60", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 60
    while not (out / "processes.json").exists():
        assert proc.poll() is None
        assert time.monotonic() < deadline
        time.sleep(0.1)
    pids = json.loads((out / "processes.json").read_text())
    proc.kill()
    proc.wait(timeout=10)
    deadline = time.monotonic() + 10
    while any(_alive(pid) for pid in pids.values()) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in pids.values())
