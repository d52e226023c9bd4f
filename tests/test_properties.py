"""Property tests: three independent methods agree on random stable plants (hypothesis).

Plants of order 2–4 with poles in the left half-plane, under PI and PID control, and P control
with a loop gain below one (delay-independent by construction). For every delay-dependent case:
- the direct method's τ* (W polynomial, eq. 11–18 of document 000),
- the spectral method (a root within 1e-8 of jω_c at τ*, real part changing sign at τ*(1 ∓ 1e-4)),
- the frequency-domain min PM/ω_gc (crossovers bracketed on |L(jω)|, never forming W)
agree. 1e-8 relative between the direct and frequency methods: both are polished to rounding
level, and brentq stops at xtol 1e-14, so 1e-8 leaves six orders of margin and still catches
any wrong branch (which is off by a whole period).
"""

import math
import os

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.frequency import frequency_margins
from ncs_testbed.margins.quasipoly import QuasiPolynomial
from ncs_testbed.margins.spectral import crosscheck, rightmost_roots

SETTINGS = settings(
    max_examples=int(os.environ.get("NCS_HYPOTHESIS_EXAMPLES", "40")),
    deadline=None,
    suppress_health_check=[HealthCheck.filter_too_much],
)

pole = st.floats(min_value=0.2, max_value=20.0)


@st.composite
def plant_denominator(draw) -> np.ndarray:
    """Ascending coefficients of a Hurwitz polynomial of degree 2–4 (real or complex poles)."""
    order = draw(st.integers(min_value=2, max_value=4))
    poly = np.array([1.0])
    remaining = order
    while remaining > 0:
        if remaining >= 2 and draw(st.booleans()):
            sigma, omega = draw(pole), draw(st.floats(min_value=0.1, max_value=20.0))
            factor = np.array([sigma * sigma + omega * omega, 2 * sigma, 1.0])
            remaining -= 2
        else:
            factor = np.array([draw(pole), 1.0])
            remaining -= 1
        poly = np.convolve(poly, factor)
    return poly


def stable_at_zero(eq: QuasiPolynomial) -> bool:
    return bool(np.all(eq.delay_free_roots().real < -1e-6))


def check_agreement(eq: QuasiPolynomial) -> None:
    r = delay_margin(eq)
    assert r.classification == "delay-dependent"
    check = crosscheck(eq, r.tau_star, r.omega_c)
    assert check.distance <= 1e-8 * max(1.0, r.omega_c)
    assert check.real_below < 0.0 < check.real_above
    freq = frequency_margins(eq)
    assert math.isclose(freq.delay_margin, r.tau_star, rel_tol=1e-8)


@SETTINGS
@given(
    den=plant_denominator(),
    gain=st.floats(0.5, 50.0),
    kp=st.floats(0.05, 3.0),
    ki=st.floats(0.05, 3.0),
)
def test_pi_methods_agree(den, gain, kp, ki):
    # P = s·D(s), Q = g·(Kp s + Ki): PI control of g/D(s).
    eq = QuasiPolynomial.from_ascending(np.convolve([0.0, 1.0], den), gain * np.array([ki, kp]))
    assume(stable_at_zero(eq))
    check_agreement(eq)


@SETTINGS
@given(
    den=plant_denominator(),
    gain=st.floats(0.5, 50.0),
    kp=st.floats(0.05, 3.0),
    ki=st.floats(0.05, 3.0),
    kd=st.floats(0.001, 0.3),
)
def test_pid_methods_agree(den, gain, kp, ki, kd):
    # P = s·D(s) (degree ≥ 3), Q = g·(Kd s² + Kp s + Ki) (degree 2): still retarded.
    eq = QuasiPolynomial.from_ascending(np.convolve([0.0, 1.0], den), gain * np.array([ki, kp, kd]))
    assume(stable_at_zero(eq))
    check_agreement(eq)


@SETTINGS
@given(poles=st.lists(pole, min_size=2, max_size=4), fraction=st.floats(0.05, 0.95))
def test_small_gain_is_delay_independent(poles, fraction):
    # P control of g/∏(s + p_i), real poles: |L(jω)| falls monotonically from L(0) = g/∏p_i.
    # With L(0) < 1 no root can ever reach the axis: delay-independent stable.
    den = np.array([1.0])
    for p in poles:
        den = np.convolve(den, [p, 1.0])
    gain = fraction * float(np.prod(poles))
    eq = QuasiPolynomial.from_ascending(den, [gain])
    r = delay_margin(eq)
    assert r.classification == "delay-independent"
    assert r.tau_star == math.inf
    assert frequency_margins(eq).delay_margin == math.inf
    # And the spectral method finds the rightmost root in the left half-plane at any delay.
    for tau in (0.1, 1.0, 10.0):
        assert rightmost_roots(eq, tau, count=1, nodes=40)[0].real < 0.0
