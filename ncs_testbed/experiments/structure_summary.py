"""The end-of-run summary of a structure run, computed from its recording (both time modes).

Every loop message is in the recording (in lockstep at its exact time), so the summary reads the
recording rather than a live monitor: the response of every storey, the forces, the exact
command ages at the plant (arrival − stamp of the oldest measurement used), and each node's
counters as of its last diagnostics.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ncs_nodekit.status_names import status_name
from ncs_testbed.experiments.structure_trace import COMMAND, load_structure
from ncs_testbed.recording.arrays import load
from ncs_testbed.structure_spec import CONTROLLER, FEEDFORWARD, PLANT, StructureSpec

__all__ = ["summarize_structure"]

_RELAY_KEYS = ("received", "released", "lost", "dropped_overflow", "dropped_stale")
_PLANT_KEYS = ("commands", "invalid_commands", "invalid_stamps", "watchdog_expiries", "tripped")
_CONTROLLER_KEYS = ("commands", "saturated_commands", "dropped", "invalid_stamps")


def _last(diag: Any, key: str) -> int | float | None:
    if diag is None or key not in diag.fields:
        return None
    values = diag.fields[key][np.isfinite(diag.fields[key])]
    if not values.size:
        return None
    return int(values[-1]) if float(values[-1]).is_integer() else float(values[-1])


def summarize_structure(spec: StructureSpec, mcap: str | Path, start_ns: int = 0) -> dict[str, Any]:
    """Everything a user needs after a structure run, as one JSON-ready dictionary.

    Parameters
    ----------
    spec : StructureSpec
        The run as started.
    mcap : str or pathlib.Path
        Its recording.
    start_ns : int
        Where the run starts in the recording's time, ns (0 in lockstep).
    """
    ns = spec.ns
    trace = load_structure(mcap, start_ns, ns)
    # /diagnostics is absolute, as diagnostic_updater publishes it, whatever the namespace.
    rec = load(Path(mcap), [ns + COMMAND, "/diagnostics"])
    diag = rec.topics.get("/diagnostics")
    command = rec.topics.get(ns + COMMAND)
    ages = np.zeros(0)
    if command is not None and command.stamp_ns is not None and len(command):
        ages = (command.log_time_ns - command.stamp_ns) * 1e-9
    t = trace.t
    gaps = np.diff(t)
    peak = np.max(np.abs(trace.x), axis=0) if len(t) else np.zeros(trace.n)

    def counters(node: str, task: str, keys: tuple[str, ...]) -> dict[str, Any]:
        name = status_name(node, task)
        return {k: _last(diag, f"{name}/{k}") for k in keys}

    return {
        "system": "structure",
        "preset": spec.preset,
        "actuator": spec.actuator,
        "sensors": [f"{s.storey}:{s.weight:g}:{s.delay:g}" for s in spec.sensors],
        "mu": spec.mu,
        "gains": {"K0": spec.k0, "K1": spec.k1, "K2": spec.k2},
        "samples": len(t),
        "duration_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
        "max_sample_gap_s": float(gaps.max()) if gaps.size else None,
        "peak_displacement_m": [float(v) for v in peak],
        "final_displacement_m": [float(v) for v in trace.x[-1]] if len(t) else [],
        "peak_force_n": float(np.max(np.abs(trace.force))) if trace.force.size else 0.0,
        "peak_ground_accel": float(np.max(np.abs(trace.ground))) if trace.ground.size else 0.0,
        "commands_applied": int(trace.force.size),
        "command_age_median_s": float(np.median(ages)) if ages.size else None,
        "command_age_p99_s": float(np.percentile(ages, 99)) if ages.size else None,
        "delays_configured_s": [float(d) for d in spec.channel_delays()],
        "nodes": {
            PLANT: counters(PLANT, "structure", _PLANT_KEYS),
            CONTROLLER: counters(CONTROLLER, "controller", _CONTROLLER_KEYS),
            **{r: counters(r, "relay", _RELAY_KEYS) for r in [*spec.channels, FEEDFORWARD]},
        },
    }
