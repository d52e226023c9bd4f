"""What a structure run was: its ``ncs_testbed.run`` record (frame, layout, relays, prediction).

The prediction is the exact gain margin μ* of the layout at the delays the channels act through
(T_k + T_u), from :mod:`ncs_testbed.margins.structure.gain_margin`, made at record time so that
an observed onset can be traced back to it.
"""

from __future__ import annotations

from typing import Any

from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.structure.gain_margin import gain_margin
from ncs_testbed.recording.metadata import provenance, relay_metadata
from ncs_testbed.structure_spec import FEEDFORWARD, StructureSpec

__all__ = ["structure_metadata"]

_MU_MAX = 1000.0  # the gain margin is searched up to this μ (document 001's loci reach 100)


def structure_metadata(spec: StructureSpec) -> dict[str, Any]:
    """The metadata of a run of ``spec`` (JSON-ready; non-finite numbers become None)."""
    layout = spec.layout()
    layout = layout.with_delays(spec.channel_delays())
    frame = layout.frame
    try:
        margin = gain_margin(layout, mu_max=_MU_MAX)
        prediction: dict[str, Any] = {
            "mu_star": finite_or_none(margin.mu_star),
            "eta": finite_or_none(margin.eta),
            "mu_max": _MU_MAX,
            "sample_period": 1.0 / spec.rate_hz,
        }
    except (ArithmeticError, ValueError) as exc:
        prediction = {"error": str(exc)}
    relays = {n: relay_metadata(spec.channel_relay(k)) for k, n in enumerate(spec.channels, 1)}
    relays[FEEDFORWARD] = relay_metadata(spec.feedforward)
    return {
        "system": "structure",
        "frame": {
            "preset": spec.preset,
            "masses": list(map(float, frame.masses)),
            "stiffnesses": list(map(float, frame.stiffnesses)),
            "damping_ratios": list(map(float, frame.damping_ratios)),
        },
        "layout": {
            "actuator": spec.actuator,
            "sensors": [
                {"storey": s.storey, "weight": s.weight, "delay": s.delay} for s in spec.sensors
            ],
        },
        "controller": {
            "mu": spec.mu,
            "K0": spec.k0,
            "K1": spec.k1,
            "K2": spec.k2,
            "integrator": spec.integrator,
            "force_limit": spec.force_limit,
        },
        "ground": {
            "source": spec.ground or None,
            "scale": spec.ground_scale,
            "seed": spec.ground_seed,
            "start": spec.ground_start,
        },
        "sampling": {"rate_hz": spec.rate_hz},
        "relays": relays,
        "time_mode": spec.time_mode,
        "lockstep": {"duration": spec.duration, "window": spec.lockstep_window}
        if spec.lockstep
        else None,
        **provenance(),
        "prediction": prediction,
    }
