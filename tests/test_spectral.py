"""The spectral (Chebyshev collocation) method on its own: roots it returns are roots."""

import math

import numpy as np
import pytest
from scipy.special import lambertw

from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial
from ncs_testbed.margins.spectral import crosscheck, rightmost_roots


def test_scalar_dde_matches_lambert_w():
    # s + b e^{-sτ} = 0 has the roots s = W_k(−bτ)/τ (Lambert W, branch k); the principal
    # branch is the rightmost. Newton-polished, so agreement is at rounding level (1e-12).
    b, tau = 1.0, 1.2
    eq = QuasiPolynomial.from_ascending([0.0, 1.0], [b])
    roots = rightmost_roots(eq, tau, count=2)
    exact = lambertw(-b * tau, 0) / tau
    assert roots[0] == pytest.approx(complex(exact), rel=1e-12)
    assert roots[1] == pytest.approx(complex(exact).conjugate(), rel=1e-12)


def test_tau_zero_gives_polynomial_roots():
    eq = QuasiPolynomial.from_ascending([2.0, 3.0, 1.0], [0.0, 1.0])  # s² + 4s + 2
    np.testing.assert_allclose(
        np.sort(rightmost_roots(eq, 0.0).real), np.sort((-4 + np.array([-1, 1]) * math.sqrt(8)) / 2)
    )


def test_returned_values_are_roots():
    eq = QuasiPolynomial.from_descending([1.0, 28.583, 60.404, 0.0], [608.948, 2029.826])
    for tau in (0.001, 0.03, 0.2, 0.6):
        for s in rightmost_roots(eq, tau, count=4):
            scale = abs(eq.p(s)) + abs(eq.q(s) * np.exp(-s * tau))
            assert abs(eq(s, tau)) <= 1e-12 * scale


def test_crosscheck_rejects_a_wrong_margin():
    # A margin 1 % off is not confirmed: the root is not on the axis there.
    eq = QuasiPolynomial.from_descending([1.0, 28.583, 60.404, 0.0], [608.948, 2029.826])
    check = crosscheck(eq, 0.04713 * 1.01, 18.944)
    assert not check.confirms
    assert check.distance > 1e-3


def test_bad_delay():
    eq = QuasiPolynomial.from_ascending([1.0, 1.0], [0.5])
    with pytest.raises(MarginError):
        rightmost_roots(eq, -0.1)
    with pytest.raises(MarginError):
        rightmost_roots(eq, float("nan"))
    with pytest.raises(MarginError, match="nothing to cross-check"):
        crosscheck(eq, math.inf, math.nan)
