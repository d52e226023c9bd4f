"""structure_controller: the delayed-sensor PID regulator of a shear frame (document 001).

A pure core (:mod:`~structure_controller.law`, :mod:`~structure_controller.parameters`) and its
rclpy node in ``node.py``. The law is document 001's eq. 7 with the PID controller of eq. 24,
u = −μ·Σ_k a_k·(K0·x_{s_k} + K1·ẋ_{s_k} + K2·∫x_{s_k}), run event by event on N sensor
channels that each arrive with their own delay.

Why a package of its own and not a mode of ``pi_controller``: the PI node is a single-input
speed law with a set-point (one measurement stream, one error r − y, one integral). This is a
regulator of several channels (no set-point: it drives every storey to rest) with state per
channel: each channel has its own stamps, interval h and integral, a limit on the total force
that must hold back each channel's integral separately, and the command's stamp taken over all
channels. It reuses :class:`pi_controller.law.PILaw` for each channel's integral forms (forward,
backward, tustin) rather than duplicating their difference equations, and keeps only what is
its own: the weighted sum, the velocity term, the per-channel anti-windup and the stamp rule.

Nothing here imports rclpy.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .law import (
        DEFAULT_INTEGRATOR,
        INTEGRATORS,
        Channel,
        Command,
        InvalidSampleError,
        StampOrderError,
        StructureConfigError,
        StructureLaw,
        check_settings,
    )

# Where each public name lives. A submodule is imported on the first use of one of its
# names, so that importing one submodule (which runs this file) does not import them all.
_WHERE = {
    "Channel": "law",
    "Command": "law",
    "DEFAULT_INTEGRATOR": "law",
    "INTEGRATORS": "law",
    "InvalidSampleError": "law",
    "StampOrderError": "law",
    "StructureConfigError": "law",
    "StructureLaw": "law",
    "check_settings": "law",
}

__all__ = [
    "DEFAULT_INTEGRATOR",
    "INTEGRATORS",
    "Channel",
    "Command",
    "InvalidSampleError",
    "StampOrderError",
    "StructureConfigError",
    "StructureLaw",
    "check_settings",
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
