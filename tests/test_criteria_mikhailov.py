"""The Mikhailov criterion (document 003) against closed forms, polynomial roots and Hurwitz."""

import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ncs_testbed.margins.criteria.hurwitz import hurwitz
from ncs_testbed.margins.criteria.mikhailov import mikhailov
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller

# Crossing frequencies come from companion-matrix roots of a real polynomial in ω² polished by
# Newton; for simple, well-separated roots that is accurate to a few ulps, so 1e-9 is safe.
REL = 1e-9


@st.composite
def roots_strategy(draw):
    """1–7 roots, real or complex pairs, with 0.05 ≤ |Re| ≤ 5 on a random side of the axis."""
    n = draw(st.integers(1, 7))
    roots = []
    while len(roots) < n:
        re = draw(st.floats(min_value=0.05, max_value=5.0)) * draw(st.sampled_from([-1.0, 1.0]))
        if n - len(roots) >= 2 and draw(st.booleans()):
            im = draw(st.floats(min_value=0.1, max_value=5.0))
            roots += [complex(re, im), complex(re, -im)]
        else:
            roots.append(complex(re, 0.0))
    return roots


@settings(max_examples=60, deadline=None)
@given(roots=roots_strategy(), a0=st.floats(min_value=0.1, max_value=10.0))
def test_count_and_verdict_agree_with_the_roots_and_hurwitz(roots, a0):
    # Roots at least 0.05 from the imaginary axis: the hodograph never comes near the origin, so
    # the count is exact. The phase change is (n − 2m)·π/2 exactly (it is built from quadrants).
    coefficients = a0 * np.real(np.poly(roots))
    r = mikhailov(coefficients)
    m = sum(z.real > 0 for z in roots)
    n = len(roots)
    assert r.unstable_roots == m
    assert r.phase_change == pytest.approx((n - 2 * m) * math.pi / 2, abs=1e-12)
    assert r.stable == (m == 0)
    assert r.stable == hurwitz(coefficients).stable
    assert not r.through_origin
    if r.stable:
        assert r.quadrants == tuple(k % 4 + 1 for k in range(n))


@settings(max_examples=60, deadline=None)
@given(
    a=st.lists(st.floats(min_value=0.1, max_value=10.0), min_size=4, max_size=4),
)
def test_cubic_crossings_in_closed_form(a):
    # D(jω) = (a3 − a1ω²) + j(a2ω − a0ω³): the imaginary axis at ω² = a3/a1, where the point is
    # j(a2ω − a0ω³); the real axis at ω² = a2/a0, where it is a3 − a1·a2/a0.
    a0, a1, a2, a3 = a
    w_im, w_re = math.sqrt(a3 / a1), math.sqrt(a2 / a0)
    assume(abs(w_im - w_re) > 1e-3 * w_re)  # else D(jω) ≈ 0 there: see the boundary tests
    r = mikhailov(a)
    by_axis = {c.axis[1:]: c for c in r.crossings}
    assert len(r.crossings) == 2
    assert by_axis["Im"].omega == pytest.approx(w_im, rel=REL)
    assert by_axis["Im"].point.imag == pytest.approx(a2 * w_im - a0 * w_im**3, rel=1e-8, abs=1e-12)
    assert by_axis["Im"].point.real == 0.0
    assert by_axis["Re"].omega == pytest.approx(w_re, rel=REL)
    assert by_axis["Re"].point.real == pytest.approx(a3 - a1 * a2 / a0, rel=1e-8, abs=1e-12)
    # Stable iff a1·a2 > a0·a3 (Hurwitz Δ2 > 0), i.e. the imaginary axis is met first.
    assert r.stable == (a1 * a2 > a0 * a3)
    assert r.stable == (w_im < w_re)


def test_seventh_order_passes_seven_quadrants():
    r = mikhailov(np.poly([-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0]))
    assert r.quadrants == (1, 2, 3, 4, 1, 2, 3)
    assert r.stable
    # Hermite–Biehler: for a stable polynomial the zeros of Re and Im alternate along ω, so the
    # half-axes are met in counter-clockwise order, each once per turn.
    assert [c.axis for c in r.crossings] == ["+Im", "-Re", "-Im", "+Re", "+Im", "-Re"]
    assert all(c.crossing for c in r.crossings)


@pytest.mark.parametrize(
    ("coefficients", "origin", "boundary", "m", "why"),
    [
        ([1.0, 3.0, 3.0, 9.0], [math.sqrt(3.0)], True, 0, "(s+1)^3 + 8: roots −3, ±j√3"),
        ([1.0, 1.0, 0.0], [0.0], True, 0, "s(s + 1)"),
        ([1.0, 0.0, 2.0, 0.0, 1.0], [1.0], True, 0, "(s^2 + 1)^2"),
        ([1.0, -1.0, 1.0, -1.0], [1.0], False, 1, "(s^2 + 1)(s − 1)"),
        ([1.0, -1.0, 0.0], [0.0], False, 1, "s(s − 1)"),
    ],
)
def test_through_the_origin(coefficients, origin, boundary, m, why):
    r = mikhailov(coefficients)
    assert r.stable is False, why
    assert list(r.through_origin) == pytest.approx(origin, rel=1e-9, abs=1e-12), why
    assert r.boundary is boundary, why
    assert r.unstable_roots == m, why
    assert math.isnan(r.phase_change)
    assert "origin" in r.verdict
    # Each passage at ω > 0 is listed once, at the origin itself.
    passages = [c for c in r.crossings if c.axis == "0"]
    assert [c.omega for c in passages] == pytest.approx([w for w in origin if w > 0], rel=1e-9)
    assert all(c.point == 0j for c in passages)


def test_path_on_the_real_axis_only():
    # s^4 + s^2 + 1 has only even powers: D(jω) = ω^4 − ω^2 + 1 > 0 is real for all ω and never
    # leaves the positive real axis, so Δarg = 0 = (4 − 2m)·π/2 gives m = 2 (roots e^{±jπ/3},
    # e^{±j2π/3}).
    r = mikhailov([1.0, 0.0, 1.0, 0.0, 1.0])
    assert r.quadrants == ()
    assert r.unstable_roots == 2
    assert r.stable is False
    assert r.boundary is False


def test_a_touch_is_not_a_crossing():
    # s^4 + s^3 + 2s^2 + 0.5s + 1: Re D(jω) = ω^4 − 2ω^2 + 1 = (ω^2 − 1)^2 touches zero at ω = 1
    # without changing sign, where Im D = 0.5 − 1 = −0.5: the path touches −Im and turns back.
    c = [1.0, 1.0, 2.0, 0.5, 1.0]
    r = mikhailov(c)
    touch = [x for x in r.crossings if x.omega == pytest.approx(1.0, rel=1e-6)]
    assert len(touch) == 1
    assert touch[0].axis == "-Im"
    assert touch[0].crossing is False
    assert r.unstable_roots == sum(z.real > 0 for z in np.roots(c))


def test_zoom_window_shows_the_crossings_near_the_origin():
    r = mikhailov([0.1, 0.8, 1.2, 2.0])
    re0, re1, im0, im1 = r.zoom_window()
    for z in [0j, complex(r.start), *(c.point for c in r.crossings)]:
        assert re0 < z.real < re1
        assert im0 < z.imag < im1
    # Near the origin: far smaller than the path at ω = 1000 rad/s, |D| ≈ 1e8 (Fig. 3.9).
    assert max(re1 - re0, im1 - im0) < 20.0
    assert abs(r.evaluate(1000.0)) > 1e7
    with pytest.raises(MarginError, match="margin"):
        r.zoom_window(-0.1)


def test_negative_leading_coefficient_is_normalised():
    a = [0.1, 0.8, 1.2, 2.0]
    pos, neg = mikhailov(a), mikhailov([-x for x in a])
    assert neg.normalised
    assert neg.start == pos.start == 2.0
    assert neg.quadrants == pos.quadrants
    assert neg.stable
    assert "a0 < 0" in neg.verdict


def test_loop_with_delay_is_not_applicable():
    loop = DelayedLoop(Rational.from_descending([2.0], [1.0, 2.0, 1.0]), controller(1.0), 0.3)
    r = mikhailov(loop)
    assert not r.applicable
    assert r.stable is None
    assert "transcendental" in r.reason
    json.dumps(r.to_dict(), allow_nan=False)
    with pytest.raises(MarginError, match="no hodograph"):
        r.evaluate(1.0)
    with pytest.raises(MarginError, match="no hodograph"):
        r.zoom_window()
    # At T = 0 the polynomial is P + Q = s^2 + 2s + 3, and evaluate gives D(jω) = 3 − ω² + 2jω.
    r0 = mikhailov(loop.with_delay(0.0))
    assert r0.stable
    assert r0.evaluate(1.5) == pytest.approx(3.0 - 2.25 + 3.0j, rel=1e-15)


def test_to_dict_is_strict_json():
    back = json.loads(json.dumps(mikhailov([0.1, 0.8, 1.2, 12.0]).to_dict(), allow_nan=False))
    assert back["quadrants"] == [1, 4, 3]
    assert back["unstable_roots"] == 2
    assert back["crossings"][0]["axis"] == "+Re"


@pytest.mark.parametrize("bad", [[], [math.nan, 1.0], [0.0], [5.0], "s+1", [[1.0, 2.0]]])
def test_bad_input_is_refused(bad):
    with pytest.raises(MarginError):
        mikhailov(bad)


def test_bad_tolerance_is_refused():
    with pytest.raises(MarginError, match="rtol"):
        mikhailov([1.0, 1.0], rtol=2.0)
