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
- :mod:`~ncs_testbed.margins.structure.delay_margin`: at a fixed gain, the scaled-delay margin
  α* (every delay α·T_k0) and the stability intervals in one delay, with their crossings.
- :mod:`~ncs_testbed.margins.structure.root_locus`: the exact closed-loop roots against μ
  (Figs. 2, 3, 7, 8, 9, 13), followed continuously, with their imaginary-axis crossings.
- :mod:`~ncs_testbed.margins.structure.paper_bounds`: the paper's closed forms (small-gain
  tests, eqs. 22, 26, 27, 60; delay limits, eqs. 65–69; gain bounds, eqs. 32, 33, 59, 73) and
  :func:`paper_bound`, the one that applies to a layout.
- :mod:`~ncs_testbed.margins.structure.sampled_model`: the loop as it runs, sampled (its timing
  contract, hold matrices and augmented-state matrix M(μ));
- :mod:`~ncs_testbed.margins.structure.sampled_margin`: its exact gain margin μ*_h and delay
  scaling α*_h.
"""

import sys
import types
from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ncs_testbed.margins.structure.characteristic import Characteristic, characteristic
    from ncs_testbed.margins.structure.counting import RootOnAxisError, rhp_count
    from ncs_testbed.margins.structure.delay_margin import (
        DelayCrossing,
        DelayMarginError,
        ScaledDelayMargin,
        StabilityIntervals,
        scaled_delay_margin,
        stability_intervals,
    )
    from ncs_testbed.margins.structure.gain_margin import GainMargin, gain_margin, small_gain_rates
    from ncs_testbed.margins.structure.layout import (
        LayoutError,
        Pid,
        Sensor,
        StructureLayout,
        parse_sensor,
    )
    from ncs_testbed.margins.structure.paper_bounds import (
        CollocatedBound,
        DelayLimit,
        NonCollocatedBound,
        NotApplicableError,
        PaperBound,
        approximate_bound,
        collocated_delay_limit,
        collocated_small_gain_terms,
        collocated_velocity_bound,
        damped_small_gain_terms,
        non_collocated_velocity_bound,
        paper_bound,
        pid_bound_without_delay,
        poles_move_left,
        small_gain_stable,
        small_gain_terms,
        undelayed_non_collocated,
    )
    from ncs_testbed.margins.structure.root_locus import LocusCrossing, RootLocus, root_locus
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
    from ncs_testbed.margins.structure.spectral import rightmost_roots, spectral_rhp_count

# Where each public name lives. A submodule is imported on the first use of one of its
# names, so that importing one submodule (which runs this file) does not import them all.
_WHERE = {
    "Characteristic": "characteristic",
    "CollocatedBound": "paper_bounds",
    "DelayCrossing": "delay_margin",
    "DelayLimit": "paper_bounds",
    "DelayMarginError": "delay_margin",
    "GainMargin": "gain_margin",
    "LayoutError": "layout",
    "LocusCrossing": "root_locus",
    "NonCollocatedBound": "paper_bounds",
    "NotApplicableError": "paper_bounds",
    "PaperBound": "paper_bounds",
    "Pid": "layout",
    "RootLocus": "root_locus",
    "RootOnAxisError": "counting",
    "SampledDelayScaling": "sampled_margin",
    "SampledGainMargin": "sampled_margin",
    "SampledLoop": "sampled_model",
    "ScaledDelayMargin": "delay_margin",
    "Sensor": "layout",
    "StabilityIntervals": "delay_margin",
    "StructureLayout": "layout",
    "approximate_bound": "paper_bounds",
    "characteristic": "characteristic",
    "collocated_delay_limit": "paper_bounds",
    "collocated_small_gain_terms": "paper_bounds",
    "collocated_velocity_bound": "paper_bounds",
    "damped_small_gain_terms": "paper_bounds",
    "gain_margin": "gain_margin",
    "hold_matrices": "sampled_model",
    "initial_state": "sampled_model",
    "loop_spectral_radius": "sampled_model",
    "non_collocated_velocity_bound": "paper_bounds",
    "paper_bound": "paper_bounds",
    "parse_sensor": "layout",
    "pid_bound_without_delay": "paper_bounds",
    "plant_matrices": "sampled_model",
    "poles_move_left": "paper_bounds",
    "rhp_count": "counting",
    "rightmost_roots": "spectral",
    "root_locus": "root_locus",
    "sampled_delay_margin_scaled": "sampled_margin",
    "sampled_gain_margin": "sampled_margin",
    "sampled_loop": "sampled_model",
    "sampled_loop_matrix": "sampled_model",
    "scaled_delay_margin": "delay_margin",
    "small_gain_rates": "gain_margin",
    "small_gain_stable": "paper_bounds",
    "small_gain_terms": "paper_bounds",
    "spectral_rhp_count": "spectral",
    "split_delay": "sampled_model",
    "stability_intervals": "delay_margin",
    "undelayed_non_collocated": "paper_bounds",
}

__all__ = [
    "Characteristic",
    "CollocatedBound",
    "DelayCrossing",
    "DelayLimit",
    "DelayMarginError",
    "GainMargin",
    "LayoutError",
    "LocusCrossing",
    "NonCollocatedBound",
    "NotApplicableError",
    "PaperBound",
    "Pid",
    "RootLocus",
    "RootOnAxisError",
    "SampledDelayScaling",
    "SampledGainMargin",
    "SampledLoop",
    "ScaledDelayMargin",
    "Sensor",
    "StabilityIntervals",
    "StructureLayout",
    "approximate_bound",
    "characteristic",
    "collocated_delay_limit",
    "collocated_small_gain_terms",
    "collocated_velocity_bound",
    "damped_small_gain_terms",
    "gain_margin",
    "hold_matrices",
    "initial_state",
    "loop_spectral_radius",
    "non_collocated_velocity_bound",
    "paper_bound",
    "parse_sensor",
    "pid_bound_without_delay",
    "plant_matrices",
    "poles_move_left",
    "rhp_count",
    "rightmost_roots",
    "root_locus",
    "sampled_delay_margin_scaled",
    "sampled_gain_margin",
    "sampled_loop",
    "sampled_loop_matrix",
    "scaled_delay_margin",
    "small_gain_rates",
    "small_gain_stable",
    "small_gain_terms",
    "spectral_rhp_count",
    "split_delay",
    "stability_intervals",
    "undelayed_non_collocated",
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


class _Package(types.ModuleType):
    """The package module, where a public function keeps its name over its submodule."""

    def __setattr__(self, name: str, value: object) -> None:
        # Importing a submodule binds it on its package. characteristic, gain_margin and
        # root_locus name both a submodule and its function; the package's name is the function
        # (as it was when this file imported them all), reached through __getattr__.
        if name in _WHERE and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
