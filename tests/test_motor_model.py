"""Tests of the DC motor model (doc 000, Ayasun 2013, eqs. 1-2 and §4.1).

Tolerances: float64 has eps ≈ 2.2e-16.  Closed-form quantities made of a
handful of multiplications are checked to 1e-12 relative (a few hundred eps),
quantities going through ``expm`` or a linear solve to 1e-12..1e-10 relative,
and values printed in a paper to the half-unit of their last printed digit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from dc_motor_sim import AYASUN_2013, DCMotorParams, MotorParameterError, zoh_discretize

# Constants of doc 000 §4.1 with the B misprint corrected (47.3e-6, see model.py).
J, LA, RA, B, K, KA = 42.6e-6, 0.170, 4.67, 47.3e-6, 14.7e-3, 14.7e-3


def _tf_value(num: np.ndarray, den: np.ndarray, s: complex) -> complex:
    """Evaluate num(s)/den(s) for coefficient arrays in descending powers."""
    return complex(np.polyval(num, s) / np.polyval(den, s))


def _ss_value(a: np.ndarray, b: np.ndarray, c: np.ndarray, s: complex) -> complex:
    """Evaluate C·(sI − A)⁻¹·B."""
    n = a.shape[0]
    return complex((c @ np.linalg.solve(s * np.eye(n) - a, b))[0, 0])


# ---------------------------------------------------------------- Ayasun constants


def test_ayasun_constants_are_those_of_section_4_1() -> None:
    # Doc 000 §4.1 lists J, La, Ra, K, Ka; B is the corrected 47.3e-6.  Exact
    # float equality: the dataclass only stores float(value).
    assert (AYASUN_2013.J, AYASUN_2013.La, AYASUN_2013.Ra) == (J, LA, RA)
    assert (AYASUN_2013.B, AYASUN_2013.K, AYASUN_2013.Ka) == (B, K, KA)


def test_ayasun_p2_coefficient() -> None:
    # p2 = Ra/La + B/J = 4.67/0.170 + 47.3e-6/42.6e-6
    #    = 27.470588235 + 1.110328638 = 28.580916874   (doc 000 eq. 7)
    # The paper prints 28.583 (Step 1 of §4.1): 2.1e-3 above the value of its
    # listed constants, i.e. it was not computed from B = 47.3e-6 exactly.
    # Tolerance 1e-4 relative: the hand value is rounded to 9 digits.
    _, den = AYASUN_2013.transfer_function()
    assert den[1] == pytest.approx(28.580917, rel=1e-4)
    assert den[1] == pytest.approx(28.580916874, rel=1e-9)
    assert 28.583 - den[1] == pytest.approx(2.083e-3, abs=1e-6)


def test_ayasun_p1_coefficient() -> None:
    # p1 = (Ra·B + K·Ka)/(J·La) = (2.20891e-4 + 2.16090e-4)/7.242e-6 = 60.33982
    # (doc 000 eq. 7).  The paper prints 60.404; the source documents' notes confirm that the
    # listed constants give 60.340.  Tolerance: half a unit of the 3rd decimal.
    _, den = AYASUN_2013.transfer_function()
    assert den[2] == pytest.approx(60.340, abs=5e-4)
    assert den[2] != pytest.approx(60.404, abs=5e-3)


def test_ayasun_plant_gain_matches_q0() -> None:
    # K/(J·La) = 14.7e-3/(42.6e-6·0.170) = 2029.826015; doc 000 §4.1 Step 1
    # prints q0 = K·Ki/(J·La) = 2029.826 at Ki = 1 and q1 = 608.948 at Kp = 0.3.
    # Tolerance 1e-3 absolute: the paper prints three decimals.
    num, den = AYASUN_2013.transfer_function()
    assert den[0] == 1.0  # monic, exactly
    assert num.shape == (1,)
    assert num[0] == pytest.approx(2029.826, abs=1e-3)
    assert 0.3 * num[0] == pytest.approx(608.948, abs=1e-3)


def test_printed_b_misprint_would_give_a_different_p2() -> None:
    # With the printed B = 47.3e-3, p2 = 27.4706 + 47.3e-3/42.6e-6 = 1137.80,
    # nowhere near the paper's own 28.583: the printed exponent is a misprint.
    # Tolerance 0.05 absolute on a hand value rounded to 2 decimals.
    misprinted = DCMotorParams(J=J, La=LA, Ra=RA, B=47.3e-3, K=K, Ka=KA)
    _, den = misprinted.transfer_function()
    assert den[1] == pytest.approx(1137.8, abs=0.05)
    assert abs(den[1] - 28.583) > 1000.0


def test_paper_coefficients_correspond_to_b_47_4e_6() -> None:
    # Observation (not a requirement): B = 47.4e-6 reproduces every printed
    # digit of Step 1, p2 = 28.583, p1 = 60.404, and the τ = 0 closed-loop roots
    # -12.547 ± j20.600, -3.489 (Kp = 0.3, Ki = 1) of doc 000 §4.1.  So the
    # paper probably computed with 47.4e-6; we keep the listed 47.3e-6.
    # Tolerances: half a unit of the last printed digit.
    alt = DCMotorParams(J=J, La=LA, Ra=RA, B=47.4e-6, K=K, Ka=KA)
    num, den = alt.transfer_function()
    assert den[1] == pytest.approx(28.583, abs=5e-4)
    assert den[2] == pytest.approx(60.404, abs=5e-4)
    closed_loop = np.array([1.0, den[1], den[2] + 0.3 * num[0], 1.0 * num[0]])
    roots = sorted(np.roots(closed_loop), key=lambda z: (z.real, z.imag))
    assert roots[0] == pytest.approx(complex(-12.547, -20.600), abs=1e-3)
    assert roots[1] == pytest.approx(complex(-12.547, 20.600), abs=1e-3)
    assert roots[2] == pytest.approx(-3.489, abs=1e-3)


# ---------------------------------------------------------------- model forms

S_POINTS = [0.0, 1.0, 10j, -3.0 + 7j, 100.0 + 1000j, 1e-3j]
# sI − A is singular at s = 0 once the integrating θ state is added.
SS_CASES = [(s, False) for s in S_POINTS] + [(s, True) for s in S_POINTS if s != 0.0]


@pytest.mark.parametrize(("s", "with_position"), SS_CASES)
def test_state_space_matches_transfer_function(s: complex, with_position: bool) -> None:
    # C(sI−A)⁻¹B must equal G(s) of eq. (2); the θ state is unobservable from
    # ω so it must not change the transfer function.  1e-12 relative: both are
    # a few dozen flops, and the (ω, i_a) block that alone determines ω has
    # cond(sI − A) ≤ 2e3 at these points (θ is a pure integrator fed by ω).
    ss = AYASUN_2013.state_space(with_position=with_position)
    num, den = AYASUN_2013.transfer_function()
    assert _ss_value(ss.A, ss.B, ss.C, s) == pytest.approx(_tf_value(num, den, s), rel=1e-12)


def test_state_space_shapes_and_position_row() -> None:
    ss2 = AYASUN_2013.state_space()
    ss3 = AYASUN_2013.state_space(with_position=True)
    assert [m.shape for m in ss2] == [(2, 2), (2, 1), (2, 1), (1, 2)]
    assert [m.shape for m in ss3] == [(3, 3), (3, 1), (3, 1), (1, 3)]
    # dθ/dt = ω exactly, and the first two states are unchanged by adding θ.
    np.testing.assert_array_equal(ss3.A[2], [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(ss3.A[:2, :2], ss2.A)
    # Load torque opposes the motion: −1/J on dω/dt, nothing on di_a/dt (eq. 1).
    np.testing.assert_array_equal(ss2.E[:, 0], [-1.0 / J, 0.0])


def test_steady_state_and_dc_gain() -> None:
    # ω_ss = (K·u − Ra·T_l)/(Ra·B + K·Ka) and i_ss = (B·u + Ka·T_l)/(Ra·B + K·Ka)
    # from setting eq. (1)'s derivatives to zero.  Check that A·x + B·u + E·T_l
    # vanishes (residual relative to the largest term, 1e-12) and that
    # dc_gain = G(0) = num/den[-1] (independent formula, 1e-12 relative).
    u, t_l = 12.0, 2e-3
    omega, current = AYASUN_2013.steady_state(u, t_l)
    ss = AYASUN_2013.state_space()
    x = np.array([[omega], [current]])
    terms = np.hstack([ss.A * x.T, ss.B * u, ss.E * t_l])
    residual = terms.sum(axis=1)
    assert np.all(np.abs(residual) <= 1e-12 * np.abs(terms).max(axis=1))
    num, den = AYASUN_2013.transfer_function()
    assert AYASUN_2013.dc_gain() == pytest.approx(num[0] / den[-1], rel=1e-12)
    assert AYASUN_2013.steady_state(1.0)[0] == pytest.approx(AYASUN_2013.dc_gain(), rel=1e-12)


# ---------------------------------------------------------------- ZOH


def _ayasun_ab() -> tuple[np.ndarray, np.ndarray]:
    """A and [B, E] (voltage and load torque) of the Ayasun motor."""
    ss = AYASUN_2013.state_space()
    return ss.A, np.hstack([ss.B, ss.E])


@pytest.mark.parametrize("h", [1e-6, 1e-3, 0.0123, 0.5, 3.0])
def test_zoh_matches_scipy_cont2discrete(h: float) -> None:
    # scipy's ZOH is the same augmented-expm construction; 1e-12 relative to
    # the matrix norm leaves room for different expm scaling paths.
    a, b = _ayasun_ab()
    c = np.eye(2)
    d = np.zeros((2, 2))
    phi_ref, gamma_ref, *_ = scipy.signal.cont2discrete((a, b, c, d), h, method="zoh")
    phi, gamma = zoh_discretize(a, b, h)
    np.testing.assert_allclose(phi, phi_ref, rtol=1e-12, atol=1e-12 * np.abs(phi_ref).max())
    np.testing.assert_allclose(gamma, gamma_ref, rtol=1e-12, atol=1e-12 * np.abs(gamma_ref).max())


@pytest.mark.parametrize(("h1", "h2"), [(1e-3, 2e-3), (0.0173, 0.25), (1e-7, 0.04713)])
def test_zoh_semigroup_composition(h1: float, h2: float) -> None:
    # Φ(h1+h2) = Φ(h2)Φ(h1) and Γ(h1+h2) = Φ(h2)Γ(h1) + Γ(h2): exactness of the
    # discretization over irregular intervals.  1e-12 relative to the matrix
    # norm: each side is an expm plus one product, errors of a few eps·‖Ah‖.
    a, b = _ayasun_ab()
    phi1, gamma1 = zoh_discretize(a, b, h1)
    phi2, gamma2 = zoh_discretize(a, b, h2)
    phi12, gamma12 = zoh_discretize(a, b, h1 + h2)
    np.testing.assert_allclose(phi12, phi2 @ phi1, rtol=0, atol=1e-12 * np.abs(phi12).max())
    # Column by column: the voltage and torque columns differ in scale by 1e4.
    for col in range(gamma12.shape[1]):
        expected = phi2 @ gamma1[:, col] + gamma2[:, col]
        scale = np.abs(gamma12[:, col]).max()
        np.testing.assert_allclose(gamma12[:, col], expected, rtol=0, atol=1e-12 * scale)


def _analytic_step_speed(t: np.ndarray, voltage: float) -> np.ndarray:
    """ω(t) for a voltage step from rest: k/(ab)·[1 + (b·e^{at} − a·e^{bt})/(a − b)].

    With G(s) = k/((s − a)(s − b)), a ≠ b real (the Ayasun poles are real:
    p2² − 4·p1 = 575.5 > 0).
    """
    num, den = AYASUN_2013.transfer_function()
    p2, p1 = den[1], den[2]
    disc = math.sqrt(p2 * p2 - 4.0 * p1)
    a, b = (-p2 + disc) / 2.0, (-p2 - disc) / 2.0
    k = num[0]
    return voltage * k / (a * b) * (1.0 + (b * np.exp(a * t) - a * np.exp(b * t)) / (a - b))


def test_repeated_zoh_steps_match_analytic_step_response() -> None:
    # 4000 steps of 1 ms: 4 s, ≈ 9.2 time constants of the slow pole at
    # −2.295 1/s.  Rounding accumulates
    # roughly linearly, ~N·eps ≈ 5e-13; 1e-10 relative to the final speed is
    # a comfortable bound that still catches any O(h) integration error.
    a, b = _ayasun_ab()
    h, n, u = 1e-3, 4000, 12.0
    phi, gamma = zoh_discretize(a, b, h)
    x = np.zeros(2)
    speeds = [0.0]
    for _ in range(n):
        x = phi @ x + gamma @ np.array([u, 0.0])
        speeds.append(x[0])
    t = h * np.arange(n + 1)
    expected = _analytic_step_speed(t, u)
    np.testing.assert_allclose(speeds, expected, rtol=0, atol=1e-10 * expected[-1])
    # Second code path: scipy.signal.lsim on the same plant, whose interpolation
    # is exact for a constant input; same tolerance.
    _, y_lsim, _ = scipy.signal.lsim(
        (a, b[:, :1], np.array([[1.0, 0.0]]), 0.0), u * np.ones_like(t), t
    )
    np.testing.assert_allclose(speeds, y_lsim, rtol=0, atol=1e-10 * expected[-1])
    # And it settles to dc_gain·u: after 9.2 slow time constants the residual
    # is ≈ 1.1·e^-9.2 ≈ 1.1e-4 relative, so 2e-4 relative.
    assert speeds[-1] == pytest.approx(AYASUN_2013.dc_gain() * u, rel=2e-4)


def test_irregular_zoh_steps_match_analytic_step_response() -> None:
    # The ROS node integrates between events at irregular times; exactness
    # means the result depends only on the instants, not on the spacing.
    # 500 random intervals in [0, 4 ms]; same 1e-10 tolerance as above.
    rng = np.random.default_rng(20130322)
    a, b = _ayasun_ab()
    u = 5.0
    steps = rng.uniform(0.0, 4e-3, size=500)
    x = np.zeros(2)
    speeds = []
    for h in steps:
        phi, gamma = zoh_discretize(a, b[:, 0], float(h))
        x = phi @ x + gamma * u
        speeds.append(x[0])
    expected = _analytic_step_speed(np.cumsum(steps), u)
    np.testing.assert_allclose(speeds, expected, rtol=0, atol=1e-10 * abs(expected).max())


def test_zoh_load_torque_column_gives_speed_drop() -> None:
    # Holding u and T_l for a long time converges to steady_state(u, T_l):
    # with 20 s (≈ 46 time constants of the slow pole) the transient is < e^-45.
    # 1e-9 relative: expm of a matrix with ‖A·h‖ ≈ 3e3 loses a few digits.
    a, b = _ayasun_ab()
    u, t_l = 10.0, 1e-3
    _, gamma = zoh_discretize(a, b, 20.0)
    x = gamma @ np.array([u, t_l])
    omega, current = AYASUN_2013.steady_state(u, t_l)
    np.testing.assert_allclose(x, [omega, current], rtol=1e-9)
    assert omega < AYASUN_2013.steady_state(u)[0]


def test_zoh_zero_interval_is_identity() -> None:
    a, b = _ayasun_ab()
    phi, gamma = zoh_discretize(a, b, 0.0)
    np.testing.assert_array_equal(phi, np.eye(2))
    np.testing.assert_array_equal(gamma, np.zeros((2, 2)))
    # A 1-D b keeps its shape.
    _, gamma_1d = zoh_discretize(a, b[:, 0], 1e-3)
    assert gamma_1d.shape == (2,)


@pytest.mark.parametrize("h", [-1e-9, math.nan, math.inf, True, "0.1"])
def test_zoh_rejects_bad_interval(h: object) -> None:
    a, b = _ayasun_ab()
    with pytest.raises(MotorParameterError, match=r"^h \(interval, s\)"):
        zoh_discretize(a, b, h)  # type: ignore[arg-type]


def test_zoh_rejects_bad_shapes() -> None:
    a, b = _ayasun_ab()
    with pytest.raises(MotorParameterError, match="square"):
        zoh_discretize(a[:1], b, 1e-3)
    with pytest.raises(MotorParameterError, match="rows"):
        zoh_discretize(a, np.ones((3, 1)), 1e-3)


# ---------------------------------------------------------------- validation

GOOD = {"J": J, "La": LA, "Ra": RA, "B": B, "K": K, "Ka": KA}


@pytest.mark.parametrize(
    ("field", "value", "pattern"),
    [
        ("J", math.nan, r"J \(rotor inertia, kg·m²\) must be finite, got nan"),
        ("J", -1.0, r"J \(rotor inertia, kg·m²\) must be > 0, got -1\.0"),
        ("J", 0.0, r"J \(rotor inertia, kg·m²\) must be > 0, got 0\.0"),
        ("La", math.inf, r"La \(armature inductance, H\) must be finite"),
        ("Ra", 0.0, r"Ra \(armature resistance, Ω\) must be > 0, got 0\.0"),
        ("B", -1e-9, r"B \(viscous friction, N·m·s/rad\) must be >= 0, got -1e-09"),
        ("K", -math.inf, r"K \(torque constant, N·m/A\) must be finite"),
        ("Ka", 0, r"Ka \(back-EMF constant, V·s/rad\) must be > 0, got 0\.0"),
        ("K", True, r"K \(torque constant, N·m/A\) must be a real number, got True of type bool"),
        ("Ra", "4.67", r"Ra \(armature resistance, Ω\) must be a real number, got '4\.67'"),
        ("J", None, r"J \(rotor inertia, kg·m²\) must be a real number, got None"),
        ("La", 1 + 0j, r"La \(armature inductance, H\) must be a real number"),
    ],
)
def test_invalid_parameters_are_refused(field: str, value: object, pattern: str) -> None:
    kwargs = {**GOOD, field: value}
    with pytest.raises(MotorParameterError, match=pattern) as info:
        DCMotorParams(**kwargs)  # type: ignore[arg-type]
    assert isinstance(info.value, ValueError)


def test_zero_friction_is_allowed_and_numbers_are_normalised() -> None:
    params = DCMotorParams(J=1, La=np.float32(0.5), Ra=np.int64(2), B=0, K=1, Ka=1)
    assert params.B == 0.0
    assert all(type(v) is float for v in (params.J, params.La, params.Ra, params.B))


def test_steady_state_rejects_nan_voltage() -> None:
    with pytest.raises(MotorParameterError, match=r"voltage \(V\) must be finite"):
        AYASUN_2013.steady_state(math.nan)


# ---------------------------------------------------------------- properties

_positive = st.floats(min_value=1e-4, max_value=1e3, allow_nan=False, allow_infinity=False)
_friction = st.one_of(st.just(0.0), _positive)


@settings(max_examples=300, deadline=None)
@given(j=_positive, la=_positive, ra=_positive, b=_friction, k=_positive, ka=_positive)
def test_any_valid_motor_is_hurwitz_with_expected_dc_gain(
    j: float, la: float, ra: float, b: float, k: float, ka: float
) -> None:
    params = DCMotorParams(J=j, La=la, Ra=ra, B=b, K=k, Ka=ka)
    a = params.state_space().A
    # Hurwitz criterion for a 2nd-order polynomial s² + a1·s + a0 (doc 003,
    # Hurwitz Example 2): stable iff a1 > 0 and a0 > 0.  For a 2×2 matrix
    # a1 = −trace(A), a0 = det(A).  Computed from the entries (a sum of two
    # positive terms each), not from eigenvalues, whose small member is
    # ill-conditioned for very stiff motors.
    a1 = -(a[0, 0] + a[1, 1])
    a0 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    assert a1 > 0.0
    assert a0 > 0.0
    # Same polynomial as the transfer function's denominator (1e-12 relative).
    _, den = params.transfer_function()
    np.testing.assert_allclose(den, [1.0, a1, a0], rtol=1e-12)
    # Eigenvalue check where it is well conditioned: the smaller root is about
    # a0/a1 and eigvals' absolute error is about eps·a1, so require a0/a1² to
    # be well above eps (1e-10, a 10⁶ margin).
    if a0 / a1**2 > 1e-10:
        assert np.linalg.eigvals(a).real.max() < 0.0
    # dc_gain = K/(Ra·B + K·Ka) (eq. 2 at s = 0); 1e-12 relative, a few flops.
    assert params.dc_gain() == pytest.approx(k / (ra * b + k * ka), rel=1e-12)
    assert params.steady_state(1.0)[0] == pytest.approx(params.dc_gain(), rel=1e-12)
