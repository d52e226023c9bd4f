"""Tests of the load-torque schedule (dc_motor_sim.load) and the doc 003 §3.6 scenarios.

All values are compared exactly: the schedule only stores float(value) and looks them up.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dc_motor_sim.load import LOAD_SCENARIOS, LoadSchedule, scenario
from dc_motor_sim.model import MotorParameterError

# ---------------------------------------------------------------- parsing


def test_from_flat_parses_pairs_and_round_trips() -> None:
    sched = LoadSchedule.from_flat([0.5, 2.0, 1.5, -1.0, 3, 0])
    assert sched.steps == ((0.5, 2.0), (1.5, -1.0), (3.0, 0.0))
    assert sched.times == (0.5, 1.5, 3.0)
    assert sched.torques == (2.0, -1.0, 0.0)
    assert sched.to_flat() == [0.5, 2.0, 1.5, -1.0, 3.0, 0.0]
    assert LoadSchedule.from_flat(sched.to_flat()) == sched


def test_from_flat_empty_means_no_load() -> None:
    sched = LoadSchedule.from_flat([])
    assert sched == LoadSchedule(())
    assert sched.torque_at(0.0) == 0.0
    assert sched.torque_at(1e9) == 0.0


def test_from_flat_accepts_numpy_arrays() -> None:
    sched = LoadSchedule.from_flat(np.array([0.0, 1.25]))
    assert sched.steps == ((0.0, 1.25),)


@pytest.mark.parametrize(
    ("values", "index"),
    [
        ([0.0, 1.0, 2.0], "2"),  # odd length: the last element has no partner
        ([-0.1, 1.0], "0"),  # negative time
        ([0.0, 1.0, 0.0, 2.0], "2"),  # not strictly increasing (equal)
        ([1.0, 1.0, 0.5, 2.0], "2"),  # decreasing
        ([0.0, math.nan], "1"),  # NaN torque
        ([0.0, 1.0, math.inf, 2.0], "2"),  # infinite time
        ([0.0, -math.inf], "1"),  # infinite torque
        ([0.0, 1.0, 1.0, "2"], "3"),  # not a number
        ([True, 1.0], "0"),  # bool is refused, not read as 1
    ],
)
def test_from_flat_bad_element_names_load_torque_and_index(values: list, index: str) -> None:
    with pytest.raises(MotorParameterError, match=rf"load_torque.*\b{index}\b"):
        LoadSchedule.from_flat(values)


def test_from_flat_refuses_non_sequence() -> None:
    with pytest.raises(MotorParameterError, match="load_torque"):
        LoadSchedule.from_flat(3.0)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("steps", "index"),
    [
        (((0.0, 1.0), (0.0, 2.0)), 1),
        (((-1.0, 1.0),), 0),
        (((0.0, 1.0), (1.0,)), 1),
        (((0.0, math.nan),), 0),
        ((5.0,), 0),
    ],
)
def test_constructor_bad_step_names_the_step(steps: tuple, index: int) -> None:
    with pytest.raises(MotorParameterError, match=rf"steps\[{index}\]"):
        LoadSchedule(steps)


# ---------------------------------------------------------------- lookup


def test_torque_is_zero_before_first_step_and_right_continuous() -> None:
    sched = LoadSchedule(((1.0, 5.0), (2.0, -3.0)))
    assert sched.torque_at(0.0) == 0.0
    assert sched.torque_at(math.nextafter(1.0, 0.0)) == 0.0
    assert sched.torque_at(1.0) == 5.0  # the new torque applies at the step instant
    assert sched.torque_at(1.5) == 5.0
    assert sched.torque_at(2.0) == -3.0
    assert sched.torque_at(100.0) == -3.0


def test_step_at_zero_applies_from_the_start() -> None:
    assert LoadSchedule(((0.0, 2.0),)).torque_at(0.0) == 2.0


def test_breakpoints_are_strictly_inside() -> None:
    sched = LoadSchedule(((1.0, 5.0), (2.0, -3.0), (3.0, 0.0)))
    assert sched.breakpoints_between(0.0, 4.0) == (1.0, 2.0, 3.0)
    assert sched.breakpoints_between(1.0, 3.0) == (2.0,)  # endpoints excluded
    assert sched.breakpoints_between(1.5, 1.9) == ()
    assert sched.breakpoints_between(3.0, 10.0) == ()


def test_schedule_is_immutable_and_hashable() -> None:
    sched = LoadSchedule(((1.0, 5.0),))
    with pytest.raises(AttributeError):
        sched.steps = ()  # type: ignore[misc]
    assert hash(sched) == hash(LoadSchedule([[1, 5]]))  # type: ignore[arg-type]


# ---------------------------------------------------------------- doc 003 scenarios


def test_scenario_names() -> None:
    assert LOAD_SCENARIOS == ("no_load", "load_at_start", "load_in_steady_state")


def test_no_load_scenario_item_2_1() -> None:
    assert scenario("no_load", 10.0) == LoadSchedule(())
    assert scenario("2.1", 10.0, t_on=1.0, t_off=2.0) == LoadSchedule(())


def test_load_at_start_scenario_item_2_2() -> None:
    assert scenario("load_at_start", 10.0, t_off=4.0).steps == ((0.0, 10.0), (4.0, 0.0))
    assert scenario("2.2", 10.0).steps == ((0.0, 10.0),)  # never removed


def test_load_in_steady_state_scenario_item_2_3() -> None:
    sched = scenario("load_in_steady_state", 10.0, t_on=2.0, t_off=5.0)
    assert sched.steps == ((2.0, 10.0), (5.0, 0.0))
    assert [sched.torque_at(t) for t in (1.0, 2.0, 4.9, 5.0)] == [0.0, 10.0, 10.0, 0.0]
    assert scenario("2.3", 10.0, t_on=2.0).steps == ((2.0, 10.0),)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("full_load", 1.0), "unknown load scenario"),
        (("load_at_start", math.nan), "rated_torque"),
        (("load_at_start", 1.0, 1.0), "t_on"),
        (("load_in_steady_state", 1.0, 0.0), "t_on"),
        (("load_in_steady_state", 1.0, -1.0), "t_on"),
        (("load_in_steady_state", 1.0, 2.0, 2.0), "t_off"),
        (("load_at_start", 1.0, 0.0, math.nan), "t_off"),
    ],
)
def test_scenario_bad_input(args: tuple, match: str) -> None:
    with pytest.raises(MotorParameterError, match=match):
        scenario(*args)
