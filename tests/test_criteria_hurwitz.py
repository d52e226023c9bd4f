"""The Hurwitz criterion (document 003, eqs. 3.31–3.33) against closed forms and the roots."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ncs_testbed.margins.criteria.hurwitz import hurwitz, hurwitz_matrix
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller

# The determinants are exact for the binary coefficients; a closed form evaluated in floating
# point rounds a few times, so 1e-12 (relative, or absolute for values of order one) is tight.
DET_RTOL = 1e-12


def test_matrix_follows_eq_3_32_for_n_4():
    # Eq. (3.32), written out for n = 4: a1..a4 on the diagonal, indices fall down a column.
    a0, a1, a2, a3, a4 = 10.0, 11.0, 12.0, 13.0, 14.0
    expected = [
        [a1, a3, 0.0, 0.0],
        [a0, a2, a4, 0.0],
        [0.0, a1, a3, 0.0],
        [0.0, a0, a2, a4],
    ]
    assert hurwitz_matrix([a0, a1, a2, a3, a4]).tolist() == expected
    assert [list(r) for r in hurwitz([a0, a1, a2, a3, a4]).matrix] == expected


@pytest.mark.parametrize(
    "coefficients",
    [[2.0, 3.0], [1.0, 0.5, 7.0], [0.3, 2.0, 1.1, 0.4], [1.0, 4.0, 2.0, 9.0], [2.0, -1.0, 3.0]],
)
def test_low_order_closed_forms(coefficients):
    # n = 1: Δ1 = a1. n = 2: Δ1 = a1, Δ2 = a1·a2. n = 3: Δ2 = a1a2 − a0a3, Δ3 = a3·Δ2.
    a = coefficients
    r = hurwitz(a)
    n = len(a) - 1
    if n == 1:
        expected = [a[1]]
    elif n == 2:
        expected = [a[1], a[1] * a[2]]
    else:
        d2 = a[1] * a[2] - a[0] * a[3]
        expected = [a[1], d2, a[3] * d2]
    assert r.determinants == pytest.approx(expected, rel=DET_RTOL, abs=DET_RTOL)


def _poly_from_roots(roots, a0=1.0):
    return a0 * np.real(np.poly(roots))


root_re = st.floats(min_value=0.05, max_value=5.0)
root_im = st.floats(min_value=0.0, max_value=5.0)


@st.composite
def roots_strategy(draw):
    """1–7 roots, real or complex pairs, each with |Re| ≥ 0.05 and a random side of the axis."""
    n = draw(st.integers(1, 7))
    roots = []
    while len(roots) < n:
        re = draw(root_re) * draw(st.sampled_from([-1.0, 1.0]))
        if n - len(roots) >= 2 and draw(st.booleans()):
            im = draw(st.floats(min_value=0.1, max_value=5.0))
            roots += [complex(re, im), complex(re, -im)]
        else:
            roots.append(complex(re, 0.0))
    return roots


@settings(max_examples=60, deadline=None)
@given(roots=roots_strategy(), a0=st.floats(min_value=0.1, max_value=10.0))
def test_verdict_agrees_with_the_roots(roots, a0):
    # Roots at least 0.05 from the axis with moduli ≤ ~7: no determinant is near zero, so the
    # verdict must be exact: stable ⇔ every root has Re < 0.
    r = hurwitz(_poly_from_roots(roots, a0))
    assert r.stable == all(z.real < 0 for z in roots)
    assert not r.boundary


@settings(max_examples=60, deadline=None)
@given(roots=roots_strategy(), a0=st.floats(min_value=0.1, max_value=10.0))
def test_orlando_formula_and_eq_3_33(roots, a0):
    # Orlando's formula, independent of any determinant routine:
    # Δ(n−1) = (−1)^{n(n−1)/2} · a0^{n−1} · Π_{i<j} (s_i + s_j).
    # And eq. (3.33): Δn = an·Δ(n−1). Tolerance 1e-9 of ``scales`` (Σ_j |a_j ∂Δk/∂a_j| ≥ |Δk|):
    # the coefficients are rounded once from the roots, which moves Δk by about 1e-16 of that
    # scale; the product over pairs loses a few ulps per factor.
    a = _poly_from_roots(roots, a0)
    n = len(a) - 1
    r = hurwitz(a)
    if n >= 2:
        pairs = [roots[i] + roots[j] for i in range(n) for j in range(i + 1, n)]
        orlando = (-1) ** (n * (n - 1) // 2) * a0 ** (n - 1) * np.prod(pairs).real
        assert r.determinants[n - 2] == pytest.approx(orlando, abs=1e-9 * r.scales[n - 2])
    previous = r.determinants[n - 2] if n >= 2 else 1.0
    assert r.determinants[-1] == pytest.approx(a[-1] * previous, abs=DET_RTOL * r.scales[-1])
    # Euler's identity for the degree-k homogeneous Δk: Σ_j a_j ∂Δk/∂a_j = k·Δk, so the scale
    # Σ_j |a_j ∂Δk/∂a_j| is at least k·|Δk| (1e-9: the cofactors are computed in floating point).
    for k, (d, sc) in enumerate(zip(r.determinants, r.scales, strict=True), 1):
        assert sc >= k * abs(d) * (1.0 - 1e-9)


@pytest.mark.parametrize("n", [12, 16, 20])
@pytest.mark.parametrize("lam", [1e-5, 1.0, 1e5])
def test_high_degree_with_well_separated_roots(n, lam):
    # Real roots spread over λ·[−5, −0.5]: the determinants fall far below the sum of the moduli
    # of their terms as k grows, but each changes by only ~1e-8 under 1e-9 relative changes of
    # the coefficients; the verdict must be stable, as the roots say, at any scale λ (the
    # coefficients then span up to 10^(5n) and Δn over- or underflows a float).
    roots = -lam * np.linspace(0.5, 5.0, n)
    r = hurwitz(_poly_from_roots(roots))
    assert r.stable
    assert not r.boundary


@pytest.mark.parametrize("lam", [1e-3, 0.0625, 1e3])
def test_verdict_and_determinants_scale_with_the_roots(lam):
    # Roots λ·s_i give coefficients a_k·λ^k and determinants Δk·λ^(k(k+1)/2) (each entry
    # a_(2j−i) of eq. 3.32 gains λ^(2j−i)); the verdict must not depend on λ. Rel. 1e-9: the
    # coefficients are rounded once from the roots.
    roots = [-0.5, -1.0 + 2.0j, -1.0 - 2.0j, -3.0]
    base = hurwitz(_poly_from_roots(roots))
    scaled = hurwitz(_poly_from_roots([lam * z for z in roots]))
    assert base.stable
    assert scaled.stable
    for k, (d0, d1) in enumerate(zip(base.determinants, scaled.determinants, strict=True), 1):
        assert d1 == pytest.approx(d0 * lam ** (k * (k + 1) / 2), rel=1e-9)
    # A pair on the axis is on the boundary at every scale.
    assert hurwitz(_poly_from_roots([lam * 1j, -lam * 1j, -2.0 * lam])).boundary


def test_negative_leading_coefficient_is_normalised():
    a = [0.1, 0.8, 1.2, 2.0]
    pos, neg = hurwitz(a), hurwitz([-x for x in a])
    assert neg.normalised
    assert not pos.normalised
    assert neg.determinants == pos.determinants
    assert neg.stable
    assert "a0 < 0" in neg.verdict
    assert neg.coefficients == tuple(-x for x in a)  # as given


def test_leading_zeros_are_dropped():
    assert hurwitz([0.0, 0.0, 1.0, 3.0, 2.0]).coefficients == (1.0, 3.0, 2.0)


@pytest.mark.parametrize(
    ("coefficients", "boundary", "why"),
    [
        ([1.0, 3.0, 3.0, 9.0], True, "(s+1)^3 + 8: roots −3, ±j√3"),
        ([1.0, 0.0, 1.0], True, "s^2 + 1: roots ±j"),
        ([1.0, 1.0, 0.0], True, "s(s + 1): a root at 0"),
        ([1.0, 0.0, 2.0, 0.0, 1.0], True, "(s^2 + 1)^2: double roots ±j"),
        ([1.0, 1.0, -1.0, -1.0], False, "(s^2 − 1)(s + 1): Δ2 = 0 from the pair ±1"),
        ([1.0, 0.0, 0.0, 1.0], False, "s^3 + 1: Δ1 = 0, Δ2 < 0, two roots in Re s > 0"),
    ],
)
def test_vanishing_determinants(coefficients, boundary, why):
    r = hurwitz(coefficients)
    assert r.stable is False, why
    assert r.boundary is boundary, why
    assert ("on the stability boundary" in r.verdict) is boundary
    # Independent check of the label: the largest real part of the roots, 0 on the boundary.
    assert bool(abs(np.max(np.roots(coefficients).real)) <= 1e-7) is boundary


@pytest.mark.parametrize(("k", "verdict"), [(7.9, "stable"), (8.0, "boundary"), (8.1, "unstable")])
def test_critical_gain_of_k_over_s_plus_1_cubed(k, verdict):
    # (s+1)^3 + K = s^3 + 3s^2 + 3s + (1 + K): Δ2 = 9 − (1 + K) = 8 − K, so K = 8 is critical.
    loop = DelayedLoop(Rational.from_descending([1.0], [1.0, 3.0, 3.0, 1.0]), controller(k))
    r = hurwitz(loop)
    assert r.coefficients == pytest.approx((1.0, 3.0, 3.0, 1.0 + k), rel=1e-15)
    assert r.determinants[1] == pytest.approx(8.0 - k, abs=1e-13)
    assert (r.stable, r.boundary) == {
        "stable": (True, False),
        "boundary": (False, True),
        "unstable": (False, False),
    }[verdict]


def test_loop_with_delay_is_not_applicable():
    loop = DelayedLoop(Rational.from_descending([2.0], [1.0, 2.0, 1.0]), controller(1.0), 0.1)
    r = hurwitz(loop)
    assert not r.applicable
    assert r.stable is None
    assert not r.boundary
    assert "transcendental" in r.reason
    assert r.verdict.startswith("not applicable")
    assert r.determinants == ()
    assert r.order == 0
    json.dumps(r.to_dict(), allow_nan=False)
    # The same loop at T = 0 is tested on P + Q = s^2 + 2s + 3.
    r0 = hurwitz(loop.with_delay(0.0))
    assert r0.applicable
    assert r0.coefficients == (1.0, 2.0, 3.0)
    assert r0.stable


def test_to_dict_is_strict_json():
    d = hurwitz([0.1, 0.8, 1.2, 12.0]).to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["criterion"] == "hurwitz"
    assert back["stable"] is False
    assert back["determinants"][1] == pytest.approx(-0.24, abs=1e-12)
    assert "units" in back


@pytest.mark.parametrize(
    "bad",
    [[], [math.nan, 1.0], [1.0, math.inf], [0.0, 0.0], [3.0], "1 2 3", [[1.0, 2.0]], ["a", 1]],
)
def test_bad_input_is_refused(bad):
    with pytest.raises(MarginError):
        hurwitz(bad)


@pytest.mark.parametrize("rtol", [0.0, -1e-9, 1.0, math.nan, "1e-9"])
def test_bad_tolerance_is_refused(rtol):
    with pytest.raises(MarginError, match="rtol"):
        hurwitz([1.0, 2.0, 3.0], rtol=rtol)


@pytest.mark.parametrize(
    ("delta", "stable", "boundary"),
    [(-1e-6, True, False), (-1e-12, False, True), (1e-12, False, True), (1e-6, False, False)],
)
def test_zero_tolerance_is_relative_to_the_terms(delta, stable, boundary):
    # s^3 + 3s^2 + 3s + (9 + 18δ): Δ2 = a1·a2 − a0·a3 = −18δ, and its sensitivity scale is
    # Σ_j |a_j ∂Δ2/∂a_j| = |a1a2| + |a2a1| + |a0a3| + |a3a0| ≈ 36. With rtol = 1e-9, |δ| = 1e-12
    # (|Δ2| = 1.8e-11 ≤ 3.6e-8) is zero, the boundary; |δ| = 1e-6 (1.8e-5) is not.
    r = hurwitz([1.0, 3.0, 3.0, 9.0 + 18.0 * delta])
    assert r.determinants[1] == pytest.approx(-18.0 * delta, rel=1e-3)
    assert r.scales[1] == pytest.approx(36.0, rel=1e-5)
    assert r.stable is stable
    assert r.boundary is boundary
