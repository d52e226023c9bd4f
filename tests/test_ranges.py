"""Physical ranges from the motor preset (dc_motor_sim.limits) and where they are applied.

Each range is derived from what the preset states (its constants and rated voltage) by the
rules of dc_motor_sim.limits; here they are recomputed from the formulas, and for the lab
motors checked against doc 003's own ω_no-load (eq. 3.19) as a second path. Then each place
that applies them: the motor's parameter table and load schedule, the controller's helpers,
LoopSpec.validate and the command line (one line, exit 2, nothing started), and the
parameters-file check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dc_motor_sim.limits import COMMAND_FACTOR, MotorLimits, preset_limits
from dc_motor_sim.load import LoadSchedule
from dc_motor_sim.model import MotorParameterError
from dc_motor_sim.parameters import parameter_table
from dc_motor_sim.presets import AYASUN_RATED_VOLTAGE, MOTOR_PRESETS, get_lab_motor, get_motor
from dc_motor_sim.simulator import MotorSimulator
from ncs_testbed.cli import main
from ncs_testbed.experiments.modefit import fit_dominant_mode
from ncs_testbed.experiments.runner import clipped_samples
from ncs_testbed.margins.sampled import sampled_delay_margin
from ncs_testbed.params_file import ParamsFileError, check_params_file
from ncs_testbed.spec import LoopSpec, SpecError
from pi_controller.law import ControllerConfigError, PILaw, check_setpoint, within
from pi_controller.parameters import AYASUN_SETPOINT_LIMIT, AYASUN_SPEED_LIMIT, check_ranges

AYASUN = preset_limits("ayasun")


# -- the rules ------------------------------------------------------------------------------


def test_ayasun_ranges_from_its_constants_and_24_volts():
    m = get_motor("ayasun")
    omega_0 = 24.0 * m.K / (m.Ra * m.B + m.K * m.Ka)  # doc 000 eq. (2) at s = 0
    assert AYASUN.rated_voltage == AYASUN_RATED_VOLTAGE == 24.0
    assert AYASUN.no_load_speed == pytest.approx(omega_0, rel=1e-14)
    assert omega_0 == pytest.approx(807.358, abs=1e-3)
    assert AYASUN.stall_torque == pytest.approx(m.K * 24.0 / m.Ra, rel=1e-14)
    assert AYASUN.v_max == 48.0
    assert AYASUN.setpoint == pytest.approx(2 * omega_0, rel=1e-14)
    assert AYASUN.load_torque == pytest.approx(2 * m.K * 24.0 / m.Ra, rel=1e-14)
    assert AYASUN.speed == pytest.approx(10 * omega_0, rel=1e-14)
    assert AYASUN.command == 2400.0


@pytest.mark.parametrize("variant", range(1, 13))
def test_lab_motor_no_load_speed_is_doc_003_eq_3_19(variant):
    # Two paths: G(0)·U of the mapped DCMotorParams, and doc 003's U_A/KΦ.
    lab = get_lab_motor(variant)
    limits = preset_limits(f"lab-{variant}")
    assert limits.rated_voltage == 220.0
    assert limits.no_load_speed == pytest.approx(lab.omega_no_load, rel=1e-12)
    assert limits.stall_torque == pytest.approx(lab.k_phi * 220.0 / lab.nameplate.r_armature_ohm)


@pytest.mark.parametrize("name", MOTOR_PRESETS)
def test_every_speed_a_preset_can_hold_is_inside_the_speed_range(name):
    # The extreme steady state within the ranges: −2·U_N against a +2·T_stall load (and the
    # mirror image) gives 4·ω_0, 2.5 times inside the measured-speed range.
    limits, m = preset_limits(name), get_motor(name)
    omega, _ = m.steady_state(-limits.v_max, limits.load_torque)
    assert abs(omega) == pytest.approx(4 * limits.no_load_speed, rel=1e-12)
    assert 2.5 * abs(omega) == pytest.approx(limits.speed, rel=1e-12)


def test_check_v_max():
    assert AYASUN.check_v_max(48.0) == 48.0
    assert AYASUN.check_v_max(1) == 1.0
    for bad in (0.0, -1.0, 48.000001, 1e300, math.inf, math.nan, True, "24"):
        with pytest.raises(MotorParameterError, match=r"v_max must be in \(0, 48\] V"):
            AYASUN.check_v_max(bad)


def test_check_setpoint():
    assert AYASUN.check_setpoint(-AYASUN.setpoint) == -AYASUN.setpoint
    for bad in (1e308, -1e308, math.inf, math.nan, AYASUN.setpoint * (1 + 1e-12)):
        with pytest.raises(MotorParameterError, match=r"setpoint must be within ±1614\.72 rad/s"):
            AYASUN.check_setpoint(bad)


def test_command_rule():
    # Applied (and clipped to ±v_max by the simulator) up to 100·U_N; dropped beyond.
    assert AYASUN.command_valid(2400.0)
    assert AYASUN.command_valid(-2400.0)
    for bad in (2400.0 * (1 + 1e-12), 1e308, -1e308, math.inf, -math.inf, math.nan):
        assert not AYASUN.command_valid(bad), bad
    sim = MotorSimulator(get_motor("ayasun"), v_max=AYASUN.rated_voltage)
    assert sim.set_voltage(0, 0.9 * COMMAND_FACTOR * 24.0) == 24.0


def test_limits_refuse_nonsense():
    with pytest.raises(MotorParameterError, match="rated_voltage must be > 0"):
        MotorLimits(0.0, 1.0, 1.0)
    with pytest.raises(MotorParameterError, match="unknown motor preset"):
        preset_limits("lab-13")


def test_load_torque_range():
    limit = AYASUN.load_torque
    assert LoadSchedule.from_flat([0.0, limit, 1.0, -limit], limit).torques == (limit, -limit)
    with pytest.raises(MotorParameterError, match=r"load_torque\[1\] \(torque, N·m\) must be"):
        LoadSchedule.from_flat([0.0, 1e300], limit)
    with pytest.raises(MotorParameterError, match=r"load_torque\[3\]"):
        LoadSchedule.from_flat([0.0, 0.0, 1.0, 2 * limit], limit)


def test_motor_table_v_max_is_the_preset_rated_voltage():
    for name, rated in (("ayasun", 24.0), ("lab-1", 220.0)):
        table = {p.name: p for p in parameter_table(get_motor(name), preset_limits(name))}
        assert table["v_max"].default == rated
        assert table["v_max"].range == (0.0, 2 * rated)


# -- the controller -------------------------------------------------------------------------


def test_controller_defaults_are_the_ayasun_ranges():
    # Written out in pi_controller (which does not import the motor package): exactly these.
    assert AYASUN.setpoint == AYASUN_SETPOINT_LIMIT
    assert AYASUN.speed == AYASUN_SPEED_LIMIT


def test_controller_range_helpers():
    assert within(10.0, 10.0)
    assert within(-10.0, 10.0)
    for bad in (10.000001, 1e308, math.inf, -math.inf, math.nan):
        assert not within(bad, 10.0), bad
    assert check_setpoint(5.0, 10.0) == 5.0
    with pytest.raises(ControllerConfigError, match=r"setpoint must be within ±10 rad/s"):
        check_setpoint(1e308, 10.0)
    with pytest.raises(ControllerConfigError, match="setpoint_limit must be > 0"):
        check_setpoint(0.0, 0.0)
    ok = {"setpoint": 0.0, "setpoint_limit": 10.0, "speed_limit": 100.0}
    check_ranges(ok)
    for change, message in (
        ({"speed_limit": 0.0}, "speed_limit must be a number > 0"),
        ({"speed_limit": math.nan}, "speed_limit must be a number > 0"),
        ({"setpoint": 1e308}, "setpoint must be within"),
        ({"setpoint_limit": math.nan}, "setpoint_limit must be finite"),
    ):
        with pytest.raises(ControllerConfigError, match=message):
            check_ranges({**ok, **change})


# -- the loop spec, the command line and the parameters file --------------------------------


def _args(spec: LoopSpec, node: str) -> dict[str, str]:
    (args,) = [a for name, _, a in spec.nodes() if name == node]
    return dict(a.split(":=", 1) for a in args[1::2] if ":=" in a)


def test_loop_spec_passes_the_preset_ranges():
    for name in ("ayasun", "lab-3"):
        spec = LoopSpec(motor=name)
        spec.validate()
        limits = preset_limits(name)
        assert float(_args(spec, "dc_motor_sim")["v_max"]) == limits.rated_voltage
        controller = _args(spec, "pi_controller")
        assert float(controller["setpoint_limit"]) == limits.setpoint
        assert float(controller["speed_limit"]) == limits.speed
    assert float(_args(LoopSpec(v_max=12.0), "dc_motor_sim")["v_max"]) == 12.0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"setpoint": 1e308}, "setpoint must be within ±1614.72 rad/s"),
        ({"initial_setpoint": -1e308}, "initial_setpoint must be within"),
        ({"motor": "lab-1", "setpoint": 200.0}, "setpoint must be within ±180.429 rad/s"),
        ({"v_max": 0.0}, r"v_max must be in \(0, 48\] V"),
        ({"v_max": 1e300}, r"v_max must be in \(0, 48\] V"),
        ({"motor": "lab-1", "v_max": 441.0}, r"v_max must be in \(0, 440\] V"),
    ],
)
def test_loop_spec_refuses_values_out_of_the_preset_range(change, message):
    with pytest.raises(SpecError, match=message):
        LoopSpec(**change).validate()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--setpoint", "1e308"], "setpoint must be within"),
        (["--v-max", "0"], "v_max must be in"),
        (["--v-max", "1e300"], "v_max must be in"),
    ],
)
def test_run_refuses_an_out_of_range_option_in_one_line(argv, message, tmp_path, capsys):
    code = main(["run", *argv, "--out", str(tmp_path / "run")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert message in err[0], err
    assert not (tmp_path / "run" / "logs").exists()  # no node was started


def _file(tmp_path, text: str):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("dc_motor_sim:\n  ros__parameters:\n    v_max: 1.0e+300\n", "v_max must be in"),
        ("/**:\n  ros__parameters:\n    v_max: 0.0\n", "v_max must be in"),
        (
            "dc_motor_sim:\n  ros__parameters:\n    load_torque: [0.0, 1.0e+300]\n",
            r"load_torque\[1\] \(torque, N·m\) must be within ±0.151092 N·m",
        ),
        ("pi_controller:\n  ros__parameters:\n    setpoint: 1.0e+308\n", "setpoint must be"),
        # The file's own preset sets the ranges: 200 rad/s is beyond lab-1's 180.4.
        (
            "dc_motor_sim:\n  ros__parameters:\n    motor: lab-1\n"
            "pi_controller:\n  ros__parameters:\n    setpoint: 200.0\n",
            "±180.429 rad/s",
        ),
        ("dc_motor_sim:\n  ros__parameters:\n    motor: lab-13\n", "unknown motor preset"),
    ],
)
def test_params_file_values_out_of_range_are_refused(tmp_path, text, message):
    with pytest.raises(ParamsFileError, match=message):
        check_params_file(_file(tmp_path, text))


def test_params_file_ranges_follow_the_preset(tmp_path):
    text = "dc_motor_sim:\n  ros__parameters:\n    v_max: 220.0\n"
    with pytest.raises(ParamsFileError, match=r"\(0, 48\] V"):
        check_params_file(_file(tmp_path, text))
    assert check_params_file(_file(tmp_path, text), "lab-1")
    # A file whose preset is not the run's is refused: the controller's ranges follow --motor.
    path = _file(tmp_path, "dc_motor_sim:\n  ros__parameters:\n    motor: lab-1\n")
    with pytest.raises(SpecError, match="give --motor lab-1"):
        LoopSpec(params_file=str(path)).validate()
    LoopSpec(motor="lab-1", params_file=str(path)).validate()


# -- the onset experiments: the fit stops where the motor clips ------------------------------


def test_clipped_samples_marks_what_a_clipped_command_acted_on():
    t = np.arange(8) * 1.0  # samples at 0, 1, ..., 7 s
    # Commands: 1 V at 0.5 s, 30 V (clipped at 24) at 2.5 s, 1 V at 3.2 s, 30 V at 6.0 s.
    command_t = np.array([0.5, 2.5, 3.2, 6.0])
    command_v = np.array([1.0, 30.0, 1.0, -30.0])
    mask = clipped_samples(t, command_t, command_v, 24.0)
    # Sample 3 follows [2, 3), with the clipped command from 2.5 s; sample 4 follows [3, 4),
    # where it is still held until 3.2 s. A command arriving at a sample instant (6.0 s) acts
    # after that sample, as the motor node orders them: sample 7, not 6.
    assert mask.tolist() == [False, False, False, True, True, False, False, True]
    assert not clipped_samples(t, command_t, np.ones(4), 24.0).any()
    assert not clipped_samples(t, command_t, np.full(4, 24.0), 24.0).any()  # at the limit


def _loop(tau_ns: int, seconds: float, v_max: float) -> tuple[np.ndarray, np.ndarray]:
    """The lockstep loop with the cores (Kp = 0.9, Ki = 1, backward, 1 kHz): ω and clipped."""
    sim = MotorSimulator(get_motor("ayasun"), v_max=v_max)
    law = PILaw(0.9, 1.0)
    pending: list[tuple[int, float]] = []
    speeds, arrivals, volts = [], [], []
    for k in range(round(seconds * 1000) + 1):
        t = k * 1_000_000
        while pending and pending[0][0] <= t:
            arrival, u = pending.pop(0)
            sim.set_voltage(arrival, u)
            arrivals.append(arrival * 1e-9)
            volts.append(u)
        y = sim.sample(t).velocity
        speeds.append(y)
        pending.append((t + tau_ns, law.update(10.0 - y, 0.0 if k == 0 else 1e-3)))
    t_s = np.arange(len(speeds)) * 1e-3
    return np.asarray(speeds), clipped_samples(t_s, np.array(arrivals), np.array(volts), v_max)


def test_the_mode_fit_of_a_clipped_run_ends_where_the_clipping_starts():
    # 4 % above τ*_h the oscillation of Kp = 0.9 reaches the rated 24 V at about 2.6 s, inside
    # the 1–3 s fit window of the onset search. Fitted across the clipping, σ is off by about
    # 2 % (a limit cycle is no mode; 0.388 against 0.381 1/s); cut where the clipping starts,
    # it is the unclipped loop's σ. Noise-free records resolve σ to about 1e-6 1/s
    # (tests/test_modefit), and both fits see the same samples before the cut, so 1e-4 relative
    # is a wide margin.
    margin = sampled_delay_margin(get_motor("ayasun"), 0.9, 1.0, h=1e-3, integrator="backward")
    tau_ns = round(1.04 * margin.tau_star_sampled * 1e9)
    band = (0.6 * margin.omega, 1.5 * margin.omega)
    y, clipped = _loop(tau_ns, 3.0, v_max=24.0)
    free, none = _loop(tau_ns, 3.0, v_max=math.inf)
    t = np.arange(len(y)) * 1e-3
    assert clipped[1000:].any()
    assert not none.any()
    reference = fit_dominant_mode(t, free, t_start=1.0, omega_band=band)
    cut = fit_dominant_mode(t, y, t_start=1.0, saturated=clipped, omega_band=band)
    uncut = fit_dominant_mode(t, y, t_start=1.0, omega_band=band)
    assert reference.accepted
    assert cut.accepted
    assert reference.sigma > 0.3
    assert cut.sigma == pytest.approx(reference.sigma, rel=1e-4)
    assert cut.t_end < 2.7  # the window ends at the first clipped sample (2.63 s)
    assert abs(uncut.sigma - reference.sigma) > 0.01 * reference.sigma  # what the cut prevents
