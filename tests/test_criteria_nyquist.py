"""The Nyquist criterion with the delay: Z against the direct method, closed forms and roots.

The reference is :func:`~ncs_testbed.margins.direct_method.delay_margin` (document 000's
method): its stability intervals and its crossings with their root tendencies, which give the
right-half-plane count at any delay as unstable_at_zero + 2·Σ RT over the crossings before it.
Z is an integer, so every comparison is exact.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dc_motor_sim.presets import get_motor
from ncs_testbed.margins.criteria.nyquist import (
    StabilityBoundaryError,
    nyquist,
    nyquist_curve,
    rhp_root_count,
)
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller, motor_plant
from ncs_testbed.margins.spectral import rightmost_roots


def motor_loop() -> DelayedLoop:
    return DelayedLoop(motor_plant(get_motor("ayasun")), controller(0.3, 1.0), label="motor PI")


def plant(den, num=(1.0,)) -> Rational:
    return Rational.from_descending(list(num), list(den))


def tendency_count(margin, tau: float) -> int:
    """Right-half-plane roots at delay τ from the direct method's crossings (document 000)."""
    return margin.unstable_at_zero + 2 * sum(
        c.root_tendency for c in margin.crossings if 0.0 < c.tau < tau
    )


def delays_avoiding_crossings(margin, count: int) -> list[float]:
    """``count`` delays over [0, tau_max], none within 1e-6 relative of a crossing delay."""
    grid = np.linspace(0.0, margin.tau_max, count)
    return [
        float(t)
        for t in grid
        if all(abs(c.tau - t) > 1e-6 * max(c.tau, 1e-12) for c in margin.crossings)
    ]


LOOPS = {
    "motor PI": motor_loop(),
    "2/(s+1)^2": DelayedLoop(plant([1.0, 2.0, 1.0]), controller(2.0)),
    "10/(s+1)^3 (unstable at T = 0)": DelayedLoop(plant([1.0, 3.0, 3.0, 1.0]), controller(10.0)),
    "2/(s-1) (open-loop unstable)": DelayedLoop(plant([1.0, -1.0]), controller(2.0)),
    "0.5/(s+1) (delay-independent)": DelayedLoop(plant([1.0, 1.0]), controller(0.5)),
    "K/s(s+1), K = 0.5": DelayedLoop(plant([1.0, 1.0, 0.0]), controller(0.5)),
    "K/(s+1)(s+5), K = 20": DelayedLoop(plant([1.0, 6.0, 5.0]), controller(20.0)),
}


@pytest.mark.parametrize("name", list(LOOPS))
def test_z_agrees_with_the_direct_method_over_many_delays(name):
    loop = LOOPS[name]
    margin = delay_margin(loop.equation())
    delays = delays_avoiding_crossings(margin, 41)
    assert len(delays) >= 35
    for t in delays:
        r = nyquist(loop.with_delay(t))
        assert (r.unstable_roots == 0) == margin.stable_at(t), (name, t)
        assert r.unstable_roots == tendency_count(margin, t), (name, t)
        assert r.encirclements == r.unstable_roots - r.rhp_poles


def test_motor_loop_margin_47_12_ms():
    # Document 000, §4.1: τ* = 47.12 ms for Kp = 0.3, Ki = 1.0 (printed to 0.01 ms).
    loop = motor_loop()
    margin = delay_margin(loop.equation())
    assert margin.tau_star == pytest.approx(0.04712, abs=5e-6)
    below = nyquist(loop.with_delay(margin.tau_star * (1 - 1e-4)))
    above = nyquist(loop.with_delay(margin.tau_star * (1 + 1e-4)))
    assert below.stable
    assert below.unstable_roots == 0
    assert above.unstable_roots == 2
    # The PI controller's integrator is a pole of L on the axis: indented, not in P₊.
    assert below.axis_poles == (0j,)
    assert below.rhp_poles == 0


def test_motor_loop_counts_agree_with_spectral_roots():
    # A second, independent algorithm: Chebyshev collocation of the delay equation
    # (ncs_testbed.margins.spectral), its rightmost roots Newton-polished. Delays kept short
    # enough (|s|·T ≲ 20 for the roots near the axis) for its default resolution.
    loop = motor_loop()
    for t in (0.02, 0.06, 0.2, 0.35):
        z = nyquist(loop.with_delay(t)).unstable_roots
        roots = rightmost_roots(loop.equation(), t, count=z + 4)
        assert z == int(np.sum(roots.real > 0.0)), t


def test_second_order_margin_is_pi_over_2_at_1_rad_s():
    # L = 2/(s+1)^2: |L(jω)| = 2/(1 + ω²) = 1 at ω = 1 rad/s, where ∠L = −2·atan(1) = −π/2, so
    # the phase margin π/2 is used up by ωT = π/2: τ* = π/2 s. At exactly that delay Δ(j) = 0.
    loop = LOOPS["2/(s+1)^2"]
    margin = delay_margin(loop.equation())
    assert margin.tau_star == pytest.approx(math.pi / 2, rel=1e-12)
    assert margin.omega_c == pytest.approx(1.0, rel=1e-12)
    assert nyquist(loop.with_delay(math.pi / 2 - 1e-3)).unstable_roots == 0
    assert nyquist(loop.with_delay(math.pi / 2 + 1e-3)).unstable_roots == 2
    with pytest.raises(StabilityBoundaryError, match="stability boundary") as info:
        nyquist(loop.with_delay(math.pi / 2))
    # The sample that triggers the error is within the tolerance of the root, so within 1e-6.
    assert info.value.omega == pytest.approx(1.0, rel=1e-6)


def test_unstable_at_zero_matches_the_polynomial_roots():
    # 10/(s+1)^3 at T = 0: (s+1)^3 + 10 has a pair in Re s > 0 (the critical gain is 8).
    loop = LOOPS["10/(s+1)^3 (unstable at T = 0)"]
    r = nyquist(loop)
    roots = np.roots(loop.characteristic_polynomial()[::-1])
    assert r.unstable_roots == int(np.sum(roots.real > 0)) == 2
    assert r.rhp_poles == 0
    assert r.encirclements == 2
    assert not r.stable


def test_open_loop_unstable_plant():
    # L = 2/(s − 1): P₊ = 1. At T = 0, 1 + L = (s + 1)/(s − 1): Z = 0 and L(jω) runs once
    # counter-clockwise round the circle |L + 1| = 1 (N = −1). With the delay, |L(jω)| = 1 at
    # ω = √3 with θ = arg(−Q/P) = π/3, so τ* = π/(3√3) s (document 000, eq. 14).
    loop = LOOPS["2/(s-1) (open-loop unstable)"]
    r0 = nyquist(loop)
    assert (r0.unstable_roots, r0.rhp_poles, r0.encirclements) == (0, 1, -1)
    tau_star = math.pi / (3.0 * math.sqrt(3.0))
    assert delay_margin(loop.equation()).tau_star == pytest.approx(tau_star, rel=1e-12)
    assert nyquist(loop.with_delay(0.999 * tau_star)).stable
    above = nyquist(loop.with_delay(1.001 * tau_star))
    assert (above.unstable_roots, above.encirclements) == (2, 1)


def test_delay_independent_loop_stays_stable():
    # |L(jω)| = 0.5/|1 + jω| < 1 for every ω: no root ever reaches the axis.
    loop = LOOPS["0.5/(s+1) (delay-independent)"]
    assert delay_margin(loop.equation()).classification == "delay-independent"
    for t in (0.0, 0.1, 1.0, 10.0, 100.0):
        assert nyquist(loop.with_delay(t)).unstable_roots == 0


@st.composite
def random_loop(draw):
    """A plant of degree 1–4 with poles in the left half-plane, real or complex, and a gain."""
    degree = draw(st.integers(1, 4))
    poles = []
    while len(poles) < degree:
        re = -(10.0 ** draw(st.floats(-1.5, 1.0)))
        if degree - len(poles) >= 2 and draw(st.booleans()):
            im = 10.0 ** draw(st.floats(-1.0, 1.0))
            poles += [complex(re, im), complex(re, -im)]
        else:
            poles.append(complex(re, 0.0))
    den = np.real(np.poly(poles))
    # |L(0)| = 10^u. Near u = 0 the crossing frequency tends to 0 and the crossing delays to
    # infinity (|L(0)| = 1 puts a root of W at ω = 0), which makes the analysed range absurdly
    # long: keep |L(0)| at least 2 % away from 1.
    u = draw(st.floats(-1.0, 1.5).filter(lambda x: abs(x) > 0.01))
    return DelayedLoop(plant(den.tolist()), controller(float(10.0**u * abs(den[-1]))))


@settings(max_examples=40, deadline=None)
@given(loop=random_loop(), fraction=st.floats(0.0, 1.0))
def test_random_loops_agree_with_the_direct_method(loop, fraction):
    # Plants with stable poles and positive gains; the closed loop may or may not be stable at
    # T = 0 (the count then starts from unstable_at_zero). T is drawn over the analysed range,
    # away from every crossing delay.
    margin = delay_margin(loop.equation())
    t = fraction * margin.tau_max
    assume(all(abs(c.tau - t) > 1e-6 * max(c.tau, 1e-12) for c in margin.crossings))
    r = nyquist(loop.with_delay(t))
    assert (r.unstable_roots == 0) == margin.stable_at(t)
    assert r.unstable_roots == tendency_count(margin, t)
    if t == 0.0:
        roots = np.roots(loop.characteristic_polynomial()[::-1])
        assert r.unstable_roots == int(np.sum(roots.real > 0))


def test_rhp_root_count_on_a_quasi_polynomial():
    # s + 1 + 2e^{−sT} (the equation of 2/(s+1)): |Q| = 2 > |P| at ω = 0, so the tail frequency
    # must lie beyond the root ω̄ = 3 of ω − (1 + 2), and the count is 0 below τ* and 2 above it.
    eq = QuasiPolynomial.from_ascending([1.0, 1.0], [2.0])
    margin = delay_margin(eq)
    below = rhp_root_count(eq, 0.5 * margin.tau_star)
    assert below.count == 0
    assert below.omega_tail > 3.0
    assert rhp_root_count(eq, 1.5 * margin.tau_star).count == 2
    # Δarg over [0, ∞) is (n/2 − Z)·π.
    assert below.phase_change == pytest.approx(0.5 * math.pi, abs=1e-9)


def test_root_at_the_origin_is_on_the_boundary():
    # Δ(0) = P(0) + Q(0) whatever the delay. The plant s/(s(s+1)), kept uncancelled, has
    # P(0) = Q(0) = 0, so s = 0 is a closed-loop root at every delay.
    loop = DelayedLoop(Rational([0.0, 1.0], [0.0, 1.0, 1.0]), controller(1.0), 0.2)
    with pytest.raises(StabilityBoundaryError) as info:
        nyquist(loop)
    assert info.value.omega == 0.0


def test_to_dict_is_strict_json():
    r = nyquist(motor_loop().with_delay(0.03))
    back = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert back["unstable_roots"] == 0
    assert back["axis_poles"] == [[0.0, 0.0]]
    assert back["units"]["delay"] == "s"


def test_curve_points():
    loop = motor_loop().with_delay(0.03)
    omega, values = nyquist_curve(loop, points=500)
    assert np.all(omega > 0)
    assert np.all(np.diff(omega) > 0)
    np.testing.assert_allclose(values, loop.frequency_response(omega), rtol=1e-15)
    # Where the curve can still reach −1 (|L| ≥ 0.05), ωT steps by at most 0.05 rad.
    big = np.abs(values[:-1]) >= 0.05
    assert np.max(np.diff(omega)[big] * loop.delay) <= 0.05 + 1e-12


def test_bad_input_is_refused():
    with pytest.raises(MarginError, match="DelayedLoop"):
        nyquist(motor_loop().equation())
    with pytest.raises(MarginError, match="not strictly proper"):
        nyquist(DelayedLoop(plant([1.0, 1.0]), controller(1.0, 0.0, 0.5), 0.1))
    with pytest.raises(MarginError, match="delay"):
        rhp_root_count(motor_loop().equation(), -1.0)
    with pytest.raises(MarginError, match="rtol"):
        nyquist(motor_loop(), rtol=0.0)
    with pytest.raises(MarginError, match="points"):
        nyquist_curve(motor_loop(), points=3)
    with pytest.raises(MarginError, match="DelayedLoop"):
        nyquist_curve("loop")
