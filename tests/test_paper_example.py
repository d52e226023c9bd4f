"""The worked example of document 000 §4.1 (Kp = 0.3, Ki = 1.0), Steps 1–4, to the printed digit.

Each tolerance is half a unit of the last printed digit: the paper rounds, so a correct value
lies within that distance of the printed one.
"""

import numpy as np
import pytest

from dc_motor_sim.model import AYASUN_2013
from ncs_testbed.margins.characteristic import loop_equation, paper_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.spectral import crosscheck


@pytest.fixture(scope="module")
def printed():
    """The margin of the equation exactly as printed in Step 1."""
    return delay_margin(paper_equation(0.3, 1.0))


def test_step1_printed_coefficients():
    # Step 1: (s^3 + 28.583 s^2 + 60.404 s) + (608.948 s + 2029.826) e^{-sτ}
    eq = paper_equation(0.3, 1.0)
    np.testing.assert_allclose(eq.p.coef, [0.0, 60.404, 28.583, 1.0], rtol=0, atol=5e-4)
    np.testing.assert_allclose(eq.q.coef, [2029.826, 608.948], rtol=0, atol=5e-4)


def test_step1_delay_free_roots(printed):
    # Step 1: s_{1,2} = −12.547 ± j20.600, s_3 = −3.489 (three decimals → 5e-4).
    expected = np.sort_complex([-12.547 + 20.600j, -12.547 - 20.600j, -3.489])
    np.testing.assert_allclose(printed.delay_free_roots, expected, rtol=0, atol=5e-4)
    assert printed.unstable_at_zero == 0


def test_step2_w_polynomial(printed):
    # Step 2: W = ω^6 + 696.2 ω^4 − 3.672e5 ω^2 − 4.120e6 (four significant digits).
    t0, t2, t4, t6 = printed.w_coefficients
    assert t6 == 1.0
    assert t4 == pytest.approx(696.2, abs=0.05)
    assert t2 == pytest.approx(-3.672e5, abs=50)
    assert t0 == pytest.approx(-4.120e6, abs=500)


def test_step2_single_positive_root(printed):
    # "This polynomial has only 1 positive real root, ω_c = 18.944 rad/s."
    assert len(printed.frequencies) == 1
    assert printed.frequencies[0].omega == pytest.approx(18.944, abs=5e-4)


def test_step3_delay_margin(printed):
    # Step 3: τ* = 0.04713 s (five decimals → 5e-6).
    assert printed.classification == "delay-dependent"
    assert printed.tau_star == pytest.approx(0.04713, abs=5e-6)
    assert printed.omega_c == pytest.approx(18.944, abs=5e-4)


def test_step4_root_tendency(printed):
    # Step 4: RT = +1, the pair crosses into the right half-plane at ±j18.944.
    assert printed.root_tendency == +1
    assert all(c.root_tendency == +1 for c in printed.crossings)


def test_crosschecked_by_spectral_method(printed):
    # At τ* the rightmost pair is within 1e-8 of ±jω_c, and its real part changes
    # sign between τ*(1 ∓ 1e-4).
    check = crosscheck(printed.equation, printed.tau_star, printed.omega_c)
    assert check.distance <= 1e-8
    assert check.real_below < 0.0 < check.real_above
    assert check.confirms


def test_physical_constants_close_to_printed():
    # The listed constants (with B = 47.3e-6) give p1 = 60.340 instead of the printed 60.404,
    # so τ* moves a little: 0.047123 s against the printed 0.04713 (it rounds to 0.04712).
    result = delay_margin(loop_equation(AYASUN_2013, 0.3, 1.0))
    assert result.classification == "delay-dependent"
    assert result.tau_star == pytest.approx(0.04713, rel=5e-4)
    assert result.tau_star != pytest.approx(0.04713, abs=5e-6)


def test_simulated_onset_is_above_the_margin(printed):
    # Document 000 §4.2: the Simulink loop was marginally stable at 0.04726 s, 0.2758 % above τ*.
    assert (0.04726 - printed.tau_star) / printed.tau_star == pytest.approx(0.002758, abs=2e-4)
    assert not printed.stable_at(0.04726)
    assert printed.stable_at(0.046)  # Fig. 5: stable at τ = 0.046 s
    assert not printed.stable_at(0.048)  # Fig. 6: growing oscillations at τ = 0.048 s
