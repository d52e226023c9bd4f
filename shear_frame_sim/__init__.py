"""Simulated shear-frame structure: the pure model core (no ROS import).

Re-exports the frame (document 001 eq. 1, §6 presets) and its modes (:mod:`shear_frame_sim.model`),
the ground-acceleration records (:mod:`shear_frame_sim.ground`: PEER NGA ``.AT2``, CSV and a
seeded Kanai–Tajimi synthetic record) and the event-driven exact simulator
(:mod:`shear_frame_sim.simulator`). The node's parameter table is
:mod:`shear_frame_sim.parameters`, and the rclpy node is :mod:`shear_frame_sim.node` (neither is
imported here, so the core stays importable without ROS).
"""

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
