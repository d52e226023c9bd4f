"""Document 003's worked examples, every printed number checked against the computation.

Document 003 is the lab work on the separately excited DC motor; its appendix works a
block-diagram reduction (Example 1, Fig. 3.7, eqs. 3.27–3.30), two Hurwitz examples (Examples 2
and 3, eqs. 3.31–3.33) and two Mikhailov examples (Examples 1 and 2, Figs. 3.9–3.11). Where the
printed number is a slip, the test asserts the correct value and names both.

Tolerances: the Hurwitz determinants are exact for the binary coefficients, so 1e-12 absolute
covers the rounding of 0.1, 0.8 and 1.2; crossing frequencies and points come from polynomial
roots accurate to a few ulps (1e-9 relative). A number printed with one decimal is matched to
within half a unit of that decimal (0.05); a printed number further away than that is a slip.
"""

import math

import numpy as np
import pytest

from ncs_testbed.margins.criteria.hurwitz import hurwitz
from ncs_testbed.margins.criteria.mikhailov import mikhailov
from ncs_testbed.margins.rational import Rational

EXACT = 1e-12
PRINTED_ONE_DECIMAL = 0.05

# Example 3's and Mikhailov Example 1's polynomial, 0.1s^3 + 0.8s^2 + 1.2s + 2 (document 003).
STABLE_CUBIC = [0.1, 0.8, 1.2, 2.0]
# Mikhailov Example 2's polynomial, 0.1s^3 + 0.8s^2 + 1.2s + 12 (document 003).
UNSTABLE_CUBIC = [0.1, 0.8, 1.2, 12.0]


def rhp_roots(coefficients) -> int:
    """Independent reference: roots of the polynomial in Re s > 0 (companion matrix)."""
    return int(np.sum(np.roots(coefficients).real > 0.0))


# ------------------------------------------------------------------ block diagram, Example 1


def test_example1_local_feedback_printed_0_3s_over_s_s_plus_1_is_0_3s_over_s2_s_0_3():
    # Document 003, Example 1 (Fig. 3.7), rule 1 with eq. (3.27): 0.3/(s+1) closed by 1/s.
    # The last step is printed "0.3s/((s+1)·s)", which drops the "+ 0.3" that the line before
    # it has; the correct result, which the next step then uses, is 0.3s/(s^2 + s + 0.3).
    local = Rational.from_descending([0.3], [1.0, 1.0]).feedback(
        Rational.from_descending([1], [1, 0])
    )
    assert local.num_descending.tolist() == pytest.approx([0.3, 0.0], abs=EXACT)
    assert local.den_descending.tolist() == pytest.approx([1.0, 1.0, 0.3], abs=EXACT)
    printed_slip = Rational.from_descending([0.3, 0.0], [1.0, 1.0, 0.0])
    s = 0.7j
    assert abs(local(s) - printed_slip(s)) > 0.1  # the printed form is a different function


def test_example1_series_connection():
    # Document 003, Example 1, rule 3 with eq. (3.30): 0.2/(0.1s+1) · 0.3s/(s^2+s+0.3)
    # = 0.06s/(0.1s^3 + s^2 + 0.1s^2 + s + 0.03s + 0.3) = 0.06s/(0.1s^3 + 1.1s^2 + 1.03s + 0.3),
    # the printed expansion and its sum both right.
    local = Rational.from_descending([0.3, 0.0], [1.0, 1.0, 0.3])
    series = Rational.from_descending([0.2], [0.1, 1.0]) * local
    assert series.num_descending.tolist() == pytest.approx([0.06, 0.0], abs=EXACT)
    assert series.den_descending.tolist() == pytest.approx([0.1, 1.1, 1.03, 0.3], abs=EXACT)


def test_example1_closed_loop_and_static_equation():
    # Document 003, Example 1, eq. (3.27) with the feedback 0.1: the denominator gains
    # 0.06s·0.1 = 0.006s, W_closed = 0.06s/(0.1s^3 + 1.1s^2 + 1.036s + 0.3). The differential
    # equation 0.1y''' + 1.1y'' + 1.036y' + 0.3y = 0.06x' has the static equation 0.3y = 0
    # (all derivatives zero), so the output is 0 in steady state for any constant reference.
    forward = Rational.from_descending([0.2], [0.1, 1.0]) * (
        Rational.from_descending([0.3], [1.0, 1.0]).feedback(Rational.from_descending([1], [1, 0]))
    )
    closed = forward.feedback(0.1)
    assert closed.num_descending.tolist() == pytest.approx([0.06, 0.0], abs=EXACT)
    assert closed.den_descending.tolist() == pytest.approx([0.1, 1.1, 1.036, 0.3], abs=EXACT)
    # Static equation: s = 0 leaves den(0)·y = num(0)·x, i.e. 0.3·y = 0·x.
    assert closed.den[0] == pytest.approx(0.3, abs=EXACT)
    assert closed.num[0] == 0.0
    assert closed.dc_gain() == 0.0
    # Not printed, but the reduced loop is stable (Hurwitz and the roots agree), so the
    # steady state the static equation describes is reached.
    assert hurwitz(closed.den_descending).stable
    assert rhp_roots(closed.den_descending) == 0


# ------------------------------------------------------------------------ Hurwitz, Example 2


def test_hurwitz_example2_printed_delta1_0_8_is_a1_1_2():
    # Document 003, Example 2: Q(s) = 0.8s^2 + 1.2s + 2, a0 = 0.8, a1 = 1.2, a2 = 2 (eq. 3.31).
    # Printed: Δ2 = |1.2 0; 0.8 2| = (1.2 × 2) − (0.8 × 0) = 2.4 > 0 (correct), and
    # "Δ1 = a1 = 0.8 > 0": a slip, a1 = 1.2, so Δ1 = 1.2. The same line's "Δ2 = a2·Δ1 = a2·a1 =
    # 1.2 × 2" uses a1 = 1.2 itself.
    r = hurwitz([0.8, 1.2, 2.0])
    assert [list(row) for row in r.matrix] == [[1.2, 0.0], [0.8, 2.0]]
    assert r.determinants[0] == pytest.approx(1.2, abs=EXACT)
    assert r.determinants[0] != pytest.approx(0.8, abs=PRINTED_ONE_DECIMAL)
    assert r.determinants[1] == pytest.approx(2.4, abs=EXACT)
    assert r.determinants[1] == pytest.approx(2.0 * r.determinants[0], abs=EXACT)  # eq. 3.33
    assert r.stable
    assert rhp_roots([0.8, 1.2, 2.0]) == 0


@pytest.mark.parametrize("a", [(0.8, 1.2, 2.0), (1.0, 0.01, 50.0), (3.0, 7.0, 0.02)])
def test_hurwitz_example2_conclusion_second_order(a):
    # Document 003, end of Example 2: a second-order system is stable if all the terms of its
    # characteristic polynomial are positive (Δ1 = a1 > 0, Δ2 = a2·a1 > 0).
    assert hurwitz(list(a)).stable
    assert rhp_roots(list(a)) == 0


# ------------------------------------------------------------------------ Hurwitz, Example 3


def test_hurwitz_example3_printed_0_95_and_1_5_are_0_96_and_1_52():
    # Document 003, Example 3: Q(s) = 0.1s^3 + 0.8s^2 + 1.2s + 2. The printed matrix
    # |0.8 2 0; 0.1 1.2 0; 0 0.8 2| is right. Printed: Δ3 = 2 × [(0.8 × 1.2) − (0.1 × 2)]
    # = 2 × (0.95 − 0.2) = 1.5. Slip: 0.8 × 1.2 = 0.96, so Δ2 = 0.96 − 0.2 = 0.76 and
    # Δ3 = 2 × 0.76 = 1.52 (the printed 1.5 follows from the slip, 2 × 0.75).
    r = hurwitz(STABLE_CUBIC)
    assert [list(row) for row in r.matrix] == [[0.8, 2.0, 0.0], [0.1, 1.2, 0.0], [0.0, 0.8, 2.0]]
    assert r.determinants[0] == pytest.approx(0.8, abs=EXACT)
    assert r.determinants[1] == pytest.approx(0.76, abs=EXACT)
    assert r.determinants[2] == pytest.approx(1.52, abs=EXACT)
    assert r.determinants[2] == pytest.approx(2.0 * r.determinants[1], abs=EXACT)  # eq. 3.33
    # 1.52 rounds to 1.5 at one decimal, but the printed intermediate 0.95 is not 0.96 rounded.
    assert abs(r.determinants[1] + 0.2 - 0.95) > 0.005
    # "All Hurwitz subdeterminants are positive so the third-order system ... is stable."
    assert r.stable
    assert rhp_roots(STABLE_CUBIC) == 0


# ---------------------------------------------------------------------- Mikhailov, Example 1


def test_mikhailov_example1_printed_minus_7_5_is_minus_7_6():
    # Document 003, Mikhailov Example 1 (Figs. 3.9, 3.10): D(jω) = 0.1(jω)^3 + 0.8(jω)^2
    # + 1.2jω + 2 = (2 − 0.8ω²) + j(1.2ω − 0.1ω³). Printed: starts at [2, j0]; crosses the
    # positive imaginary semi-axis at [0, j1.5]; enters quadrant 3 at [−7.5; 0]. Computed: the
    # imaginary axis at ω² = 2.5 (Im = 0.95·√2.5 = 1.502, printed 1.5: agrees) and the negative
    # real axis at ω² = 12, Re = 2 − 0.8·12 = −7.6: the printed −7.5 is a slip.
    r = mikhailov(STABLE_CUBIC)
    assert r.start == 2.0
    assert r.order == 3
    im_axis, re_axis = r.crossings
    assert im_axis.axis == "+Im"
    assert im_axis.omega == pytest.approx(math.sqrt(2.5), rel=1e-9)
    assert im_axis.point.imag == pytest.approx(0.95 * math.sqrt(2.5), rel=1e-9)
    assert im_axis.point.imag == pytest.approx(1.5, abs=PRINTED_ONE_DECIMAL)
    assert re_axis.axis == "-Re"
    assert re_axis.omega == pytest.approx(math.sqrt(12.0), rel=1e-9)
    assert re_axis.point.real == pytest.approx(-7.6, rel=1e-9)
    assert re_axis.point.real != pytest.approx(-7.5, abs=PRINTED_ONE_DECIMAL)
    # Quadrants 1, 2, then to infinity in quadrant 3 ("with ω approaching 1000").
    assert r.quadrants == (1, 2, 3)
    d = complex(r.evaluate(1000.0))
    assert d.real < 0
    assert d.imag < 0
    # Verdict: stable, as Hurwitz (Example 3, same polynomial) and the roots say.
    assert r.stable
    assert r.unstable_roots == 0
    assert hurwitz(STABLE_CUBIC).stable
    assert rhp_roots(STABLE_CUBIC) == 0


def test_mikhailov_example1_zoom_is_the_domain_of_the_origin():
    # Document 003, Figs. 3.9 and 3.10: up to ω = 1000 rad/s the plot is of order 1e8 (Im D =
    # 1200 − 1e8 at ω = 1000), too big to see the origin; the zoom shows the start and both
    # crossings.
    r = mikhailov(STABLE_CUBIC)
    assert abs(r.evaluate(1000.0).imag - (1.2e3 - 0.1e9)) < 1e-6 * 1e8
    re0, re1, im0, im1 = r.zoom_window()
    assert re0 < -7.6 < 2.0 < re1
    assert im0 < 0.0 < 1.502 < im1
    assert max(re1 - re0, im1 - im0) < 15.0


# ---------------------------------------------------------------------- Mikhailov, Example 2


def test_mikhailov_example2_printed_2_2_is_2_4():
    # Document 003, Mikhailov Example 2 (Fig. 3.11): D(jω) = (12 − 0.8ω²) + j(1.2ω − 0.1ω³).
    # Printed: starts at [12, j0], crosses the positive real semi-axis at [2.2, j0], enters
    # quadrant 4, crosses the negative imaginary semi-axis at [0; −1.2], enters quadrant 3.
    # Computed: Im = 0 at ω² = 12 where Re = 12 − 9.6 = 2.4 (the printed 2.2 is a slip); Re = 0
    # at ω² = 15 where Im = −0.3·√15 = −1.162 (printed −1.2: agrees).
    r = mikhailov(UNSTABLE_CUBIC)
    assert r.start == 12.0
    re_axis, im_axis = r.crossings
    assert re_axis.axis == "+Re"
    assert re_axis.omega == pytest.approx(math.sqrt(12.0), rel=1e-9)
    assert re_axis.point.real == pytest.approx(2.4, rel=1e-9)
    assert re_axis.point.real != pytest.approx(2.2, abs=PRINTED_ONE_DECIMAL)
    assert im_axis.axis == "-Im"
    assert im_axis.omega == pytest.approx(math.sqrt(15.0), rel=1e-9)
    assert im_axis.point.imag == pytest.approx(-0.3 * math.sqrt(15.0), rel=1e-9)
    assert im_axis.point.imag == pytest.approx(-1.2, abs=PRINTED_ONE_DECIMAL)
    # Quadrants 1, 4, 3 instead of 1, 2, 3: unstable ("typical of unstable control system").
    assert r.quadrants == (1, 4, 3)
    assert r.stable is False
    # Consistent with Hurwitz (Δ2 = 0.8·1.2 − 0.1·12 = −0.24 < 0) and with the roots, two of
    # which (0.148 ± 3.80j) are in the right half-plane.
    h = hurwitz(UNSTABLE_CUBIC)
    assert h.determinants[1] == pytest.approx(-0.24, abs=EXACT)
    assert h.stable is False
    assert r.unstable_roots == rhp_roots(UNSTABLE_CUBIC) == 2
