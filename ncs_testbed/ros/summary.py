"""The end-of-run summary: response figures from the recorded speed, and every node's counters."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ncs_nodekit.status_names import FEEDBACK, FEEDFORWARD, LOOP_STATUSES, MOTOR
from ncs_testbed.experiments.response import summary_figures
from ncs_testbed.spec import LoopSpec

if TYPE_CHECKING:  # the lockstep summary uses this module without a monitor (nor rclpy)
    from ncs_testbed.ros.monitor import LoopMonitor

__all__ = ["response_figures", "status_line", "summarize"]


def response_figures(t: np.ndarray, y: np.ndarray, setpoint: float) -> dict[str, float]:
    """Step-response figures of a speed record (the measures of documents 002 and 003).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times from the start of the step, s.
    y : numpy.ndarray
        Speed, rad/s.
    setpoint : float
        Reference, rad/s.

    Returns
    -------
    dict
        ``final``, ``steady_state_error``, ``peak``, ``peak_time``, ``overshoot`` and
        ``settling_time``, as :func:`ncs_testbed.experiments.response.summary_figures` computes
        them (empty when there is nothing to measure).
    """
    return summary_figures(t, y, setpoint)


def summarize(
    monitor: LoopMonitor, spec: LoopSpec, start_ns: int, duration_s: float
) -> dict[str, Any]:
    """Everything a user needs after a run, as one JSON-ready dictionary.

    The response figures use the speed samples stamped within ``duration_s`` of the setpoint
    step at ``start_ns`` (wall ns); the counters are the nodes' last diagnostics.
    """
    speed = monitor.traces["speed"]
    stamps = np.asarray(speed.stamps_ns, dtype=np.int64)
    values = np.asarray(speed.values, dtype=float)
    keep = (stamps >= start_ns) & (stamps <= start_ns + int(duration_s * 1e9))
    t = (stamps[keep] - start_ns) * 1e-9
    y = values[keep]
    diag = {key: monitor.diagnostics.get(name, {}) for key, name in LOOP_STATUSES.items()}
    motor = diag["motor"]
    age = motor.get("command_age_median_s")
    configured = spec.mean_delay()
    gaps = np.diff(stamps[keep]) * 1e-9 if keep.sum() > 1 else np.array([])
    return {
        "kp": spec.kp,
        "ki": spec.ki,
        "setpoint": spec.setpoint,
        "delay_configured_s": configured,
        "samples": int(keep.sum()),
        "duration_s": float(t[-1]) if len(t) else 0.0,
        "max_sample_gap_s": float(gaps.max()) if gaps.size else None,
        "response": response_figures(t, y, spec.setpoint),
        "command_age_median_s": age,
        "command_age_p99_s": motor.get("command_age_p99_s"),
        # What the middleware adds to the configured delays, measured from the stamps.
        "latency_extra_s": (age - configured) if isinstance(age, float) else None,
        "watchdog_expiries": motor.get("watchdog_expiries"),
        "tripped": motor.get("tripped"),
        "nodes": diag,
    }


def status_line(monitor: LoopMonitor, spec: LoopSpec, elapsed_s: float) -> str:
    """One line: time, speed, setpoint, applied delays, command age, losses."""
    speed = monitor.traces["speed"].values
    w = speed[-1] if speed else math.nan
    fb = monitor.diagnostics.get(FEEDBACK, {})
    ff = monitor.diagnostics.get(FEEDFORWARD, {})
    age = monitor.diagnostics.get(MOTOR, {}).get("command_age_median_s")
    lost = sum(int(d.get("lost") or 0) for d in (fb, ff))
    drops = sum(int(d.get("dropped_overflow") or 0) + int(d.get("dropped_stale") or 0)
                for d in (fb, ff))  # fmt: skip

    def ms(v: object) -> str:
        return f"{1e3 * v:6.2f}" if isinstance(v, float) else "   -  "

    return (
        f"t={elapsed_s:6.2f} s  ω={w:9.4f} rad/s  r={spec.setpoint:g}  "
        f"τ_B={ms(fb.get('delay_last_s'))} ms  τ_F={ms(ff.get('delay_last_s'))} ms  "
        f"age={ms(age)} ms  lost={lost}  drops={drops}"
    )
