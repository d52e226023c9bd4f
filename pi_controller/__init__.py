"""pi_controller: the PI speed controller (a pure core, and its rclpy node in ``node.py``).

Re-exports the discrete PI law (:mod:`pi_controller.law`): its difference equations, state-space
and pulse-transfer forms, output limits with clamping anti-windup, and input validation. Nothing
here imports rclpy.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

# Where each public name lives. A submodule is imported on the first use of one of its
# names, so that importing one submodule (which runs this file) does not import them all.
_WHERE = {
    "ControllerConfigError": "law",
    "DEFAULT_INTEGRATOR": "law",
    "INTEGRATORS": "law",
    "InvalidSampleError": "law",
    "PILaw": "law",
    "discrete_state_space": "law",
    "is_valid_sample": "law",
    "transfer_function_z": "law",
}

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
