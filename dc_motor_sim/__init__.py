"""Simulated DC motor: the pure model core (no ROS import).

Re-exports the linear motor model (:mod:`dc_motor_sim.model`), the named
presets of doc 000 (Ayasun 2013) and doc 003 (lab work 3)
(:mod:`dc_motor_sim.presets`), and the event-driven exact simulator with its
load schedule and command watchdog. The rclpy node is :mod:`dc_motor_sim.node`
(not imported here, so the core stays importable without ROS).
"""

from .discretize import discretize_motor
from .load import LOAD_SCENARIOS, LoadSchedule, scenario
from .model import AYASUN_2013, DCMotorParams, MotorParameterError, StateSpace, zoh_discretize
from .presets import (
    LAB_MOTOR_TABLE,
    MOTOR_PRESETS,
    RECOMMENDED_ALPHA_RANGE,
    LabMotorNameplate,
    SeparatelyExcitedMotor,
    derive_lab_motor,
    get_lab_motor,
    get_motor,
)
from .simulator import MotorSimulator, Sample
from .watchdog import CommandWatchdog

__all__ = [
    "AYASUN_2013",
    "LAB_MOTOR_TABLE",
    "LOAD_SCENARIOS",
    "MOTOR_PRESETS",
    "RECOMMENDED_ALPHA_RANGE",
    "CommandWatchdog",
    "DCMotorParams",
    "LabMotorNameplate",
    "LoadSchedule",
    "MotorParameterError",
    "MotorSimulator",
    "Sample",
    "SeparatelyExcitedMotor",
    "StateSpace",
    "derive_lab_motor",
    "discretize_motor",
    "get_lab_motor",
    "get_motor",
    "scenario",
    "zoh_discretize",
]
