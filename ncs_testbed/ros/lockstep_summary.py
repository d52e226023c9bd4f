"""The end-of-run summary of a lockstep run, computed from its recording.

A lockstep run has no live monitor (the launcher joins no domain), and needs none: every loop
message is in the recording at its exact time. The keys are those of
:func:`ncs_testbed.ros.summary.summarize`, so both modes print the same summary; what only
lockstep has (the real-time factor) is under ``"lockstep"``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ncs_nodekit.status_names import FEEDBACK, FEEDFORWARD, MOTOR, field_name
from ncs_testbed.recording.arrays import load
from ncs_testbed.ros.lockstep_run import LockstepRun
from ncs_testbed.ros.summary import response_figures

__all__ = ["summarize_lockstep"]

_LOOP = ("/motor/state", "/controller/measurement", "/controller/command", "/motor/command")


def summarize_lockstep(run: LockstepRun) -> dict[str, Any]:
    """Everything a user needs after a lockstep run, as one JSON-ready dictionary.

    Parameters
    ----------
    run : LockstepRun
        A finished, recorded run.

    Returns
    -------
    dict
        Response figures of the speed from t = 0 (the set-point step), the exact command ages
        (arrival − stamp), per-relay message counts (received and released exactly, from the
        recording; lost and dropped as of each relay's last diagnostics), and the time owner's
        report.
    """
    spec = run.spec
    ns = spec.ns  # the run's loop topics are under its namespace; /diagnostics is absolute
    rec = load(run.mcap, [*(ns + t for t in _LOOP), "/diagnostics"])
    topics = {(t[len(ns) :] if t != "/diagnostics" else t): v for t, v in rec.topics.items()}
    diag = topics.get("/diagnostics")

    def last(key: str) -> int | float | None:
        """A node's counter at its last diagnostics (published every diagnostics_period)."""
        if diag is None or key not in diag.fields:
            return None
        values = diag.fields[key][np.isfinite(diag.fields[key])]
        return (
            None
            if not values.size
            else (int(values[-1]) if values[-1].is_integer() else float(values[-1]))
        )

    state, measurement = topics.get("/motor/state"), topics.get("/controller/measurement")
    command, applied = topics.get("/controller/command"), topics.get("/motor/command")
    n = {
        k: len(v) if v is not None else 0
        for k, v in zip(_LOOP, (state, measurement, command, applied), strict=True)
    }
    if state is not None and len(state):
        t = state.log_time_ns * 1e-9
        y = state.fields["velocity"]
        gaps = np.diff(state.log_time_ns) * 1e-9
    else:
        t = y = gaps = np.array([])
    if applied is not None and len(applied):
        ages = (applied.log_time_ns - applied.stamp_ns) * 1e-9
        age_median, age_p99 = float(np.median(ages)), float(np.percentile(ages, 99))
    else:
        age_median = age_p99 = None
    configured = spec.mean_delay()
    return {
        "kp": spec.kp,
        "ki": spec.ki,
        "setpoint": spec.setpoint,
        "delay_configured_s": configured,
        "samples": n["/motor/state"],
        "duration_s": float(t[-1]) if len(t) else 0.0,
        "max_sample_gap_s": float(gaps.max()) if gaps.size else None,
        "response": response_figures(t, y, spec.setpoint) if len(t) else {},
        "command_age_median_s": age_median,
        "command_age_p99_s": age_p99,
        # Exactly 0 for constant delays: no middleware latency enters sim time.
        "latency_extra_s": None if age_median is None else age_median - configured,
        "watchdog_expiries": last(field_name(MOTOR, "watchdog_expiries")),
        "tripped": None,
        "nodes": {
            "feedback": {
                "received": n["/motor/state"],
                "released": n["/controller/measurement"],
                "lost": last(field_name(FEEDBACK, "lost")),
                "dropped_overflow": last(field_name(FEEDBACK, "dropped_overflow")),
                "dropped_stale": last(field_name(FEEDBACK, "dropped_stale")),
            },
            "feedforward": {
                "received": n["/controller/command"],
                "released": n["/motor/command"],
                "lost": last(field_name(FEEDFORWARD, "lost")),
                "dropped_overflow": last(field_name(FEEDFORWARD, "dropped_overflow")),
                "dropped_stale": last(field_name(FEEDFORWARD, "dropped_stale")),
            },
        },
        "lockstep": {**run.report, "launcher_wall_time_s": run.wall_time_s},
    }
