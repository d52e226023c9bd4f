"""Delay margins of the shear-frame loop at fixed gain (document 001 §6 layouts; unit, pure).

Two delay engines are checked against each other and against the gain-margin engine: the
scaled-delay margin α* (roots of the frozen polynomial F_ψ followed in ψ = ηα) and the
stability intervals in one delay (the magnitude condition |A| = |B|), both confirmed by the
argument-principle count on every segment and spot-checked by spectral collocation.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ncs_testbed.margins.structure.characteristic import characteristic
from ncs_testbed.margins.structure.counting import RootOnAxisError, rhp_count
from ncs_testbed.margins.structure.delay_margin import (
    scaled_delay_margin,
    stability_intervals,
)
from ncs_testbed.margins.structure.gain_margin import gain_margin
from ncs_testbed.margins.structure.layout import LayoutError, Pid, Sensor, StructureLayout
from ncs_testbed.margins.structure.paper_bounds import (
    collocated_velocity_bound,
    non_collocated_velocity_bound,
)
from ncs_testbed.margins.structure.spectral import spectral_rhp_count
from shear_frame_sim.model import ShearFrame, get_frame

UNDAMPED = get_frame("udwadia5-undamped")
DAMPED = get_frame("udwadia5")
VELOCITY = Pid(K1=1.0)
FRAMES = pytest.mark.parametrize("frame", [UNDAMPED, DAMPED], ids=["undamped", "damped"])


def ex61(frame: ShearFrame, t4: float = 0.018) -> StructureLayout:
    """Document 001 Ex. 6.1: actuator and sensor at storey 4, a_4 = 1, velocity feedback."""
    return StructureLayout(frame, 4, (Sensor(4, 1.0, t4),), VELOCITY)


def ex62(frame: ShearFrame, t5: float = 0.04) -> StructureLayout:
    """Document 001 Ex. 6.2, Fig. 9: actuator 4, sensor 5 (a_5 = 1), delay T_5."""
    return StructureLayout(frame, 4, (Sensor(5, 1.0, t5),), VELOCITY)


def fig13(frame: ShearFrame) -> StructureLayout:
    """Document 001 Fig. 13: actuator 3; sensors 2, 4, 5; a = 1, −1, 1; T = 25, 83.5, 55 ms."""
    sensors = (Sensor(2, 1.0, 0.025), Sensor(4, -1.0, 0.0835), Sensor(5, 1.0, 0.055))
    return StructureLayout(frame, 3, sensors, VELOCITY)


def with_delay(layout: StructureLayout, channel: int, delay: float) -> StructureLayout:
    delays = [s.delay for s in layout.sensors]
    delays[channel - 1] = delay
    return layout.with_delays(tuple(delays))


def has_crossing(layout: StructureLayout, mu: float, eta: float) -> bool:
    """Whether the gain-margin engine finds a root at ±iη at gain μ (1e-6 relative)."""
    return any(
        abs(m - mu) <= 1e-6 * mu and abs(e - eta) <= 1e-6 * eta
        for e, m in gain_margin(layout, mu_max=10 * mu).crossings
    )


# --- a known answer ----------------------------------------------------------------------------


@pytest.mark.parametrize("mu", [1.0, 5.0])
def test_one_storey_crossings_are_the_closed_form(mu):
    # Known answer: one storey (k = 100 N/m, m = 1 kg, undamped) with collocated delayed
    # velocity feedback has Δ = s² + 100 + μ s e^{−sT}. On s = iη, |100 − η²| = μη gives
    # η± = (√(μ² + 400) ± μ)/2, and the phase gives T = (π/2 + 2πr)/η+ (into the right half
    # plane) and T = (3π/2 + 2πr)/η− (out of it). Both engines reproduce every one to 1e-10.
    frame = ShearFrame((1.0,), (100.0,), (0.0,))
    layout = StructureLayout(frame, 1, (Sensor(1, 1.0, 0.1),), VELOCITY)
    up = (math.sqrt(mu * mu + 400.0) + mu) / 2
    down = (math.sqrt(mu * mu + 400.0) - mu) / 2
    expected = sorted(
        [((math.pi / 2 + 2 * math.pi * r) / up, up, 1) for r in range(10)]
        + [((1.5 * math.pi + 2 * math.pi * r) / down, down, -1) for r in range(10)]
    )
    expected = [e for e in expected if e[0] <= 3.0]
    single = stability_intervals(layout, mu, 1, t_max=3.0)
    scaled = scaled_delay_margin(layout, mu, alpha_max=30.0)  # α = T / 0.1 s
    for got in (
        [(c.delay, c.eta, c.direction) for c in single.crossings],
        [(c.delay * 0.1, c.eta, c.direction) for c in scaled.crossings],
    ):
        assert len(got) == len(expected)
        for (t, eta, d), (te, etae, de) in zip(got, expected, strict=True):
            assert t == pytest.approx(te, rel=1e-10)
            assert eta == pytest.approx(etae, rel=1e-10)
            assert d == de
    assert single.intervals[0] == (0.0, pytest.approx(math.pi / (2 * up), rel=1e-10))
    assert scaled.alpha_star * 0.1 == pytest.approx(math.pi / (2 * up), rel=1e-10)


# --- Example 6.1 -------------------------------------------------------------------------------


@FRAMES
def test_ex61_scaled_margin_is_consistent_with_the_gain_margin_and_eq_33(frame):
    # Document 001 Ex. 6.1 at the gain of Fig. 4 (μ = 20): the delay T_4 may grow from
    # 0.018 s by α* (1.0846 undamped, 1.2021 damped) before a root reaches the axis. At
    # α* the gain-margin engine gives μ* = 20 at the same η (1e-6), the one-delay engine
    # ends its first stability interval there (1e-9), and, undamped, eq. 33 at T_4 = α*·0.018
    # equals 20 too (Result 5.3 is exact).
    mu = 20.0
    layout = ex61(frame)
    margin = scaled_delay_margin(layout, mu, alpha_max=3.0)
    assert not margin.unstable_at_zero
    assert margin.count_at_zero == 0
    expected = {UNDAMPED: 1.08458, DAMPED: 1.20210}[frame]
    assert margin.alpha_star == pytest.approx(expected, abs=1e-5)
    at_star = layout.with_delays(margin.delays_star)
    exact = gain_margin(at_star)
    assert exact.mu_star == pytest.approx(mu, rel=1e-6)
    assert exact.eta == pytest.approx(margin.eta, rel=1e-6)
    single = stability_intervals(layout, mu, 1, t_max=0.05)
    assert single.intervals[0][0] == 0.0
    assert single.intervals[0][1] == pytest.approx(margin.delays_star[0], rel=1e-9)
    assert margin.intervals[0] == (0.0, pytest.approx(margin.alpha_star, rel=1e-12))
    if frame is UNDAMPED:
        assert collocated_velocity_bound(at_star).mu == pytest.approx(mu, rel=1e-9)


def test_ex61_long_delay_has_no_stable_interval_near_fig2_on_the_undamped_frame():
    # Document 001 Fig. 2: T_4 = 0.025 s is unstable for every μ > 0 on the undamped frame;
    # at μ = 20 the stable delays are [0, 0.01952) only, so 0.025 s is outside every interval.
    single = stability_intervals(ex61(UNDAMPED), 20.0, 1, t_max=0.1)
    assert not single.stable_at(0.025)
    assert single.stable_at(0.018)
    assert single.intervals == ((0.0, pytest.approx(0.0195225, abs=1e-7)),)


# --- Example 6.2 and Fig. 13: intervals checked against both counters -------------------------


def _check_segments(layout: StructureLayout, mu: float, channel: int, result) -> None:
    """Every segment's count equals the argument principle's and the collocation's count."""
    assert result.segments[0][0] == 0.0
    assert result.segments[-1][1] == result.t_max
    for lo, hi, n in result.segments:
        mid = with_delay(layout, channel, 0.5 * (lo + hi))
        assert rhp_count(characteristic(mid), mu) == n
        assert spectral_rhp_count(mid, mu) == n
    for a, b in result.intervals:
        for end in (a, b):
            if 0 < end < result.t_max:
                eta = next(c.eta for c in result.crossings if c.delay == end)
                assert has_crossing(with_delay(layout, channel, end), mu, eta)


@FRAMES
def test_ex62_stabilising_delay_window(frame):
    # Document 001 Ex. 6.2 (Result 5.10, Fig. 9): non-collocated velocity feedback is
    # unstable without delay and made stable by T_5 = 0.04 s. At the gain of Fig. 10
    # (μ = 10) the stable window in T_5 is (0.03050, 0.04648) s undamped and (0.02196,
    # 0.05437) s damped; 0.04 s is inside both. Each end is a crossing the gain-margin engine
    # finds at μ = 10; undamped, eq. 59 at the upper end is 10 (Result 5.11 is exact).
    mu = 10.0
    layout = ex62(frame)
    result = stability_intervals(layout, mu, 1, t_max=0.1)
    expected = {UNDAMPED: (0.030496, 0.046478), DAMPED: (0.021955, 0.054373)}[frame]
    ((lo, hi),) = result.intervals
    assert (lo, hi) == (pytest.approx(expected[0], abs=1e-6), pytest.approx(expected[1], abs=1e-6))
    assert result.stable_at(0.04)
    assert not result.stable_at(0.0)
    _check_segments(layout, mu, 1, result)
    if frame is UNDAMPED:
        assert non_collocated_velocity_bound(with_delay(layout, 1, hi)).mu == pytest.approx(
            mu, rel=1e-9
        )
    # Scaling T_5 from 0.04 s gives the same window in α = T_5 / 0.04 s.
    scaled = scaled_delay_margin(layout, mu, alpha_max=2.5)
    assert scaled.unstable_at_zero
    ((alo, ahi),) = scaled.intervals
    assert alo * 0.04 == pytest.approx(lo, rel=1e-9)
    assert ahi * 0.04 == pytest.approx(hi, rel=1e-9)


@FRAMES
@pytest.mark.parametrize("channel", [1, 2, 3])
def test_fig13_one_delay_at_a_time(frame, channel):
    # Document 001 Fig. 13 at μ = 10 (below its exact margin, 25.0 undamped, 25.9 damped):
    # each channel's delay varied alone over [0, 0.1] s; the paper's own delay lies in a
    # stable interval of each, and every segment's count is confirmed by both counters.
    mu = 10.0
    layout = fig13(frame)
    result = stability_intervals(layout, mu, channel, t_max=0.1)
    assert result.stable_at(layout.sensors[channel - 1].delay)
    _check_segments(layout, mu, channel, result)


@FRAMES
def test_fig13_scaled_delays(frame):
    # Document 001 Fig. 13 at μ = 10: without delay (α = 0) the three-sensor loop is
    # unstable (2 roots to the right: non-collocated, Result 5.6 undamped), and it is the
    # delays that stabilise it; the paper's delays (α = 1) lie in the stable α-interval
    # (0.9404, 1.2577) undamped, (0.7680, 2.2599) damped. At the interval's upper end the
    # gain-margin engine finds the root on the axis at μ = 10 (1e-6).
    mu = 10.0
    layout = fig13(frame)
    margin = scaled_delay_margin(layout, mu, alpha_max=1.5 if frame is UNDAMPED else 2.5)
    assert margin.unstable_at_zero
    assert margin.count_at_zero == 2
    lo, hi = next((a, b) for a, b in margin.intervals if a < 1.0 < b)
    expected = {UNDAMPED: (0.94042, 1.25774), DAMPED: (0.76802, 2.25985)}[frame]
    assert (lo, hi) == (pytest.approx(expected[0], abs=1e-5), pytest.approx(expected[1], abs=1e-5))
    eta = next(c.eta for c in margin.crossings if c.delay == hi)
    assert has_crossing(layout.with_delays(tuple(hi * s.delay for s in layout.sensors)), mu, eta)
    for a, b, n in margin.segments[:4]:
        mid = layout.with_delays(tuple(0.5 * (a + b) * s.delay for s in layout.sensors))
        assert spectral_rhp_count(mid, mu) == n


def test_results_are_json_ready():
    margin = scaled_delay_margin(ex61(UNDAMPED), 20.0, alpha_max=1.05)
    assert margin.alpha_star == math.inf  # α* = 1.0846 lies beyond 1.05
    d = margin.as_dict()
    assert d["alpha_star"] is None
    assert d["eta"] is None
    assert json.loads(json.dumps(d, allow_nan=False))["intervals"] == [[0.0, 1.05]]
    single = stability_intervals(ex61(UNDAMPED), 20.0, 1, t_max=0.03)
    back = json.loads(json.dumps(single.as_dict(), allow_nan=False))
    assert back["crossings"][0]["direction"] == 1
    assert back["segments"][0][2] == 0


def test_bad_input_is_refused_with_a_reason():
    layout = ex61(DAMPED)
    with pytest.raises(LayoutError, match="mu"):
        scaled_delay_margin(layout, 0.0)
    with pytest.raises(LayoutError, match="alpha_max"):
        scaled_delay_margin(layout, 1.0, alpha_max=math.inf)
    with pytest.raises(LayoutError, match="every base delay is 0"):
        scaled_delay_margin(ex61(DAMPED, 0.0), 1.0)
    with pytest.raises(LayoutError, match="channel 2"):
        stability_intervals(layout, 1.0, 2, t_max=0.1)
    with pytest.raises(LayoutError, match="t_max"):
        stability_intervals(layout, 1.0, 1, t_max=-1.0)
    zero = StructureLayout(DAMPED, 4, (Sensor(4, 1.0, 0.01), Sensor(2, 0.0, 0.01)), VELOCITY)
    with pytest.raises(LayoutError, match="weight 0"):
        stability_intervals(zero, 1.0, 2, t_max=0.1)
    # Negative position feedback puts a root at s = 0 for every delay at μ = 1/[K̃⁻¹]_44.
    mu0 = 1.0 / np.linalg.inv(DAMPED.stiffness_matrix)[3, 3]
    origin = StructureLayout(DAMPED, 4, (Sensor(4, 1.0, 0.01),), Pid(K0=-1.0))
    with pytest.raises(RootOnAxisError, match="s = 0"):
        scaled_delay_margin(origin, mu0)


def test_the_interval_about_the_nominal_delays_matches_the_sampled_margins_limit():
    # Document 001 Ex. 6.2 (force on storey 4, sensor 5, T5 = 0.04 s, velocity feedback) at
    # μ = 10 on the damped frame: unstable without delay, stable for α in an interval about 1.
    # Its ends are the h → 0 limits of the sampled α*_h and of its lower end: sampling and hold
    # add about h/2 of delay, that is h/(2·T5) = 0.0125 of α at h = 1 ms, up to O(h²) (measured
    # 2e-5 to 4e-5 here); 1e-3 holds that remainder and fails a shift of a tenth of h/2.
    from ncs_testbed.margins.structure.sampled_margin import sampled_delay_margin_scaled

    layout = StructureLayout(get_frame("udwadia5"), 4, (Sensor(5, 1.0, 0.04),), Pid(0, 1, 0))
    sdm = scaled_delay_margin(layout, 10.0)
    lower, upper, eta = sdm.about_nominal()
    assert lower < 1.0 < upper
    h = 1e-3
    sampled = sampled_delay_margin_scaled(layout, 10.0, h)
    shift = h / (2 * 0.04)
    assert sampled.alpha_star == pytest.approx(upper - shift, abs=1e-3)
    assert sampled.alpha_lower == pytest.approx(lower - shift, abs=1e-3)
    assert sampled.eta == pytest.approx(eta, rel=2e-2)
    d = sdm.as_dict()
    assert (d["alpha_lower"], d["alpha_upper"]) == (lower, upper)
