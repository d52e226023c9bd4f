"""The loop as it really ran (wall mode), from its recording, and its delay margin recomputed.

In wall mode the middleware adds latency to every configured delay and the motor's timer is not
exact. :func:`loop_as_run` measures, from one MCAP recording, the motor's effective sampling,
the controller's period and the extra delay on each path; :func:`predict_as_run` recomputes the
sampled-data margin τ*_h (:func:`ncs_testbed.margins.sampled.sampled_delay_margin`) for those
figures and estimates, in s of τ, what that recomputation leaves out.

What the stamps measure
-----------------------
Every loop message carries the header stamp t_k of the motor sample it derives from: the motor
stamps a sample with its clock at the instant it takes it (the sample callback's ``now``), the
relays forward the bytes unchanged and the controller copies the stamp into its command. The
recorder logs each message when it receives it (log_time), on the same host clock. So:

* **sampling**, from the stamps t_k: they are the instants the motor sampled. The log times of
  ``motor/state`` add the transport to the recorder and the recorder's own scheduling, which
  the loop never sees, so they are not used. A sample the recorder missed on ``motor/state`` but
  that reached the controller is still a sample: the instants are the union of the stamps on
  ``motor/state``, ``controller/measurement`` and ``motor/command``;
* **sensor → controller**, S_k = log(``controller/measurement``) − t_k: the measurement's age
  when the feedback relay's output reaches the recorder, a subscriber of that topic beside the
  controller (the relay's in-hop, its delay and release error, and the out-hop);
* **total**, A_k = log(``motor/command``) − t_k: the command's age at the actuator side, the
  age the motor itself reports as ``command_age`` (taken there at its own arrival);
* **controller → actuator**, A_k − S_k: from the measurement's arrival on the controller side to
  the command's arrival on the actuator side, so the controller's computation is in it;
* **controller segment** (information), log(``controller/command``) − log(``controller/
  measurement``): the computation plus one DDS hop; the rest of A_k − S_k is the feedforward
  relay.

Each is relative to its configured delay (τ_B, τ_F, τ_B + τ_F; a random delay model's mean).
S, A − S and A are taken over the same samples (those with a measurement and a command), so the
paths' extra delays add up to the total's, sample by sample. What no stamp gives: the recorder
stands in for the controller and the motor as the receiver, so a difference between DDS's
delivery to the recorder and to the node is not seen (the motor's own ``command_age_median_s``
on ``/diagnostics``, kept as :attr:`AsRun.motor_age_median_s`, checks it on the total).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from dc_motor_sim.model import DCMotorParams
from ncs_nodekit.status_names import MOTOR, field_name
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import QuasiPolynomial, horner
from ncs_testbed.margins.sampled import sampled_delay_margin
from ncs_testbed.recording.arrays import Recording, load

__all__ = [
    "MISSED_TICK_FACTOR",
    "AsRun",
    "AsRunPrediction",
    "DelayStats",
    "Effect",
    "LoopArrays",
    "PeriodStats",
    "SamplingStats",
    "as_run_from_arrays",
    "configured_delays_from_metadata",
    "first_by_stamp",
    "hold_jitter_shift",
    "latency_jitter_shift",
    "loop_as_run",
    "predict_as_run",
]

MISSED_TICK_FACTOR = 1.5
"""An interval longer than this many nominal periods has missed ticks (half way to two)."""

_STATE = "motor/state"
_MEASUREMENT = "controller/measurement"
_CONTROLLER = "controller/command"
_COMMAND = "motor/command"
_SETPOINT = "controller/setpoint"
_AGE = field_name(MOTOR, "command_age_median_s")


# ---------------------------------------------------------------- statistics


@dataclass(frozen=True)
class PeriodStats:
    """Intervals between successive instants.

    Attributes
    ----------
    n : int
        Number of intervals.
    mean_s, std_s : float
        Mean and standard deviation (population, ddof = 0) of the intervals, s.
    """

    n: int
    mean_s: float
    std_s: float

    def to_dict(self) -> dict[str, Any]:
        """Every field, plain Python."""
        return asdict(self)


@dataclass(frozen=True)
class SamplingStats:
    """The motor's effective sampling, from the sample stamps.

    Attributes
    ----------
    nominal_s : float
        Nominal period 1/rate_hz, s.
    n_samples : int
        Samples in the window (the union of the stamps, module docstring).
    missing_from_state : int
        Of those, samples the recorder did not receive on ``motor/state`` (seen downstream only).
    mean_s : float
        Effective mean sample interval, s: the window's span over its intervals.
    std_s, p99_s, max_s : float
        Standard deviation (population; the jitter, missed ticks included), 99th percentile
        (numpy's linear interpolation) and largest interval, s.
    missed_gaps : int
        Intervals longer than :data:`MISSED_TICK_FACTOR` nominal periods.
    missed_ticks : int
        Ticks missed in them: round(interval/nominal) − 1 each (at least 1).
    variance_on_time_s2, variance_missed_s2 : float
        The parts of the interval variance std_s² (s²) from the on-time intervals and from the
        missed-tick gaps: Σ (h_k − mean)²/N over each set, N the number of intervals. They add
        up to std_s².
    """

    nominal_s: float
    n_samples: int
    missing_from_state: int
    mean_s: float
    std_s: float
    p99_s: float
    max_s: float
    missed_gaps: int
    missed_ticks: int
    variance_on_time_s2: float
    variance_missed_s2: float

    @property
    def n_intervals(self) -> int:
        """Intervals between the samples."""
        return self.n_samples - 1

    def to_dict(self) -> dict[str, Any]:
        """Every field, plain Python, and ``n_intervals``."""
        return {**asdict(self), "n_intervals": self.n_intervals}


@dataclass(frozen=True)
class DelayStats:
    """A path's measured delay minus its configured delay (the extra delay), s.

    Attributes
    ----------
    configured_s : float
        The configured delay (a random model's mean), s.
    n : int
        Messages measured.
    median_s, mean_s, p99_s, std_s, max_s : float
        Median, mean, 99th percentile (linear interpolation), standard deviation (population)
        and largest value of measured − configured, s.
    """

    configured_s: float
    n: int
    median_s: float
    mean_s: float
    p99_s: float
    std_s: float
    max_s: float

    def to_dict(self) -> dict[str, Any]:
        """Every field, plain Python."""
        return asdict(self)


def _periods(instants_ns: np.ndarray) -> PeriodStats | None:
    if instants_ns.size < 2:
        return None
    # Statistics of the integer ns values (exact as float64, and so are their sums at these
    # sizes), converted to s at the end: equal intervals then give a std of exactly 0.
    d = np.diff(instants_ns).astype(np.float64)
    return PeriodStats(n=int(d.size), mean_s=float(np.mean(d)) / 1e9, std_s=float(np.std(d)) / 1e9)


def _delays(measured_ns: np.ndarray, configured_s: float) -> DelayStats | None:
    if measured_ns.size == 0:
        return None
    x = measured_ns.astype(np.float64)  # ns, as in _periods
    return DelayStats(
        configured_s=float(configured_s),
        n=int(x.size),
        median_s=float(np.median(x)) / 1e9 - configured_s,
        mean_s=float(np.mean(x)) / 1e9 - configured_s,
        p99_s=float(np.quantile(x, 0.99)) / 1e9 - configured_s,
        std_s=float(np.std(x)) / 1e9,
        max_s=float(np.max(x)) / 1e9 - configured_s,
    )


def _sampling(stamps_ns: np.ndarray, n_state: int, nominal_s: float) -> SamplingStats:
    if stamps_ns.size < 2:
        raise ValueError(f"need at least 2 samples in the window, got {stamps_ns.size}")
    d_ns = np.diff(stamps_ns)
    n = d_ns.size
    # The span over the intervals in integer ns: for exact k·h stamps it is h to the last bit.
    mean_ns = (stamps_ns[-1] - stamps_ns[0]) / n
    d = d_ns.astype(np.float64)  # ns, as in _periods
    missed = d > MISSED_TICK_FACTOR * nominal_s * 1e9
    ticks = np.maximum(np.rint(d[missed] / (nominal_s * 1e9)).astype(np.int64) - 1, 1)
    dev2 = (d - mean_ns) ** 2
    return SamplingStats(
        nominal_s=nominal_s,
        n_samples=int(stamps_ns.size),
        missing_from_state=int(stamps_ns.size - n_state),
        mean_s=float(mean_ns / 1e9),
        std_s=float(np.std(d)) / 1e9,
        p99_s=float(np.quantile(d, 0.99)) / 1e9,
        max_s=float(np.max(d)) / 1e9,
        missed_gaps=int(np.count_nonzero(missed)),
        missed_ticks=int(np.sum(ticks)),
        variance_on_time_s2=float(np.sum(dev2[~missed]) / n) / 1e18,
        variance_missed_s2=float(np.sum(dev2[missed]) / n) / 1e18,
    )


# ---------------------------------------------------------------- the loop as it ran


@dataclass(frozen=True)
class LoopArrays:
    """The columns :func:`as_run_from_arrays` needs, in ns (int64), one element per message.

    Attributes
    ----------
    state_stamp_ns : numpy.ndarray
        ``motor/state`` header stamps (the sampling instants).
    command_stamp_ns, command_log_ns : numpy.ndarray
        ``motor/command`` header stamps and log times (arrival on the actuator side).
    measurement_stamp_ns, measurement_log_ns : numpy.ndarray or None
        ``controller/measurement`` header stamps and log times (arrival on the controller side).
    controller_stamp_ns, controller_log_ns : numpy.ndarray or None
        ``controller/command`` header stamps and log times (the controller's output).
    """

    state_stamp_ns: np.ndarray
    command_stamp_ns: np.ndarray
    command_log_ns: np.ndarray
    measurement_stamp_ns: np.ndarray | None = None
    measurement_log_ns: np.ndarray | None = None
    controller_stamp_ns: np.ndarray | None = None
    controller_log_ns: np.ndarray | None = None


@dataclass(frozen=True)
class AsRun:
    """The loop as it ran: sampling, controller period, extra delay per path (module docstring).

    Attributes
    ----------
    nominal_rate_hz : float
        The configured sampling rate, Hz.
    window_start_ns, window_end_ns : int
        The stamps (ns) the statistics cover, both ends included.
    sampling : SamplingStats
        The motor's sampling.
    controller_period : PeriodStats or None
        Intervals between the stamps of successive commands (``motor/command``): the h the
        event-triggered PI law integrated over; longer than the sampling's where a sample
        produced no command.
    actuation_period : PeriodStats or None
        Intervals between the commands' arrivals (``motor/command`` log times): the lengths of
        the holds at the actuator.
    sensor_to_controller, controller_to_actuator : DelayStats or None
        Extra delay of each path; None without ``controller/measurement``.
    total : DelayStats or None
        Extra command age (A_k − τ_B − τ_F), over the same samples as the paths when they are
        measured, else over every command.
    controller_segment : DelayStats or None
        The controller's computation plus one hop (configured 0), part of controller_to_actuator.
    motor_age_median_s : float or None
        The motor's own median command age, s (its last ``/diagnostics`` report logged within
        the window; it covers the last ``command_age_window`` commands, at most 4096, before
        that report); None from arrays.
    """

    nominal_rate_hz: float
    window_start_ns: int
    window_end_ns: int
    sampling: SamplingStats
    controller_period: PeriodStats | None
    actuation_period: PeriodStats | None
    sensor_to_controller: DelayStats | None
    controller_to_actuator: DelayStats | None
    total: DelayStats | None
    controller_segment: DelayStats | None = None
    motor_age_median_s: float | None = None

    @property
    def latency_extra_mean_s(self) -> float:
        """Total loop extra latency, s: the sum of the paths' means (the total's mean without them).

        0 when no command was measured.
        """
        if self.sensor_to_controller is not None and self.controller_to_actuator is not None:
            return self.sensor_to_controller.mean_s + self.controller_to_actuator.mean_s
        return self.total.mean_s if self.total is not None else 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, nested; every time in s (``_s``), ns (``_ns``) or s² (``_s2``)."""
        out: dict[str, Any] = {
            "nominal_rate_hz": self.nominal_rate_hz,
            "window_start_ns": self.window_start_ns,
            "window_end_ns": self.window_end_ns,
            "latency_extra_mean_s": self.latency_extra_mean_s,
            "motor_age_median_s": self.motor_age_median_s,
        }
        for name in (
            "sampling", "controller_period", "actuation_period", "sensor_to_controller",
            "controller_to_actuator", "total", "controller_segment",
        ):  # fmt: skip
            value = getattr(self, name)
            out[name] = None if value is None else value.to_dict()
        return out


def _in_window(stamps: np.ndarray, start: int, end: int) -> np.ndarray:
    return (stamps >= start) & (stamps <= end)


def first_by_stamp(stamps: np.ndarray, logs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sorted unique stamps and the log time of each stamp's first message."""
    unique, first = np.unique(stamps, return_index=True)
    return unique, logs[first]


def as_run_from_arrays(
    arrays: LoopArrays,
    *,
    nominal_rate_hz: float,
    configured_delays: Sequence[float] | Mapping[str, float],
    start_ns: int | None = None,
    end_ns: int | None = None,
    motor_age_median_s: float | None = None,
) -> AsRun:
    """The loop as it ran, from the stamp and log-time columns (module docstring).

    Parameters
    ----------
    arrays : LoopArrays
        The columns, ns.
    nominal_rate_hz : float
        Configured sampling rate, Hz.
    configured_delays : pair of float, or mapping
        (τ_B, τ_F): the configured (mean) delays of the feedback and feedforward relays, s; or
        a mapping with ``feedback`` and ``feedforward``.
    start_ns, end_ns : int, optional
        Only messages whose stamp is in [start_ns, end_ns]; default the whole arrays.
    motor_age_median_s : float, optional
        Carried into :attr:`AsRun.motor_age_median_s`.

    Returns
    -------
    AsRun

    Raises
    ------
    ValueError
        For a rate that is not > 0, or fewer than 2 samples in the window.
    """
    if not (math.isfinite(nominal_rate_hz) and nominal_rate_hz > 0):
        raise ValueError(f"nominal_rate_hz must be > 0, got {nominal_rate_hz!r}")
    tau_b, tau_f = _as_pair(configured_delays)
    state = np.asarray(arrays.state_stamp_ns, dtype=np.int64)
    cmd_stamp = np.asarray(arrays.command_stamp_ns, dtype=np.int64)
    cmd_log = np.asarray(arrays.command_log_ns, dtype=np.int64)
    meas = None
    if arrays.measurement_stamp_ns is not None and arrays.measurement_log_ns is not None:
        meas = (
            np.asarray(arrays.measurement_stamp_ns, dtype=np.int64),
            np.asarray(arrays.measurement_log_ns, dtype=np.int64),
        )
    every = [state, cmd_stamp] + ([meas[0]] if meas is not None else [])
    start = min(int(a.min()) for a in every if a.size) if start_ns is None else int(start_ns)
    end = max(int(a.max()) for a in every if a.size) if end_ns is None else int(end_ns)

    state_in = np.unique(state[_in_window(state, start, end)])
    union = np.unique(np.concatenate([a[_in_window(a, start, end)] for a in every]))
    sampling = _sampling(union, int(state_in.size), 1.0 / nominal_rate_hz)

    keep = _in_window(cmd_stamp, start, end)
    cmd_stamp, cmd_log = cmd_stamp[keep], cmd_log[keep]
    controller_period = _periods(np.sort(cmd_stamp))
    actuation_period = _periods(np.sort(cmd_log))
    c_stamp, c_log = first_by_stamp(cmd_stamp, cmd_log)
    age = c_log - c_stamp
    s_path = f_path = segment = None
    if meas is not None:
        keep = _in_window(meas[0], start, end)
        m_stamp, m_log = first_by_stamp(meas[0][keep], meas[1][keep])
        both, i_m, i_c = np.intersect1d(m_stamp, c_stamp, assume_unique=True, return_indices=True)
        sensor = m_log[i_m] - both
        age = age[i_c]
        s_path = _delays(sensor, tau_b)
        f_path = _delays(age - sensor, tau_f)
        if arrays.controller_stamp_ns is not None and arrays.controller_log_ns is not None:
            k_stamp = np.asarray(arrays.controller_stamp_ns, dtype=np.int64)
            k_log = np.asarray(arrays.controller_log_ns, dtype=np.int64)
            keep = _in_window(k_stamp, start, end)
            k_stamp, k_log = first_by_stamp(k_stamp[keep], k_log[keep])
            _, j_m, j_k = np.intersect1d(m_stamp, k_stamp, assume_unique=True, return_indices=True)
            segment = _delays(k_log[j_k] - m_log[j_m], 0.0)
    return AsRun(
        nominal_rate_hz=float(nominal_rate_hz),
        window_start_ns=start,
        window_end_ns=end,
        sampling=sampling,
        controller_period=controller_period,
        actuation_period=actuation_period,
        sensor_to_controller=s_path,
        controller_to_actuator=f_path,
        total=_delays(age, tau_b + tau_f),
        controller_segment=segment,
        motor_age_median_s=motor_age_median_s,
    )


def configured_delays_from_metadata(recording: Recording) -> tuple[float, float]:
    """(τ_B, τ_F), s: the mean delay of each relay's model in the ``ncs_testbed.run`` metadata.

    Raises
    ------
    ValueError
        Without that metadata, or for a delay model whose mean cannot be rebuilt from it.
    """
    from delay_relay.models import ChannelConfigError, make_delay_model

    try:
        relays = json.loads(recording.metadata["ncs_testbed.run"]["relays"])
        means = []
        for name in ("feedback", "feedforward"):
            described = dict(relays[name]["delay"])
            means.append(float(make_delay_model(described.pop("kind"), **described).mean_delay()))
    except (KeyError, TypeError, ValueError, ChannelConfigError) as exc:
        raise ValueError(
            f"{recording.path}: no configured delays in the run metadata ({exc}); "
            "pass configured_delays"
        ) from exc
    return means[0], means[1]


def loop_as_run(
    recording_or_path: Recording | str | os.PathLike,
    *,
    nominal_rate_hz: float | None = None,
    configured_delays: Sequence[float] | Mapping[str, float] | None = None,
    start_ns: int | None = None,
    duration_s: float | None = None,
    namespace: str = "",
) -> AsRun:
    """The loop as it ran, from a wall-mode recording (module docstring).

    Parameters
    ----------
    recording_or_path : Recording or path
        A loaded recording, or the ``.mcap`` file.
    nominal_rate_hz : float, optional
        Configured sampling rate, Hz; default the run metadata's ``sampling.rate_hz``.
    configured_delays : pair of float, or mapping, optional
        (τ_B, τ_F), s (as :func:`as_run_from_arrays`); default
        :func:`configured_delays_from_metadata`.
    start_ns : int, optional
        First stamp counted, ns; default the set-point step (the log time of the first
        ``controller/setpoint`` message), else the first sample.
    duration_s : float, optional
        Length of the window, s; default to the end of the recording.
    namespace : str, optional
        The run's namespace (topics are ``<namespace>/motor/state`` …).

    Returns
    -------
    AsRun

    Raises
    ------
    ValueError
        If the recording lacks ``motor/state`` or ``motor/command`` stamps, or a default it
        needs from its metadata.
    """
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    names = {t: f"{ns}/{t}" for t in (_STATE, _MEASUREMENT, _CONTROLLER, _COMMAND, _SETPOINT)}
    if isinstance(recording_or_path, Recording):
        rec = recording_or_path
    else:
        rec = load(recording_or_path, [*names.values(), "/diagnostics"])
    state, command = rec.topics.get(names[_STATE]), rec.topics.get(names[_COMMAND])
    for topic, data in ((names[_STATE], state), (names[_COMMAND], command)):
        if data is None or data.stamp_ns is None or len(data) == 0:
            raise ValueError(f"{rec.path}: no {topic} messages with stamps")
    if nominal_rate_hz is None:
        try:
            nominal_rate_hz = float(
                json.loads(rec.metadata["ncs_testbed.run"]["sampling"])["rate_hz"]
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{rec.path}: no sampling rate in the metadata; pass it") from exc
    if configured_delays is None:
        configured_delays = configured_delays_from_metadata(rec)
    setpoint = rec.topics.get(names[_SETPOINT])
    if start_ns is None and setpoint is not None and len(setpoint):
        start_ns = int(setpoint.log_time_ns[0])
    end_ns = None
    if duration_s is not None:
        first = int(state.stamp_ns.min()) if start_ns is None else start_ns
        end_ns = first + round(duration_s * 1e9)
    measurement = rec.topics.get(names[_MEASUREMENT])
    controller = rec.topics.get(names[_CONTROLLER])
    has_meas = measurement is not None and measurement.stamp_ns is not None
    has_ctrl = controller is not None and controller.stamp_ns is not None
    arrays = LoopArrays(
        state_stamp_ns=state.stamp_ns,
        command_stamp_ns=command.stamp_ns,
        command_log_ns=command.log_time_ns,
        measurement_stamp_ns=measurement.stamp_ns if has_meas else None,
        measurement_log_ns=measurement.log_time_ns if has_meas else None,
        controller_stamp_ns=controller.stamp_ns if has_ctrl else None,
        controller_log_ns=controller.log_time_ns if has_ctrl else None,
    )
    age = None
    diag = rec.topics.get("/diagnostics")
    if diag is not None and _AGE in diag.fields:
        # The last report within the window: the later ones cover the shutdown.
        within = np.isfinite(diag.fields[_AGE])
        if end_ns is not None:
            within &= diag.log_time_ns <= end_ns
        ages = diag.fields[_AGE][within]
        age = float(ages[-1]) if ages.size else None
    return as_run_from_arrays(
        arrays,
        nominal_rate_hz=nominal_rate_hz,
        configured_delays=configured_delays,
        start_ns=start_ns,
        end_ns=end_ns,
        motor_age_median_s=age,
    )


# ---------------------------------------------------------------- the prediction


@dataclass(frozen=True)
class Effect:
    """One effect on the delay margin, as a shift of the configured delay at the onset.

    Attributes
    ----------
    name : str
        What it is.
    shift_s : float
        Change of the configured delay at which the loop goes unstable, s: negative when the
        effect makes the loop go unstable at a smaller configured delay.
    formula : str
        How ``shift_s`` was computed, with the inputs' values.
    """

    name: str
    shift_s: float
    formula: str

    def to_dict(self) -> dict[str, Any]:
        """Every field, and ``shift_ms``."""
        return {**asdict(self), "shift_ms": self.shift_s * 1e3}


@dataclass(frozen=True)
class AsRunPrediction:
    """The delay margin of the loop as it ran (:func:`predict_as_run`).

    Attributes
    ----------
    tau_star_s : float
        τ*, the continuous loop's margin (direct method), s.
    omega_c : float
        Its crossing frequency, rad/s.
    tau_star_h_nominal_s : float
        τ*_h at the nominal period 1/rate_hz, s.
    tau_star_h_effective_s : float
        τ*_h at the effective mean sample interval, s.
    h_effective_s : float
        That interval, s.
    latency_extra_mean_s : float
        The measured mean extra latency of the loop (both paths), s.
    predicted_onset_s : float
        τ*_h(effective) − latency_extra_mean_s: the configured total delay τ_B + τ_F at which
        the loop as it ran should go unstable, s (comparable with an observed onset τ_obs).
    included, left_out : tuple of Effect
        What the prediction accounts for, and estimates of what it does not.
    """

    tau_star_s: float
    omega_c: float
    tau_star_h_nominal_s: float
    tau_star_h_effective_s: float
    h_effective_s: float
    latency_extra_mean_s: float
    predicted_onset_s: float
    included: tuple[Effect, ...]
    left_out: tuple[Effect, ...]

    @property
    def left_out_total_s(self) -> float:
        """Sum of the left-out estimates, s (they are first order and add)."""
        return float(sum(e.shift_s for e in self.left_out))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready; times in s (``_s``), frequencies in rad/s."""
        out = {k: v for k, v in asdict(self).items() if k not in ("included", "left_out")}
        out["included"] = [e.to_dict() for e in self.included]
        out["left_out"] = [e.to_dict() for e in self.left_out]
        out["left_out_total_s"] = self.left_out_total_s
        return out


def _crossover_slopes(equation: QuasiPolynomial, omega: float) -> tuple[float, float]:
    """(n, φ') of L = Q/P at s = jω: n = −d ln|L|/d ln ω, φ' = d∠L/dω (s).

    With g(s) = d ln L/ds = Q'/Q − P'/P, d ln L(jω)/dω = j·g(jω), so n = ω·Im g(jω) and
    φ' = Re g(jω).
    """
    s = 1j * omega
    g = horner(equation._dq, s) / horner(equation._q, s) - (
        horner(equation._dp, s) / horner(equation._p, s)
    )
    return float(omega * g.imag), float(g.real)


def latency_jitter_shift(equation: QuasiPolynomial, std_s: float) -> tuple[float, str]:
    """Margin shift from a random loop delay of standard deviation ``std_s`` (s), first order.

    A delay d of mean μ and standard deviation s enters the loop's mean dynamics as
    E[e^{−jωd}] = e^{−jωμ}·(1 − ω²s²/2 + O(ω³)) for any distribution (e^{−ω²s²/2} exactly for a
    normal one): a gain reduction g = e^{−ω²s²/2}, with no phase change to second order. At the
    margin |L(jω_c)| = 1 and ∠L(jω_c) − ω_c·τ* = −π. With the gain g the crossover moves to
    ln(ω'/ω_c) = x = −ω_c²s²/(2n), n = −d ln|L|/d ln ω at ω_c; and since τ(ω) = (π + ∠L(jω))/ω,
    dτ/d ln ω = φ' − τ* with φ' = d∠L/dω, so

        Δτ = (τ* − φ')·ω_c²·s²/(2n)    (s).

    It is > 0 (|L| and ∠L fall with ω): the averaged loop gains margin. It is the mean dynamics
    of independent per-message delays; a correlated (slowly wandering) latency acts instead as a
    varying mean, and mean-square stability can be lost earlier.

    Returns
    -------
    (shift_s, formula) : tuple of float and str
    """
    margin = delay_margin(equation)
    w, tau = margin.omega_c, margin.tau_star
    if not (math.isfinite(w) and math.isfinite(tau)):
        return math.nan, "no finite margin: no crossover"
    n, dphi = _crossover_slopes(equation, w)
    shift = float((tau - dphi) * w**2 * std_s**2 / (2.0 * n))
    return shift, (
        f"(τ* − φ')·ω_c²·s²/(2n); τ* = {tau * 1e3:.4g} ms, φ' = {dphi * 1e3:.4g} ms, "
        f"ω_c = {w:.4g} rad/s, n = {n:.4g}, s = {std_s * 1e3:.4g} ms"
    )


def hold_jitter_shift(variance_s2: float, mean_s: float) -> float:
    """Margin shift from irregular hold lengths: −v/(2·h̄), s.

    A command is held until the next one, and the next sample comes one interval h_k after
    this one. Held values are, on average over time, E[h²]/(2·E[h]) = h̄/2 + v/(2h̄) old (the
    time-average age of a renewal process), v the variance of the intervals and h̄ their mean.
    τ*_h at h̄ counts the h̄/2; the rest, v/(2h̄), is an extra mean delay, so the configured
    onset moves by −v/(2h̄) (first order in ω_c·h). A sample taken late is not older data: its
    command is computed and applied that much later too, so the sample-to-actuation delay, and
    with it the gain of the loop at ω_c, is unchanged; only the holds' lengths vary.
    """
    return -variance_s2 / (2.0 * mean_s) if variance_s2 > 0.0 else 0.0


def predict_as_run(
    motor: DCMotorParams, kp: float, ki: float, integrator: str, as_run: AsRun
) -> AsRunPrediction:
    """τ*_h recomputed for the loop as it ran, and estimates of what that leaves out.

    Included: the effective mean sample interval h̄ (τ*_h(h̄), :func:`sampled_delay_margin`;
    the event-triggered law integrates over the same intervals) and each path's mean extra
    latency, subtracted from τ*_h: the predicted configured onset is τ*_h(h̄) − L̄.

    Left out, each as a shift of the configured onset (s; first order, so they add):

    (i) latency jitter, :func:`latency_jitter_shift` with s = the total extra delay's standard
        deviation (the loop sees the sum of both paths, correlations included);
    (ii) sampling jitter, :func:`hold_jitter_shift` with v = the on-time intervals' part of the
        interval variance (:attr:`SamplingStats.variance_on_time_s2`);
    (iii) missed ticks: the same with v = the gaps' part. That is their rate times their effect:
        −(gaps per interval)·(mean over the gaps of (g − h̄)²)/(2h̄); a single missed tick
        (g ≈ 2h̄) weighs h̄²/(2h̄) = h̄/2. (ii) + (iii) = −std²/(2h̄).

    These are first-order estimates. The wall onset includes the timing's effect instead by
    replaying each run's recorded timing through the loop's model
    (:mod:`ncs_testbed.experiments.timing_replay`): with the latency's heavy tails here that
    shift came out at −0.005 to +0.09 ms per onset, where (i)–(iii) sum to −0.01 to −0.03 ms.

    Parameters
    ----------
    motor : DCMotorParams
        Motor constants.
    kp, ki : float
        PI gains (V·s/rad, V/rad).
    integrator : str
        Discrete PI form (:data:`pi_controller.law.INTEGRATORS`).
    as_run : AsRun
        From :func:`loop_as_run`.

    Returns
    -------
    AsRunPrediction
    """
    h0 = 1.0 / as_run.nominal_rate_hz
    h = as_run.sampling.mean_s
    nominal = sampled_delay_margin(motor, kp, ki, h=h0, integrator=integrator).tau_star_sampled
    effective = (
        nominal
        if h == h0
        else sampled_delay_margin(motor, kp, ki, h=h, integrator=integrator).tau_star_sampled
    )
    equation = loop_equation(motor, kp, ki)
    continuous = delay_margin(equation)
    latency = as_run.latency_extra_mean_s

    included = [
        Effect(
            "mean sample interval",
            effective - nominal,
            f"τ*_h(h̄) − τ*_h(h0); h̄ = {h * 1e3:.6g} ms, h0 = {h0 * 1e3:.6g} ms",
        )
    ]
    paths = (
        ("sensor → controller mean extra latency", as_run.sensor_to_controller),
        ("controller → actuator mean extra latency", as_run.controller_to_actuator),
    )
    if all(p is not None for _, p in paths):
        included += [Effect(name, -p.mean_s, "−mean extra delay") for name, p in paths]
    else:
        included.append(Effect("loop mean extra latency", -latency, "−mean extra command age"))

    std = as_run.total.std_s if as_run.total is not None else 0.0
    shift, formula = latency_jitter_shift(equation, std)
    s = as_run.sampling
    n = s.n_intervals
    left_out = (
        Effect("latency jitter", shift, formula),
        Effect(
            "sampling jitter",
            hold_jitter_shift(s.variance_on_time_s2, h),
            f"−v_on/(2h̄); v_on = {s.variance_on_time_s2:.4g} s², h̄ = {h * 1e3:.6g} ms",
        ),
        Effect(
            "missed ticks",
            hold_jitter_shift(s.variance_missed_s2, h),
            f"−(gaps/N)·mean (g − h̄)²/(2h̄) = −v_missed/(2h̄); {s.missed_gaps} gaps "
            f"({s.missed_ticks} ticks) in N = {n} intervals, v_missed = "
            f"{s.variance_missed_s2:.4g} s²; first order while ω_c·h_max = "
            f"{continuous.omega_c * s.max_s:.3g} ≪ 1",
        ),
    )
    return AsRunPrediction(
        tau_star_s=continuous.tau_star,
        omega_c=continuous.omega_c,
        tau_star_h_nominal_s=nominal,
        tau_star_h_effective_s=effective,
        h_effective_s=h,
        latency_extra_mean_s=latency,
        predicted_onset_s=effective - latency,
        included=tuple(included),
        left_out=left_out,
    )


def _as_pair(value: Sequence[float] | Mapping[str, float]) -> tuple[float, float]:
    """(τ_B, τ_F) from a pair or a mapping with ``feedback`` and ``feedforward``."""
    if isinstance(value, Mapping):
        return float(value["feedback"]), float(value["feedforward"])
    b, f = value
    return float(b), float(f)
