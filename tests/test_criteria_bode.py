"""Bode margins with the actual delay and under Padé and cascaded-lag approximands.

References used, none of them the code under test: the exact delay margin of the direct method
(document 000), document 002's closed forms (eqs. 1.12, 2.6–2.11 and the statement under 2.11),
closed forms for K/(s+1)^n, python-control's margins of the delay-free loop, and scalar root
finding on closed-form phase equations.
"""

import itertools
import json
import math

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from dc_motor_sim.presets import get_motor
from ncs_testbed.experiments.bode_figures import bode_figure
from ncs_testbed.margins.criteria.bode import (
    MAX_PHASE_CROSSOVERS,
    approximate_bode_margins,
    bode_margins,
    bode_table,
    loop_response,
)
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller, motor_plant


def second_order(a: float, b: float, c: float, k: float, delay: float) -> DelayedLoop:
    """K/(As² + Bs + C)·e^{-sT}, document 002 eq. 2.4."""
    return DelayedLoop(Rational.from_descending([k], [a, b, c]), controller(1.0), delay)


def motor_loop(delay: float) -> DelayedLoop:
    """The PI motor loop of document 000 (Kp = 0.3, Ki = 1.0)."""
    return DelayedLoop(motor_plant(get_motor("ayasun")), controller(0.3, 1.0), delay)


def wrap_deg(x: float) -> float:
    """An angle in degrees wrapped into (−180, 180]."""
    return x - 360.0 * math.ceil((x - 180.0) / 360.0)


# The exact delay margin of the motor loop by the direct method: the reference of the tests.
MOTOR_TAU_STAR = delay_margin(motor_loop(0.0).equation()).tau_star


def test_motor_reference_is_document_000():
    # Document 000, §4.1: τ* = 47.12 ms for Kp = 0.3, Ki = 1.0 (printed to 0.01 ms).
    assert abs(MOTOR_TAU_STAR - 0.04712) <= 5e-6


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.4, 0.7, 0.95, 0.999])
def test_motor_delay_margin_completes_tau_star(fraction):
    # T + (delay margin) = τ* for T in the first stability interval [0, τ*). Both sides are
    # refined to ~1e-14 (brentq on |L| = 1, Newton in the direct method), so 1e-9 relative
    # leaves five orders of magnitude for the rounding of ∠L and of the sum.
    delay = fraction * MOTOR_TAU_STAR
    m = bode_margins(motor_loop(delay))
    direct = delay_margin(motor_loop(delay).equation())
    assert len(m.gain_crossovers) == 1
    assert m.gain_crossover == pytest.approx(direct.omega_c, rel=1e-9)
    assert delay + m.delay_margin == pytest.approx(MOTOR_TAU_STAR, rel=1e-9)
    assert m.delay_limit == pytest.approx(MOTOR_TAU_STAR, rel=1e-9)
    # PM in rad is the delay still to spend times ω_gc (same tolerance argument).
    assert math.radians(m.phase_margin) == pytest.approx(
        m.gain_crossover * m.delay_margin, rel=1e-9
    )
    assert m.stable_by_bode
    assert m.conclusive
    assert m.gain_margin > 1.0


@pytest.mark.parametrize("delay", [0.05, 0.08, 0.2])
def test_motor_beyond_tau_star_is_unstable_and_conclusive(delay):
    m = bode_margins(motor_loop(delay))
    direct = delay_margin(motor_loop(delay).equation(), tau_max=1.0)
    assert not direct.stable_at(delay)
    assert not m.stable_by_bode
    assert m.conclusive
    # A phase crossover below ω_gc with |L| > 1: the delay has spent the phase margin.
    assert m.gain_margin < 1.0
    assert m.phase_crossover < m.gain_crossover


@pytest.mark.parametrize("delay", [0.0, 0.3, 1.0, 1.5])
def test_double_lag_gain_two(delay):
    # L = 2/(s+1)²: |L(jω)| = 2/(1 + ω²) = 1 at ω = 1 exactly, ∠L(j1) = −90°, so
    # PM = 90° − T (in degrees: T·180/π) and τ* = (π/2)/1 = π/2. Tolerances: ω_gc to 1e-12
    # relative (brentq at 1e-14), the rest 1e-9 as in the motor test.
    loop = DelayedLoop(Rational.from_descending([1.0], [1.0, 2.0, 1.0]), controller(2.0), delay)
    direct = delay_margin(loop.equation())
    assert direct.tau_star == pytest.approx(math.pi / 2, rel=1e-12)
    m = bode_margins(loop)
    assert m.gain_crossover == pytest.approx(1.0, rel=1e-12)
    assert m.phase_margin == pytest.approx(90.0 - math.degrees(delay), rel=1e-9)
    assert delay + m.delay_margin == pytest.approx(math.pi / 2, rel=1e-9)
    assert m.stable_by_bode
    assert m.conclusive


@pytest.mark.parametrize("delay", [0.5, 1.0])
def test_phase_crossovers_of_double_lag_are_complete(delay):
    # For 2/(s+1)² e^{-sT} the phase is −2·atan(ω) − ωT, strictly decreasing, so the phase
    # crossovers up to ω_max are exactly the odd multiples of π in (0, 2·atan(ω_max) + ω_max·T].
    loop = DelayedLoop(Rational.from_descending([2.0], [1.0, 2.0, 1.0]), controller(1.0), delay)
    m = bode_margins(loop)
    lag = 2.0 * math.atan(m.search_limit) + m.search_limit * delay
    assert len(m.phase_crossovers) == math.floor((lag / math.pi + 1.0) / 2.0)
    for c in m.phase_crossovers:
        # 2·atan(ω) + ωT = π(1 − 2k), each to rounding (1e-12 of the phase, rad).
        phase_lag = 2.0 * math.atan(c.omega) + c.omega * delay
        assert phase_lag == pytest.approx(math.pi * (1 - 2 * c.turn), rel=1e-12)
        assert c.direction == -1
        assert c.gain_margin == pytest.approx((1.0 + c.omega**2) / 2.0, rel=1e-12)
    # The headline GM: the first crossing, found here by brentq on the closed form; 1e-12
    # relative (both refined to ~1e-14 in ω, and dGM/dω·ω/GM is below 2).
    w_pc = brentq(lambda w: 2.0 * math.atan(w) + w * delay - math.pi, 1e-9, math.pi / delay)
    assert m.phase_crossover == pytest.approx(w_pc, rel=1e-12)
    assert m.gain_margin == pytest.approx((1.0 + w_pc**2) / 2.0, rel=1e-12)
    assert m.gain_margin_db == pytest.approx(20.0 * math.log10((1.0 + w_pc**2) / 2.0), rel=1e-12)
    # The search stopped on the gain rule: 1/|L| there is 10⁶ times the smallest GM.
    assert m.search_stop == "gain"
    assert m.gain_margin_is_smallest
    assert (1.0 + m.search_limit**2) / 2.0 > 1e6 * m.gain_margin


@pytest.mark.parametrize("k", [2.0, 4.0, 7.0])
def test_delay_free_third_order_against_closed_form_and_control(k):
    # K/(s+1)³ without delay: phase −3·atan(ω) = −180° at ω = √3, where |L| = K/8, so
    # GM = 8/K; |L| = 1 at ω = √(K^{2/3} − 1). python-control's margin() is a second,
    # independent reference. brentq refines to 1e-14; python-control interpolates on its
    # own frequency data and polishes, so its values are compared at 1e-6 relative.
    loop = DelayedLoop(Rational.from_descending([1.0], [1.0, 3.0, 3.0, 1.0]), controller(k))
    m = bode_margins(loop)
    assert m.phase_crossover == pytest.approx(math.sqrt(3.0), rel=1e-12)
    assert m.gain_margin == pytest.approx(8.0 / k, rel=1e-12)
    w_gc = math.sqrt(k ** (2.0 / 3.0) - 1.0)
    assert m.gain_crossover == pytest.approx(w_gc, rel=1e-12)
    assert m.phase_margin == pytest.approx(180.0 - 3.0 * math.degrees(math.atan(w_gc)), rel=1e-12)
    gm, pm, wpc, wgc = control.margin(loop.open_loop.to_control())
    assert m.gain_margin == pytest.approx(gm, rel=1e-6)
    assert m.phase_margin == pytest.approx(pm, rel=1e-6)
    assert m.phase_crossover == pytest.approx(wpc, rel=1e-6)
    assert m.gain_crossover == pytest.approx(wgc, rel=1e-6)
    assert m.stable_by_bode == (k < 8.0)
    assert m.conclusive
    assert m.search_stop == "range"


# (A, B, C, K, T) of document 002 eq. 2.4 with |K| > |C|, so eq. 2.8 has one positive root:
# B² − 2AC > 0 and C − Aω_c² > 0 (principal branch right); B² − 2AC > 0 and C − Aω_c² < 0;
# B² − 2AC < 0, lightly damped, C − Aω_c² < 0; and a long delay with 12 − T²ω_c² < 0 (the
# Padé-2 ratio of eq. 2.10 changes sign as well).
DOC_002_CASES = [
    (1.0, 4.0, 3.0, 4.0, 0.3),
    (1.0, 3.0, 2.0, 10.0, 0.2),
    (2.0, 1.0, 5.0, 20.0, 0.1),
    (1.0, 3.0, 2.0, 10.0, 1.5),
]


def omega_c_eq_2_8(a: float, b: float, c: float, k: float) -> float:
    """Document 002, eq. 2.8 with the + sign (eq. 2.7 solved as a quadratic in ω²)."""
    beta = b * b - 2.0 * a * c
    return math.sqrt((-beta + math.sqrt(beta * beta - 4.0 * a * a * (c * c - k * k))) / (2 * a * a))


def plant_lag_deg(a: float, b: float, c: float, omega: float) -> float:
    """tan⁻¹(Bω/(C − Aω²)) of eqs. 2.9–2.11, in degrees, on the branch of the actual phase.

    The phase lag of 1/(A(jω)² + Bjω + C) runs from 0° to 180° as ω grows; the principal
    tan⁻¹ is 180° short once C − Aω² < 0, so the two-argument form is used.
    """
    return math.degrees(math.atan2(b * omega, c - a * omega * omega))


@pytest.mark.parametrize(("a", "b", "c", "k", "t"), DOC_002_CASES)
def test_document_002_crossover_eqs_2_6_to_2_8(a, b, c, k, t):
    # ω_c of eq. 2.8 against the bracketed search: 1e-10 relative (brentq at 1e-14; the
    # closed form loses a few digits to cancellation in −β + √(β² − ...)). The Padé
    # approximands keep |L| (text before eq. 2.5), so they have the same ω_c.
    w = omega_c_eq_2_8(a, b, c, k)
    # Eq. 2.6 holds at the closed-form root (rounding of its terms, 1e-12 relative).
    assert (c - a * w * w) ** 2 + (b * w) ** 2 == pytest.approx(k * k, rel=1e-12)
    loop = second_order(a, b, c, k, t)
    for m in (bode_margins(loop), *(approximate_bode_margins(loop, "pade", n) for n in (1, 2))):
        assert len(m.gain_crossovers) == 1
        assert m.gain_crossover == pytest.approx(w, rel=1e-10)


@pytest.mark.parametrize(("a", "b", "c", "k", "t"), DOC_002_CASES)
def test_document_002_phase_margins_eqs_2_9_to_2_11(a, b, c, k, t):
    # Eqs. 2.9 (actual delay), 2.10 (Padé 2), 2.11 (Padé 1), each wrapped into (−180, 180];
    # the Padé-2 term 2·tan⁻¹(6Tω/(12 − T²ω²)) also needs its two-argument branch. 1e-8 degree:
    # ω_c agrees to 1e-10 relative and the phase slope is below 10² deg per unit relative ω.
    w = omega_c_eq_2_8(a, b, c, k)
    theta = plant_lag_deg(a, b, c, w)
    pm_delay = 180.0 - (theta + math.degrees(w * t))
    pm_pade2 = 180.0 - (theta + 2.0 * math.degrees(math.atan2(6.0 * t * w, 12.0 - (t * w) ** 2)))
    pm_pade1 = 180.0 - (theta + 2.0 * math.degrees(math.atan(w * t / 2.0)))
    loop = second_order(a, b, c, k, t)
    assert bode_margins(loop).phase_margin == pytest.approx(wrap_deg(pm_delay), abs=1e-8)
    pade2 = approximate_bode_margins(loop, "pade", 2)
    assert pade2.phase_margin == pytest.approx(wrap_deg(pm_pade2), abs=1e-8)
    pade1 = approximate_bode_margins(loop, "pade", 1)
    assert pade1.phase_margin == pytest.approx(wrap_deg(pm_pade1), abs=1e-8)


@pytest.mark.parametrize(("a", "b", "c", "k", "t"), DOC_002_CASES)
def test_document_002_double_lag_with_raised_gain_has_pade_1_margin(a, b, c, k, t):
    # Statement under eq. 2.11: a double cascaded lag with the loop gain raised by
    # (1 + ω_c²T²/4) has the phase margin of the Padé-1 loop. |C₂(jω)| = 1/(1 + ω²T²/4), so
    # the raised loop crosses at the same ω_c, and eq. 1.12 gives it the same phase.
    w = omega_c_eq_2_8(a, b, c, k)
    loop = second_order(a, b, c, k, t)
    raised = approximate_bode_margins(loop.scaled(1.0 + (w * t) ** 2 / 4.0), "lag", 2)
    crossing = min(raised.gain_crossovers, key=lambda g: abs(g.omega - w))
    assert crossing.omega == pytest.approx(w, rel=1e-10)
    pm_pade1 = 180.0 - (plant_lag_deg(a, b, c, w) + 2.0 * math.degrees(math.atan(w * t / 2.0)))
    assert crossing.phase_margin == pytest.approx(wrap_deg(pm_pade1), abs=1e-8)
    pade1 = approximate_bode_margins(loop, "pade", 1)
    assert crossing.phase_margin == pytest.approx(pade1.phase_margin, abs=1e-8)


@pytest.mark.parametrize("t", [0.05, 0.5, 2.0])
def test_document_002_eq_1_12_and_lag_attenuation(t):
    # Eq. 1.12: Padé 1 and the second-order lag both add the phase −2·tan⁻¹(ωT/2); the text
    # after it: the n-th order lag attenuates by 1/(1 + (ωT/n)²)^{n/2}, Padé not at all; the
    # actual delay adds −ωT. Compared with the delay-free loop at the same ω, to rounding:
    # 1e-9 degree on phases of at most a few thousand degrees, 1e-12 relative on magnitudes.
    loop = motor_loop(t)
    w = np.geomspace(0.1, 500.0, 40)
    base_mag, base_phase = loop_response(loop.with_delay(0.0), w)
    half = np.degrees(-2.0 * np.arctan(w * t / 2.0))
    for kind, order in (("pade", 1), ("lag", 2)):
        _, phase = loop_response(loop, w, kind, order)
        np.testing.assert_allclose(phase - base_phase, half, rtol=0, atol=1e-9)
    mag, phase = loop_response(loop, w)
    np.testing.assert_allclose(mag, base_mag, rtol=1e-12)
    np.testing.assert_allclose(phase - base_phase, np.degrees(-w * t), rtol=0, atol=1e-9)
    for n in range(1, 11):
        mag, _ = loop_response(loop, w, "lag", n)
        np.testing.assert_allclose(mag / base_mag, (1.0 + (w * t / n) ** 2) ** (-n / 2), rtol=1e-12)
    for n in range(1, 7):
        mag, _ = loop_response(loop, w, "pade", n)
        np.testing.assert_allclose(mag / base_mag, 1.0, rtol=1e-12)


def test_bode_table_rows_and_convergence():
    loop = second_order(1.0, 2.0, 1.0, 2.0, 0.5)
    rows = bode_table(loop)
    assert [(r.kind, r.order) for r in rows] == [
        ("exact", 0),
        *(("pade", n) for n in range(1, 7)),
        *(("lag", n) for n in range(1, 11)),
    ]
    exact = rows[0]
    assert exact.delay_margin_error == 0.0
    assert exact.phase_margin_error == 0.0
    for r in rows[1:]:
        assert r.delay_margin_error == pytest.approx(r.delay_margin - exact.delay_margin, abs=0)
        assert r.phase_margin_error == pytest.approx(r.phase_margin - exact.phase_margin, abs=0)
        assert r.delay_margin_relative_error == pytest.approx(
            r.delay_margin_error / exact.delay_margin, rel=1e-15
        )
    # Document 002 (text after eq. 1.8, and eq. 1.9): higher orders approximate better. The
    # Padé errors shrink until they reach rounding (about 1e-14 s here), so orders 1–4 are
    # compared strictly; every lag error is above rounding.
    pade = [abs(r.delay_margin_error) for r in rows[1:7]]
    assert all(x > y for x, y in itertools.pairwise(pade[:4]))
    assert pade[5] < 1e-9 * exact.delay_margin
    lag = [abs(r.delay_margin_error) for r in rows[7:]]
    assert all(x > y for x, y in itertools.pairwise(lag))
    # The Padé loops keep |L|: ω_gc is the exact one to the search's rounding (1e-12).
    for r in rows[1:7]:
        assert r.gain_crossover == pytest.approx(exact.gain_crossover, rel=1e-12)
    text = json.dumps([r.to_dict() for r in rows])
    assert json.loads(text)[3]["kind"] == "pade"


def test_open_loop_unstable_plant_is_inconclusive():
    # 2/(s − 1): stable at T = 0 (s + 1), but L has a right-half-plane pole, so "GM > 1 and
    # PM > 0" is no proof either way.
    m = bode_margins(
        DelayedLoop(Rational.from_descending([2.0], [1.0, -1.0]), controller(1.0), 0.1)
    )
    assert not m.conclusive
    assert "right half-plane" in m.reason


def test_two_gain_crossovers_are_inconclusive():
    # 0.5/(s² + 0.2s + 1): |L(0)| = 0.5 but the resonance peak is 2.5, so |L| = 1 twice
    # (document 002, text after eq. 2.8: B² − 2AC < 0 and |K| < |C|, both signs of eq. 2.8).
    a, b, c, k = 1.0, 0.2, 1.0, 0.5
    m = bode_margins(second_order(a, b, c, k, 0.1))
    beta = b * b - 2 * a * c
    roots = [
        math.sqrt((-beta + sign * math.sqrt(beta**2 - 4 * a * a * (c * c - k * k))) / (2 * a * a))
        for sign in (-1.0, 1.0)
    ]
    assert [g.omega for g in m.gain_crossovers] == pytest.approx(roots, rel=1e-10)
    assert not m.conclusive
    assert "2 gain crossovers" in m.reason


def test_conditionally_stable_loop_is_inconclusive():
    # 10(s+1)²/(s + 0.01)³: the phase falls below −180° (three poles at 0.01) and rises back
    # (two zeros at 1) while |L| > 1, so GM < 1 although the loop is stable (direct method).
    loop = DelayedLoop(
        Rational.from_descending([10.0, 20.0, 10.0], [1.0, 0.03, 3e-4, 1e-6]), controller(1.0)
    )
    assert delay_margin(loop.equation()).stable_at(0.0)
    m = bode_margins(loop)
    assert m.gain_margin < 1.0
    assert not m.stable_by_bode
    assert not m.conclusive
    assert "conditionally stable" in m.reason


@pytest.mark.parametrize(
    ("num", "den", "gain", "words"),
    [
        ([1.0], [1.0, 1.0], -5.0, "low-frequency gain"),
        ([1.0, 1.0], [1.0, 10.0, 0.0, 0.0], 5.0, "imaginary axis"),
    ],
)
def test_negative_gain_and_double_integrator_are_inconclusive(num, den, gain, words):
    m = bode_margins(DelayedLoop(Rational.from_descending(num, den), controller(gain), 0.01))
    assert not m.conclusive
    assert words in m.reason


def test_small_gain_loop_is_stable_for_every_delay():
    # 0.5/(s + 1): |L| ≤ 0.5, no gain crossover; the direct method calls it delay-independent.
    loop = DelayedLoop(Rational.from_descending([0.5], [1.0, 1.0]), controller(1.0), 3.0)
    m = bode_margins(loop)
    assert delay_margin(loop.equation()).classification == "delay-independent"
    assert m.gain_crossovers == ()
    assert m.phase_margin == math.inf
    assert m.delay_margin == math.inf
    assert m.gain_margin > 1.0
    assert m.stable_by_bode
    assert m.conclusive


def test_resonance_beyond_the_gain_rule_is_not_missed():
    # 2/(s+1)³ · 1/(s²/ω0² + 2ζs/ω0 + 1), ω0 = 1000 rad/s, ζ = 1e-9: |L| ≈ 2/ω³ would reach
    # 10⁻⁶ of the first crossover's 1/GM near 200 rad/s, but the resonance lifts |L(jω0)| to
    # 2·(1 + ω0²)^{-3/2}/(2ζ) ≈ 1. T is chosen from the closed-form phase at ω0,
    # −3·atan(ω0) − 90° − ω0·T, so that it is −6300° = −180° − 17·360° there: a phase crossover
    # at the resonance peak, with GM ≈ 1, below the 3.08 of the first one. It lies within the
    # resonance half-width ζ·ω0 (1e-9 relative) of ω0, where |L| is flat to second order, so
    # ω_pc is compared to 1e-8 and GM to 1e-6 relative.
    w0, zeta = 1e3, 1e-9
    delay = math.radians(6300.0 - 3.0 * math.degrees(math.atan(w0)) - 90.0) / w0
    plant = Rational.from_descending([1.0], [1.0, 3.0, 3.0, 1.0]) * Rational.from_descending(
        [1.0], [1.0 / w0**2, 2.0 * zeta / w0, 1.0]
    )
    loop = DelayedLoop(plant, controller(2.0), delay)
    m = bode_margins(loop)
    assert m.phase_crossover == pytest.approx(w0, rel=1e-8)
    assert m.gain_margin == pytest.approx(1.0 / abs(loop.open_loop(1j * w0)), rel=1e-6)
    assert m.gain_margin < m.phase_crossovers[0].gain_margin
    assert m.search_limit > w0


def test_search_bounds_frequency_and_count():
    loop = DelayedLoop(Rational.from_descending([2.0], [1.0, 2.0, 1.0]), controller(1.0), 0.5)
    m = bode_margins(loop, omega_max=50.0)
    assert m.search_stop == "frequency"
    assert m.search_limit == 50.0
    assert all(c.omega <= 50.0 for c in m.phase_crossovers)
    # 2/(s + 1) with T = 10 s: a phase crossover every 2π/T ≈ 0.63 rad/s and |L| ~ 2/ω, so
    # the gain rule would need millions; the list is capped, and the headline GM stays the
    # smallest since |L| decreases beyond ω = 2 (the monotone bound for one pole).
    long = DelayedLoop(Rational.from_descending([2.0], [1.0, 1.0]), controller(1.0), 10.0)
    m = bode_margins(long)
    assert m.search_stop == "count"
    assert len(m.phase_crossovers) == MAX_PHASE_CROSSOVERS
    assert m.gain_margin_is_smallest


def test_bad_input_is_refused():
    loop = motor_loop(0.01)
    with pytest.raises(MarginError, match="kind"):
        approximate_bode_margins(loop, "taylor", 2)
    with pytest.raises(MarginError, match="order"):
        approximate_bode_margins(loop, "pade", 0)
    with pytest.raises(MarginError, match="omega_max"):
        bode_margins(loop, omega_max=-1.0)
    with pytest.raises(MarginError, match="strictly proper"):
        bode_margins(DelayedLoop(Rational.from_descending([1.0], [1.0, 1.0]), controller(1, 0, 1)))
    with pytest.raises(MarginError, match="frequencies"):
        loop_response(loop, [0.0, 1.0])
    with pytest.raises(MarginError, match="DelayedLoop"):
        bode_margins(loop.open_loop)


def test_to_dict_is_json_ready():
    m = bode_margins(motor_loop(0.02))
    back = json.loads(json.dumps(m.to_dict()))
    assert back["delay"] == 0.02
    assert back["delay_limit"] == pytest.approx(MOTOR_TAU_STAR, rel=1e-9)
    assert len(back["phase_crossovers"]) == len(m.phase_crossovers)
    assert back["gain_margin_db"] == pytest.approx(20 * math.log10(m.gain_margin), rel=1e-12)


@st.composite
def lag_loops(draw):
    """K·e^{-sT}/(s^r·Π(s + a_i)): real stable poles, P control, so |L| and the phase fall."""
    poles = draw(st.lists(st.floats(0.2, 5.0), min_size=1, max_size=3))
    integrator = draw(st.booleans()) and len(poles) < 3
    excess = draw(st.floats(1.2, 20.0)) if not integrator else draw(st.floats(0.2, 5.0))
    den = np.poly([-a for a in poles])
    if integrator:
        den = np.append(den, 0.0)
    return Rational.from_descending([1.0], den), excess * float(np.prod(poles))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(lag_loops(), st.floats(0.0, 2.0))
def test_bode_verdict_matches_direct_method(plant_gain, fraction):
    plant, gain = plant_gain
    base = DelayedLoop(plant, controller(gain))
    assume(np.all(np.real(np.roots(base.characteristic_polynomial()[::-1])) < 0))
    tau_star = delay_margin(base.equation()).tau_star
    delay = fraction * tau_star
    direct = delay_margin(base.equation(), tau_max=2.5 * tau_star)
    assume(all(abs(delay - c.tau) > 1e-6 * c.tau for c in direct.crossings))
    m = bode_margins(base.with_delay(delay))
    # Monotone |L| and phase: one gain crossover, nothing conditionally stable, so the simple
    # criterion must be conclusive and agree with the exact stability of the delayed loop.
    assert len(m.gain_crossovers) == 1
    assert m.conclusive, m.reason
    assert m.stable_by_bode == direct.stable_at(delay)
    if m.stable_by_bode:
        # 1e-9 relative, as in the motor test.
        assert delay + m.delay_margin == pytest.approx(tau_star, rel=1e-9)


def test_bode_figure_writes_png(tmp_path):
    loop = motor_loop(0.03)
    out = bode_figure(loop, bode_margins(loop), tmp_path / "sub" / "bode.png")
    assert out == tmp_path / "sub" / "bode.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match=r"\.png"):
        bode_figure(loop, bode_margins(loop), tmp_path / "bode.svg")
