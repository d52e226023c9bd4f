"""Document 001's closed forms (eqs. 20-27, 32-33, 41-45, 56, 59-73) against the exact engine."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from ncs_testbed.margins.structure.characteristic import characteristic
from ncs_testbed.margins.structure.gain_margin import gain_margin, small_gain_rates
from ncs_testbed.margins.structure.layout import Pid, Sensor, StructureLayout
from ncs_testbed.margins.structure.paper_bounds import (
    NotApplicableError,
    approximate_bound,
    collocated_delay_limit,
    collocated_small_gain_terms,
    collocated_velocity_bound,
    damped_small_gain_terms,
    non_collocated_velocity_bound,
    paper_bound,
    pid_bound_without_delay,
    poles_move_left,
    small_gain_stable,
    small_gain_terms,
    undelayed_non_collocated,
)
from shear_frame_sim.model import get_frame

UNDAMPED = get_frame("udwadia5-undamped")


def _ex61(delay: float, frame=UNDAMPED) -> StructureLayout:
    """Document 001 Ex. 6.1: actuator and sensor at storey 4, a = 1, velocity feedback."""
    return StructureLayout(frame, 4, (Sensor(4, 1.0, delay),), Pid(K1=1.0))


def test_eq_33_gives_the_papers_bound_and_equals_the_exact_gain_margin():
    bound = collocated_velocity_bound(_ex61(0.018))
    # Document 001 Ex. 6.1, Fig. 3: μ < 37.9 at η = 87.27 rad/s (eqs. 33 and 41), printed to
    # half a unit of the last digit.
    assert bound.mu == pytest.approx(37.9, abs=0.05)
    assert bound.eta == pytest.approx(87.27, abs=0.005)
    # On the undamped frame the bound is exact: the smallest gain with a root on the axis.
    exact = gain_margin(_ex61(0.018))
    assert exact.mu_star == pytest.approx(bound.mu, rel=1e-9)
    assert exact.eta == pytest.approx(bound.eta, rel=1e-9)


def test_eq_42_bounds_increase_with_m_so_eta_0_is_the_crossing():
    bounds = collocated_velocity_bound(_ex61(0.018), orders=5).bounds
    etas = [eta for eta, _ in bounds]
    np.testing.assert_allclose(etas, [(4 * m + 1) * math.pi / 0.036 for m in range(5)])
    mus = [mu for _, mu in bounds]
    assert all(b > a for a, b in itertools.pairwise(mus))  # eq. 43
    # The exact engine finds the same higher crossings (η_1 = 5π/(2T)) where they exist.
    crossings = gain_margin(_ex61(0.018)).crossings
    (mu_1,) = [mu for eta, mu in crossings if eta == pytest.approx(etas[1], rel=1e-9)]
    assert mu_1 == pytest.approx(mus[1], rel=1e-6)


def test_small_gain_test_agrees_with_the_exact_count():
    # Document 001 Result 5.1(b): collocated velocity feedback is stable for small gains iff
    # T_j < π/(2·λ_max) = 0.02046 s; Ex. 6.1 at 0.025 s is unstable for every μ > 0 (Fig. 2).
    assert small_gain_stable(_ex61(0.018))
    assert not small_gain_stable(_ex61(0.025))
    assert not gain_margin(_ex61(0.018)).small_gain_unstable
    assert gain_margin(_ex61(0.025)).small_gain_unstable
    terms = small_gain_terms(_ex61(0.025))
    lam = UNDAMPED.modes.frequencies
    assert list(terms < 0) == list(lam * 0.025 > math.pi / 2)  # modes past the quarter period


def test_non_collocated_velocity_feedback_without_delay_is_unstable():
    # Document 001 Result 5.6 (Fig. 8): sensor at storey 5, actuator at 4, T = 0.
    layout = StructureLayout(UNDAMPED, 4, (Sensor(5, 1.0, 0.0),), Pid(K1=1.0))
    assert not small_gain_stable(layout)
    assert gain_margin(layout).small_gain_unstable


def test_the_closed_forms_refuse_what_they_do_not_cover():
    with pytest.raises(ValueError, match="undamped"):
        small_gain_terms(_ex61(0.018, get_frame("udwadia5")))
    with pytest.raises(ValueError, match=r"0 < T_j < π/\(2·λ_max\) = 0.0204"):
        collocated_velocity_bound(_ex61(0.025))
    pd = StructureLayout(UNDAMPED, 4, (Sensor(4, 1.0, 0.01),), Pid(K0=1.0, K1=1.0))
    with pytest.raises(ValueError, match="velocity feedback"):
        collocated_velocity_bound(pd)
    far = StructureLayout(UNDAMPED, 4, (Sensor(5, 1.0, 0.01),), Pid(K1=1.0))
    with pytest.raises(ValueError, match="collocated"):
        collocated_velocity_bound(far)


# --- the remaining closed forms (eqs. 20-22, 27, 32, 45, 56, 59, 60, 65-69, 73) -------------

DAMPED = get_frame("udwadia5")
VELOCITY = Pid(K1=1.0)


def _layout(frame, actuator, *sensors, pid=VELOCITY) -> StructureLayout:
    return StructureLayout(frame, actuator, tuple(Sensor(*s) for s in sensors), pid)


def _fig13(frame) -> StructureLayout:
    """Document 001 Fig. 13: actuator 3; sensors 2, 4, 5; a = 1, −1, 1; T = 25, 83.5, 55 ms."""
    return _layout(frame, 3, (2, 1.0, 0.025), (4, -1.0, 0.0835), (5, 1.0, 0.055))


def _modal_rates(layout: StructureLayout) -> np.ndarray:
    """Exact Re ds/dμ at μ → 0+ of the modes' poles (eq. 20 from the cleared quasi-polynomial)."""
    _, rates = small_gain_rates(characteristic(layout))
    return rates.real[: layout.frame.n]


def test_eq_60_is_minus_twice_the_exact_rate_and_reduces_to_eq_26():
    # Document 001 eqs. 60-61 against eq. 20 evaluated as −Q(γ)/P0'(γ) on the cleared
    # quasi-polynomial (an independent route): a PID law on Fig. 13's three delayed sensors,
    # damped frame. Agreement to rounding (1e-10 relative). With the printed "+" before the
    # sine term of eq. 60 it fails by 5 % of the largest term, which is why the module uses
    # "−" (the sign of eqs. 26, 61, 64 and 70).
    pid = Pid(K0=3.0, K1=1.0, K2=30.0)
    layout = StructureLayout(DAMPED, 3, _fig13(DAMPED).sensors, pid)
    terms = damped_small_gain_terms(layout)
    np.testing.assert_allclose(terms, -2.0 * _modal_rates(layout), rtol=1e-10)
    md = DAMPED.modes
    lam, xi = md.frequencies, md.decay_rates
    omega = np.sqrt(lam**2 - xi**2)
    sine = (
        sum(
            s.weight * np.exp(xi * s.delay) * np.sin(omega * s.delay) * md.shapes[s.storey - 1]
            for s in layout.sensors
        )
        * md.shapes[2]
    )
    a_r = pid.K0 - (pid.K1 + pid.K2 / lam**2) * xi
    printed = terms + 2.0 * a_r / omega * sine  # eq. 60 with "+" before its sine term
    assert np.max(np.abs(printed + 2.0 * _modal_rates(layout))) > 1e-2 * np.max(np.abs(terms))
    undamped = StructureLayout(UNDAMPED, 3, layout.sensors, pid)
    np.testing.assert_allclose(
        damped_small_gain_terms(undamped), small_gain_terms(undamped), rtol=1e-12
    )
    np.testing.assert_allclose(
        small_gain_terms(undamped), -2.0 * _modal_rates(undamped), rtol=1e-10
    )


@pytest.mark.parametrize(
    ("layout", "left"),
    [
        (_ex61(0.018), True),  # Fig. 3
        (_ex61(0.025), False),  # Fig. 2
        (_layout(UNDAMPED, 4, (4, 1.0, 0.0), (2, 0.5, 0.0)), False),  # Fig. 7, Remark 5.2
        (_layout(UNDAMPED, 4, (5, 1.0, 0.0)), False),  # Fig. 8, Result 5.6
        (_layout(UNDAMPED, 4, (5, 1.0, 0.04)), True),  # Fig. 9, Result 5.10
        (_fig13(UNDAMPED), True),  # Fig. 13
    ],
)
def test_eq_22_on_the_undamped_frame_is_small_gain_stability(layout, left):
    # Document 001 Results 4.1-4.2: on the undamped frame eq. 22 is necessary and sufficient;
    # the exact engine's small-gain verdict (gain_margin) must agree for every figure's layout.
    assert poles_move_left(layout) is left
    assert small_gain_stable(layout) is left
    assert gain_margin(layout).small_gain_unstable is not left


def test_eq_27_is_eq_26_without_the_positive_modal_factor():
    # Document 001 Result 5.1(a): eq. 27 is eq. 26 with p = 1, s_1 = j, divided by t_{j,r}².
    for delay in (0.0, 0.018, 0.025, 0.05):
        layout = StructureLayout(UNDAMPED, 4, (Sensor(4, 1.0, delay),), Pid(K0=20, K1=1, K2=40))
        t_j2 = UNDAMPED.modes.shapes[3] ** 2
        np.testing.assert_allclose(
            collocated_small_gain_terms(layout), small_gain_terms(layout) / t_j2, rtol=1e-12
        )


_LIMIT_CASES = [
    # (weight a_j, PID law, label on the undamped frame, label on the damped frame)
    (1.0, Pid(K1=1.0), "Result 5.1(b)", "Result 5.14(a), eq. 65"),
    (-1.0, Pid(K2=1000.0), "Result 5.1(c)", "Result 5.14(b), eq. 67"),
    (1.0, Pid(K1=1.0, K2=50.0), "Result 5.1(d)", "Result 5.14(c), eq. 68"),
    (-1.0, Pid(K0=100.0), "Result 5.1(e)", "Result 5.14(d), eq. 69"),
    (1.0, Pid(K0=30.0, K1=1.0, K2=50.0), "Result 5.14(c), eq. 68", "Result 5.14(c), eq. 68"),
]


@pytest.mark.parametrize("frame", [UNDAMPED, DAMPED], ids=["undamped", "damped"])
@pytest.mark.parametrize(("weight", "pid", "undamped_label", "damped_label"), _LIMIT_CASES)
def test_collocated_delay_limits_are_where_a_modal_pole_turns_right(
    frame, weight, pid, undamped_label, damped_label
):
    # Document 001 Results 5.1(b)-(e) and 5.14(a)-(d), eqs. 65, 67, 68, 69: just below the
    # limit every mode's exact rate Re ds/dμ (eq. 20) is negative, just above (1e-6 relative)
    # one is positive: the limit is where a pole first turns, not only a sufficient delay.
    limit = collocated_delay_limit(_layout(frame, 4, (4, weight, 0.0), pid=pid))
    assert limit.label == (undamped_label if frame is UNDAMPED else damped_label)
    below = _modal_rates(_layout(frame, 4, (4, weight, limit.delay * (1 - 1e-6)), pid=pid))
    above = _modal_rates(_layout(frame, 4, (4, weight, limit.delay * (1 + 1e-6)), pid=pid))
    assert np.all(below < 0)
    assert np.any(above > 0)
    assert limit.covers(limit.delay * 0.5)
    assert not limit.covers(limit.delay)


def test_the_undamped_limits_are_the_quarter_and_half_period_of_the_top_mode():
    # Document 001 Result 5.1(b)-(e): π/(2 λ_max) = 0.02046 s (Ex. 6.1: T_4 = 0.025 s is
    # "greater than π/2λ_max", 0.018 s below), π/λ_max for proportional feedback; damping
    # moves the velocity limit up by atan(ξ/ω)/ω (eq. 65) and the integral one down (eq. 67).
    lam_max = UNDAMPED.modes.frequencies.max()
    velocity = collocated_delay_limit(_ex61(0.0))
    assert velocity.delay == pytest.approx(math.pi / (2 * lam_max), rel=1e-14)
    assert velocity.delay == pytest.approx(0.02046, abs=5e-6)
    assert velocity.covers(0.018)
    assert not velocity.covers(0.025)
    proportional = collocated_delay_limit(_layout(UNDAMPED, 4, (4, -1.0, 0.0), pid=Pid(K0=1)))
    assert proportional.delay == pytest.approx(math.pi / lam_max, rel=1e-14)
    assert not proportional.covers(0.0)  # Remark 5.1(b): no delay, the poles stay on the axis
    damped_v = collocated_delay_limit(_ex61(0.0, DAMPED))
    damped_i = collocated_delay_limit(_layout(DAMPED, 4, (4, -1.0, 0.0), pid=Pid(K2=1.0)))
    assert damped_i.delay < velocity.delay < damped_v.delay


def test_integral_feedback_of_result_5_1c_moves_the_integrators_pole_right():
    # Not in the paper: its Results 5.1(c) and 5.14(b) need a_j < 0 for the modes, and then
    # the controller's own pole at s = 0 moves with ds/dμ = −a_j K2 [K̃⁻¹]_jj > 0 (eq. 20 at
    # s = 0). So the loop is unstable for every small μ; eq. 22 with that pole and the exact
    # engine both say so.
    layout = _layout(UNDAMPED, 4, (4, -1.0, 0.01), pid=Pid(K2=1000.0))
    assert collocated_delay_limit(layout).covers(0.01)
    assert np.all(_modal_rates(layout) < 0)
    assert not poles_move_left(layout)
    assert gain_margin(layout).small_gain_unstable
    bound = paper_bound(layout)
    assert (bound.mu, bound.eta, bound.label) == (0.0, 0.0, "eq. 20 at s = 0")


def test_result_5_4_identity_and_results_5_6_and_5_8_without_delay():
    # Document 001 eq. 45 (Result 5.4): Σ_r t_{s,r} t_{j,r} = m⁻¹_{s,j}, to rounding.
    phi = UNDAMPED.modes.shapes
    np.testing.assert_allclose(phi @ phi.T, np.linalg.inv(UNDAMPED.mass_matrix), atol=1e-14)
    # Result 5.6 (Fig. 8: sensor 5, actuator 4, T = 0): diagonal M, so eq. 56's sum is 0 and
    # the loop is unstable for every small μ; the exact engine agrees, at the same mode.
    for sensors in [((5, 1.0, 0.0),), ((5, 1.0, 0.0), (2, -0.7, 0.0), (1, 3.0, 0.0))]:
        layout = _layout(UNDAMPED, 4, *sensors)
        verdict = undelayed_non_collocated(layout)
        assert (verdict.mu, verdict.label, verdict.kind) == (0.0, "Result 5.6", "exact")
        exact = gain_margin(layout)
        assert exact.small_gain_unstable
        assert verdict.eta == pytest.approx(exact.eta, rel=1e-12)
    # PI feedback (K1 < K2/λ_max²) is covered as well (Remark 5.9).
    pi = _layout(UNDAMPED, 4, (5, 1.0, 0.0), pid=Pid(K0=5.0, K2=1e5))
    assert undelayed_non_collocated(pi).mu == 0.0
    assert gain_margin(pi).small_gain_unstable


def test_eq_59_is_the_exact_margin_of_ex_62_and_lists_the_crossings():
    # Document 001 Ex. 6.2, Fig. 9 (Result 5.11): T_5 = 0.04 s, "μ = 39.0 at η = 39.24".
    # eq. 59 at η_0 = π/(2T_5) = 39.270 rad/s gives G = 39.1035, equal to the exact gain
    # margin to rounding (1e-9). The printed pair is held to the discrepancy the exact value
    # shows, 0.15 in μ and 0.04 rad/s in η: η_0 is the crossing Result 5.11 itself
    # prescribes, and B at the printed η would be 39.06, so the printed values were read off
    # the traced locus rather than evaluated.
    layout = _layout(UNDAMPED, 4, (5, 1.0, 0.04))
    bound = non_collocated_velocity_bound(layout)
    exact = gain_margin(layout)
    assert bound.mu == pytest.approx(exact.mu_star, rel=1e-9)
    assert bound.eta == pytest.approx(exact.eta, rel=1e-12)
    assert bound.eta == pytest.approx(math.pi / 0.08, rel=1e-15)
    assert bound.mu == pytest.approx(39.1035, abs=5e-5)
    assert abs(bound.mu - 39.0) <= 0.15
    assert abs(bound.eta - 39.24) <= 0.04
    # Every B_l > 0 it lists is a crossing the exact engine finds at η_l (1e-9).
    for eta_l, b_l in bound.bounds:
        assert any(
            eta == pytest.approx(eta_l, rel=1e-9) and mu == pytest.approx(b_l, rel=1e-9)
            for eta, mu in exact.crossings
        )


def test_eq_59_with_the_sensor_at_the_actuator_is_eq_33():
    # Document 001 Result 5.11 vs Result 5.3: with s_1 = j, eq. 59 at l = 0 is eq. 33.
    b59 = non_collocated_velocity_bound(_ex61(0.018))
    b33 = collocated_velocity_bound(_ex61(0.018))
    assert b59.mu == pytest.approx(b33.mu, rel=1e-13)
    assert b59.eta == pytest.approx(b33.eta, rel=1e-15)


@pytest.mark.parametrize(
    ("weight", "pid", "mu", "eta"),
    [
        # Negative position feedback on a PID loop: a root reaches ±i(K2/K1)^{1/2}, eq. 32.
        (1.0, Pid(K0=-200.0, K1=1.0, K2=50.0), "finite", math.sqrt(50.0)),
        # K2 = 0: the crossing is a real root through s = 0 (η = 0), at 1/[K̃⁻¹]_jj / |K0|.
        (1.0, Pid(K0=-300.0, K1=1.0), "finite", 0.0),
        # Positive K0: eq. 32 is negative, stable for every μ (Remark 5.4).
        (1.0, Pid(K0=200.0, K1=1.0, K2=50.0), "inf", None),
        # Velocity feedback without delay: Remark 5.3.
        (1.0, Pid(K1=1.0), "inf", None),
    ],
)
def test_eq_32_is_the_exact_margin_of_the_undelayed_collocated_pid_loop(weight, pid, mu, eta):
    # Document 001 Result 5.2 and Remarks 5.3-5.4 against the exact gain margin (rounding,
    # 1e-9: eq. 32 is a ratio of two 5×5 and 4×4 determinants).
    layout = _layout(UNDAMPED, 4, (4, weight, 0.0), pid=pid)
    bound = pid_bound_without_delay(layout)
    exact = gain_margin(layout)
    assert bound.kind == "exact"
    if mu == "inf":
        assert bound.mu == math.inf
        assert exact.mu_star == math.inf
    else:
        assert bound.mu == pytest.approx(exact.mu_star, rel=1e-9)
        assert bound.eta == pytest.approx(eta, abs=1e-12)
        assert exact.eta == pytest.approx(eta, abs=1e-9)


def test_eq_32_refuses_a_pi_loop_whose_integrator_moves_right():
    # PI control collocated without delay needs a_j K2 < 0 for its modes (eq. 27), which sends
    # the integrator's pole right: the exact margin is 0, so eq. 32 must not claim "stable".
    layout = _layout(UNDAMPED, 4, (4, -1.0, 0.0), pid=Pid(K0=5.0, K2=30.0))
    with pytest.raises(NotApplicableError, match="integrator"):
        pid_bound_without_delay(layout)
    assert gain_margin(layout).mu_star == 0.0
    assert paper_bound(layout).mu == 0.0


@pytest.mark.parametrize(
    ("sensors", "exact"),
    [
        # Document 001 Fig. 7 (sensors 4 and 2, a = 1, 0.5, T = 0) and Fig. 8 (sensor 5, T = 0),
        # on the damped frame of the Table. Exact margins from gain_margin: 16.067, 5.828.
        ((((4, 1.0, 0.0), (2, 0.5, 0.0))), 16.067),
        ((((5, 1.0, 0.0),)), 5.828),
    ],
)
def test_eq_73_approximates_the_damped_margin_without_delay(sensors, exact):
    # Document 001 Result 5.15, eq. 73: first order in μ, hence approximate. Here (ζ ≤ 1.2 %)
    # it falls 1.5 % (Fig. 7) and 0.8 % (Fig. 8) below the exact margin; it is held to 2 %,
    # the accuracy a first-order estimate has while the rate of the crossing pole stays close
    # to its value at μ = 0. eq. 73 is also evaluated here literally from δ_r of eq. 72.
    layout = _layout(DAMPED, 4, *sensors)
    bound = approximate_bound(layout)
    margin = gain_margin(layout)
    assert margin.mu_star == pytest.approx(exact, abs=1e-3)
    assert bound.kind == "approximate"
    assert abs(bound.mu - margin.mu_star) <= 0.02 * margin.mu_star
    md = DAMPED.modes
    phi = md.shapes
    delta = -sum(a * phi[s - 1] * phi[3] for s, a, _ in sensors)  # eq. 72
    mu_r = [2 * xi / d for xi, d in zip(md.decay_rates, delta, strict=True) if d > 0]
    assert bound.mu == pytest.approx(min(mu_r), rel=1e-12)


# The dispatcher on every layout of document 001 §6, both frames: (layout, label, kind).
_DISPATCH = [
    (_ex61(0.025), "Result 5.1(a), eq. 27", "exact"),  # Fig. 2: 0
    (_ex61(0.018), "Result 5.3, eq. 33", "exact"),  # Fig. 3: 37.89
    (_ex61(0.0), "Remark 5.3", "exact"),  # inf
    (_layout(UNDAMPED, 4, (4, 1.0, 0.0), (2, 0.5, 0.0)), "Result 4.2, eq. 26", "exact"),  # Fig. 7
    (_layout(UNDAMPED, 4, (5, 1.0, 0.0)), "Result 5.6", "exact"),  # Fig. 8: 0
    (_layout(UNDAMPED, 4, (5, 1.0, 0.04)), "Result 5.11, eq. 59", "exact"),  # Fig. 9: 39.10
    (_fig13(UNDAMPED), None, None),  # Fig. 13: stable for small μ, no closed form
    (_ex61(0.025, DAMPED), None, None),  # a delayed pole moving right: no estimate
    (_ex61(0.018, DAMPED), "Result 5.3, eq. 33 (undamped frame)", "approximate"),
    (_layout(DAMPED, 4, (4, 1.0, 0.0), (2, 0.5, 0.0)), "Result 5.15, eq. 73", "approximate"),
    (_layout(DAMPED, 4, (5, 1.0, 0.0)), "Result 5.15, eq. 73", "approximate"),
    (_layout(DAMPED, 4, (5, 1.0, 0.04)), "Result 5.11, eq. 59 (undamped frame)", "approximate"),
    (_fig13(DAMPED), None, None),
]


@pytest.mark.parametrize(("layout", "label", "kind"), _DISPATCH)
def test_paper_bound_picks_the_closed_form_and_it_is_exact_where_the_paper_says(
    layout, label, kind
):
    bound = paper_bound(layout)
    if label is None:
        assert bound is None
        return
    assert (bound.label, bound.kind) == (label, kind)
    assert bound.why
    exact = gain_margin(layout)
    if kind == "exact":
        # The paper's proofs make these the gain margin itself: equal to rounding (1e-9).
        assert bound.mu == pytest.approx(exact.mu_star, rel=1e-9) or bound.mu == exact.mu_star
        if math.isfinite(bound.mu):
            assert bound.eta == pytest.approx(exact.eta, rel=1e-9)
    else:
        # The paper (§6): the undamped bound "gives a good approximation" for the lightly
        # damped frame; here it is 12 % (Ex. 6.1, 37.89 vs 42.95), 0.3 % (Ex. 6.2, 39.10 vs
        # 39.22) and for eq. 73 below 2 % off: held to 15 %, and on the safe side (below).
        assert bound.mu <= exact.mu_star
        assert bound.mu >= 0.85 * exact.mu_star
    json.dumps(bound.as_dict(), allow_nan=False)


def test_paper_bound_takes_another_frame_and_writes_json_without_inf():
    bound = paper_bound(_ex61(0.0, DAMPED), UNDAMPED)
    assert (bound.label, bound.mu) == ("Remark 5.3", math.inf)
    assert bound.as_dict()["mu"] is None
    assert bound.as_dict()["eta"] is None
    assert json.loads(json.dumps(bound.as_dict(), allow_nan=False))["label"] == "Remark 5.3"


def test_a_mode_the_sensors_cannot_see_gives_mu_0_by_remark_4_2():
    # Document 001 Remark 4.2 (eq. 23): sensors weighted so that mode 1 is unobservable.
    phi = UNDAMPED.modes.shapes
    layout = _layout(UNDAMPED, 4, (4, 1.0, 0.0), (5, float(-phi[3, 0] / phi[4, 0]), 0.0))
    bound = paper_bound(layout)
    assert (bound.mu, bound.label) == (0.0, "Remark 4.2, eq. 23")
    assert bound.eta == pytest.approx(UNDAMPED.modes.frequencies[0], rel=1e-12)
    assert gain_margin(layout).mu_star == 0.0


def test_the_new_closed_forms_refuse_what_they_do_not_cover():
    assert issubclass(NotApplicableError, ValueError)
    with pytest.raises(NotApplicableError, match="collocated"):
        collocated_delay_limit(_layout(UNDAMPED, 4, (5, 1.0, 0.0)))
    with pytest.raises(NotApplicableError, match="a_j"):
        collocated_delay_limit(_layout(UNDAMPED, 4, (4, -1.0, 0.0)))
    with pytest.raises(NotApplicableError, match="every delay 0"):
        undelayed_non_collocated(_layout(UNDAMPED, 4, (5, 1.0, 0.04)))
    with pytest.raises(NotApplicableError, match="away from the actuator"):
        undelayed_non_collocated(_ex61(0.0))
    with pytest.raises(NotApplicableError, match="stable for small"):
        non_collocated_velocity_bound(_ex61(0.025))
    with pytest.raises(NotApplicableError, match="delay T > 0"):
        non_collocated_velocity_bound(_ex61(0.0))
    with pytest.raises(NotApplicableError, match="no delay"):
        pid_bound_without_delay(_ex61(0.018))
    with pytest.raises(NotApplicableError, match=r"Remark 5\.1b"):
        pid_bound_without_delay(_layout(UNDAMPED, 4, (4, 1.0, 0.0), pid=Pid(K0=1.0)))
    with pytest.raises(NotApplicableError, match="damped"):
        approximate_bound(_layout(UNDAMPED, 4, (5, 1.0, 0.0)))
    with pytest.raises(NotApplicableError, match="without delay"):
        approximate_bound(_ex61(0.025, DAMPED))
    with pytest.raises(NotApplicableError, match="moves left"):
        approximate_bound(_ex61(0.0, DAMPED))
    with pytest.raises(NotApplicableError, match="undamped"):
        collocated_small_gain_terms(_ex61(0.018, DAMPED))
