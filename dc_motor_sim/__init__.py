"""Simulated DC motor: the pure model core (no ROS import).

Re-exports the linear motor model (:mod:`dc_motor_sim.model`), the named
presets of doc 000 (Ayasun 2013) and doc 003 (lab work 3)
(:mod:`dc_motor_sim.presets`), and the event-driven exact simulator with its
load schedule and command watchdog. The rclpy node is :mod:`dc_motor_sim.node`
(not imported here, so the core stays importable without ROS).
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

# Where each public name lives. A submodule is imported on the first use of one of its
# names, so that importing one submodule (which runs this file) does not import them all.
_WHERE = {
    "AYASUN_2013": "model",
    "CommandWatchdog": "watchdog",
    "DCMotorParams": "model",
    "LAB_MOTOR_TABLE": "presets",
    "LOAD_SCENARIOS": "load",
    "LabMotorNameplate": "presets",
    "LoadSchedule": "load",
    "MOTOR_PRESETS": "presets",
    "MotorParameterError": "model",
    "MotorSimulator": "simulator",
    "RECOMMENDED_ALPHA_RANGE": "presets",
    "Sample": "simulator",
    "SeparatelyExcitedMotor": "presets",
    "StateSpace": "model",
    "derive_lab_motor": "presets",
    "discretize_motor": "discretize",
    "get_lab_motor": "presets",
    "get_motor": "presets",
    "scenario": "load",
    "zoh_discretize": "model",
}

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


def __getattr__(name: str) -> Any:
    """Import a public name's submodule on first use (PEP 562)."""
    try:
        submodule = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(import_module(f"{__name__}.{submodule}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})
