"""Sampled-data delay margin τ*_h of the loop exactly as lockstep runs it (pure Python).

- :mod:`~ncs_testbed.margins.sampled.model`: the timing contract of the sampled loop, its hold
  matrices and its augmented-state matrix M(τ);
- :mod:`~ncs_testbed.margins.sampled.crossing`: the unit-circle crossings of det(zI − M), the
  fast method;
- :mod:`~ncs_testbed.margins.sampled.scan`: the scan of ρ(M), the slow reference;
- :mod:`~ncs_testbed.margins.sampled.margin`: τ*_h itself (:func:`sampled_delay_margin`).
"""

from ncs_testbed.margins.sampled.margin import METHODS, SampledMargin, sampled_delay_margin
from ncs_testbed.margins.sampled.model import (
    hold_matrices,
    initial_state,
    sampled_loop_matrix,
    spectral_radius,
    split_delay,
)

__all__ = [
    "METHODS",
    "SampledMargin",
    "hold_matrices",
    "initial_state",
    "sampled_delay_margin",
    "sampled_loop_matrix",
    "spectral_radius",
    "split_delay",
]
