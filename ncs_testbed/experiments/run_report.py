"""The report of one run of the motor loop: its specifications and the static theory, from MCAP.

``ncs-testbed run ... --record R.mcap --report DIR`` writes ``DIR/report.md`` with three
figures (:mod:`ncs_testbed.experiments.run_report_figures`): speed, armature current and load
torque against time. The figures and the numbers come from the recording's ``motor/state``
(read with :func:`ncs_testbed.recording.arrays.load`: ω is ``velocity``, the armature current
``effort``, t the ``header.stamp``, the sampling instant); the load is the schedule the run
applied (in lockstep exactly; in wall mode at the instants the motor acknowledged the switch).

The run is cut into phases at the load's switching instants (document 003 §3.6 item 2: before
the load, under it, after it). Each phase gives:

- its final speed and current, the means over the last tenth of the phase, and the steady-state
  error ``setpoint − final speed`` (document 003 §3.6 item 6), steady when the tail's
  peak-to-peak stays within the 2 % band of :mod:`ncs_testbed.experiments.response`;
- the static prediction of both. The motor at rest in its steady state obeys document 000's
  eq. (1) with the derivatives zero, K·u = (Ra·B + K·Ka)·ω + Ra·T_l and K·i = B·ω + T_l; for a
  lab motor (B = 0, K = Ka = KΦ) these are document 003's eq. (3.11) without derivatives,
  ω = k_M·U_A − k_S·M_R (eqs. 3.25, 3.26), and eq. (3.4), I_A = M_R/KΦ. With integral action
  the loop holds ω at the set-point; with P control u = Kp·(r − ω), so the load lowers the speed
  by k_S·M_R/(1 + Kp·k_M). A held voltage is a constant at steady state, so neither the sampling
  and zero-order hold nor the delay change these; a command beyond ±v_max is clipped by the
  motor, and the prediction is then the clipped voltage's;
- after a switch, the largest deviation from the previous phase's final speed and the recovery
  time: from the switch to the last exit from ±2 % of the set-point around the phase's final
  speed.

The first phase is the set-point step: overshoot, rise time, peak time and the settling times
in the 5 % and 2 % bands (:func:`ncs_testbed.experiments.response.step_quality`; document 003
§3.6 item 7 names no band, so both usual ones are given).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, replace
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from dc_motor_sim.load import LoadSchedule
from dc_motor_sim.model import DCMotorParams
from ncs_testbed.experiments.response import DEFAULT_BAND, step_quality
from ncs_testbed.experiments.run_report_figures import plot_current, plot_load, plot_speed
from ncs_testbed.recording.arrays import load

__all__ = [
    "Phase",
    "RunAnalysis",
    "RunTrace",
    "StaticPoint",
    "analyse_run",
    "load_trace",
    "static_point",
    "write_run_report",
]

# The step specifications' bands, fractions of the step: 5 % and 2 %, the usual two.
BANDS = (0.05, 0.02)
# A phase's final value is judged over its last tenth (as the run summary judges the run's).
_TAIL_FRACTION = 0.1


@dataclass(frozen=True)
class RunTrace:
    """The motor's samples of one run.

    Attributes
    ----------
    t : numpy.ndarray
        Sampling instants, s from the set-point step (only those at or after it).
    speed : numpy.ndarray
        Measured speed ω, rad/s.
    current : numpy.ndarray
        Armature current i_a, A.
    """

    t: np.ndarray
    speed: np.ndarray
    current: np.ndarray


def load_trace(
    path: str | os.PathLike[str],
    *,
    namespace: str = "",
    t0_ns: int = 0,
    t_end: float = math.inf,
) -> RunTrace:
    """The ``motor/state`` samples of a recording from the set-point step to ``t_end``.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mcap`` recording.
    namespace : str, optional
        The run's absolute namespace ("" for the root).
    t0_ns : int, optional
        The instant of the set-point step on the motor's clock, ns: 0 in lockstep, the wall
        time the step was published in wall mode.
    t_end : float, optional
        The run's end, s from the step: a wall-mode recording goes on while the loop is torn
        down, and those samples are no part of the run.

    Raises
    ------
    ValueError
        If the recording has no motor samples at or after the step.
    """
    topic = f"{namespace}/motor/state"
    data = load(path, [topic]).topics.get(topic)
    if data is None or not len(data) or data.stamp_ns is None:
        raise ValueError(f"{path}: no {topic} samples to report on")
    t_all = (data.stamp_ns - t0_ns) * 1e-9
    keep = (data.stamp_ns >= t0_ns) & (t_all <= t_end)
    t = t_all[keep]
    if t.size < 2:
        raise ValueError(f"{path}: fewer than two {topic} samples after the set-point step")
    return RunTrace(t, data.fields["velocity"][keep], data.fields["effort"][keep])


@dataclass(frozen=True)
class StaticPoint:
    """The loop's steady state at a constant load (see the module docstring).

    Attributes
    ----------
    speed : float
        ω, rad/s.
    current : float
        i_a, A.
    voltage : float
        The applied armature voltage, V (within ±v_max).
    clipped : bool
        Whether the controller asks for more than ±v_max, so that the motor holds the limit.
    """

    speed: float
    current: float
    voltage: float
    clipped: bool


def static_point(
    motor: DCMotorParams, *, kp: float, ki: float, setpoint: float, torque: float, v_max: float
) -> StaticPoint:
    """The steady state of the loop at set-point ``setpoint`` (rad/s) and load ``torque`` (N·m).

    ``kp`` (V·s/rad) and ``ki`` (V/rad) are the PI gains; ``ki > 0`` holds the set-point, ``ki
    = 0`` is P control. ``v_max`` (V) is the motor's voltage limit.
    """
    damping = motor.Ra * motor.B + motor.K * motor.Ka  # V per rad/s, times K: eq. (1) at rest
    if ki > 0.0:
        speed = setpoint
        voltage = (damping * setpoint + motor.Ra * torque) / motor.K
    else:
        speed = (motor.K * kp * setpoint - motor.Ra * torque) / (damping + motor.K * kp)
        voltage = kp * (setpoint - speed)
    clipped = abs(voltage) > v_max
    if clipped:
        voltage = math.copysign(v_max, voltage)
        speed = (motor.K * voltage - motor.Ra * torque) / damping
    return StaticPoint(speed, (motor.B * speed + torque) / motor.K, voltage, clipped)


@dataclass(frozen=True)
class Phase:
    """One stretch of the run at a constant load torque.

    Attributes
    ----------
    name : str
        ``before load``, ``under load``, ``after load`` or ``no load``.
    start, end : float
        Its bounds, s from the set-point step.
    torque : float
        The load torque, N·m.
    speed, current : float
        Means over the last tenth of the phase: rad/s, A.
    error : float
        ``setpoint − speed``, rad/s.
    steady : bool
        Whether the tail's peak-to-peak speed is within ±2 % of the set-point.
    predicted : StaticPoint
        The static theory.
    peak_deviation : float
        Largest deviation from the previous phase's final speed after the switch, rad/s (signed;
        NaN for the first phase).
    recovery_time : float
        From the switch to the last exit from ±2 % of the set-point around ``speed``, s (0 when
        never outside; NaN for the first phase or an unsteady one).
    """

    name: str
    start: float
    end: float
    torque: float
    speed: float
    current: float
    error: float
    steady: bool
    predicted: StaticPoint
    peak_deviation: float
    recovery_time: float


@dataclass(frozen=True)
class RunAnalysis:
    """The run's specifications: the set-point step and each load phase.

    Attributes
    ----------
    setpoint : float
        The step's reference, rad/s.
    step : dict
        Of the first phase: ``overshoot`` (%), ``rise_time``, ``peak_time`` (s), and
        ``settling_time_5`` and ``settling_time_2`` (s; inf when the phase does not settle in
        that band around the set-point); NaN where the phase is too short to judge.
    phases : tuple of Phase
        In time order.
    """

    setpoint: float
    step: dict[str, float]
    phases: tuple[Phase, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form (non-finite numbers stay floats)."""
        return {"setpoint": self.setpoint, "step": dict(self.step),
                "phases": [asdict(p) for p in self.phases]}  # fmt: skip


def analyse_run(
    trace: RunTrace,
    motor: DCMotorParams,
    *,
    kp: float,
    ki: float,
    setpoint: float,
    schedule: LoadSchedule,
    v_max: float,
) -> RunAnalysis:
    """The specifications of a recorded run (module docstring).

    Parameters
    ----------
    trace : RunTrace
        The recorded samples, s from the step.
    motor : DCMotorParams
        The motor's constants.
    kp, ki : float
        PI gains, V·s/rad and V/rad.
    setpoint : float
        The step's reference, rad/s, non-zero.
    schedule : LoadSchedule
        The applied load steps, s from the step, N·m.
    v_max : float
        The motor's voltage limit, V.

    Raises
    ------
    ValueError
        For a zero set-point (no step to judge).
    """
    if setpoint == 0.0:
        raise ValueError("a run report needs a set-point step: the set-point is 0")
    t, y, current = trace.t, trace.speed, trace.current
    end = float(t[-1])
    cuts = [0.0, *(s for s in schedule.times if 0.0 < s < end), end]
    width = DEFAULT_BAND * abs(setpoint)
    loaded = False
    phases: list[Phase] = []
    for start, stop in pairwise(cuts):
        inside = (t >= start) & ((t < stop) if stop < end else (t <= stop))
        torque = schedule.torque_at(start)
        name = "under load" if torque else ("after load" if loaded else "before load")
        loaded = loaded or bool(torque)
        tail = inside & (t >= stop - _TAIL_FRACTION * (stop - start))
        if np.count_nonzero(tail) < 2:
            tail = inside
        final = float(np.mean(y[tail]))
        steady = bool(np.ptp(y[tail]) <= 2.0 * width)
        peak = recovery = math.nan
        if phases:
            deviation = y[inside] - phases[-1].speed
            peak = float(deviation[np.argmax(np.abs(deviation))])
            outside = np.flatnonzero(np.abs(y[inside] - final) > width)
            if steady:
                recovery = 0.0 if not outside.size else float(t[inside][outside[-1]] - start)
        phases.append(
            Phase(
                name=name,
                start=start,
                end=stop,
                torque=torque,
                speed=final,
                current=float(np.mean(current[tail])),
                error=setpoint - final,
                steady=steady,
                predicted=static_point(
                    motor, kp=kp, ki=ki, setpoint=setpoint, torque=torque, v_max=v_max
                ),
                peak_deviation=peak,
                recovery_time=recovery,
            )
        )
    if len(phases) == 1 and not phases[0].torque:
        phases[0] = replace(phases[0], name="no load")
    return RunAnalysis(float(setpoint), _step_specs(t, y, setpoint, cuts[1]), tuple(phases))


def _step_specs(t: np.ndarray, y: np.ndarray, setpoint: float, stop: float) -> dict[str, float]:
    """Overshoot, rise, peak and settling times of the step, over the first phase."""
    inside = t <= stop
    tail = _TAIL_FRACTION * float(stop)
    out = {"overshoot": math.nan, "rise_time": math.nan, "peak_time": math.nan}
    for band in BANDS:
        key = f"settling_time_{band * 100:g}"
        try:
            q = step_quality(t[inside], y[inside], reference=setpoint, band=band, tail=tail)
        except ValueError:
            out[key] = math.nan
            continue
        out[key] = q.settling_time
        if band == DEFAULT_BAND:
            out.update(overshoot=q.overshoot, rise_time=q.rise_time, peak_time=q.peak_time)
    return out


def write_run_report(
    out_dir: str | os.PathLike[str],
    trace: RunTrace,
    analysis: RunAnalysis,
    schedule: LoadSchedule,
    *,
    header: list[str],
) -> dict[str, Path]:
    """Write ``speed.png``, ``current.png``, ``load.png`` and ``report.md`` into ``out_dir``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The report folder (created).
    trace : RunTrace
        The recorded samples.
    analysis : RunAnalysis
        Their specifications, from :func:`analyse_run`.
    schedule : LoadSchedule
        The applied load steps.
    header : list of str
        Lines that describe the run (motor, gains, delays, scenario), written first.

    Returns
    -------
    dict
        Name → path of every file written.
    """
    out = Path(out_dir)
    events = [p.start for p in analysis.phases[1:]]
    end = float(trace.t[-1])
    files = {
        "speed": plot_speed(out / "speed.png", trace.t, trace.speed,
                            setpoint=analysis.setpoint, events=events),
        "current": plot_current(out / "current.png", trace.t, trace.current, events=events,
                                predicted=[(p.start, p.end, p.predicted.current)
                                           for p in analysis.phases]),
        "load": plot_load(out / "load.png", schedule, end),
    }  # fmt: skip
    files["report"] = out / "report.md"
    files["report"].write_text(_markdown(analysis, header, len(trace.t), end))
    return files


def _num(v: float, unit: str = "", digits: int = 4) -> str:
    if not math.isfinite(v):
        return "not settled" if v == math.inf else "n/a"
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"


def _markdown(a: RunAnalysis, header: list[str], samples: int, end: float) -> str:
    s = a.step
    lines = [
        "# Run report",
        "",
        *(f"- {h}" for h in header),
        f"- {samples} motor samples over {end:.4g} s from the set-point step "
        f"({a.setpoint:.6g} rad/s)",
        "",
        "## Set-point step (first phase)",
        "",
        "| overshoot | rise time 10–90 % | peak time | settling 5 % | settling 2 % |",
        "|---|---|---|---|---|",
        f"| {_num(s['overshoot'], '%')} | {_num(s['rise_time'], 's')} | "
        f"{_num(s['peak_time'], 's')} | {_num(s['settling_time_5'], 's')} | "
        f"{_num(s['settling_time_2'], 's')} |",
        "",
        "## Load phases: recorded against the static theory",
        "",
        "Final values are means over the last tenth of each phase; the prediction is the steady "
        "state of document 003 eq. (3.11) and eq. (3.4) with the loop closed (document 000 "
        "eq. (1) for a motor with friction).",
        "",
        "| phase | t, s | M_R, N·m | ω, rad/s | predicted | error r − ω, rad/s | predicted "
        "| i_a, A | predicted | peak deviation, rad/s | recovery (2 %), s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in a.phases:
        q = p.predicted
        steady = "" if p.steady else " (not steady)"
        clipped = " (v_max)" if q.clipped else ""
        lines.append(
            f"| {p.name} | {p.start:.4g}–{p.end:.4g} | {p.torque:.4g} | {p.speed:.6g}{steady} | "
            f"{q.speed:.6g}{clipped} | {p.error:.4g} | {a.setpoint - q.speed:.4g} | "
            f"{p.current:.5g} | {q.current:.5g} | {_num(p.peak_deviation)} | "
            f"{_num(p.recovery_time)} |"
        )
    lines += [
        "",
        "![speed](speed.png)",
        "",
        "![armature current](current.png)",
        "",
        "![load torque](load.png)",
        "",
    ]
    return "\n".join(lines)
