"""The theory of a shear frame under delayed multi-sensor PID control (document 001; pure).

- :mod:`~ncs_testbed.margins.structure.layout`: where the actuator and the sensors are, their
  weights and delays, and the PID gains (document 001 eqs. 7 and 24).
- :mod:`~ncs_testbed.margins.structure.characteristic`: the closed loop's characteristic
  function, in the paper's form det A(s)·(1 + μ L(s)) (eq. 10) and as the multi-delay
  quasi-polynomial P0(s) + μ Σ_k a_k P_k(s) e^{−sT_k}; the open loop L(s) (eq. 18); a bound on
  the modulus of right-half-plane roots.
- :mod:`~ncs_testbed.margins.structure.counting`: the number of right-half-plane roots at a
  gain, by the argument principle.
- :mod:`~ncs_testbed.margins.structure.spectral`: the rightmost roots by Chebyshev collocation
  of the multi-delay DDE, the independent check of the count.
- :mod:`~ncs_testbed.margins.structure.gain_margin`: the exact gain margin μ* at fixed delays,
  its crossing frequency, and the small-gain test of eqs. 20–22.
- :mod:`~ncs_testbed.margins.structure.paper_bounds`: the paper's closed forms for the undamped
  frame, the small-gain test of eq. 26 and the collocated bound of eqs. 33, 41–42.
- :mod:`~ncs_testbed.margins.structure.sampled_model`: the loop as it runs, sampled (its timing
  contract, hold matrices and augmented-state matrix M(μ));
- :mod:`~ncs_testbed.margins.structure.sampled_margin`: its exact gain margin μ*_h and delay
  scaling α*_h.
"""

from ncs_testbed.margins.structure.sampled_margin import (
    SampledDelayScaling,
    SampledGainMargin,
    sampled_delay_margin_scaled,
    sampled_gain_margin,
)
from ncs_testbed.margins.structure.sampled_model import (
    SampledLoop,
    hold_matrices,
    initial_state,
    loop_spectral_radius,
    plant_matrices,
    sampled_loop,
    sampled_loop_matrix,
    split_delay,
)

__all__ = [
    "SampledDelayScaling",
    "SampledGainMargin",
    "SampledLoop",
    "hold_matrices",
    "initial_state",
    "loop_spectral_radius",
    "plant_matrices",
    "sampled_delay_margin_scaled",
    "sampled_gain_margin",
    "sampled_loop",
    "sampled_loop_matrix",
    "split_delay",
]
