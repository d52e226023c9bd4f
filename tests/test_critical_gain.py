"""Critical gain at a fixed delay, exact and under Padé and lag approximations (document 002)."""

import itertools
import json
import math

import numpy as np
import numpy.polynomial.polynomial as npp
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from dc_motor_sim.presets import get_motor
from ncs_testbed.margins.approximations import cascaded_lag, pade
from ncs_testbed.margins.critical_gain import (
    CriticalGain,
    CriticalGainTable,
    approximate_critical_gain,
    critical_gain,
    critical_gain_table,
)
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller, motor_plant

# The four plants of document 002, ch. IV (list of figures, Figs. 4.1–4.6), descending dens.
PLANTS = {
    "1/(s+1)": [1.0, 1.0],
    "1/s(s+1)": [1.0, 1.0, 0.0],
    "1/(s+1)^2": [1.0, 2.0, 1.0],
    "1/(s+1)(s+5)": [1.0, 6.0, 5.0],
}


def plant_loop(name: str, delay: float) -> DelayedLoop:
    return DelayedLoop(Rational.from_descending([1.0], PLANTS[name]), controller(1.0), delay)


# Closed forms, independent of the module: the first phase crossover ω solves
# phase(ω, T) = 0 (increasing in ω from a negative value at ω = 0⁺), and K* = 1/|L(jω)|. For these
# plants |L(jω)| decreases in ω, so the first crossover has the smallest gain margin.
CLOSED_FORMS = {
    "1/(s+1)": (
        lambda w, t: w * t + math.atan(w) - math.pi,
        lambda w: math.sqrt(1.0 + w * w),
        lambda t: math.pi / t,
    ),
    "1/s(s+1)": (
        lambda w, t: w * t + math.atan(w) - math.pi / 2.0,
        lambda w: w * math.sqrt(1.0 + w * w),
        lambda t: math.pi / (2.0 * t),
    ),
    "1/(s+1)^2": (
        lambda w, t: w * t + 2.0 * math.atan(w) - math.pi,
        lambda w: 1.0 + w * w,
        lambda t: math.pi / t,
    ),
    "1/(s+1)(s+5)": (
        lambda w, t: w * t + math.atan(w) + math.atan(w / 5.0) - math.pi,
        lambda w: math.sqrt((1.0 + w * w) * (25.0 + w * w)),
        lambda t: math.pi / t,
    ),
}


def closed_form(name: str, delay: float) -> tuple[float, float]:
    """(K*, ω) from the closed form of ``name`` at delay T, ω by brentq to ~1e-15 relative."""
    phase, gain, upper = CLOSED_FORMS[name]
    # phase(ω) is increasing, < 0 at ω → 0⁺ and ≥ 0 at the upper end (each atan term ≥ 0).
    w = brentq(phase, 1e-300, upper(delay), args=(delay,), xtol=1e-300, rtol=8.9e-16)
    return gain(w), w


def brackets(loop: DelayedLoop, k: float) -> tuple[bool, bool]:
    """Direct-method stability at the loop's delay for gains K*(1 − 1e-6) and K*(1 + 1e-6)."""
    t = loop.delay
    out = []
    for factor in (1.0 - 1e-6, 1.0 + 1e-6):
        result = delay_margin(loop.scaled(k * factor).equation(), tau_max=2.0 * t + 1.0)
        out.append(result.stable_at(t))
    return out[0], out[1]


# ---------------------------------------------------------------- the exact critical gain


def test_closed_form_reference_itself():
    # The closed form of K/(s+1) at T = 1 against the values quoted for it (ω ≈ 2.0288,
    # K* ≈ 2.2618, four decimals: half a unit of the last digit, 5e-5).
    k, w = closed_form("1/(s+1)", 1.0)
    assert w == pytest.approx(2.0288, abs=5e-5)
    assert k == pytest.approx(2.2618, abs=5e-5)


@pytest.mark.parametrize("name", list(PLANTS))
@pytest.mark.parametrize("delay", [0.2, 1.0, 5.0])
def test_exact_matches_closed_forms(name, delay):
    # Both sides solve the same phase condition by brentq to ~1e-14 relative in ω, and K* is a
    # smooth function of ω with a logarithmic derivative of order 1 (≤ 2 for these plants), so
    # agreement to 1e-10 relative leaves four orders of magnitude for the rounding of the
    # module's root-based continuous phase.
    k_ref, w_ref = closed_form(name, delay)
    g = critical_gain(plant_loop(name, delay))
    assert g.method == "exact"
    assert g.k == pytest.approx(k_ref, rel=1e-10)
    assert g.omega == pytest.approx(w_ref, rel=1e-10)


@pytest.mark.parametrize("name", list(PLANTS))
@pytest.mark.parametrize("delay", [0.2, 1.0, 5.0])
def test_exact_brackets_the_direct_method(name, delay):
    # The definition itself, by another algorithm (document 000's direct method at fixed k):
    # stable at T just below K*, unstable just above. A relative step of 1e-6 moves the crossing
    # delay by ~1e-6·T, far above the direct method's ~1e-12 accuracy.
    loop = plant_loop(name, delay)
    assert brackets(loop, critical_gain(loop).k) == (True, False)


def test_zero_delay_has_no_finite_limit_for_the_first_order_plant():
    # K/(s+1) without delay: s + 1 + K has its root at −1 − K for every K > 0.
    g = critical_gain(plant_loop("1/(s+1)", 0.0))
    assert g.k == math.inf
    assert math.isnan(g.omega)


@pytest.mark.parametrize("name", list(PLANTS))
def test_zero_delay_document_plants_are_stable_for_every_gain(name):
    # First- and second-order plants with positive coefficients: P + K is Hurwitz for all K > 0.
    assert critical_gain(plant_loop(name, 0.0)).k == math.inf


def test_zero_delay_third_order_routh():
    # K/(s+1)³ at T = 0: s³ + 3s² + 3s + 1 + K is Hurwitz iff 3·3 > 1 + K (Routh), so K* = 8,
    # with roots ±j√3 there (s² = −3 from the auxiliary polynomial 3s² + 9). The rational path is
    # exact up to the rounding of a polished polynomial root: 1e-12.
    loop = DelayedLoop(Rational.from_descending([1.0], [1.0, 3.0, 3.0, 1.0]), controller(1.0))
    g = critical_gain(loop)
    assert g.k == pytest.approx(8.0, rel=1e-12)
    assert g.omega == pytest.approx(math.sqrt(3.0), rel=1e-12)


def test_small_delay_limit_of_the_first_order_plant():
    # ωT + atan ω = π with ω → ∞ as T → 0: ωT → π/2, and K* = √(1 + ω²) → ω, so K*·T → π/2. The
    # remainder is about (2/π)·T (from atan ω ≈ π/2 − 1/ω): below 1e-5 at T = 1e-6.
    gains = [critical_gain(plant_loop("1/(s+1)", t)).k for t in (1e-2, 1e-3, 1e-4, 1e-6)]
    assert all(a < b for a, b in itertools.pairwise(gains))
    assert gains[-1] * 1e-6 == pytest.approx(math.pi / 2.0, abs=1e-5)
    # And the closed form itself at T = 1e-3 (rel 1e-10 as above).
    assert gains[1] == pytest.approx(closed_form("1/(s+1)", 1e-3)[0], rel=1e-10)


def test_negative_dc_gain_crosses_at_zero():
    # L = −1/(s+1): 1 + k·L(0) = 0 at k = 1, a real root at s = 0 for any delay; the next
    # crossover (atan ω + ωT = 2π) has the gain margin √(1 + ω²) > 1. Exact arithmetic: 1e-15.
    for delay in (0.0, 1.0):
        loop = DelayedLoop(Rational.from_descending([-1.0], [1.0, 1.0]), controller(1.0), delay)
        g = critical_gain(loop)
        assert g.k == pytest.approx(1.0, rel=1e-15)
        assert g.omega == 0.0
        if delay:
            assert brackets(loop, g.k) == (True, False)
        # N(0) = D(0) = 1 for every approximation, so the crossing at s = 0 is the same.
        assert approximate_critical_gain(loop, "pade", 2).k == pytest.approx(1.0, rel=1e-15)


@pytest.mark.parametrize(
    ("num", "den", "delay"),
    [
        # Zeros on the imaginary axis (±2j): the phase jumps by π at ω = 2.
        ([1.0, 0.0, 4.0], [1.0, 5.0, 9.0, 7.0, 2.0], 0.5),
        ([1.0, 0.0, 4.0], [1.0, 5.0, 9.0, 7.0, 2.0], 3.0),
        # A lightly damped resonance (ζ = 0.01).
        ([1.0], [1.0, 0.02, 1.0], 0.3),
        # A slow left-half-plane zero: the phase rises and falls (a turning point).
        ([1.0, 0.1], [1.0, 3.0, 3.0, 1.0], 1.0),
        # A right-half-plane zero.
        ([-1.0, 2.0], [1.0, 3.0, 2.0], 0.7),
    ],
)
def test_awkward_loops_bracket_the_direct_method(num, den, delay):
    # As test_exact_brackets_the_direct_method, on the cases that exercise the phase's branches.
    loop = DelayedLoop(Rational.from_descending(num, den), controller(1.0), delay)
    assert brackets(loop, critical_gain(loop).k) == (True, False)


@pytest.mark.parametrize(("kp", "ki"), [(0.3, 1.0), (0.9, 0.1), (0.1, 3.0)])
def test_motor_loop_at_its_delay_margin_has_unit_critical_gain(kp, ki):
    # Document 000's PI motor loop: at T = τ* (direct method; ≈ 47.12 ms for Kp = 0.3, Ki = 1)
    # the loop with its own gain is on the stability limit, so K* = 1 and ω = ω_c. τ* and ω_c
    # are Newton-polished to ~1e-13 and K*(T) has a logarithmic derivative of order 1, so 1e-8
    # relative is generous.
    base = DelayedLoop(motor_plant(get_motor("ayasun")), controller(kp, ki))
    margin = delay_margin(base.equation())
    if (kp, ki) == (0.3, 1.0):
        assert margin.tau_star == pytest.approx(0.04712, abs=1e-5)
    g = critical_gain(base.with_delay(margin.tau_star))
    assert g.k == pytest.approx(1.0, rel=1e-8)
    assert g.omega == pytest.approx(margin.omega_c, rel=1e-8)


# ---------------------------------------------------------------- approximations


@pytest.mark.parametrize("delay", [0.2, 1.0, 5.0])
def test_pade1_first_order_closed_form(delay):
    # K/(s+1) with e^{-sT} ≈ (2 − Ts)/(2 + Ts) (document 002, eq. 1.6): the characteristic
    # polynomial (s + 1)(2 + Ts) + K(2 − Ts) = Ts² + (2 + T − KT)s + 2(1 + K) is Hurwitz iff
    # its coefficients are positive, i.e. K < 1 + 2/T; there s² = −2(1 + K)/T, so
    # ω = 2√(1 + T)/T. Polished polynomial roots: 1e-12.
    g = approximate_critical_gain(plant_loop("1/(s+1)", delay), "pade", 1)
    assert g.method == "pade-1"
    assert g.k == pytest.approx(1.0 + 2.0 / delay, rel=1e-12)
    assert g.omega == pytest.approx(2.0 * math.sqrt(1.0 + delay) / delay, rel=1e-12)


@pytest.mark.parametrize("delay", [0.2, 1.0, 5.0])
def test_lag_first_order_closed_forms(delay):
    # Lag 1 (eq. 1.10): (s + 1)(1 + Ts) + K has positive coefficients for all K: no limit.
    assert approximate_critical_gain(plant_loop("1/(s+1)", delay), "lag", 1).k == math.inf
    # Lag 2 (eq. 1.11): (s + 1)(1 + Ts/2)² + K = (T²/4)s³ + (T + T²/4)s² + (1 + T)s + 1 + K;
    # Routh: (T + T²/4)(1 + T) > (T²/4)(1 + K), so K* = (4/T + 1)(1 + T) − 1 and ω² = a1/a3.
    g = approximate_critical_gain(plant_loop("1/(s+1)", delay), "lag", 2)
    assert g.k == pytest.approx((4.0 / delay + 1.0) * (1.0 + delay) - 1.0, rel=1e-12)
    assert g.omega == pytest.approx(math.sqrt((1.0 + delay) / (delay**2 / 4.0)), rel=1e-12)


@pytest.mark.parametrize("name", list(PLANTS))
@pytest.mark.parametrize("delay", [0.2, 1.0, 5.0])
def test_lag2_is_pade1_with_its_attenuation(name, delay):
    # Document 002, eq. 1.12: Padé-1 and lag-2 contribute the same phase lag −2·atan(ωT/2), so
    # they have the same phase crossovers, and lag-2 attenuates by 1/(1 + (ωT/2)²) (document
    # 002, §II.2: "increased by a factor of (1 + ω²T²/4)"). Two independent polynomial problems
    # of degrees 2–4, each root polished by Newton: 1e-12.
    loop = plant_loop(name, delay)
    p1 = approximate_critical_gain(loop, "pade", 1)
    l2 = approximate_critical_gain(loop, "lag", 2)
    assert l2.omega == pytest.approx(p1.omega, rel=1e-12)
    assert l2.k == pytest.approx(p1.k * (1.0 + (p1.omega * delay / 2.0) ** 2), rel=1e-12)


@pytest.mark.parametrize("name", list(PLANTS))
def test_approximations_converge_in_order(name):
    # At T = 1 the Padé error falls with every order, and so does the cascaded lag's (infinite
    # counts as largest). Padé-6 matches the phase of e^{-jωT} to about
    # (ωT)^13·(6!)²/(12!·13!) ≈ 1e-9 rad at ωT ≈ 2 (the first neglected term), so its K*
    # is within 1e-6 relative; the lag converges only like 1/n, so no such bound is asserted.
    table = critical_gain_table(plant_loop(name, 1.0))
    pade_errors = [abs(table.row(f"pade-{n}").relative_error) for n in range(1, 7)]
    lag_errors = [abs(table.row(f"lag-{n}").relative_error) for n in range(1, 11)]
    assert all(a > b for a, b in itertools.pairwise(pade_errors))
    assert all(a > b for a, b in itertools.pairwise(lag_errors))
    assert pade_errors[-1] < 1e-6


def hurwitz(coef: np.ndarray) -> bool:
    return bool(np.all(npp.polyroots(coef).real < 0.0))


def scanned_limit(loop: DelayedLoop, kind: str, order: int, k_hi: float) -> float:
    """First loss of stability of den_L·D + k·num_L·N on (0, k_hi], by scan and bisection.

    Independent of the module's phase-crossover polynomial: only root counts of the
    characteristic polynomial are used. The scan (400 log-spaced gains from 1e-4·k_hi) finds the
    first unstable gain; bisection to 1e-13 relative then locates the limit.
    """
    num, den = (pade if kind == "pade" else cascaded_lag)(order, loop.delay)
    n, d = num.coef, den.coef
    lo_ = loop.open_loop
    pd, qn = npp.polymul(lo_.den, d), npp.polymul(lo_.num, n)

    def stable(k):
        return hurwitz(npp.polyadd(pd, k * qn))

    grid = np.geomspace(1e-4 * k_hi, k_hi, 400)
    flags = [stable(k) for k in grid]
    if all(flags):
        return math.inf
    first = flags.index(False)
    assert first > 0, "unstable already at the smallest scanned gain"
    a, b = grid[first - 1], grid[first]
    while b - a > 1e-13 * b:
        m = 0.5 * (a + b)
        a, b = (m, b) if stable(m) else (a, m)
    return 0.5 * (a + b)


@st.composite
def stable_loops(draw):
    """A strictly proper, stable L (1–3 poles, real or a complex pair; optional integrator)."""
    poles = []
    n = draw(st.integers(1, 3))
    while len(poles) < n:
        re = -draw(st.floats(0.2, 5.0))
        if len(poles) + 2 <= n and draw(st.booleans()):
            im = draw(st.floats(0.1, 5.0))
            poles += [complex(re, im), complex(re, -im)]
        else:
            poles.append(complex(re, 0.0))
    den = np.real(np.poly(poles))
    # Zeros of either sign but |z| ≥ 0.1: a zero at (or within rounding of) s = 0 next to an
    # integrator is a pole-zero pair at the origin, refused (tested below) or undecidable.
    zeros = [
        draw(st.floats(0.1, 5.0)) * draw(st.sampled_from([-1.0, 1.0]))
        for _ in range(draw(st.integers(0, n - 1)))
    ]
    num = np.real(np.poly(zeros)) if zeros else np.array([1.0])
    num = num * draw(st.floats(0.2, 5.0)) * draw(st.sampled_from([-1.0, 1.0]))
    if draw(st.booleans()):
        # An integrator, with a positive gain (a negative one is refused; tested below).
        den = np.append(den, 0.0)
        num = num if num[-1] > 0 else -num
    delay = draw(st.floats(0.05, 5.0))
    return DelayedLoop(Rational.from_descending(num, den), controller(1.0), delay)


@settings(max_examples=30, deadline=None)
@given(stable_loops())
def test_random_stable_loops_bracket_the_direct_method(loop):
    # The definition of K* checked by the direct method, as above, on random plants with real
    # and complex poles, left- and right-half-plane zeros, either sign and an integrator.
    g = critical_gain(loop)
    assert math.isfinite(g.k)
    assert g.k > 0.0
    assert brackets(loop, g.k) == (True, False)


@settings(max_examples=20, deadline=None)
@given(stable_loops(), st.sampled_from([("pade", 1), ("pade", 3), ("lag", 2), ("lag", 5)]))
def test_random_approximations_match_a_root_count_scan(loop, approximation):
    # Scan-and-bisect on the root count (another algorithm) gives the same limit: the bisection
    # is carried to 1e-13 and the module's roots are Newton-polished, so 1e-9 relative covers
    # the rounding of the roots near the axis. The scan runs up to 4·K* (inf: up to 1e4).
    kind, order = approximation
    g = approximate_critical_gain(loop, kind, order)
    k_hi = 4.0 * g.k if math.isfinite(g.k) else 1e4
    reference = scanned_limit(loop, kind, order, k_hi)
    if math.isinf(g.k):
        assert reference == math.inf
    else:
        assert g.k == pytest.approx(reference, rel=1e-9)


# ---------------------------------------------------------------- the table and its records


def test_table_rows_and_errors():
    table = critical_gain_table(plant_loop("1/(s+1)", 1.0), pade_orders=[1, 2], lag_orders=[1, 2])
    assert isinstance(table, CriticalGainTable)
    assert [r.gain.method for r in table.rows] == ["pade-1", "pade-2", "lag-1", "lag-2"]
    assert table.delay == 1.0
    # Errors by their definition (exact floating-point identities).
    for r in table.rows:
        if math.isfinite(r.gain.k):
            assert r.error == r.gain.k - table.exact.k
            assert r.relative_error == r.gain.k / table.exact.k - 1.0
    assert table.row("lag-1").relative_error == math.inf
    with pytest.raises(KeyError):
        table.row("pade-9")
    # JSON round trip (inf and nan as Infinity/NaN).
    data = json.loads(json.dumps(table.to_dict()))
    assert data["exact"]["method"] == "exact"
    assert data["rows"][2]["k"] == math.inf
    assert CriticalGain(**{k: data["rows"][0][k] for k in ("k", "omega", "method")}) == (
        table.rows[0].gain
    )


def test_table_at_zero_delay_all_infinite_agree():
    table = critical_gain_table(plant_loop("1/(s+1)", 0.0), pade_orders=[2], lag_orders=[3])
    assert table.exact.k == math.inf
    assert [(r.error, r.relative_error) for r in table.rows] == [(0.0, 0.0), (0.0, 0.0)]


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("num", "den", "reason"),
    [
        ([1.0], [1.0, -1.0], "right half-plane"),
        ([1.0], [1.0, 0.0, 0.0], "2 poles at s = 0"),
        ([-1.0], [1.0, 1.0, 0.0], "negative loop gain"),
        ([1.0, 0.0], [1.0, 1.0, 0.0], "a pole and a zero at s = 0"),
        ([1.0], [1.0, 0.0, 1.0], "imaginary axis"),
        ([1.0, 1.0], [1.0, 2.0], "not strictly proper"),
    ],
)
def test_loops_without_a_critical_gain_are_refused(num, den, reason):
    loop = DelayedLoop(Rational.from_descending(num, den), controller(1.0), 1.0)
    with pytest.raises(MarginError, match=reason):
        critical_gain(loop)
    with pytest.raises(MarginError, match=reason):
        approximate_critical_gain(loop, "pade", 2)


@pytest.mark.parametrize(
    ("kind", "order"), [("taylor", 2), ("pade", 0), ("lag", 1.5), ("pade", True)]
)
def test_bad_approximations_are_refused(kind, order):
    with pytest.raises(MarginError):
        approximate_critical_gain(plant_loop("1/(s+1)", 1.0), kind, order)


def test_not_a_loop_is_refused():
    with pytest.raises(MarginError, match="DelayedLoop"):
        critical_gain(Rational.from_descending([1.0], [1.0, 1.0]))  # type: ignore[arg-type]
