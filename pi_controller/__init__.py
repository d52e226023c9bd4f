"""pi_controller: the PI speed controller (a pure core, and its rclpy node in ``node.py``).

Re-exports the discrete PI law (:mod:`pi_controller.law`): its difference equations, state-space
and pulse-transfer forms, output limits with clamping anti-windup, and input validation. Nothing
here imports rclpy.
"""

from .law import (
    DEFAULT_INTEGRATOR,
    INTEGRATORS,
    ControllerConfigError,
    InvalidSampleError,
    PILaw,
    discrete_state_space,
    is_valid_sample,
    transfer_function_z,
)

__all__ = [
    "DEFAULT_INTEGRATOR",
    "INTEGRATORS",
    "ControllerConfigError",
    "InvalidSampleError",
    "PILaw",
    "discrete_state_space",
    "is_valid_sample",
    "transfer_function_z",
]
