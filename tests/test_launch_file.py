"""The launch file, read as source: its arguments, their choices, and the namespace of its nodes.

``launch`` and ``launch_ros`` cannot be installed here, so the file is parsed with :mod:`ast`
and its literal tables are evaluated with :func:`ast.literal_eval`. The choices are compared
with the cores' own tuples, so a kind added to a core and forgotten here fails the test.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from dc_motor_sim.presets import MOTOR_PRESETS
from delay_relay.channel import ORDER_POLICIES
from delay_relay.loss import LOSS_KINDS
from delay_relay.models import DELAY_KINDS
from ncs_nodekit.table import TIME_MODES
from pi_controller.law import INTEGRATORS

LAUNCH = Path(__file__).resolve().parents[1] / "launch" / "testbed.launch.py"
TREE = ast.parse(LAUNCH.read_text())


def _assignments() -> dict[str, ast.expr]:
    return {
        node.targets[0].id: node.value
        for node in TREE.body
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name)
    }


def _value(expr: ast.expr, names: dict[str, ast.expr]):
    """A literal, where names of other module-level literals are allowed (``_ORDERS``)."""
    if isinstance(expr, ast.Name):
        return _value(names[expr.id], names)
    if isinstance(expr, ast.Dict):
        return {
            _value(k, names): _value(v, names) for k, v in zip(expr.keys, expr.values, strict=True)
        }
    return ast.literal_eval(expr)


NAMES = _assignments()
ARGUMENTS = _value(NAMES["ARGUMENTS"], NAMES)
CHOICES = _value(NAMES["CHOICES"], NAMES)


def test_declared_arguments():
    assert set(ARGUMENTS) == {
        "kp", "ki", "setpoint", "delay_feedback", "delay_feedforward", "params_file",
        "time_mode", "duration", "namespace", "motor", "integrator",
        "feedback_delay_model", "feedforward_delay_model", "feedback_loss_model",
        "feedforward_loss_model", "feedback_order", "feedforward_order",
        "load_scenario", "load_on", "load_off", "load_fraction", "load_torque",
    }  # fmt: skip
    assert ARGUMENTS["namespace"][0] == ""  # the root, as without the argument


@pytest.mark.parametrize(
    ("name", "core"),
    [
        ("time_mode", TIME_MODES),
        ("motor", MOTOR_PRESETS),
        ("integrator", INTEGRATORS),
        ("feedback_delay_model", DELAY_KINDS),
        ("feedforward_delay_model", DELAY_KINDS),
        ("feedback_loss_model", LOSS_KINDS),
        ("feedforward_loss_model", LOSS_KINDS),
        ("feedback_order", ORDER_POLICIES),
        ("feedforward_order", ORDER_POLICIES),
    ],
)
def test_choices_are_the_cores_tuples(name, core):
    assert tuple(CHOICES[name]) == tuple(core)
    assert ARGUMENTS[name][0] in core  # the default is one of the choices


def test_only_declared_arguments_have_choices():
    assert set(CHOICES) <= set(ARGUMENTS)


def _calls(name: str) -> list[ast.Call]:
    return [
        n
        for n in ast.walk(TREE)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == name
    ]


def _is_configuration(expr: ast.expr, argument: str) -> bool:
    return (
        isinstance(expr, ast.Call)
        and isinstance(expr.func, ast.Name)
        and expr.func.id == "LaunchConfiguration"
        and [ast.literal_eval(a) for a in expr.args] == [argument]
    )


def test_choices_reach_the_declarations():
    (declare,) = _calls("DeclareLaunchArgument")
    assert "{'choices': list(CHOICES[name])} if name in CHOICES" in ast.unparse(declare)


def test_every_node_gets_the_namespace():
    nodes = _calls("Node")
    # The motor, the controller, the time owner and the relay helper (called twice).
    executables = {
        ast.literal_eval(k.value) for n in nodes for k in n.keywords if k.arg == "executable"
    }
    assert executables == {"dc_motor_sim", "pi_controller", "lockstep_clock", "delay_relay"}
    for node in nodes:
        (ns,) = [k.value for k in node.keywords if k.arg == "namespace"]
        assert _is_configuration(ns, "namespace"), ast.unparse(node)


def test_the_time_owner_names_its_participants_relative_to_its_namespace():
    (owner,) = [
        n
        for n in _calls("Node")
        if any(k.arg == "executable" and ast.literal_eval(k.value) == "lockstep_clock"
               for k in n.keywords)
    ]  # fmt: skip
    text = ast.unparse(owner)
    assert "'participants': list(NAMES)" in text
    assert all(not n.startswith("/") for n in _value(NAMES["NAMES"], NAMES))


@pytest.mark.parametrize(
    ("parameter", "argument"),
    [
        ("motor", "motor"),
        ("integrator", "integrator"),
        ("delay_model", "{name}_delay_model"),
        ("loss_model", "{name}_loss_model"),
        ("order", "{name}_order"),
    ],
)
def test_enumerated_arguments_reach_the_node_parameters(parameter, argument):
    # The parameter dictionaries hold `parameter: LaunchConfiguration(argument)` (per relay, an
    # f-string on the relay's name).
    found = []
    for d in (n for n in ast.walk(TREE) if isinstance(n, ast.Dict)):
        for k, v in zip(d.keys, d.values, strict=True):
            if isinstance(k, ast.Constant) and k.value == parameter and isinstance(v, ast.Call):
                found.append(ast.unparse(v))
    if "{name}" in argument:
        assert f"LaunchConfiguration(f'{argument}')" in found
    else:
        assert f"LaunchConfiguration('{argument}')" in found
