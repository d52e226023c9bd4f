"""Simulated shear-frame structure: the pure model core (no ROS import).

Re-exports the frame (document 001 eq. 1, §6 presets) and its modes (:mod:`shear_frame_sim.model`),
the ground-acceleration records (:mod:`shear_frame_sim.ground`: PEER NGA ``.AT2``, CSV and a
seeded Kanai–Tajimi synthetic record) and the event-driven exact simulator
(:mod:`shear_frame_sim.simulator`). The node's parameter table is
:mod:`shear_frame_sim.parameters`, and the rclpy node is :mod:`shear_frame_sim.node` (neither is
imported here, so the core stays importable without ROS).
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .ground import (
        SYNTHETIC,
        G,
        GroundMotion,
        GroundMotionError,
        KanaiTajimi,
        amin_ang_envelope,
        kanai_tajimi_psd,
        kanai_tajimi_variance,
        load_ground,
        read_at2,
        read_csv,
        synthetic_record,
    )
    from .model import PRESETS, UDWADIA5_DAMPING, Modes, ShearFrame, ShearFrameError, get_frame
    from .simulator import FrameSample, ShearFrameSimulator, discretize_frame, state_matrices

# Where each public name lives. A submodule is imported on the first use of one of its
# names, so that importing one submodule (which runs this file) does not import them all.
_WHERE = {
    "FrameSample": "simulator",
    "G": "ground",
    "GroundMotion": "ground",
    "GroundMotionError": "ground",
    "KanaiTajimi": "ground",
    "Modes": "model",
    "PRESETS": "model",
    "SYNTHETIC": "ground",
    "ShearFrame": "model",
    "ShearFrameError": "model",
    "ShearFrameSimulator": "simulator",
    "UDWADIA5_DAMPING": "model",
    "amin_ang_envelope": "ground",
    "discretize_frame": "simulator",
    "get_frame": "model",
    "kanai_tajimi_psd": "ground",
    "kanai_tajimi_variance": "ground",
    "load_ground": "ground",
    "read_at2": "ground",
    "read_csv": "ground",
    "state_matrices": "simulator",
    "synthetic_record": "ground",
}

__all__ = [
    "PRESETS",
    "SYNTHETIC",
    "UDWADIA5_DAMPING",
    "FrameSample",
    "G",
    "GroundMotion",
    "GroundMotionError",
    "KanaiTajimi",
    "Modes",
    "ShearFrame",
    "ShearFrameError",
    "ShearFrameSimulator",
    "amin_ang_envelope",
    "discretize_frame",
    "get_frame",
    "kanai_tajimi_psd",
    "kanai_tajimi_variance",
    "load_ground",
    "read_at2",
    "read_csv",
    "state_matrices",
    "synthetic_record",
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
