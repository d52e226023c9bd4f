"""The shear_frame_sim node's parameter table and its checks (shear_frame_sim.parameters)."""

from __future__ import annotations

import math

import pytest

from ncs_nodekit.table import TIME_MODE, defaults
from shear_frame_sim.model import ShearFrame, ShearFrameError, get_frame
from shear_frame_sim.parameters import (
    DEFAULT_ACTUATOR,
    DEFAULT_PRESET,
    PARAMETERS,
    check_force_limit,
    check_initial,
    parameter_table,
    trip_threshold,
)

NAMES = {
    "preset",
    "actuator",
    "rate_hz",
    "command_timeout",
    "force_limit",
    "displacement_trip",
    "reset_trip",
    "ground",
    "ground_scale",
    "ground_seed",
    "ground_start",
    "initial_displacement",
    "initial_velocity",
    "diagnostics_period",
}
# Fixed for a run: the frame and where its actuator is, the earthquake, and the initial state.
READ_ONLY = {
    "preset",
    "actuator",
    "ground",
    "ground_seed",
    "ground_start",
    "initial_displacement",
    "initial_velocity",
}


def test_table_names_types_and_read_only_flags() -> None:
    names = [p.name for p in PARAMETERS]
    assert len(names) == len(set(names))
    assert set(names) == NAMES
    assert TIME_MODE.name not in names  # declared by ncs_nodekit.params
    assert {p.name for p in PARAMETERS if p.read_only} == READ_ONLY
    types = {p.name: p.type for p in PARAMETERS}
    assert types["initial_displacement"] == types["initial_velocity"] == "double_array"
    assert types["actuator"] == types["ground_seed"] == "int"
    assert types["ground"] == types["preset"] == "string"
    assert types["reset_trip"] == "bool"


def test_every_default_is_inside_its_range_and_described() -> None:
    for p in PARAMETERS:
        assert p.description, p.name
        if p.range is not None:
            lo, hi = p.range
            assert lo <= p.default <= hi, p.name


def test_defaults_are_document_001_example_6_1() -> None:
    # Document 001 §6, Example 6.1: the five-storey frame (response runs with the Table's modal
    # damping) with the controller at mass 4.
    d = defaults(PARAMETERS)
    assert d["preset"] == DEFAULT_PRESET == "udwadia5"
    assert d["actuator"] == DEFAULT_ACTUATOR == 4
    assert d["ground"] == ""
    assert d["ground_scale"] == 1.0
    assert d["displacement_trip"] == 0.0  # off, as the motor's omega_trip
    assert d["initial_displacement"] is None
    assert d["initial_velocity"] is None


def test_actuator_range_is_the_frames_storeys() -> None:
    actuator = {p.name: p for p in PARAMETERS}["actuator"]
    assert actuator.range == (1, 5)
    one = ShearFrame((1.0,), (100.0,), (0.0,), "one")
    table = {p.name: p for p in parameter_table(one)}
    assert table["actuator"].range == (1, 1)
    assert table["actuator"].default == 1
    assert parameter_table(get_frame("udwadia5-undamped"))[0].name == "preset"


def test_force_limit_check() -> None:
    assert check_force_limit(250.0) == 250.0
    assert check_force_limit(7) == 7.0
    for bad in (0.0, -1.0, 2e9, math.nan, True, "5"):
        with pytest.raises(ShearFrameError, match="force_limit"):
            check_force_limit(bad)


def test_trip_threshold_zero_is_off() -> None:
    assert trip_threshold(0.0) == math.inf
    assert trip_threshold(0.25) == 0.25


def test_initial_vector_check() -> None:
    assert check_initial(None, 3, "x") == [0.0, 0.0, 0.0]
    assert check_initial([], 2, "x") == [0.0, 0.0]
    assert check_initial([1, 2.5], 2, "x") == [1.0, 2.5]
    with pytest.raises(ShearFrameError, match="initial_velocity must be empty or 3"):
        check_initial([1.0, 2.0], 3, "initial_velocity")
    with pytest.raises(ShearFrameError, match="finite"):
        check_initial([1.0, math.inf], 2, "x")
