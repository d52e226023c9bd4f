"""Step-response quality measures against responses whose measures are known exactly.

The reference response is the underdamped second-order unit step, the form of document 003
§3.5 (W = k/(T²s² + 2ξTs + 1), ω_n = 1/T):

    y(t) = 1 − e^{−ζω_n t} sin(ω_d t + φ)/√(1 − ζ²),  ω_d = ω_n√(1 − ζ²),  φ = arccos ζ,

with overshoot 100·exp(−ζπ/√(1 − ζ²)) % and peak time π/ω_d. Its settling and rise times have
no closed form; they are found by brute force (a fine grid, then a bracketing root finder).
"""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from ncs_testbed.experiments.response import DEFAULT_BAND, StepQuality, step_quality

WN = 10.0  # natural frequency, rad/s
H = 1e-3  # sample period, s (the testbed records the speed at 1 kHz)
DURATION = 8.0  # s; long enough that the tail mean is the final value to ≤ 1e-6 (see below)


def second_order(t: np.ndarray, zeta: float, wn: float = WN) -> np.ndarray:
    root = math.sqrt(1.0 - zeta**2)
    return 1.0 - np.exp(-zeta * wn * t) * np.sin(wn * root * t + math.acos(zeta)) / root


def last_exit(f, t_end: float, level: float) -> float:
    """Brute force: last t at which |f(t) − 1| crosses ``level``, on a grid 100× finer than H."""
    fine = np.arange(0.0, t_end, H / 100.0)
    e = np.abs(f(fine) - 1.0) - level
    k = int(np.flatnonzero(e > 0.0)[-1])
    return brentq(lambda s: abs(float(f(np.array([s]))[0]) - 1.0) - level, fine[k], fine[k + 1])


def first_reach(f, t_end: float, level: float) -> float:
    """Brute force: first t at which f(t) reaches ``level``."""
    fine = np.arange(0.0, t_end, H / 100.0)
    k = int(np.flatnonzero(f(fine) >= level)[0])
    return brentq(lambda s: float(f(np.array([s]))[0]) - level, fine[k - 1], fine[k])


@pytest.mark.parametrize("zeta", [0.2, 0.4, 0.6, 0.8])
def test_second_order_step_matches_analytic_measures(zeta):
    t = np.arange(0.0, DURATION, H)
    q = step_quality(t, second_order(t, zeta), reference=1.0)
    root = math.sqrt(1.0 - zeta**2)

    # The tail mean differs from the final value 1 by at most the envelope at the start of the
    # tail, e^{−ζω_n(DURATION − 0.5)}/√(1 − ζ²) ≤ 3e-7 here; it enters overshoot and error.
    envelope = math.exp(-zeta * WN * (DURATION - 0.5)) / root
    assert q.settled
    assert q.band == DEFAULT_BAND == 0.02
    assert abs(q.steady_state_error) <= envelope

    # Overshoot: the largest sample is within one sample period of the true peak, where y' = 0,
    # so it falls short of it by at most ½·max|y''|·H²; |y''| ≤ ω_n²/√(1 − ζ²). In percent, plus
    # the final-value error (counted twice: numerator and denominator).
    exact_overshoot = 100.0 * math.exp(-zeta * math.pi / root)
    tol = 100.0 * (0.5 * WN**2 / root * H**2 + 2.0 * envelope)
    assert q.overshoot == pytest.approx(exact_overshoot, abs=tol)

    # Peak time: the peak sample is one of the two samples around the true peak (the response
    # is unimodal there), so it is within one sample period of π/ω_d.
    assert q.peak_time == pytest.approx(math.pi / (WN * root), abs=H)

    # Settling and rise times are interpolated between the two samples that bracket the
    # crossing, so each crossing is within one sample period of the brute-force one (the rise
    # time, a difference of two crossings, within two). In practice they agree to ~1e-6 s.
    def f(s):
        return second_order(s, zeta)

    exact_settling = last_exit(f, DURATION, DEFAULT_BAND)
    assert q.settling_time == pytest.approx(exact_settling, abs=H)
    # The exponential envelope bounds the settling time from above (a standard check).
    assert q.settling_time <= math.log(1.0 / (DEFAULT_BAND * root)) / (zeta * WN) + H
    exact_rise = first_reach(f, DURATION, 0.9) - first_reach(f, DURATION, 0.1)
    assert q.rise_time == pytest.approx(exact_rise, abs=2 * H)


def test_step_down_with_offset_step_instant_and_scale_gives_same_times():
    # A step from 10 down to 4 rad/s at t = 1 s, shaped like the unit step above: the times
    # must be those of the unit step (measured from the step instant) and the overshoot the same.
    zeta, t_step, y0, ref = 0.3, 1.0, 10.0, 4.0
    t = np.arange(0.0, DURATION, H)
    unit = step_quality(t, second_order(t, zeta), reference=1.0)
    ts = np.arange(0.0, DURATION + t_step, H)
    after = np.maximum(ts - t_step, 0.0)
    y = np.where(ts < t_step, y0, y0 + (ref - y0) * second_order(after, zeta))
    q = step_quality(ts, y, reference=ref, initial=y0, t_step=t_step)
    # The samples after the step are those of the unit record up to rounding of the time grid
    # (1e-12 s), so the percentages agree to 1e-6 and the times to far better than H.
    assert q.overshoot == pytest.approx(unit.overshoot, abs=1e-6)
    for name in ("peak_time", "settling_time", "rise_time"):
        assert getattr(q, name) == pytest.approx(getattr(unit, name), abs=H)
    assert q.settled


def test_steady_state_error_of_a_response_settling_at_9_5():
    # First-order response to 9.5 rad/s with reference 10: the error is 0.5 rad/s (exact to
    # 9.5·e^{−(3 − 0.5)/0.1} ≈ 1e-10). 9.5 is outside the ±2 % band (±0.2 rad/s) around 10,
    # so the record is steady but not settled.
    t = np.arange(0.0, 3.0, H)
    y = 9.5 * (1.0 - np.exp(-t / 0.1))
    q = step_quality(t, y, reference=10.0)
    assert q.steady_state_error == pytest.approx(0.5, abs=1e-9)
    assert not q.settled
    assert q.settling_time == math.inf
    # Monotone: no first maximum, and no overshoot beyond rounding of the tail mean.
    assert math.isnan(q.peak_time)
    assert 0.0 <= q.overshoot < 1e-6
    # 10 % → 90 % of the final value of a first-order lag: T·ln 9 (interpolation: within H).
    assert q.rise_time == pytest.approx(0.1 * math.log(9.0), abs=H)


def test_wider_band_settles_the_offset_response():
    # With a ±6 % band (±0.6 rad/s) the same response settles when it reaches 9.4 rad/s:
    # 9.5(1 − e^{−t/T}) = 9.4 at t = T·ln(9.5/0.1). Interpolated: within one sample period.
    t = np.arange(0.0, 3.0, H)
    q = step_quality(t, 9.5 * (1.0 - np.exp(-t / 0.1)), reference=10.0, band=0.06)
    assert q.settled
    assert q.band == 0.06
    assert q.settling_time == pytest.approx(0.1 * math.log(9.5 / 0.1), abs=H)


@pytest.mark.parametrize(
    "shape",
    [
        pytest.param(lambda t: 1.0 - np.exp(0.5 * t) * np.cos(2 * np.pi * t), id="oscillatory"),
        pytest.param(lambda t: np.expm1(t), id="aperiodic"),  # document 003, Fig. 3.14a/b
    ],
)
def test_unstable_response_is_not_settled_and_has_no_steady_state_error(shape):
    t = np.arange(0.0, 5.0, H)
    q = step_quality(t, shape(t), reference=1.0)
    assert not q.settled
    assert q.settling_time == math.inf
    assert math.isnan(q.steady_state_error)
    assert q.overshoot > 100.0


def test_aperiodic_growth_has_no_peak():
    # Still rising at the end of the record: there is no maximum.
    t = np.arange(0.0, 5.0, H)
    assert math.isnan(step_quality(t, np.expm1(t), reference=1.0).peak_time)


def test_sustained_oscillation_beyond_band_is_not_steady():
    # Marginal stability (document 003, Fig. 3.13): constant amplitude 0.3 > the band.
    t = np.arange(0.0, 5.0, H)
    q = step_quality(t, 1.0 - 0.3 * np.cos(8.0 * t), reference=1.0)
    assert not q.settled
    assert math.isnan(q.steady_state_error)


def test_response_that_leaves_the_band_in_the_tail_is_not_settled():
    # Settled to 1, then a late disturbance 0.1 s before the end: not settled within the record.
    t = np.arange(0.0, 3.0, H)
    y = 1.0 - np.exp(-t / 0.1)
    y[t > 2.9] -= 0.1
    q = step_quality(t, y, reference=1.0)
    assert not q.settled
    assert q.settling_time == math.inf


def test_as_dict_is_json_ready():
    t = np.arange(0.0, 2.0, H)
    d = step_quality(t, second_order(t, 0.5), reference=1.0).as_dict()
    assert list(d) == [
        "overshoot",
        "peak_time",
        "settling_time",
        "steady_state_error",
        "rise_time",
        "band",
        "settled",
    ]
    assert isinstance(d["settled"], bool)
    assert all(type(v) is float for k, v in d.items() if k != "settled")
    assert json.loads(json.dumps(d)) == d
    assert isinstance(StepQuality(**d), StepQuality)


T = np.arange(0.0, 2.0, H)
Y = second_order(T, 0.5)


@pytest.mark.parametrize(
    ("t", "y", "kwargs", "match"),
    [
        (np.array([]), np.array([]), {}, "empty"),
        (T, Y[:-1], {}, "differ in length"),
        (T, np.where(T > 1.0, np.nan, Y), {}, "finite"),
        (np.where(T > 1.0, np.nan, T), Y, {}, "finite"),
        (T, np.where(T > 1.0, np.inf, Y), {}, "finite"),
        (T[::-1], Y, {}, "increasing"),
        (np.zeros_like(T), Y, {}, "increasing"),
        (T.reshape(2, -1), Y.reshape(2, -1), {}, "one-dimensional"),
        (T, Y, {"reference": 0.0}, "no step"),
        (T, Y, {"reference": math.nan}, "reference must be finite"),
        (T, Y, {"band": 0.0}, "band"),
        (T, Y, {"band": 1.0}, "band"),
        (T, Y, {"tail": 0.0}, "tail"),
        (T, Y, {"tail": 5.0}, "shorter than tail"),
        (T, Y, {"t_step": 10.0}, "shorter than tail"),
    ],
)
def test_bad_input_raises_value_error(t, y, kwargs, match):
    kwargs = {"reference": 1.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        step_quality(t, y, **kwargs)
