"""The run summary's step-response figures (ncs_testbed.experiments.response.summary_figures).

They are :func:`step_quality`'s measures with the tail the last 10 % of the record, plus the
measured final value and peak. The reference response is the unit-gain second-order step
1 − e^{−ζω_n t}(cos ω_d t + ζ/√(1 − ζ²)·sin ω_d t), whose overshoot is 100·exp(−ζπ/√(1 − ζ²)) %
and peak time π/ω_d (any control textbook, e.g. Ogata, Modern Control Engineering, §5-3).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ncs_testbed.experiments.response import step_quality, summary_figures

H = 1e-3  # sample period, s: the motor's 1 kHz
WN = 20.0  # natural frequency, rad/s
T = np.arange(0.0, 3.0 + H / 2, H)


def second_order(t: np.ndarray, zeta: float) -> np.ndarray:
    root = math.sqrt(1.0 - zeta * zeta)
    wd = WN * root
    return 1.0 - np.exp(-zeta * WN * t) * (np.cos(wd * t) + zeta / root * np.sin(wd * t))


@pytest.mark.parametrize("setpoint", [10.0, -4.0])
def test_underdamped_step_against_the_analytic_figures(setpoint):
    zeta = 0.3
    fig = summary_figures(T, setpoint * second_order(T, zeta), setpoint)
    root = math.sqrt(1.0 - zeta * zeta)
    overshoot = 100.0 * math.exp(-zeta * math.pi / root)
    # The peak falls between samples: sampling at H misses the true maximum by at most
    # (ω_d·H)²/2 of the peak's excursion, 2e-4 relative here; the tail has decayed to e^{−16}.
    assert fig["overshoot"] == pytest.approx(overshoot, rel=1e-3)
    assert fig["peak"] == pytest.approx(setpoint * (1.0 + overshoot / 100.0), rel=1e-4)
    assert fig["peak_time"] == pytest.approx(math.pi / (WN * root), abs=H)
    assert fig["final"] == pytest.approx(setpoint, abs=1e-6 * abs(setpoint))
    assert fig["steady_state_error"] == pytest.approx(0.0, abs=1e-6 * abs(setpoint))
    # The settling time is step_quality's, on the same tail.
    q = step_quality(T, setpoint * second_order(T, zeta), reference=setpoint, tail=0.3)
    assert q.settled
    assert fig["settling_time"] == q.settling_time
    assert 0.0 < fig["settling_time"] < 1.0


def test_unstable_record_keeps_its_measured_final_value():
    # Growing oscillation around the set-point: no final value to settle to, so no error and
    # no settling time; "final" is still what the record shows over its last 10 %.
    y = 10.0 * (1.0 - np.exp(0.5 * T) * np.cos(8.0 * T))
    fig = summary_figures(T, y, 10.0)
    t = T
    tail = y[t >= t[-1] - 0.3]
    assert fig["final"] == pytest.approx(float(np.mean(tail)), rel=1e-12)
    assert fig["final"] != pytest.approx(10.0, abs=0.1)
    assert math.isnan(fig["steady_state_error"])
    assert math.isnan(fig["settling_time"])
    assert fig["peak"] == pytest.approx(float(np.max(y)), rel=1e-12)
    assert fig["overshoot"] > 100.0


def test_monotone_response_has_no_peak_time():
    y = 10.0 * (1.0 - np.exp(-T / 0.1))
    fig = summary_figures(T, y, 10.0)
    assert math.isnan(fig["peak_time"])
    # e^{−30} of the step is left at the end of the record: below any rounding that matters.
    assert fig["overshoot"] == pytest.approx(0.0, abs=1e-6)
    assert fig["settling_time"] == pytest.approx(0.1 * math.log(50.0), abs=H)


@pytest.mark.parametrize(
    ("t", "y", "setpoint"),
    [
        (np.array([]), np.array([]), 10.0),
        (np.array([0.0]), np.array([1.0]), 10.0),
        (T, np.ones_like(T), 0.0),
        (np.array([0.0, 0.1, 0.1, 0.2]), np.ones(4), 10.0),
        (np.array([0.0, 0.1, 0.2]), np.array([0.0, np.nan, 1.0]), 10.0),
        (np.array([-0.1, 0.1, 0.2]), np.ones(3), 10.0),
    ],
    ids=["empty", "one sample", "no step", "repeated time", "nan speed", "before the step"],
)
def test_nothing_to_measure_gives_no_figures(t, y, setpoint):
    assert summary_figures(t, y, setpoint) == {}
