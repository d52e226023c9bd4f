"""Simulated DC motor: the pure model core (no ROS import).

Re-exports the linear motor model (:mod:`dc_motor_sim.model`) and the named
presets of doc 000 (Ayasun 2013) and doc 003 (lab work 3)
(:mod:`dc_motor_sim.presets`).
"""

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

__all__ = [
    "AYASUN_2013",
    "LAB_MOTOR_TABLE",
    "MOTOR_PRESETS",
    "RECOMMENDED_ALPHA_RANGE",
    "DCMotorParams",
    "LabMotorNameplate",
    "MotorParameterError",
    "SeparatelyExcitedMotor",
    "StateSpace",
    "derive_lab_motor",
    "get_lab_motor",
    "get_motor",
    "zoh_discretize",
]
