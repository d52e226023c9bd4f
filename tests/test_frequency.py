"""Frequency-domain margins of L = Q/P against documents 000 and 002 and closed forms."""

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from ncs_testbed.margins.frequency import FrequencyMargins, GainCrossover, frequency_margins
from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial


def loop(p_ascending, q_ascending) -> QuasiPolynomial:
    """P(s) + Q(s)·e^{-sτ} from ascending coefficients, i.e. L(s) = Q(s)/P(s)."""
    return QuasiPolynomial.from_ascending(p_ascending, q_ascending)


def l_of(qp: QuasiPolynomial, omega: float) -> complex:
    """L(jω) = Q(jω)/P(jω) evaluated directly."""
    return complex(qp.q(1j * omega) / qp.p(1j * omega))


# Document 000, §4.1 Step 1 (Kp = 0.3, Ki = 1.0).
AYASUN = QuasiPolynomial.from_descending([1.0, 28.583, 60.404, 0.0], [608.948, 2029.826])


def test_ayasun_step1_single_crossover():
    # Document 000, §4.1 Steps 2–3: one positive root ω_c = 18.944 rad/s (printed to three
    # decimals: tolerance half a unit, 5e-4) and τ* = 0.04713 s (five decimals: 5e-6).
    m = frequency_margins(AYASUN)
    assert len(m.crossovers) == 1
    (c,) = m.crossovers
    assert c.omega == pytest.approx(18.944, abs=5e-4)
    assert m.delay_margin == pytest.approx(0.04713, abs=5e-6)
    assert m.delay_margin == c.delay_margin
    # The crossover is refined to rounding: |L(jω_c)| = 1 to 1e-12.
    assert abs(l_of(AYASUN, c.omega)) == pytest.approx(1.0, abs=1e-12)
    # At that delay ±jω_c is a characteristic root: |Δ|/|P| at rounding level (1e-12).
    residual = abs(AYASUN(1j * c.omega, m.delay_margin)) / abs(AYASUN.p(1j * c.omega))
    assert residual < 1e-12
    # PM·π/180 = ω_c·τ* (the delay margin is the phase margin spent by the delay).
    assert math.radians(c.phase_margin) == pytest.approx(c.omega * c.delay_margin, rel=1e-12)
    # L has relative degree 2 and its phase tends to −180° from above: no phase crossover.
    assert m.gain_margin == math.inf
    assert math.isnan(m.phase_crossover)


@pytest.mark.parametrize(("k", "a"), [(2.0, 1.0), (5.0, 0.5), (1.5, 1.2)])
def test_first_order_lag_closed_form(k, a):
    # L = K/(s + a): document 002 eq. 2.6 with A = 0, B = 1, C = a gives ω_c = √(K² − a²),
    # and eq. 2.9 with T = 0 gives PM = 180° − atan(ω_c/a). brentq refines ω_c to ~1e-14
    # relative, so 1e-12 relative leaves room for the rounding of the closed forms.
    m = frequency_margins(loop([a, 1.0], [k]))
    omega = math.sqrt(k * k - a * a)
    pm = 180.0 - math.degrees(math.atan(omega / a))
    (c,) = m.crossovers
    assert c.omega == pytest.approx(omega, rel=1e-12)
    assert c.phase_margin == pytest.approx(pm, rel=1e-12)
    assert m.delay_margin == pytest.approx(math.radians(pm) / omega, rel=1e-12)
    assert m.gain_margin == math.inf


@pytest.mark.parametrize("k", [0.5, 1.0, 4.0])
def test_integrator_with_lag_closed_form(k):
    # L = k/(s(s + 1)), document 002 eq. 1.23 (the normalised second-order plant): eq. 2.13
    # with A = 0, B = C = 1 is k² = ω²(1 + ω²), so ω_c² = (√(1 + 4k²) − 1)/2, and eq. 2.15
    # gives PM = 90° − atan(ω_c). P(0) = 0 here (|L| → ∞ as ω → 0). Tolerance as above.
    m = frequency_margins(loop([0.0, 1.0, 1.0], [k]))
    omega = math.sqrt((math.sqrt(1.0 + 4.0 * k * k) - 1.0) / 2.0)
    pm = 90.0 - math.degrees(math.atan(omega))
    (c,) = m.crossovers
    assert c.omega == pytest.approx(omega, rel=1e-12)
    assert c.phase_margin == pytest.approx(pm, rel=1e-12)
    assert m.delay_margin == pytest.approx(math.radians(pm) / omega, rel=1e-12)


@pytest.mark.parametrize("k", [2.0, 6.0])
def test_triple_lag_gain_margin(k):
    # L = K/(s + 1)³: the phase −3·atan(ω) is −180° at ω = √3, where |L| = K/8, so the gain
    # margin (document 002, eq. 2.1) is 8/K; the gain crossover is (1 + ω²)^{3/2} = K.
    m = frequency_margins(loop([1.0, 3.0, 3.0, 1.0], [k]))
    assert m.phase_crossover == pytest.approx(math.sqrt(3.0), rel=1e-12)
    assert m.gain_margin == pytest.approx(8.0 / k, rel=1e-12)
    omega = math.sqrt(k ** (2.0 / 3.0) - 1.0)
    (c,) = m.crossovers
    assert c.omega == pytest.approx(omega, rel=1e-12)
    pm = 180.0 - 3.0 * math.degrees(math.atan(omega))
    assert c.phase_margin == pytest.approx(pm, rel=1e-12)


def test_resonant_loop_two_crossovers():
    # L = K/(As² + Bs + C) with B² − 2AC < 0 and |K| < |C|: document 002 eq. 2.8 then has two
    # real roots ω_c, "consequently, two values for the phase margin result". K = 0.5, A = 1,
    # B = 0.1, C = 1 gives ω² = (1.99 ± 0.98)/2. Each crossover must satisfy |L| = 1 to 1e-10.
    a, b, c, k = 1.0, 0.1, 1.0, 0.5
    qp = loop([c, b, a], [k])
    m = frequency_margins(qp)
    beta = b * b - 2 * a * c
    root = math.sqrt(beta * beta - 4 * a * a * (c * c - k * k))
    expected = sorted(math.sqrt((-beta + sign * root) / (2 * a * a)) for sign in (-1, 1))
    assert [x.omega for x in m.crossovers] == pytest.approx(expected, rel=1e-12)
    for x in m.crossovers:
        assert abs(l_of(qp, x.omega)) == pytest.approx(1.0, abs=1e-10)
        # Eq. 2.9 with T = 0; atan2 puts the angle of C − Aω² + jBω in (0°, 180°).
        pm = 180.0 - math.degrees(math.atan2(b * x.omega, c - a * x.omega**2))
        assert x.phase_margin == pytest.approx(pm, rel=1e-12)
        assert x.delay_margin == pytest.approx(math.radians(pm) / x.omega, rel=1e-12)
    assert m.delay_margin == min(x.delay_margin for x in m.crossovers)
    # The delay margin is set by the upper crossover, where little phase is left.
    assert m.delay_margin == m.crossovers[1].delay_margin


def test_lightly_damped_resonance_is_resolved(monkeypatch):
    # L = K·ω₀²/((s² + 10⁻³ω₀s + ω₀²)(1 + s/10)), ζ = 5e-4, with K chosen so that
    # 1 − (ω/ω₀)² ≈ ±8e-4 at |L| = 1: two crossovers ~1.1e-3 rad/s apart, a sixth of one
    # log-grid cell (0.46 %). Only the extra grid points across the resonance separate them,
    # as switching those off shows. |L| = 1 to 1e-10 (it is ~1e-13 at this sharp peak).
    k, w0 = math.sqrt(1e-6 + 6.4e-7), 1.37
    p = np.polynomial.Polynomial([w0**2, 1e-3 * w0, 1.0]) * np.polynomial.Polynomial([1, 0.1])
    qp = loop(p.coef, [k * w0**2])
    m = frequency_margins(qp)
    assert len(m.crossovers) == 2
    assert m.crossovers[1].omega - m.crossovers[0].omega == pytest.approx(8e-4 * w0, rel=0.1)
    for x in m.crossovers:
        assert abs(l_of(qp, x.omega)) == pytest.approx(1.0, abs=1e-10)
    monkeypatch.setattr("ncs_testbed.margins.frequency._RESONANCE_POINTS", 0)
    assert frequency_margins(qp).crossovers == ()


@pytest.mark.parametrize(
    ("p", "q"),
    [
        ([1.0, 1.0], [0.5]),  # L = 0.5/(s + 1): |L| ≤ 0.5
        ([1.0, 2.0, 1.0], [0.5]),  # eq. 2.8, B² − 2AC > 0, |K| < |C|: "no phase margin"
    ],
)
def test_no_crossover(p, q):
    m = frequency_margins(loop(p, q))
    assert m.crossovers == ()
    assert m.delay_margin == math.inf


def test_high_order_tie_at_zero_frequency():
    # P = 1 + s + s² + s³ + s⁴, Q = 1 + s + s²: |P(jω)|² − |Q(jω)|² = ω⁶(ω² − 1), so |L(0)| = 1
    # and |L| − 1 is below rounding up to ω ≈ 2e-3. The single crossover is ω = 1; rounding
    # noise near ω = 0 must not be taken for crossings (this once gave 36 spurious ones).
    qp = loop([1.0, 1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0])
    m = frequency_margins(qp)
    assert [c.omega for c in m.crossovers] == pytest.approx([1.0], rel=1e-12)


def test_right_half_plane_zero_phase_is_continuous():
    # L = 2(1 − s)/(s(s + 2)): the RHP zero adds phase lag −atan(ω); the crossover ω_c solves
    # 4(1 + ω²) = ω²(ω² + 4), i.e. ω_c² = 2, and ∠L = −90° − atan(ω_c) − atan(ω_c/2).
    qp = loop([0.0, 2.0, 1.0], [2.0, -2.0])
    (c,) = frequency_margins(qp).crossovers
    assert c.omega == pytest.approx(math.sqrt(2.0), rel=1e-12)
    w = c.omega
    pm = 90.0 - math.degrees(math.atan(w) + math.atan(w / 2.0))
    assert c.phase_margin == pytest.approx(pm, rel=1e-12)


def test_imaginary_axis_pole_is_skipped():
    # L = 0.5/(s² + 1): a pole at s = j, where |L| = ∞ and ∠L jumps from 0° to −180°. The
    # crossovers ω² = 0.5 and 1.5 are found on either side; the jump is not a crossing.
    m = frequency_margins(loop([1.0, 0.0, 1.0], [0.5]))
    assert [c.omega for c in m.crossovers] == pytest.approx([0.5**0.5, 1.5**0.5], rel=1e-12)
    assert [c.phase_margin for c in m.crossovers] == pytest.approx([180.0, 0.0], abs=1e-9)


def test_to_dict_round_trips_through_json():
    d = frequency_margins(AYASUN).to_dict()
    back = json.loads(json.dumps(d))
    assert back["crossovers"] == d["crossovers"]
    assert back["delay_margin"] == d["delay_margin"]
    assert back["gain_margin"] == math.inf
    assert math.isnan(back["phase_crossover"])
    assert len(back["crossovers"]) == 1
    assert set(back["crossovers"][0]) == {"omega", "phase_margin", "delay_margin"}


def test_dataclasses_are_frozen():
    m = frequency_margins(AYASUN)
    assert isinstance(m, FrequencyMargins)
    assert isinstance(m.crossovers[0], GainCrossover)
    with pytest.raises(AttributeError):
        m.delay_margin = 0.0  # type: ignore[misc]


def test_rejects_nonsense():
    with pytest.raises(MarginError):
        frequency_margins("s + 1")  # type: ignore[arg-type]
    # Roots at 1e-30 and 1e30: the crossovers could be anywhere in 66 decades.
    with pytest.raises(MarginError, match="frequency range"):
        frequency_margins(loop([1.0, 1e30, 1.0], [0.5]))


def _w_roots(qp: QuasiPolynomial) -> np.ndarray:
    """Test oracle only: positive ω with |P(jω)|² = |Q(jω)|² (the direct method's W(ω²))."""
    pj = np.polynomial.Polynomial(qp.p.coef * 1j ** np.arange(qp.p.coef.size))
    qj = np.polynomial.Polynomial(qp.q.coef * 1j ** np.arange(qp.q.coef.size))
    conj = lambda c: np.polynomial.Polynomial(np.conj(c.coef))  # noqa: E731 — R̄(ω), ω real
    w = (pj * conj(pj) - qj * conj(qj)).coef.real
    r = np.polynomial.Polynomial(w).roots()
    return np.sort(r.real[(np.abs(r.imag) < 1e-9 * np.abs(r)) & (r.real > 0)])


coefficient = st.floats(min_value=-5.0, max_value=5.0, allow_nan=False).filter(
    lambda x: abs(x) > 1e-3
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    p=st.lists(coefficient, min_size=2, max_size=4),
    q=st.lists(coefficient, min_size=1, max_size=3),
)
def test_random_loops_agree_with_w_polynomial(p, q):
    # Property: every crossover found has |L| = 1 (1e-10) and makes ±jω a characteristic root
    # at its delay margin (|Δ|/|P| ≤ 1e-9), and the set of crossovers equals the positive
    # roots of W(ω²) (an independent oracle), where those are simple and well separated.
    p = [*p, 1.0]
    assume(len(q) < len(p))
    # Keep |L(0)| away from 1, where the oracle's own roots cluster at ω = 0 by rounding.
    assume(abs(abs(p[0]) - abs(q[0])) > 0.05)
    qp = loop(p, q)
    roots = _w_roots(qp)
    gaps = np.diff(np.concatenate([[0.0], roots]))
    assume(roots.size == 0 or np.min(gaps / roots) > 1e-2)
    m = frequency_margins(qp)
    assert [c.omega for c in m.crossovers] == pytest.approx(list(roots), rel=1e-8)
    for c in m.crossovers:
        assert abs(l_of(qp, c.omega)) == pytest.approx(1.0, abs=1e-10)
        residual = abs(qp(1j * c.omega, c.delay_margin)) / abs(qp.p(1j * c.omega))
        assert residual < 1e-9
        assert -180.0 < c.phase_margin <= 180.0
