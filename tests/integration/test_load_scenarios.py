"""Document 003's load scenarios in the live loop: ``ncs-testbed run`` over DDS, in lockstep.

Each test runs the command as a user does (a subprocess that starts the node processes, which
talk over DDS on loopback), then reads its MCAP with the real reader
(:func:`ncs_testbed.recording.arrays.load`) and holds the recorded speed and current to the
static theory of document 003: with integral action the speed returns to the set-point after
the load step; with P control the load lowers it by k_S·M_R/(1 + Kp·k_M) (eqs. 3.11, 3.14 and
3.26 with the proportional loop closed), and the current is I_S (eq. 3.4).

Tolerances. After a switch the speed error is a sum of the loop's modes, the slowest of which
decays by ρ per sample, ρ the spectral radius of the sampled loop as lockstep runs it (sampling,
zero-order hold and the delay, :func:`ncs_testbed.margins.sampled.model.spectral_radius`). The
modes start at the size of what excited them: the step r for the start, and for a load switch
the open-loop speed drop k_S·M_R (eq. 3.26), what the load does to the speed before the
controller answers. The bound on what is left n samples later is 10·size·ρⁿ; the factor 10
covers a sum of modes that starts larger than its cause (they are not orthogonal) and a
window mean that starts ``WINDOW`` before the instant the bound is taken at. At steady state
the held voltage is constant, so the sampling and the hold change nothing; the rest is the
exact simulator's rounding, far below ``FLOOR``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dc_motor_sim.presets import get_lab_motor, get_motor
from ncs_testbed.load_spec import motor_defaults
from ncs_testbed.margins.sampled.model import spectral_radius
from ncs_testbed.recording.arrays import load

pytestmark = pytest.mark.integration

EXE = str(Path(sys.executable).parent / "ncs-testbed")
H = 1e-3  # s: the run's default 1 kHz sampling
WINDOW = 0.05  # s: the steady values are means over the last 50 samples before a switch
# rad/s (or A): rounding of the exact simulator over a few thousand steps of ~40 rad/s is
# ~1e-12; this floor only keeps a bound of 1e-15 from failing on it.
FLOOR = 1e-9
AMPLITUDE_FACTOR = 10.0  # see the module docstring


def _run(tmp_path: Path, *argv: str) -> tuple[dict, Path]:
    out = tmp_path / "run"
    mcap = tmp_path / "run.mcap"
    done = subprocess.run(
        [EXE, "run", "--time-mode", "lockstep", *argv, "--record", str(mcap), "--json",
         "--out", str(out)],
        capture_output=True, text=True, timeout=180, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout), mcap


def _recorded(mcap: Path) -> dict[str, np.ndarray]:
    rec = load(mcap, ["/motor/state", "/motor/command"], strict=True)
    state, command = rec["/motor/state"], rec["/motor/command"]
    return {
        "t_ns": state.stamp_ns,  # lockstep: sim time, 0 at the set-point step
        "t": state.stamp_ns * 1e-9,
        "speed": state.fields["velocity"],
        "current": state.fields["effort"],
        "voltage": command.fields["effort"],
    }


def _before(r: dict[str, np.ndarray], key: str, t: float) -> float:
    """Mean of ``key`` over the last WINDOW s before ``t``."""
    # In integer ns, so that the window holds exactly its 50 samples.
    end = round(t * 1e9)
    inside = (r["t_ns"] >= end - round(WINDOW * 1e9)) & (r["t_ns"] < end)
    assert np.count_nonzero(inside) == round(WINDOW / H)
    return float(np.mean(r[key][inside]))


def _left(size: float, rho: float, since: float, until: float) -> float:
    """What the modes excited at ``since`` with ``size`` leave at the window before ``until``."""
    samples = (until - WINDOW - since) / H
    return AMPLITUDE_FACTOR * size * rho**samples + FLOOR


def test_pi_returns_to_the_setpoint_after_the_load_step_lab_motor(tmp_path):
    """lab-1, its default PI gains, τ_F = 10 ms, load_in_steady_state over 3 s (on 1, off 2)."""
    tau = 0.01
    report = tmp_path / "report"
    summary, mcap = _run(
        tmp_path, "--motor", "lab-1", "--load-scenario", "load_in_steady_state",
        "--duration", "3", "--feedforward-delay", str(tau), "--report", str(report),
    )  # fmt: skip
    lab, d = get_lab_motor(1), motor_defaults("lab-1")
    r_ref, torque = d["setpoint"], lab.load_torque_rated()
    t_on, t_off, t_end = 1.0, 2.0, 3.0
    assert summary["load"]["applied"] == [[t_on, torque], [t_off, 0.0]]
    rec = _recorded(mcap)
    # The theory below is that of the linear loop: no command reached the voltage limit.
    assert np.max(np.abs(rec["voltage"])) < 220.0
    rho = spectral_radius(get_motor("lab-1"), d["kp"], d["ki"], "backward", H, tau)
    assert rho < 1.0
    drop = lab.k_S * torque  # eq. (3.26): the open-loop speed drop, 11.7 rad/s for lab-1

    # The load did pull the speed down: by far more than what the tolerance allows.
    under = (rec["t"] >= t_on) & (rec["t"] < t_off)
    dip = r_ref - float(np.min(rec["speed"][under]))
    tol_under = _left(drop, rho, t_on, t_off)
    assert dip > 100 * tol_under
    # ... and the integral took it back: zero steady-state error under the load, and after it.
    assert abs(r_ref - _before(rec, "speed", t_on)) <= _left(r_ref, rho, 0.0, t_on)
    assert abs(r_ref - _before(rec, "speed", t_off)) <= tol_under
    assert abs(r_ref - _before(rec, "speed", t_end + H)) <= _left(drop, rho, t_off, t_end)
    # Under the load the motor draws I_S = I_load (eq. 3.4: I_A = M_R/KΦ at rest), from 0 A.
    i_load = lab.nameplate.i_load_a
    assert abs(_before(rec, "current", t_off) - i_load) <= _left(i_load, rho, t_on, t_off)
    assert abs(_before(rec, "current", t_end + H)) <= _left(i_load, rho, t_off, t_end)

    # The report: its files, and its phases as the recording gives them.
    files = summary["report"]["files"]
    for name in ("speed", "current", "load"):
        assert Path(files[name]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = Path(files["report"]).read_text()
    assert "| under load | 1–2 |" in text
    phases = {p["name"]: p for p in summary["report"]["phases"]}
    assert set(phases) == {"before load", "under load", "after load"}
    # Means over the last tenth (0.1 s) of the phase: twice the window of the asserts above.
    assert abs(phases["under load"]["error"]) <= _left(drop, rho, t_on, t_off - WINDOW)
    assert phases["under load"]["predicted"]["speed"] == r_ref


def test_p_control_drops_the_speed_by_the_static_prediction(tmp_path):
    """lab-7, P only, τ_B = 10 ms, the scenario from a params file: half the rated load.

    Kp = 2·KΦ, so Kp·k_M = 2: at Kp·k_M = 1 (the default Kp) the sampled-margin search of the
    run's metadata does not return (see the report of this change).
    """
    tau, fraction = 0.01, 0.5
    t_on, t_off, t_end = 0.6, 1.2, 1.8
    params = tmp_path / "params.yaml"
    params.write_text(
        "load_scenario:\n  ros__parameters:\n    scenario: '2.3'\n"
        f"    t_on: {t_on}\n    t_off: {t_off}\n    fraction: {fraction}\n"
    )
    lab = get_lab_motor(7)
    kp, r_ref = 2.0 * lab.k_phi, motor_defaults("lab-7")["setpoint"]
    summary, mcap = _run(
        tmp_path, "--motor", "lab-7", "--kp", repr(kp), "--ki", "0", "--params-file",
        str(params), "--duration", str(t_end), "--feedback-delay", str(tau),
    )  # fmt: skip
    torque = lab.load_torque(fraction * lab.nameplate.i_load_a)  # M_R = KΦ·I_S
    assert summary["load"]["applied"] == [[t_on, pytest.approx(torque, rel=1e-15)], [t_off, 0.0]]
    rec = _recorded(mcap)
    assert np.max(np.abs(rec["voltage"])) < 220.0
    rho = spectral_radius(get_motor("lab-7"), kp, 0.0, "backward", H, tau)
    drop = lab.k_S * torque

    # Without load, P control leaves ω = Kp·k_M·r/(1 + Kp·k_M) (eq. 3.11 at rest, u = Kp(r − ω)).
    gain = kp * lab.k_M
    free = gain * r_ref / (1.0 + gain)
    tol_free = _left(r_ref, rho, 0.0, t_on)
    assert abs(_before(rec, "speed", t_on) - free) <= tol_free
    # Under the load: lower by k_S·M_R/(1 + Kp·k_M) (eqs. 3.14, 3.26 with the loop closed).
    predicted = drop / (1.0 + gain)
    measured = _before(rec, "speed", t_on) - _before(rec, "speed", t_off)
    assert abs(measured - predicted) <= tol_free + _left(drop, rho, t_on, t_off)
    # The predicted drop is what a PI loop would not have: this test tells the two apart.
    assert predicted > 1000 * (tol_free + _left(drop, rho, t_on, t_off))
    # The current is I_S = F·I_load (eq. 3.4), and the speed comes back once the load is off.
    i_s = fraction * lab.nameplate.i_load_a
    assert abs(_before(rec, "current", t_off) - i_s) <= _left(i_s, rho, t_on, t_off)
    assert abs(_before(rec, "speed", t_end + H) - free) <= _left(drop, rho, t_off, t_end)
