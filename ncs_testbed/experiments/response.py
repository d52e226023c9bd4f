"""Quality of a recorded step response: overshoot, peak time, settling, rise time, error.

The measures are the "quality of response" of document 002 (Liang 1971: overshoot and peak
time, set against the phase and gain margins in §II.3–II.4, Figs. 2.3–2.11, and against the
dominant roots in §III.3) and the "time domain specifications" and "steady-state errors" that
document 003 (Laboratory work 3, §3.6, assignment items 6 and 7) asks to assess.

Neither document, in the text held here, writes the measures out: the 002 excerpt stops at the
first line of §II.3, and 003 refers to outside pages for them. The formulas below are therefore
the standard textbook ones, chosen to match how the documents use them; each docstring says
what is taken from where. In particular the settling band is 2 % (``band=0.02``): document 003
gives no band (neither 2 % nor 5 %), and 2 % is the usual choice. The run summary
(:mod:`ncs_testbed.ros.summary`) reports the same measures through :func:`summary_figures`.

All measures are computed on the samples at or after the step instant ``t_step``; times are
measured from ``t_step``. The response is taken in the direction of the step, so a step down
(``reference < initial``) is handled like a step up.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["DEFAULT_BAND", "DEFAULT_TAIL", "StepQuality", "step_quality", "summary_figures"]

# Settling band as a fraction of the step size |reference - initial|. Document 003 gives none;
# 2 % is the usual choice.
DEFAULT_BAND = 0.02

# Length of the end of a record over which the final value and settling are judged, s.
DEFAULT_TAIL = 0.5

# The run summary judges the final value over the last tenth of its record.
_SUMMARY_TAIL_FRACTION = 0.1

# Rise-time levels, fractions of the final change (the usual 10 % -> 90 % rise time).
_RISE_LOW = 0.1
_RISE_HIGH = 0.9


@dataclass(frozen=True)
class StepQuality:
    """Step-response quality measures of one record.

    Attributes
    ----------
    overshoot : float
        Maximum percent overshoot, %, ``100 (y_peak - y_f) / |y_f - y_0|`` with ``y_peak`` the
        largest value of the response in the step direction, ``y_f`` the final value (the tail
        mean when the tail is steady, else the reference) and ``y_0`` the initial value; 0 when
        the response never exceeds ``y_f``. Document 002 plots it against the margins (Figs.
        2.3–2.11). NaN when ``y_f`` is not beyond ``y_0`` in the step direction (the loop did not
        follow the step).
    peak_time : float
        Time from the step to the first maximum of the response, s (002, Figs. 2.3–2.5, where
        it is normalised by the time scale of §1.4, Eqs. 1.19–1.23). NaN if the response has no
        maximum above ``y_f`` in the record (a monotone, overdamped response).
    settling_time : float
        Time from the step to the last exit from the band ``reference ± band·|reference - y_0|``,
        s, interpolated linearly between the two samples around the exit; ``inf`` if the record
        does not settle (see ``settled``).
    steady_state_error : float
        ``reference - y_f``, rad/s, with ``y_f`` the mean over the last ``tail`` seconds: the
        record's estimate of the steady-state value that 003 obtains from the static equation
        (§3.6 item 3, Appendix Example 1) and whose error it asks to assess (§3.6 item 6). NaN
        when the tail is not steady (peak-to-peak over the tail wider than the settling band):
        an unstable response, or one still oscillating beyond the band at the end of the record
        (003, Appendix, "Unit step response h(t) as stability indicator", Figs. 3.12–3.14).
    rise_time : float
        Time from the first crossing of ``y_0 + 0.1 (y_f - y_0)`` to the first crossing of
        ``y_0 + 0.9 (y_f - y_0)``, s, each interpolated linearly; NaN if either is not reached.
    band : float
        The settling band used, as a fraction of the step size (0.02 is ±2 %).
    settled : bool
        True when every sample of the last ``tail`` seconds is inside the band around the
        reference, so that the settling time is backed by at least ``tail`` seconds of record. A
        response with a steady-state error larger than the band is steady (finite
        ``steady_state_error``) but not settled.
    """

    overshoot: float
    peak_time: float
    settling_time: float
    steady_state_error: float
    rise_time: float
    band: float
    settled: bool

    def as_dict(self) -> dict[str, float | bool]:
        """JSON-ready form (``inf`` and NaN stay floats; ``json`` writes them as Infinity/NaN)."""
        return {
            key: (bool(value) if isinstance(value, bool | np.bool_) else float(value))
            for key, value in asdict(self).items()
        }


def step_quality(
    t: np.ndarray,
    y: np.ndarray,
    *,
    reference: float,
    t_step: float = 0.0,
    initial: float = 0.0,
    band: float = DEFAULT_BAND,
    tail: float = DEFAULT_TAIL,
) -> StepQuality:
    """Quality measures of a step response recorded as samples ``(t, y)``.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times, s, one-dimensional, finite and strictly increasing.
    y : numpy.ndarray
        The response (motor speed), rad/s, finite, same length as ``t``.
    reference : float
        The value the step asks for (the setpoint after the step), rad/s.
    t_step : float, optional
        Instant of the step, s. Samples before it are ignored; times are measured from it.
    initial : float, optional
        The value before the step, rad/s; must differ from ``reference``.
    band : float, optional
        Settling band as a fraction of ``|reference - initial|``, in (0, 1); 0.02 (±2 %) by
        default (document 003 gives no band).
    tail : float, optional
        Length of the end of the record, s, over which the final value is averaged and
        steadiness and settling are judged. The record after the step must be at least this
        long.

    Returns
    -------
    StepQuality
        The measures; see :class:`StepQuality` for each definition.

    Raises
    ------
    ValueError
        On empty, non-finite or mismatched arrays, non-increasing times, ``reference`` equal to
        ``initial``, a band outside (0, 1), a non-positive ``tail``, or a record after the step
        shorter than ``tail``.

    Notes
    -----
    The final value ``y_f`` is the tail mean when the tail is steady and the reference
    otherwise (an unstable record has no final value). The first maximum is the largest sample
    of the first excursion above ``y_f``: from the first sample above ``y_f`` until the response
    falls below ``y_f`` minus the band (this hysteresis keeps a small ripple from splitting one
    peak in two) or the record ends; when that largest sample is the last one the response is
    still rising and there is no maximum. A monotone response still creeping up over the tail
    shows a small overshoot (its last samples lie above the tail mean; the excess is bounded by
    the tail's spread, which a steady tail keeps within the band). Measurement noise of the
    order of the overshoot makes these sample-based measures unreliable; smooth such records
    first.
    """
    t_arr, y_arr = _validated(t, y, reference, t_step, initial, band, tail)
    after = t_arr >= t_step
    t_arr, y_arr = t_arr[after] - t_step, y_arr[after]

    step = reference - initial
    sign = math.copysign(1.0, step)
    width = band * abs(step)  # half-width of the band, rad/s

    in_tail = _in_tail(t_arr, tail)
    tail_y = y_arr[in_tail]
    steady = float(np.ptp(tail_y)) <= 2.0 * width
    final = float(np.mean(tail_y)) if steady else reference

    settled, settling_time = _settling(t_arr, y_arr - reference, width, in_tail)
    change = sign * (final - initial)  # final change in the step direction
    if change > 0.0:
        above = sign * (y_arr - final)  # > 0 above the final value
        overshoot = 100.0 * max(float(np.max(above)), 0.0) / change
        peak_time = _first_peak_time(t_arr, above, width)
        low = _first_crossing(t_arr, sign * (y_arr - initial), _RISE_LOW * change)
        high = _first_crossing(t_arr, sign * (y_arr - initial), _RISE_HIGH * change)
        rise_time = high - low
    else:
        overshoot = peak_time = rise_time = math.nan
    return StepQuality(
        overshoot=overshoot,
        peak_time=peak_time,
        settling_time=settling_time,
        steady_state_error=reference - final if steady else math.nan,
        rise_time=rise_time,
        band=float(band),
        settled=settled,
    )


def summary_figures(t: np.ndarray, y: np.ndarray, setpoint: float) -> dict[str, float]:
    """The run summary's figures of a set-point step from rest at t = 0, by :func:`step_quality`.

    The tail over which the final value is judged is the last 10 % of the record, the band
    :data:`DEFAULT_BAND`, and the speed before the step 0.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times from the step, s, >= 0 and strictly increasing.
    y : numpy.ndarray
        Speed, rad/s, finite.
    setpoint : float
        Reference after the step, rad/s.

    Returns
    -------
    dict
        ``final`` (mean over the tail, rad/s), ``steady_state_error`` (rad/s, NaN when the tail
        is not steady), ``peak`` (the largest speed in the step direction, rad/s), ``peak_time``
        (s, NaN without a maximum above the final value), ``overshoot`` (%) and
        ``settling_time`` (s, NaN when the record does not settle), each as
        :class:`StepQuality` defines it. Empty when there is nothing to measure: fewer than two
        samples, a zero setpoint, or samples that break the rules above.
    """
    t_arr = np.asarray(t, dtype=float)
    y_arr = np.asarray(y, dtype=float)
    if t_arr.ndim != 1 or t_arr.shape != y_arr.shape or t_arr.size < 2 or setpoint == 0:
        return {}
    if not (
        np.all(np.isfinite(t_arr))
        and np.all(np.isfinite(y_arr))
        and t_arr[0] >= 0.0
        and np.all(np.diff(t_arr) > 0.0)
    ):
        return {}
    tail = _SUMMARY_TAIL_FRACTION * float(t_arr[-1] - t_arr[0])
    q = step_quality(t_arr, y_arr, reference=setpoint, tail=tail)
    k = int(np.argmax(y_arr * math.copysign(1.0, setpoint)))
    return {
        "final": float(np.mean(y_arr[_in_tail(t_arr, tail)])),
        "steady_state_error": q.steady_state_error,
        "peak": float(y_arr[k]),
        "peak_time": q.peak_time,
        "overshoot": q.overshoot,
        "settling_time": q.settling_time if q.settled else math.nan,
    }


def _in_tail(t: np.ndarray, tail: float) -> np.ndarray:
    """Mask of the samples in the last ``tail`` seconds of the record."""
    return t >= t[-1] - tail


def _validated(
    t: np.ndarray,
    y: np.ndarray,
    reference: float,
    t_step: float,
    initial: float,
    band: float,
    tail: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Arrays as float and all arguments checked; ValueError with the reason otherwise."""
    t_arr = np.asarray(t, dtype=float)
    y_arr = np.asarray(y, dtype=float)
    if t_arr.ndim != 1 or y_arr.ndim != 1:
        raise ValueError(
            f"t and y must be one-dimensional, got shapes {t_arr.shape}, {y_arr.shape}"
        )
    if t_arr.size == 0:
        raise ValueError("t and y are empty")
    if t_arr.size != y_arr.size:
        raise ValueError(f"t and y differ in length ({t_arr.size} != {y_arr.size})")
    if not (np.all(np.isfinite(t_arr)) and np.all(np.isfinite(y_arr))):
        raise ValueError("t and y must be finite (found NaN or inf)")
    if np.any(np.diff(t_arr) <= 0.0):
        raise ValueError("t must be strictly increasing")
    for name, value in (("reference", reference), ("t_step", t_step), ("initial", initial)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value}")
    if reference == initial:
        raise ValueError(f"reference equals initial ({reference}): there is no step")
    if not 0.0 < band < 1.0:
        raise ValueError(f"band is a fraction in (0, 1), got {band}")
    if not (math.isfinite(tail) and tail > 0.0):
        raise ValueError(f"tail must be a positive duration in s, got {tail}")
    if t_arr[-1] - t_step < tail:
        raise ValueError(
            f"the record after the step ({max(t_arr[-1] - t_step, 0.0):.6g} s) is shorter than "
            f"tail ({tail} s)"
        )
    return t_arr, y_arr


def _settling(
    t: np.ndarray, error: np.ndarray, width: float, in_tail: np.ndarray
) -> tuple[bool, float]:
    """Whether the record settles in ``|error| <= width``, and the time of the last exit (s)."""
    outside = np.abs(error) > width
    if np.any(outside[in_tail]):
        return False, math.inf
    if not np.any(outside):
        return True, float(t[0])
    k = int(np.flatnonzero(outside)[-1])  # last sample outside; k + 1 is inside
    edge = math.copysign(width, error[k])
    frac = (error[k] - edge) / (error[k] - error[k + 1])
    return True, float(t[k] + frac * (t[k + 1] - t[k]))


def _first_peak_time(t: np.ndarray, above: np.ndarray, width: float) -> float:
    """Time of the largest sample of the first excursion of ``above`` over 0 (s), or NaN."""
    over = np.flatnonzero(above > 0.0)
    if over.size == 0:
        return math.nan
    start = int(over[0])
    below = np.flatnonzero(above[start:] < -width)
    stop = start + int(below[0]) if below.size else above.size
    k = start + int(np.argmax(above[start:stop]))
    return math.nan if k == above.size - 1 else float(t[k])


def _first_crossing(t: np.ndarray, x: np.ndarray, level: float) -> float:
    """First time ``x`` reaches ``level`` (s), interpolated linearly; NaN if never."""
    hit = np.flatnonzero(x >= level)
    if hit.size == 0:
        return math.nan
    k = int(hit[0])
    if k == 0:
        return float(t[0])
    frac = (level - x[k - 1]) / (x[k] - x[k - 1])
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))
