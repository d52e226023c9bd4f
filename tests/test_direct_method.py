"""The direct method on equations with closed-form answers, and its edge cases."""

import itertools
import math

import numpy as np
import pytest

from ncs_testbed.margins.direct_method import delay_margin, w_polynomial
from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial
from ncs_testbed.margins.spectral import rightmost_roots


def first_order(a: float, b: float) -> QuasiPolynomial:
    """S + a + b·e^{-sτ}."""
    return QuasiPolynomial.from_ascending([a, 1.0], [b])


@pytest.mark.parametrize(("a", "b"), [(1.0, 2.0), (0.5, 3.0), (2.0, 2.5), (0.0, 1.0)])
def test_first_order_closed_form(a, b):
    # s + a + b e^{-sτ}, b > |a|: ω = sqrt(b² − a²), τ* = arccos(−a/b)/ω (Hayes, 1950).
    # Both come from a polished root, so they are exact to rounding (1e-12 relative).
    r = delay_margin(first_order(a, b))
    omega = math.sqrt(b * b - a * a)
    assert r.classification == "delay-dependent"
    assert r.omega_c == pytest.approx(omega, rel=1e-12)
    assert r.tau_star == pytest.approx(math.acos(-a / b) / omega, rel=1e-12)
    assert r.root_tendency == +1


def test_first_order_delay_independent():
    # |b| < a: |P(jω)| > |Q(jω)| for all ω, no crossing ever (Hayes' region).
    r = delay_margin(first_order(2.0, 1.0))
    assert r.classification == "delay-independent"
    assert r.tau_star == math.inf
    assert r.intervals == ((0.0, math.inf),)
    assert r.crossings == ()


def test_unstable_at_zero():
    # s + 1 − 2 e^{-sτ}: at τ = 0 the root is s = +1.
    r = delay_margin(first_order(1.0, -2.0))
    assert r.classification == "unstable-at-zero"
    assert r.unstable_at_zero == 1
    assert r.tau_star == 0.0


def test_zero_root_for_every_delay():
    # (s² + s) + s e^{-sτ}: P(0) + Q(0) = 0, so s = 0 is a root whatever τ.
    r = delay_margin(QuasiPolynomial.from_ascending([0.0, 1.0, 1.0], [0.0, 1.0]))
    assert r.classification == "zero-root"
    assert math.isnan(r.tau_star)
    assert r.intervals == ()


def test_w_polynomial_matches_definition():
    # W(ω²) = |P(jω)|² − |Q(jω)|² evaluated directly at several ω (rounding-level agreement).
    eq = QuasiPolynomial.from_ascending([3.0, -1.0, 2.0, 0.5, 1.0], [1.0, 0.3, -2.0])
    w = np.polynomial.Polynomial(w_polynomial(eq))
    for omega in (0.0, 0.3, 1.7, 4.0, 11.0):
        direct = abs(eq.p(1j * omega)) ** 2 - abs(eq.q(1j * omega)) ** 2
        assert w(omega**2) == pytest.approx(direct, rel=1e-12, abs=1e-9)


@pytest.fixture(scope="module")
def switching():
    """s² + 0.1s + 1 + 0.2e^{-sτ}: a light oscillator with stability switches."""
    return QuasiPolynomial.from_ascending([1.0, 0.1, 1.0], [0.2])


def test_stability_switches(switching):
    # Two crossing frequencies: the lower one stabilising (RT = −1), the upper destabilising.
    r = delay_margin(switching, tau_max=60.0)
    assert [f.root_tendency for f in r.frequencies] == [-1, +1]
    assert r.classification == "delay-dependent"
    assert len(r.intervals) >= 2  # the loop regains stability after τ*
    assert r.intervals[0][0] == 0.0
    assert r.intervals[0][1] == r.tau_star


def test_intervals_agree_with_spectral_roots(switching):
    # Independent check of the interval bookkeeping: at the middle of every stable interval and
    # of every unstable gap, the sign of the rightmost root's real part (spectral method) agrees.
    r = delay_margin(switching, tau_max=60.0)
    edges = sorted({0.0, r.tau_max, *(c.tau for c in r.crossings)})
    for lo, hi in itertools.pairwise(edges):
        mid = 0.5 * (lo + hi)
        rightmost = rightmost_roots(switching, mid, count=1, nodes=60)[0].real
        assert (rightmost < 0) == r.stable_at(mid), (lo, hi, rightmost)


def test_tangency_is_not_a_crossing():
    # s² + s + 1 + (√3/2)e^{-sτ}: W = (ω² − 1/2)², a double root, so the roots touch the axis at
    # ω = 1/√2 without crossing (RT = 0) and the loop stays stable for every delay.
    eq = QuasiPolynomial.from_ascending([1.0, 1.0, 1.0], [math.sqrt(3.0) / 2.0])
    r = delay_margin(eq)
    assert len(r.frequencies) == 1
    f = r.frequencies[0]
    assert f.multiplicity == 2
    assert f.root_tendency == 0
    assert f.omega == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-6)
    assert r.classification == "delay-independent"


def test_crossings_are_roots_and_periodic():
    eq = QuasiPolynomial.from_descending([1.0, 28.583, 60.404, 0.0], [608.948, 2029.826])
    r = delay_margin(eq)
    for c in r.crossings:
        s = 1j * c.omega
        scale = abs(eq.p(s)) + abs(eq.q(s))
        assert abs(eq(s, c.tau)) <= 1e-12 * scale
    taus = [c.tau for c in r.crossings]
    assert np.allclose(np.diff(taus), 2 * math.pi / r.omega_c, rtol=1e-12)


def test_root_tendency_matches_implicit_derivative():
    # Eq. (21): ds/dτ = Q(s)s e^{-sτ} / (P'(s) + Q'(s)e^{-sτ} − τQ(s)e^{-sτ}); its real part's
    # sign at the crossing is RT, eq. (20), independently of eq. (26).
    eq = QuasiPolynomial.from_ascending([1.0, 0.1, 1.0], [0.2])
    for c in delay_margin(eq).crossings:
        s = 1j * c.omega
        e = np.exp(-s * c.tau)
        dsdtau = eq.q(s) * s * e / (eq.p.deriv()(s) + eq.q.deriv()(s) * e - c.tau * eq.q(s) * e)
        assert np.sign(dsdtau.real) == c.root_tendency


@pytest.mark.parametrize(
    ("p", "q", "match"),
    [
        ([1.0, 1.0], [0.0], "identically zero"),
        ([1.0, 1.0], [1.0, 2.0], "not retarded"),
        ([1.0, 1.0], [1.0, 2.0, 3.0], "not retarded"),
        ([1.0, float("nan")], [1.0], "finite"),
        ([1.0, 1.0], [float("inf")], "finite"),
        ([], [1.0], "non-empty"),
    ],
)
def test_bad_equations_are_refused(p, q, match):
    with pytest.raises(MarginError, match=match):
        QuasiPolynomial.from_ascending(p, q)


def test_margin_error_is_a_value_error():
    assert issubclass(MarginError, ValueError)


def test_bad_tau_max():
    with pytest.raises(MarginError, match="tau_max"):
        delay_margin(first_order(1.0, 2.0), tau_max=-1.0)


def test_stable_at_outside_range():
    r = delay_margin(first_order(1.0, 2.0))
    with pytest.raises(MarginError, match="outside"):
        r.stable_at(r.tau_max * 2)
