"""The structure_controller's parameter table, its layout check and its names (pure)."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from ncs_nodekit.status_names import STRUCTURE_CONTROLLER, TASKS
from ncs_nodekit.table import TIME_MODE, defaults
from structure_controller import Channel, StructureConfigError, StructureLaw
from structure_controller.parameters import (
    COMMAND_TOPIC,
    PARAMETERS,
    SENSOR_STOREYS,
    SENSOR_STOREYS_DEFAULT,
    channel_topic,
    check_layout,
    check_values,
    storey_name,
)

DEFAULTS = defaults(PARAMETERS)
LAYOUT = {"sensor_weights", "n_storeys", "actuator_storey", "position_limit", "velocity_limit"}
RUNTIME = {"mu", "k0", "k1", "k2", "integrator", "force_limit", "diagnostics_period"}


def test_the_table_is_well_formed():
    names = [p.name for p in PARAMETERS]
    assert len(names) == len(set(names))
    assert TIME_MODE.name not in names, "time_mode is declared by ncs_nodekit.params"
    assert SENSOR_STOREYS not in names, "an integer array: declared by the node"
    assert set(names) == LAYOUT | RUNTIME
    for p in PARAMETERS:
        assert p.description, p.name
        assert p.read_only == (p.name in LAYOUT), p.name


def test_the_defaults_are_document_001_example_6_1():
    # Document 001 §6, Example 6.1 and Figs. 2-5: actuator and sensor at storey 4 of the
    # five-storey frame (j = 4, s_1 = 4, a_4 = 1), velocity feedback τ_c(s) = s (eq. 24 with
    # K1 = 1, K0 = K2 = 0), and μ = 20, the gain of the stable collocated run of Fig. 4.
    assert SENSOR_STOREYS_DEFAULT == (4,)
    assert DEFAULTS["sensor_weights"] == (1.0,)
    assert DEFAULTS["n_storeys"] == 5
    assert DEFAULTS["actuator_storey"] == 4
    assert (DEFAULTS["k0"], DEFAULTS["k1"], DEFAULTS["k2"]) == (0.0, 1.0, 0.0)
    assert DEFAULTS["mu"] == 20.0
    assert DEFAULTS["force_limit"] == math.inf


def test_the_defaults_make_a_valid_law():
    check_values(DEFAULTS)
    channels = check_layout(
        SENSOR_STOREYS_DEFAULT,
        DEFAULTS["sensor_weights"],
        DEFAULTS["n_storeys"],
        DEFAULTS["actuator_storey"],
    )
    assert channels == (Channel(4, 1.0),)
    law = StructureLaw(channels, **{k: DEFAULTS[k] for k in ("mu", "k0", "k1", "k2", "integrator")})
    # u = −μ·a·K1·ẋ = −20·1·1·0.01 N for ẋ = 0.01 m/s (x does not enter: K0 = K2 = 0).
    assert law.on_sample(1, 0, 0.5, 0.01).force == pytest.approx(-0.2, rel=1e-15)


def test_a_layout_gives_one_channel_per_storey_in_order():
    channels = check_layout([4, 2, 4], [1.0, 0.5, -2], 5, 4)
    assert channels == (Channel(4, 1.0), Channel(2, 0.5), Channel(4, -2.0))
    assert isinstance(channels[2].weight, float)


@pytest.mark.parametrize(
    ("storeys", "weights", "n", "j", "message"),
    [
        ([], [], 5, 4, "at least one storey"),
        ([4, 2], [1.0], 5, 4, "one weight per sensor_storeys entry: 2 storeys, 1 weights"),
        ([0], [1.0], 5, 4, r"sensor_storeys\[0\] must be an integer in 1..5"),
        ([4, 6], [1.0, 1.0], 5, 4, r"sensor_storeys\[1\] must be an integer in 1..5"),
        ([True], [1.0], 5, 4, r"sensor_storeys\[0\]"),
        ([4], [math.nan], 5, 4, r"sensor_weights\[0\] must be a finite number"),
        ([4], [math.inf], 5, 4, r"sensor_weights\[0\]"),
        ([4, 2], [0.0, 0.0], 5, 4, "every sensor weight is 0"),
        ([4], [1.0], 5, 6, "actuator_storey must be an integer in 1..5"),
        ([4], [1.0], 5, 0, "actuator_storey"),
        ([1], [1.0], 0, 1, "n_storeys must be an integer >= 1"),
    ],
)
def test_a_bad_layout_is_refused_with_the_reason(storeys, weights, n, j, message):
    with pytest.raises(StructureConfigError, match=message):
        check_layout(storeys, weights, n, j)


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("mu", -1.0, "mu must be finite and >= 0"),
        ("mu", math.nan, "mu must be finite"),
        ("k0", -1.0, "k0"),
        ("k1", math.inf, "k1"),
        ("k2", math.nan, "k2"),
        ("integrator", "euler", "integrator must be one of"),
        ("force_limit", 0.0, "force_limit must be > 0"),
        ("force_limit", math.nan, "force_limit must be > 0"),
        ("position_limit", 0.0, r"position_limit must be a finite number > 0 \(m\)"),
        ("velocity_limit", math.inf, r"velocity_limit must be a finite number > 0 \(m/s\)"),
    ],
)
def test_a_bad_value_is_refused_with_the_reason(name, value, message):
    values = {**DEFAULTS, name: value}
    with pytest.raises(StructureConfigError, match=message):
        check_values(values)


def test_topics_names_and_the_status():
    assert [channel_topic(k) for k in (1, 2, 10)] == [
        "controller/channel_1",
        "controller/channel_2",
        "controller/channel_10",
    ]
    assert COMMAND_TOPIC == "controller/command"
    assert storey_name(4) == "storey_4"
    assert TASKS["structure_controller"] == "controller"
    assert STRUCTURE_CONTROLLER == "structure_controller: controller"


def test_the_core_imports_no_rclpy():
    code = (
        "import sys, structure_controller, structure_controller.parameters; "
        "print('rclpy' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert done.stdout.strip() == "False", done.stderr
