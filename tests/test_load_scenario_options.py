"""Document 003's load scenarios as run options: parsing, spec, params file and launch file.

Nothing is started here: the options are parsed by the real parser, the spec built and checked
as ``ncs-testbed run`` does before any process starts, and the launch file's node descriptions
evaluated with a minimal stand-in for ``launch``'s substitution API (``launch`` and
``launch_ros`` cannot be installed here). The live loop is tested in
``tests/integration/test_load_scenarios.py``.
"""

from __future__ import annotations

import importlib.util
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml

from dc_motor_sim.limits import preset_limits
from dc_motor_sim.presets import LAB_MOTOR_TABLE, get_motor
from ncs_testbed.cli import build_parser, main
from ncs_testbed.cli.run import spec_from_args
from ncs_testbed.experiments.run_report import static_point
from ncs_testbed.experiments.run_report_figures import plot_current, plot_load, plot_speed
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.params_file import ParamsFileError, check_params_file, file_load_scenario
from ncs_testbed.spec import LOAD_SCENARIO_NAMES, LoadScenario, LoopSpec, SpecError, motor_defaults

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch" / "testbed.launch.py"
LAB = [f"lab-{p.variant}" for p in LAB_MOTOR_TABLE]
# The same quantity computed twice in floating point, by different but equivalent expressions:
# they may differ in the last bits only.
EXACT = 1e-12


def _rated_torque(variant: int) -> float:
    """M_R = KΦ·I_load from Table 3.1 of document 003 and eqs. (3.18), (3.20) at 220 V.

    Written out from the document here, apart from ``dc_motor_sim.presets``, so that the run's
    torque is checked against the document rather than against itself.
    """
    row = LAB_MOTOR_TABLE[variant - 1]
    omega_load = math.pi * row.n_rated_rpm / 30.0  # eq. (3.18)
    k_phi = (220.0 - row.i_load_a * row.r_armature_ohm) / omega_load  # eq. (3.20)
    return k_phi * row.i_load_a  # M_R = KΦ·I_S with I_S = I_load (eq. 3.15, §3.6 item 2)


def _spec(*argv: str) -> LoopSpec:
    return spec_from_args(build_parser().parse_args(["run", *argv]))


def _one_line_error(capsys, *argv: str) -> str:
    """Exit code 2 and one line on stderr, whether the parser or the spec refuses."""
    try:
        code = main(["run", *argv, "--out", "/nonexistent/never"])
    except SystemExit as exc:  # the parser's own refusals (a choice, a value's type)
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# -- the options and the spec ------------------------------------------------------------------


def test_steady_state_scenario_of_a_lab_motor_defaults_to_thirds_of_the_run():
    spec = _spec("--motor", "lab-1", "--load-scenario", "load_in_steady_state",
                 "--duration", "3", "--time-mode", "lockstep")  # fmt: skip
    ((t_on, torque), (t_off, off)) = spec.load_schedule().steps
    assert (t_on, t_off, off) == (1.0, 2.0, 0.0)
    assert torque == pytest.approx(_rated_torque(1), rel=EXACT)


@pytest.mark.parametrize("variant", range(1, 13))
def test_every_lab_motor_gets_its_rated_load_and_fraction(variant):
    spec = _spec("--motor", f"lab-{variant}", "--load-scenario", "2.3", "--load-on", "0.5",
                 "--load-off", "1.5", "--load-fraction", "0.25", "--duration", "2")  # fmt: skip
    ((t_on, torque), (t_off, _)) = spec.load_schedule().steps
    assert (t_on, t_off) == (0.5, 1.5)
    # Document 003 §3.6 item 3: I_S = 0.25·I_load.
    assert torque == pytest.approx(0.25 * _rated_torque(variant), rel=EXACT)


def test_aliases_are_the_scenarios():
    for alias, name in zip(("2.1", "2.2", "2.3"), LOAD_SCENARIO_NAMES[:3], strict=True):
        a = _spec("--motor", "lab-2", "--load-scenario", alias).load_schedule()
        b = _spec("--motor", "lab-2", "--load-scenario", name).load_schedule()
        assert a == b


def test_load_at_start_is_on_with_the_step_and_to_the_end_unless_switched_off():
    (step,) = _spec("--motor", "lab-3", "--load-scenario", "load_at_start").load_schedule().steps
    assert step == (0.0, pytest.approx(_rated_torque(3), rel=EXACT))
    spec = _spec("--motor", "lab-3", "--load-scenario", "2.2", "--load-off", "4")
    assert spec.load_schedule().times == (0.0, 4.0)


def test_no_load_gives_no_schedule_and_no_parameter():
    spec = _spec("--motor", "lab-4", "--load-scenario", "no_load", "--time-mode", "lockstep",
                 "--record", "/tmp/x.mcap")  # fmt: skip
    assert spec.load_schedule().steps == ()
    motor = next(args for name, _, args in spec.nodes() if name == "dc_motor_sim")
    assert not any(a.startswith("load_torque:=") for a in motor)


def test_lockstep_motor_gets_the_schedule_as_its_parameter():
    spec = _spec("--motor", "lab-5", "--load-scenario", "2.3", "--duration", "3",
                 "--time-mode", "lockstep", "--record", "/tmp/x.mcap")  # fmt: skip
    motor = next(args for name, _, args in spec.nodes() if name == "dc_motor_sim")
    (value,) = [a.split(":=", 1)[1] for a in motor if a.startswith("load_torque:=")]
    # As rcl reads a -p value: YAML; every element a double (a '.' or an exponent).
    assert yaml.safe_load(value) == spec.load_schedule().to_flat()
    assert all(isinstance(v, float) for v in yaml.safe_load(value))


def test_wall_motor_gets_no_schedule_the_launcher_switches_it():
    spec = _spec("--motor", "lab-5", "--load-scenario", "2.3")
    motor = next(args for name, _, args in spec.nodes() if name == "dc_motor_sim")
    assert not any(a.startswith("load_torque:=") for a in motor)
    assert len(spec.load_schedule().steps) == 2  # what the launcher switches, at 5/3 and 10/3 s


def test_ayasun_takes_an_explicit_torque():
    spec = _spec("--load-scenario", "2.3", "--load-torque", "0.05", "--duration", "3")
    assert spec.load_schedule().steps == ((1.0, 0.05), (2.0, 0.0))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--load-on", "1"], "--load-on need(s) --load-scenario"),
        (["--load-scenario", "2.3"], "motor ayasun has no rated load"),
        (["--motor", "lab-1", "--load-scenario", "2.3", "--load-fraction", "1",
          "--load-torque", "5"], "not both"),
        (["--motor", "lab-1", "--load-scenario", "2.2", "--load-on", "1"],
         "load_at_start switches the load on with the motor"),
        (["--motor", "lab-1", "--load-scenario", "2.3", "--load-off", "5"],
         "within the run (< 5 s)"),
        (["--motor", "lab-1", "--load-scenario", "2.3", "--load-on", "3", "--load-off", "2"],
         "after the switch-on time"),
        (["--motor", "lab-1", "--load-scenario", "2.3", "--load-on", "0"], "must be in (0, 5) s"),
        # Beyond 2 × the stall torque at 220 V (dc_motor_sim.limits): lab-1's is 367 N·m.
        (["--motor", "lab-1", "--load-scenario", "2.3", "--load-fraction", "20"],
         "beyond motor lab-1's range"),
        (["--motor", "lab-1", "--load-scenario", "no_load", "--load-on", "1"], "no_load has no"),
        (["--system", "structure", "--load-scenario", "2.3"], "not the structure's"),
        (["--system", "structure", "--report", "r"], "not the structure's"),
        (["--load-scenario", "2.4"], "invalid choice"),
        (["--motor", "lab-1", "--load-scenario", "2.3", "--load-fraction", "-1"], "must be > 0"),
    ],
)  # fmt: skip
def test_bad_load_options_are_refused_in_one_line(capsys, argv, message):
    assert message in _one_line_error(capsys, *argv)


def test_the_load_options_are_in_the_help(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for option in ("--load-scenario", "--load-on", "--load-off", "--load-fraction",
                   "--load-torque", "--report"):  # fmt: skip
        assert option in text
    assert "default 1/3 of --duration" in text
    assert "default 2/3 of --duration" in text


# -- per-motor defaults ------------------------------------------------------------------------


def test_ayasun_defaults_are_document_000s():
    assert motor_defaults("ayasun") == {"kp": 0.3, "ki": 1.0, "setpoint": 10.0}
    spec = _spec()
    assert (spec.kp, spec.ki, spec.setpoint) == (0.3, 1.0, 10.0)


def test_explicit_gains_win_over_the_motor_defaults():
    spec = _spec("--motor", "lab-1", "--kp", "2", "--ki", "0", "--setpoint", "20")
    assert (spec.kp, spec.ki, spec.setpoint) == (2.0, 0.0, 20.0)


@pytest.mark.parametrize("motor", LAB)
def test_lab_defaults_give_a_stable_loop_with_headroom(motor):
    d = motor_defaults(motor)
    params = get_motor(motor)
    margin = delay_margin(loop_equation(params, d["kp"], d["ki"]))
    # The range motor_defaults states (58–180 ms): a loop that tolerates a networked delay of
    # tens of ms, yet is not so weak that a load takes seconds to reject.
    assert 0.05 < margin.tau_star < 0.2
    # Closed-loop roots without delay, from the characteristic polynomial s·D(s) + (Kp·s + Ki)·N.
    num, den = params.transfer_function()
    roots = np.roots(np.polyadd(np.polymul([1.0, 0.0], den), np.polymul([d["kp"], d["ki"]], num)))
    assert max(roots.real) < -5.0  # slowest time constant under 0.2 s
    limits = preset_limits(motor)
    # The initial command of the step, and the steady one under the rated load, within v_max.
    assert d["kp"] * d["setpoint"] < limits.rated_voltage
    torque = LoadScenario("2.3").torque_on(motor)
    point = static_point(params, kp=d["kp"], ki=d["ki"], setpoint=d["setpoint"], torque=torque,
                         v_max=limits.rated_voltage)  # fmt: skip
    assert not point.clipped
    assert point.voltage < 0.7 * limits.rated_voltage


def test_static_point_under_p_control_is_document_003s_drop():
    lab = LAB_MOTOR_TABLE[0]
    params = get_motor("lab-1")
    k_phi = params.K
    k_m, k_s = 1.0 / k_phi, lab.r_armature_ohm / k_phi**2  # eqs. (3.25), (3.26)
    kp, r, torque = 2.0, 30.0, _rated_torque(1)
    free = static_point(params, kp=kp, ki=0.0, setpoint=r, torque=0.0, v_max=220.0)
    loaded = static_point(params, kp=kp, ki=0.0, setpoint=r, torque=torque, v_max=220.0)
    assert free.speed - loaded.speed == pytest.approx(k_s * torque / (1 + kp * k_m), rel=EXACT)
    assert loaded.current == pytest.approx(lab.i_load_a, rel=EXACT)  # eq. (3.4) at rest
    # With integral action the set-point is held; the voltage is then eq. (3.20)'s U_A.
    held = static_point(params, kp=kp, ki=5.0, setpoint=r, torque=torque, v_max=220.0)
    assert held.speed == r
    assert held.voltage == pytest.approx(k_phi * r + lab.i_load_a * lab.r_armature_ohm, rel=EXACT)
    clipped = static_point(params, kp=kp, ki=5.0, setpoint=100.0, torque=torque, v_max=220.0)
    assert clipped.clipped
    assert clipped.voltage == 220.0
    assert clipped.speed < 100.0


# -- the params file ---------------------------------------------------------------------------


def _file(tmp_path: Path, text: str) -> str:
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return str(path)


_SECTION = (
    "load_scenario:\n  ros__parameters:\n    scenario: load_in_steady_state\n"
    "    t_on: 0.5\n    t_off: 1.5\n    fraction: 0.5\n"
)


def test_the_file_section_gives_the_same_schedule_as_the_options(tmp_path):
    path = _file(tmp_path, _SECTION + "pi_controller:\n  ros__parameters:\n    kp: 2.0\n")
    from_file = _spec("--motor", "lab-6", "--params-file", path, "--duration", "2")
    from_options = _spec("--motor", "lab-6", "--load-scenario", "2.3", "--load-on", "0.5",
                         "--load-off", "1.5", "--load-fraction", "0.5",
                         "--duration", "2")  # fmt: skip
    assert from_file.load_schedule() == from_options.load_schedule()
    assert file_load_scenario(check_params_file(path, "lab-6")) == {
        "name": "load_in_steady_state", "t_on": 0.5, "t_off": 1.5, "fraction": 0.5,
    }  # fmt: skip


def test_the_shipped_config_has_no_scenario():
    assert file_load_scenario(check_params_file(ROOT / "config" / "testbed.yaml")) is None


@pytest.mark.parametrize(
    ("text", "argv", "message"),
    [
        (_SECTION, ["--load-scenario", "2.3"], "give the load scenario once"),
        (_SECTION + "dc_motor_sim:\n  ros__parameters:\n    load_torque: [0.5, 1.0]\n", [],
         "sets the motor's load_torque"),
        ("/**:\n  ros__parameters:\n    load_torque: [0.5, 1.0]\n", ["--load-scenario", "2.2"],
         "sets the motor's load_torque"),
        (_SECTION.replace("    fraction: 0.5\n", "    fraction: 0.5\n    speed: 3\n"), [],
         "has no key 'speed'"),
        ("load_scenario:\n  ros__parameters:\n    t_on: 1.0\n", [], "needs 'scenario'"),
        # Unquoted, YAML reads 2.3 as a float.
        ("load_scenario:\n  ros__parameters:\n    scenario: 2.3\n", [], "item numbers quoted"),
        (_SECTION.replace("0.5\n    t_off", "soon\n    t_off"), [], "t_on must be a finite"),
        (_SECTION.replace("fraction: 0.5", "fraction: .nan"), [], "fraction must be a finite"),
        (_SECTION + "/lab/load_scenario:\n  ros__parameters:\n    scenario: no_load\n", [],
         "more than one load_scenario"),
        (_SECTION.replace("t_off: 1.5", "t_off: 9.0"), [], "within the run"),
    ],
)  # fmt: skip
def test_bad_files_and_conflicts_are_refused(tmp_path, capsys, text, argv, message):
    path = _file(tmp_path, text)
    err = _one_line_error(capsys, "--motor", "lab-1", "--duration", "2", "--params-file", path,
                          *argv)  # fmt: skip
    assert message in err


def test_params_file_errors_name_the_section(tmp_path):
    path = _file(tmp_path, "load_scenario:\n  ros__parameters:\n    scenario: heavy\n")
    with pytest.raises(ParamsFileError, match="'load_scenario': scenario must be one of no_load"):
        check_params_file(path)


# -- the launch file ---------------------------------------------------------------------------


class _Configuration:
    """``LaunchConfiguration``: its ``perform`` reads the context's argument values."""

    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: dict[str, str]) -> str:
        return context[self.name]


class _Record:
    """An action or value of launch: it keeps what it was given."""

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


def _stand_in_modules() -> dict[str, types.ModuleType]:
    modules = {}
    for name, attrs in {
        "launch": {},
        "launch.actions": {"DeclareLaunchArgument": _Record, "OpaqueFunction": _Record},
        "launch.launch_description": {"LaunchDescription": _Record},
        "launch.substitutions": {"LaunchConfiguration": _Configuration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": _Record},
        "launch_ros.parameter_descriptions": {"ParameterValue": _Record},
    }.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        modules[name] = module
    return modules


@pytest.fixture
def launch_nodes(monkeypatch):
    """Evaluate the launch file's nodes for argument overrides: name → its parameter dicts."""
    for name, module in _stand_in_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("testbed_launch", LAUNCH)
    launch = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch)

    def evaluate(**overrides: str) -> dict[str, list]:
        description = launch.generate_launch_description()
        *declared, opaque = description.args[0]
        context = {d.args[0]: d.kwargs["default_value"] for d in declared}
        context.update(overrides)
        nodes = opaque.kwargs["function"](context)
        return {n.kwargs["name"]: n.kwargs["parameters"] for n in nodes}

    evaluate.module = launch
    return evaluate


def test_launch_declares_the_scenarios_as_choices(launch_nodes):
    assert launch_nodes.module.CHOICES["load_scenario"] == ("", *LOAD_SCENARIO_NAMES)
    for name in ("load_scenario", "load_on", "load_off", "load_fraction", "load_torque"):
        assert launch_nodes.module.ARGUMENTS[name][0] == ""


def test_launch_gives_the_motor_the_runs_schedule(launch_nodes):
    nodes = launch_nodes(motor="lab-7", load_scenario="2.3", duration="3.0", load_fraction="0.75")
    expected = _spec("--motor", "lab-7", "--load-scenario", "2.3", "--duration", "3",
                     "--load-fraction", "0.75").load_schedule().to_flat()  # fmt: skip
    assert nodes["dc_motor_sim"][0]["load_torque"] == expected
    # The controller gets the motor's defaults, as ncs-testbed run gives them.
    d = motor_defaults("lab-7")
    assert {k: nodes["pi_controller"][0][k] for k in d} == d


def test_launch_without_a_scenario_sets_no_load_and_ayasun_gains(launch_nodes):
    nodes = launch_nodes()
    assert "load_torque" not in nodes["dc_motor_sim"][0]
    assert {k: nodes["pi_controller"][0][k] for k in ("kp", "ki", "setpoint")} == {
        "kp": 0.3, "ki": 1.0, "setpoint": 10.0,
    }  # fmt: skip
    assert launch_nodes(kp="1")["pi_controller"][0]["kp"] == 1.0


def test_launch_reads_the_params_files_section(launch_nodes, tmp_path):
    path = _file(tmp_path, _SECTION)
    nodes = launch_nodes(motor="lab-6", params_file=path, duration="2.0")
    expected = _spec("--motor", "lab-6", "--params-file", path, "--duration", "2")
    assert nodes["dc_motor_sim"][0]["load_torque"] == expected.load_schedule().to_flat()
    assert nodes["dc_motor_sim"][-1] == path  # the file still reaches the node, last


@pytest.mark.parametrize(
    ("overrides", "error", "message"),
    [
        ({"load_on": "1.0"}, ValueError, "need load_scenario"),
        ({"load_scenario": "2.3"}, SpecError, "motor ayasun has no rated load"),
        ({"load_scenario": "2.3", "motor": "lab-1", "load_on": "soon"}, ValueError,
         "load_on:='soon' is not a number"),
    ],
)  # fmt: skip
def test_launch_refuses_what_the_run_refuses(launch_nodes, overrides, error, message):
    with pytest.raises(error, match=message):
        launch_nodes(**overrides)


# -- the report's figures ----------------------------------------------------------------------


def test_figures_are_written_and_refuse_bad_input(tmp_path):
    t = np.linspace(0.0, 3.0, 301)
    speed = 10.0 * (1.0 - np.exp(-5.0 * t))
    schedule = LoadScenario("2.3", torque=0.1).schedule("ayasun", 3.0)
    files = [
        plot_speed(tmp_path / "s.png", t, speed, setpoint=10.0, events=[1.0, 2.0]),
        plot_current(tmp_path / "c.png", t, speed / 10.0, predicted=[(0.0, 1.0, 0.0)]),
        plot_load(tmp_path / "l.png", schedule, 3.0),
    ]
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match=r"must end in \.png"):
        plot_speed(tmp_path / "s.jpg", t, speed, setpoint=10.0)
    with pytest.raises(ValueError, match="one length"):
        plot_current(tmp_path / "c.png", t, speed[:-1])
    with pytest.raises(ValueError, match="finite"):
        plot_speed(tmp_path / "s.png", t, speed * np.nan, setpoint=10.0)
