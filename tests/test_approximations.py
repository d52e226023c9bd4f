"""Padé and cascaded-lag delay approximations (document 002, ch. I §1.2) and their limits."""

import itertools
import json
import math
from fractions import Fraction

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from ncs_testbed.margins.approximations import (
    ApproximationLimit,
    approximation_table,
    cascaded_lag,
    pade,
    stability_limit,
)
from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial

# Document 000, §4.1 Step 1 (Kp = 0.3, Ki = 1.0).
AYASUN = QuasiPolynomial.from_descending([1.0, 28.583, 60.404, 0.0], [608.948, 2029.826])


def exact_margin(qp: QuasiPolynomial, omega0: float, tau0: float) -> tuple[float, float]:
    """(ω, τ) with Δ(jω, τ) = 0 from fsolve on Re Δ = Im Δ = 0, scaled by |P(jω)|.

    Independent of the direct method and of ncs_testbed.margins.frequency: the two real equations
    |P| = |Q| and the phase condition are the real and imaginary parts of one complex one.
    """

    def equations(x):
        w, t = x
        d = qp(1j * w, t) / abs(qp.p(1j * w))
        return [d.real, d.imag]

    w, t = fsolve(equations, [omega0, tau0], xtol=1e-13)
    return float(w), float(t)


@pytest.fixture(scope="module")
def reference():
    w, t = exact_margin(AYASUN, 19.0, 0.047)
    return w, t


@pytest.fixture(scope="module")
def table(reference):
    return approximation_table(AYASUN, reference[1])


# --- Padé approximand, eqs. 1.3–1.8 -------------------------------------------------------


@pytest.mark.parametrize(
    ("order", "num", "den"),
    [
        (1, [2, -1], [2, 1]),  # eq. 1.6
        (2, [12, -6, 1], [12, 6, 1]),  # eq. 1.7
        (3, [120, -60, 12, -1], [120, 60, 12, 1]),  # eq. 1.8
    ],
)
def test_pade_matches_eqs_1_6_to_1_8(order, num, den):
    # With T = 1 the coefficients are correctly rounded rationals; normalised by the constant
    # term (N(0) = D(0) = 1) they equal eqs. 1.6–1.8 exactly (== on floats).
    n, d = pade(order, 1.0)
    assert n.coef.tolist() == [float(Fraction(c, num[0])) for c in num]
    assert d.coef.tolist() == [float(Fraction(c, den[0])) for c in den]
    # With T ≠ 1 the s^k coefficient carries T^k: equal to rounding (1e-15 relative).
    t = 0.37
    n, d = pade(order, t)
    assert n.coef == pytest.approx([c * t**k / num[0] for k, c in enumerate(num)], rel=1e-15)
    assert d.coef == pytest.approx([c * t**k / den[0] for k, c in enumerate(den)], rel=1e-15)


@pytest.mark.parametrize("order", range(1, 7))
def test_pade_is_all_pass(order):
    # §1.2(B): "with any order of Pade approximand there is no gain attenuation at any
    # frequency". N(jω) = conj D(jω) exactly, so |N/D| = 1 up to rounding (1e-12).
    n, d = pade(order, 0.05)
    w = np.geomspace(1e-3, 1e5, 400)
    assert np.abs(n(1j * w) / d(1j * w)) == pytest.approx(np.ones_like(w), abs=1e-12)


@pytest.mark.parametrize("order", range(1, 7))
def test_pade_matches_maclaurin_series_to_order_2n(order):
    # Eq. 1.2 and the remark after eq. 1.8: N/D agrees with e^{-x} for 2n + 1 terms, i.e.
    # D(x)·e^{-x} − N(x) = O(x^{2n+1}). The coefficients below x^{2n+1} are sums of O(1)
    # products, so they vanish to 1e-15; the x^{2n+1} one is the known Padé remainder
    # ±(n!)²/((2n)!(2n+1)!), nonzero (checked to 1e-10 relative).
    n, d = pade(order, 1.0)
    terms = 2 * order + 2
    exp_series = np.array([(-1.0) ** k / math.factorial(k) for k in range(terms)])
    product = np.convolve(d.coef, exp_series)[:terms]
    residual = product - np.pad(n.coef, (0, terms - n.coef.size))
    assert np.abs(residual[: 2 * order + 1]) == pytest.approx(0.0, abs=1e-15)
    f = math.factorial
    remainder = f(order) ** 2 / (f(2 * order) * f(2 * order + 1))
    assert abs(residual[2 * order + 1]) == pytest.approx(remainder, rel=1e-10)


# --- Cascaded lag, eqs. 1.9–1.14 -----------------------------------------------------------


def test_cascaded_lag_matches_eqs_1_10_and_1_11():
    t = 0.3
    n, d = cascaded_lag(1, t)  # eq. 1.10: 1/(1 + Ts)
    assert n.coef.tolist() == [1.0]
    assert d.coef == pytest.approx([1.0, t], rel=1e-15)
    n, d = cascaded_lag(2, t)  # eq. 1.11: 1/(1 + Ts/2)² = 1/(1 + Ts + T²s²/4)
    assert n.coef.tolist() == [1.0]
    assert d.coef == pytest.approx([1.0, t, t * t / 4.0], rel=1e-15)


@pytest.mark.parametrize("order", [1, 2, 3, 5, 10])
def test_cascaded_lag_gain_attenuation(order):
    # §1.2(B): the n-th order cascaded lag attenuates by 1/(1 + (ωT/n)²)^{n/2} (eq. 1.14).
    # Rounding only: 1e-12 relative.
    t = 0.2
    n, d = cascaded_lag(order, t)
    w = np.geomspace(1e-2, 1e3, 200)
    gain = np.abs(n(1j * w) / d(1j * w))
    assert gain == pytest.approx((1.0 + (w * t / order) ** 2) ** (-order / 2), rel=1e-12)


def test_pade1_and_lag2_have_the_phase_of_eq_1_12():
    # Eq. 1.12: Padé 1 and the second-order cascaded lag both contribute
    # θ(ω) = −2·atan(ωT/2); |θ| < π, so np.angle needs no unwrapping. Rounding: 1e-12.
    t = 0.5
    w = np.geomspace(1e-3, 1e3, 300)
    theta = -2.0 * np.arctan(w * t / 2.0)
    for n, d in (pade(1, t), cascaded_lag(2, t)):
        assert np.angle(n(1j * w) / d(1j * w)) == pytest.approx(theta, abs=1e-12)


@pytest.mark.parametrize("build", [pade, cascaded_lag])
@pytest.mark.parametrize(
    ("order", "tau"),
    [(0, 1.0), (-1, 1.0), (1.5, 1.0), (True, 1.0), ("2", 1.0), (2, -0.1), (2, math.nan)],
)
def test_bad_arguments(build, order, tau):
    with pytest.raises(MarginError):
        build(order, tau)


def test_bad_infinite_delay():
    with pytest.raises(MarginError):
        pade(2, math.inf)


# --- Stability limits on document 000's equation ---------------------------------------------


def test_reference_margin_rounds_to_published(reference):
    # Document 000, §4.1: ω_c = 18.944 rad/s and τ* = 0.04713 s. The fsolve reference is
    # checked by its residual (|Δ|/|P| ≤ 1e-13 ⇒ τ to ~1e-14 s, since ∂Δ/∂τ = −jω·Q·e^{-jωτ}
    # and |Q| = |P| there) and must round to the printed digits.
    w, t = reference
    assert abs(AYASUN(1j * w, t)) / abs(AYASUN.p(1j * w)) < 1e-13
    assert round(w, 3) == 18.944
    assert round(t, 5) == 0.04713


def test_pade_limits_converge_from_above(reference, table):
    # The Padé phase lag 2·∠D_n(jx) is below the true lag x for x > 0 (the remainder has a
    # fixed sign), so each Padé loop tolerates more delay: errors are positive and fall
    # steeply with the order (the remainder is ∝ (n!)²/((2n)!(2n+1)!)·x^{2n+1}).
    rows = [r for r in table if r.kind == "pade"]
    assert [r.order for r in rows] == list(range(1, 7))
    errors = [r.error for r in rows]
    assert all(e > 0 for e in errors[:5])
    assert all(a > 50 * b for a, b in itertools.pairwise(errors[:5]))
    # Padé(6): remainder ≈ 1.7e-13·0.89^13 ≈ 4e-14 rad of phase, the scan's brentq tolerance
    # is 1e-13·tau_max ≈ 2.4e-14 s (5e-13 relative) and the reference is good to ~1e-13
    # relative, so 1e-12 relative is what can be promised (the brief asked for 1e-9).
    assert abs(rows[-1].relative_error) < 1e-12


@pytest.mark.parametrize("order", range(1, 7))
def test_pade_limit_solves_the_phase_condition(reference, table, order):
    # Padé is all-pass, so the approximated loop crosses at the exact gain crossover ω_c, at
    # the delay where the Padé phase lag equals the exact one: 2·∠D_n(jω_cτ) = ω_c·τ*. Solving
    # that scalar equation is an independent check of the τ-scan and of ω. 1e-11 relative
    # covers the scan's brentq tolerance and the reference's accuracy.
    w, t = reference
    row = next(r for r in table if r.kind == "pade" and r.order == order)
    assert row.omega == pytest.approx(w, rel=1e-9)

    def lag_mismatch(tau):
        return 2.0 * np.angle(pade(order, tau)[1](1j * w)) - w * t

    predicted = brentq(lag_mismatch, t, 2 * t, xtol=1e-16)
    assert row.tau_limit == pytest.approx(predicted, rel=1e-11)


def test_lag_limits_converge_from_above_like_one_over_n(reference, table):
    # The cascaded lag attenuates the loop gain by exp(−(ωτ)²/2n + O(n⁻²)) and lags only
    # n·atan(ωτ/n) < ωτ: both make the approximated loop more stable than the real one, so
    # every lag limit is above τ* (non-conservative), approaching it like 1/n. To first order
    # in 1/n, with F = log|L(jω)|, Φ = ∠L(jω) + π and x = ω_cτ*, the crossover moves by
    # δω = x²/(2n·F') and the limit by δτ = (Φ' − τ*)·δω/ω_c = c/n.
    w, t = reference
    rows = [r for r in table if r.kind == "lag"]
    assert [r.order for r in rows] == list(range(1, 11))
    errors = np.array([r.error for r in rows])
    assert np.all(errors > 0)
    assert np.all(np.diff(errors) < 0)

    def log_l(omega):
        return complex(np.log(AYASUN.q(1j * omega) / AYASUN.p(1j * omega)))

    h = 1e-5  # central differences, truncation ~h² ≪ the 5 % below
    dl = (log_l(w + h) - log_l(w - h)) / (2 * h)
    c = (dl.imag - t) * (w * t) ** 2 / (2 * dl.real * w)
    # n·error → c; Richardson on n = 5, 10 removes the 1/n term of n·error, leaving O(1/n²)
    # (a few per cent at n = 5–10): 5 % tolerance.
    n_err = {r.order: r.order * r.error for r in rows}
    assert 2 * n_err[10] - n_err[5] == pytest.approx(c, rel=0.05)
    # The crossing frequency is pulled below ω_c by the attenuation, and returns to it.
    omegas = [r.omega for r in rows]
    assert all(o < w for o in omegas)
    assert np.all(np.diff(omegas) > 0)


def test_limit_beyond_tau_max_is_infinite(reference):
    _, t = reference
    limit, omega = stability_limit(AYASUN, "pade", 6, 0.9 * t)
    assert limit == math.inf
    assert math.isnan(omega)


def test_first_order_loop_closed_form():
    # s + 1 + 2e^{-sτ} with Padé 1: (s + 1)(2 + τs) + 2(2 − τs) = τs² + (2 − τ)s + 6 loses
    # stability when its s coefficient vanishes, τ = 2, with roots ±j√(6/τ) = ±j√3 (Routh).
    qp = QuasiPolynomial.from_ascending([1.0, 1.0], [2.0])
    limit, omega = stability_limit(qp, "pade", 1, 5.0)
    assert limit == pytest.approx(2.0, abs=1e-12)
    assert omega == pytest.approx(math.sqrt(3.0), rel=1e-12)


def test_table_rows_and_json(table, reference):
    assert len(table) == 16
    assert all(isinstance(r, ApproximationLimit) for r in table)
    row = table[0]
    assert row.tau_star == reference[1]
    assert row.relative_error == pytest.approx(row.error / row.tau_star, rel=1e-15)
    d = json.loads(json.dumps(row.to_dict()))
    assert d["kind"] == "pade"
    assert d["order"] == 1
    assert set(d) == {
        "kind",
        "order",
        "tau_limit",
        "omega",
        "tau_star",
        "error",
        "relative_error",
    }


def test_stability_limit_refuses_bad_input():
    unstable = QuasiPolynomial.from_ascending([-1.0, 0.0, 1.0], [0.5])  # s² − 0.5 at τ = 0
    with pytest.raises(MarginError, match="not stable at τ = 0"):
        stability_limit(unstable, "pade", 2, 1.0)
    with pytest.raises(MarginError):
        stability_limit(AYASUN, "taylor", 2, 1.0)  # type: ignore[arg-type]
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(MarginError):
            stability_limit(AYASUN, "pade", 2, bad)
    with pytest.raises(MarginError):
        stability_limit(AYASUN, "lag", 0, 1.0)
    with pytest.raises(MarginError):
        stability_limit("s + 1", "lag", 1, 1.0)  # type: ignore[arg-type]
    with pytest.raises(MarginError):
        approximation_table(AYASUN, math.nan)
    with pytest.raises(MarginError):
        approximation_table(AYASUN, 0.0)


@pytest.mark.parametrize(
    "qp",
    [AYASUN, QuasiPolynomial.from_ascending([1.0, 0.1, 1.0], [0.5])],
    ids=["doc000", "resonant"],
)
def test_pade6_agrees_with_frequency_margins(qp):
    # Two independent routes to the delay margin: the Padé(6) polynomial's τ-scan and the
    # gain-crossover search of ncs_testbed.margins.frequency. Padé(6)'s own error is ≤ 1e-13
    # relative here (ω_cτ* ≤ 0.9), so they agree to 1e-11. The resonant loop (document 002, eq. 2.8,
    # two crossovers) checks that the scan stops at the first, destabilising one.
    from ncs_testbed.margins.frequency import frequency_margins

    m = frequency_margins(qp)
    limit, omega = stability_limit(qp, "pade", 6, 5.0 * m.delay_margin)
    assert limit == pytest.approx(m.delay_margin, rel=1e-11)
    first = min(m.crossovers, key=lambda c: c.delay_margin)
    assert omega == pytest.approx(first.omega, rel=1e-9)
