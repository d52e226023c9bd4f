"""The nodes' parameter tables agree with the configuration, the launch file and the LoopSpec.

Each difference that is meant is named here with its reason; any other disagreement fails.
The launch file is read as text (its module-level dicts, through the AST): launch cannot be
imported here.
"""

from __future__ import annotations

import ast
import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from dc_motor_sim.parameters import PARAMETERS as MOTOR
from delay_relay.parameters import DELAY_PARAMETERS, LOSS_PARAMETERS
from delay_relay.parameters import PARAMETERS as RELAY
from ncs_nodekit.table import TIME_MODE, Param, defaults
from ncs_testbed.load_spec import motor_defaults
from ncs_testbed.spec import LoopSpec, RelaySpec
from pi_controller.parameters import PARAMETERS as CONTROLLER

ROOT = Path(__file__).resolve().parents[1]
TABLES = {"dc_motor_sim": MOTOR, "pi_controller": CONTROLLER, "delay_relay": RELAY}

# What the launcher (and the launch file) pass on purpose with another value than the node's
# own default, by node and parameter, with the reason.
LAUNCHER_DIFFERENCES = {
    ("dc_motor_sim", "omega_trip"): (1000.0, "the launcher arms the divergence trip (node: off)"),
    ("dc_motor_sim", "diagnostics_period"): (0.5, "the launcher's summary wants fresher counters"),
    ("pi_controller", "diagnostics_period"): (0.5, "the same period for every node of a run"),
    ("delay_relay", "statistics_period"): (0.5, "the same period for every node of a run"),
    # LoopSpec.setpoint is the step applied once the loop runs; the controller starts at
    # LoopSpec.initial_setpoint (= the node's 0), and the launch file's setpoint is that step.
    ("pi_controller", "setpoint"): (10.0, "the run's step, applied after the start"),
}  # fmt: skip


def _default(node: str, name: str) -> object:
    return defaults(TABLES[node])[name]


def _expected(node: str, name: str) -> object:
    """The value a launcher should pass: the deliberate difference, or the node's default."""
    if (node, name) in LAUNCHER_DIFFERENCES:
        return LAUNCHER_DIFFERENCES[(node, name)][0]
    return _default(node, name)


def _launch_constants() -> dict[str, object]:
    """The launch file's module-level constants (names resolved among them)."""
    tree = ast.parse((ROOT / "launch" / "testbed.launch.py").read_text())
    out: dict[str, object] = {}

    def value(node: ast.expr) -> object:
        if isinstance(node, ast.Name):
            return out[node.id]
        if isinstance(node, ast.Dict):
            return {value(k): value(v) for k, v in zip(node.keys, node.values, strict=True)}
        if isinstance(node, ast.Tuple):
            return tuple(value(e) for e in node.elts)
        return ast.literal_eval(node)

    for stmt in tree.body:
        if isinstance(stmt, ast.Assign) and isinstance(stmt.targets[0], ast.Name):
            name = stmt.targets[0].id
            if name.isupper():
                out[name] = value(stmt.value)
    return out


def test_every_table_is_well_formed():
    for node, table in TABLES.items():
        names = [p.name for p in table]
        assert len(names) == len(set(names)), node
        assert TIME_MODE.name not in names, "time_mode is declared by ncs_nodekit.params"
        for p in table:
            assert p.description, (node, p.name)
            if p.range is not None and p.default is not None:
                assert p.range[0] <= p.default <= p.range[1], (node, p.name)


def test_relay_model_parameters_are_in_the_table():
    assert {p.name for p in RELAY} >= DELAY_PARAMETERS | LOSS_PARAMETERS


def test_param_infers_and_checks_types():
    assert Param("a", 1.0, "x").type == "double"
    assert Param("a", True, "x").type == "bool"
    assert Param("a", ("/t",), "x").type == "string_array"
    with pytest.raises(ValueError, match="give a type"):
        Param("a", None, "x")
    with pytest.raises(ValueError, match="range needs a number"):
        Param("a", "s", "x", (0, 1))


def test_config_file_agrees_with_the_tables():
    config = yaml.safe_load((ROOT / "config" / "testbed.yaml").read_text())
    for node, section in config.items():
        for name, value in section["ros__parameters"].items():
            assert value == _default(node, name), (node, name)


def test_launch_file_agrees_with_the_tables():
    c = _launch_constants()
    for node, values in (
        ("dc_motor_sim", c["MOTOR"]),
        ("pi_controller", c["CONTROLLER"]),
        ("delay_relay", c["CHANNEL"]),
    ):
        for name, value in values.items():
            assert value == _expected(node, name), (node, name)
    args = {name: default for name, (default, _) in c["ARGUMENTS"].items()}
    # Empty gains and set-point mean the chosen motor's defaults; those of the default motor
    # are the controller's table defaults.
    assert args["kp"] == args["ki"] == args["setpoint"] == ""
    defaults = motor_defaults(args["motor"])
    assert defaults["kp"] == _default("pi_controller", "kp")
    assert defaults["ki"] == _default("pi_controller", "ki")
    assert defaults["setpoint"] == _expected("pi_controller", "setpoint")
    assert float(args["delay_feedback"]) == _default("delay_relay", "delay")
    assert float(args["delay_feedforward"]) == _default("delay_relay", "delay")
    assert args["time_mode"] == TIME_MODE.default


def test_loop_spec_agrees_with_the_tables():
    spec = {f.name: f.default for f in dataclasses.fields(LoopSpec)}
    for name in ("motor", "rate_hz", "command_timeout", "omega_trip", "noise_std"):
        assert spec[name] == _expected("dc_motor_sim", name), name
    # None: the preset's rated voltage, which is the node's default (for every preset).
    assert spec["v_max"] is None
    assert LoopSpec().v_max_applied() == _default("dc_motor_sim", "v_max")
    # LoopSpec.seed is the run's seed; the motor gets it as is (the relays 2S and 2S + 1).
    assert spec["seed"] == _default("dc_motor_sim", "seed")
    for name in ("kp", "ki", "integrator", "setpoint"):
        assert spec[name] == _expected("pi_controller", name), name
    assert spec["initial_setpoint"] == _default("pi_controller", "setpoint")
    assert spec["diagnostics_period"] == _expected("dc_motor_sim", "diagnostics_period")
    assert spec["time_mode"] == TIME_MODE.default


def test_relay_spec_agrees_with_the_relay_table():
    for f in dataclasses.fields(RelaySpec):
        assert f.default == _default("delay_relay", f.name), f.name


def test_tables_are_pure():
    # The cores stay importable without rclpy (their tables come from ncs_nodekit.table).
    code = (
        "import sys, dc_motor_sim.parameters, pi_controller.parameters, "
        "delay_relay.parameters, ncs_nodekit.status_names; print('rclpy' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert done.stdout.split() == ["False"]
