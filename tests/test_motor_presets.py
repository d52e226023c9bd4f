"""Tests of the motor presets (doc 003 Table 3.1 and eqs. 3.13-3.26; doc 000 §4.1).

Tolerances: the derived constants are a few float64 operations each, so values
recomputed by hand from the equations agree to 1e-9 relative with a wide
margin (the actual error is ~1e-15); transfer-function and state-space
identities are held to 1e-12 relative.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dc_motor_sim import (
    AYASUN_2013,
    LAB_MOTOR_TABLE,
    MOTOR_PRESETS,
    RECOMMENDED_ALPHA_RANGE,
    LabMotorNameplate,
    MotorParameterError,
    SeparatelyExcitedMotor,
    derive_lab_motor,
    get_lab_motor,
    get_motor,
)

# Table 3.1 of doc 003, transcribed a second time, independently of presets.py:
# variant, type, P_rated kW, n_r rpm, I_load A, R_A + R_AP Ω, J kg·m², Φ mWb, 2p.
TABLE_3_1 = [
    (1, "P42", 1.5, 750, 9.75, 2.92, 0.18, 5.1, 4),
    (2, "P42", 2.2, 1000, 13.3, 1.75, 0.18, 5.2, 4),
    (3, "P42", 4.5, 1500, 25.4, 0.78, 0.18, 5.1, 4),
    (4, "P52", 3.2, 750, 19.0, 1.078, 0.40, 7.7, 4),
    (5, "P52", 4.5, 1000, 25.2, 0.632, 0.40, 7.9, 4),
    (6, "P52", 8.0, 1500, 43.5, 0.259, 0.40, 8.2, 4),
    (7, "P62", 6.0, 750, 33.5, 0.531, 0.65, 10.5, 4),
    (8, "P62", 8.0, 1000, 43.0, 0.328, 0.65, 10.7, 4),
    (9, "P62", 14.0, 1500, 73.5, 0.1275, 0.65, 11.1, 4),
    (10, "P71", 7.0, 750, 42.0, 0.546, 1.4, 9.2, 4),
    (11, "P71", 10.0, 1000, 63.0, 0.300, 1.4, 9.7, 4),
    (12, "P71", 19.0, 1500, 103.0, 0.1235, 1.4, 10.1, 4),
]
VARIANTS = [row[0] for row in TABLE_3_1]


def test_table_3_1_transcription() -> None:
    # Exact equality: both sides are the same decimal literals.
    assert len(LAB_MOTOR_TABLE) == 12
    for plate, row in zip(LAB_MOTOR_TABLE, TABLE_3_1, strict=True):
        got = (
            plate.variant,
            plate.motor_type,
            plate.p_rated_kw,
            plate.n_rated_rpm,
            plate.i_load_a,
            plate.r_armature_ohm,
            plate.inertia,
            plate.flux_mwb,
            plate.two_p,
        )
        assert got == row


def test_preset_names() -> None:
    assert list(MOTOR_PRESETS) == ["ayasun", *(f"lab-{v}" for v in range(1, 13))]
    assert get_motor("ayasun") is AYASUN_2013


# ---------------------------------------------------------------- lab-1 by hand

# Lab-1 (P42, 750 rpm, I_load = 9.75 A, R_AΣ = 2.92 Ω, J = 0.18 kg·m², 2p = 4),
# U = 220 V, α = 2.5:
#   ω_load    = π·750/30 = 25π                                = 78.539816340 rad/s  (3.18)
#   I·R       = 9.75·2.92 = 28.47 V
#   KΦ        = (220 − 28.47)/(25π) = 191.53/(25π) = 7.6612/π = 2.438635700 V·s/rad (3.20)
#   ω_no-load = 220/KΦ = 220π/7.6612                          = 90.214376833 rad/s  (3.19)
#   Δω        = 28.47/KΦ = 28.47π/7.6612                      = 11.674560493 rad/s  (3.21)
#   L_A       = 2.5·220/(4·750·9.75) = 550/29250 = 11/585     = 0.018803419 H       (3.22)
#   T_A       = L_A/2.92 = 11/(585·2.92)                      = 0.006439527 s       (3.23)
#   T_M       = 0.18·2.92/KΦ² = 0.5256π²/7.6612²              = 0.088381527 s       (3.24)
#   k_M       = 1/KΦ = π/7.6612                               = 0.410065349 rad/(V·s) (3.25)
#   k_S       = 2.92/KΦ² = 2.92π²/7.6612²                     = 0.491008485         (3.26)
#   T         = sqrt(T_A·T_M)                                 = 0.023856555 s
#   ξ         = T_M/(2T)                                      = 1.852353079
#   M_rated   = KΦ·I_load = 7.6612·9.75/π                     = 23.776698075 N·m
_KPHI_1 = 7.6612 / math.pi
LAB1_EXPECTED = {
    "omega_load": 25.0 * math.pi,
    "k_phi": _KPHI_1,
    "omega_no_load": 220.0 / _KPHI_1,
    "delta_omega": 28.47 / _KPHI_1,
    "L_A": 11.0 / 585.0,
    "T_A": 11.0 / (585.0 * 2.92),
    "T_M": 0.5256 / _KPHI_1**2,
    "k_M": math.pi / 7.6612,
    "k_S": 2.92 / _KPHI_1**2,
    "T": math.sqrt(11.0 / (585.0 * 2.92) * 0.5256 / _KPHI_1**2),
    "xi": 0.5256 / _KPHI_1**2 / (2.0 * math.sqrt(11.0 / (585.0 * 2.92) * 0.5256 / _KPHI_1**2)),
}
# The same values rounded to 9 significant digits (as a reader would check them).
LAB1_ROUNDED = {
    "omega_load": 78.5398163,
    "k_phi": 2.43863570,
    "omega_no_load": 90.2143768,
    "delta_omega": 11.6745605,
    "L_A": 0.0188034188,
    "T_A": 0.00643952699,
    "T_M": 0.0883815272,
    "k_M": 0.410065349,
    "k_S": 0.491008485,
    "T": 0.0238565553,
    "xi": 1.85235308,
}


@pytest.mark.parametrize("quantity", sorted(LAB1_EXPECTED))
def test_lab1_derived_quantities(quantity: str) -> None:
    motor = get_lab_motor(1)
    value = getattr(motor, quantity)
    # 1e-9 relative against the closed forms above (see module docstring) ...
    assert value == pytest.approx(LAB1_EXPECTED[quantity], rel=1e-9)
    # ... and 1e-8 relative against the 9-significant-digit decimals (rounding
    # error ≤ 5e-9 relative).
    assert value == pytest.approx(LAB1_ROUNDED[quantity], rel=1e-8)


def test_lab1_rated_load_torque() -> None:
    # M_rated = KΦ·I_load = 7.6612·9.75/π = 23.7766981 N·m; 1e-9 relative.
    motor = get_lab_motor(1)
    assert motor.load_torque_rated() == pytest.approx(7.6612 * 9.75 / math.pi, rel=1e-9)
    # The assignment's scenarios I_S = 0.25, 0.5, 0.75, 1 × I_load (doc 003 §3.6,
    # task 3) map linearly onto torque KΦ·I_S.
    for fraction in (0.25, 0.5, 0.75, 1.0):
        torque = motor.load_torque(fraction * 9.75)
        assert torque == pytest.approx(fraction * motor.load_torque_rated(), rel=1e-12)


# ---------------------------------------------------------------- all 12 variants


def _doc_transfer_function(motor: SeparatelyExcitedMotor) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (3.13), k_M/(T_A·T_M·s² + T_M·s + 1), normalised to a monic denominator."""
    lead = motor.T_A * motor.T_M
    return np.array([motor.k_M / lead]), np.array([1.0, motor.T_M / lead, 1.0 / lead])


@pytest.mark.parametrize("variant", VARIANTS)
def test_doc_003_transfer_function_equals_doc_000_form(variant: int) -> None:
    # Eq. (3.13) of doc 003 and eq. (2) of doc 000 (with B = 0, K = Ka = KΦ)
    # are the same rational function; 1e-12 relative (a few flops each).
    motor = get_lab_motor(variant)
    num_doc, den_doc = _doc_transfer_function(motor)
    num, den = motor.to_params().transfer_function()
    np.testing.assert_allclose(num, num_doc, rtol=1e-12)
    np.testing.assert_allclose(den, den_doc, rtol=1e-12)


@pytest.mark.parametrize("variant", VARIANTS)
def test_disturbance_gain_is_steady_state_speed_drop(variant: int) -> None:
    # Eq. (3.14): the static gain from load torque M_R to speed is −k_S
    # (eq. 3.11 with the derivatives zeroed).  From the state space:
    # ω_ss = −C·A⁻¹·E·T_l.  1e-12 relative: a 2×2 solve with cond(A) < 2e3 (lab-12: 1.6e3).
    motor = get_lab_motor(variant)
    ss = motor.to_params().state_space()
    drop_per_nm = -(ss.C @ np.linalg.solve(ss.A, ss.E))[0, 0]
    assert drop_per_nm == pytest.approx(-motor.k_S, rel=1e-12)
    # Same through steady_state(): speed lost per N·m of load at rated voltage.
    params = motor.to_params()
    torque = motor.load_torque_rated()
    lost = (
        params.steady_state(motor.rated_voltage)[0]
        - params.steady_state(motor.rated_voltage, torque)[0]
    )
    assert lost / torque == pytest.approx(motor.k_S, rel=1e-12)


@pytest.mark.parametrize("variant", VARIANTS)
def test_rated_point_is_an_equilibrium(variant: int) -> None:
    # KΦ is chosen by eq. (3.20) so that U_rated at I_load turns at ω_load:
    # steady_state(U, KΦ·I_load) must return (ω_load, I_load), and the no-load
    # speed is ω_load + Δω (eqs. 3.19, 3.21).  1e-12 relative.
    motor = get_lab_motor(variant)
    omega, current = motor.to_params().steady_state(motor.rated_voltage, motor.load_torque_rated())
    assert omega == pytest.approx(motor.omega_load, rel=1e-12)
    assert current == pytest.approx(motor.nameplate.i_load_a, rel=1e-12)
    assert motor.omega_no_load - motor.delta_omega == pytest.approx(motor.omega_load, rel=1e-12)
    assert motor.to_params().steady_state(motor.rated_voltage)[0] == pytest.approx(
        motor.omega_no_load, rel=1e-12
    )


@pytest.mark.parametrize("variant", VARIANTS)
def test_constants_positive_and_damping_consistent(variant: int) -> None:
    motor = get_lab_motor(variant)
    for name in ("omega_load", "k_phi", "omega_no_load", "delta_omega", "L_A", "T_A", "T_M"):
        assert getattr(motor, name) > 0.0, name
    for name in ("k_M", "k_S", "T", "xi"):
        assert getattr(motor, name) > 0.0, name
    params = motor.to_params()
    assert params.B == 0.0
    assert params.K == params.Ka == motor.k_phi
    assert (params.J, params.La, params.Ra) == (
        motor.nameplate.inertia,
        motor.L_A,
        motor.nameplate.r_armature_ohm,
    )
    # 2ξT = T_M and T² = T_A·T_M (end of §3.5); 1e-12 relative.
    assert 2.0 * motor.xi * motor.T == pytest.approx(motor.T_M, rel=1e-12)
    t_char = motor.T
    assert t_char**2 == pytest.approx(motor.T_A * motor.T_M, rel=1e-12)
    # With α = 2.5 every variant is overdamped (ξ between 1.08 and 2.17), so
    # the poles of A are real and negative: the start-up transient is aperiodic.
    assert 1.0 < motor.xi < 2.2
    poles = np.linalg.eigvals(params.state_space().A)
    assert np.all(poles.imag == 0.0)
    assert np.all(poles.real < 0.0)


@pytest.mark.parametrize("variant", VARIANTS)
def test_220_volts_is_consistent_with_the_nameplate(variant: int) -> None:
    # Table 3.1 gives no voltage.  With 220 V the implied efficiency
    # P_rated/(U·I_load) is 0.70..0.87 and the electromagnetic power
    # KΦ·I_load·ω_load exceeds the shaft power: plausible for 1.5–19 kW motors.
    plate = LAB_MOTOR_TABLE[variant - 1]
    motor = get_lab_motor(variant)
    efficiency = plate.p_rated_kw * 1e3 / (220.0 * plate.i_load_a)
    assert 0.69 < efficiency < 0.87
    electromagnetic = motor.load_torque_rated() * motor.omega_load
    assert plate.p_rated_kw * 1e3 < electromagnetic < 220.0 * plate.i_load_a


def test_alpha_three_makes_variant_9_underdamped() -> None:
    # ξ ∝ 1/sqrt(T_A) ∝ 1/sqrt(α), so moving α from 2.5 to 3 (both inside the
    # recommended 2..3) scales ξ by sqrt(2.5/3) = 0.9129: lab-9 goes from
    # ξ = 1.0853 to 0.9908, an (only just) oscillatory transient.
    low, high = RECOMMENDED_ALPHA_RANGE
    assert (low, high) == (2.0, 3.0)
    nominal = get_lab_motor(9)
    at_three = get_lab_motor(9, alpha=high)
    assert at_three.xi == pytest.approx(nominal.xi * math.sqrt(2.5 / 3.0), rel=1e-12)
    assert nominal.xi > 1.0 > at_three.xi
    # Tolerance: half a unit of the 4th decimal of the hand value 0.9908.
    assert at_three.xi == pytest.approx(0.9908, abs=5e-5)


def test_alpha_and_voltage_reach_the_params() -> None:
    # L_A ∝ α·U (eq. 3.22); 1e-12 relative.
    base = get_motor("lab-3")
    scaled = get_motor("lab-3", alpha=3.0, rated_voltage=440.0)
    assert scaled.La == pytest.approx(base.La * (3.0 / 2.5) * 2.0, rel=1e-12)
    assert get_motor("lab-3", alpha=3.0) == get_lab_motor(3, alpha=3.0).to_params()
    assert derive_lab_motor(LAB_MOTOR_TABLE[2]) == get_lab_motor(3)


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize("name", ["lab-0", "lab-13", "Lab-1 ", "LAB-1", "lab1", "", "ayasun "])
def test_unknown_preset_names_the_preset_and_lists_valid_ones(name: str) -> None:
    with pytest.raises(MotorParameterError) as info:
        get_motor(name)
    message = str(info.value)
    assert repr(name) in message
    assert "ayasun, lab-1, lab-2" in message
    assert "lab-12" in message


@pytest.mark.parametrize(
    ("name", "suggestion"),
    [("Lab-1 ", "lab-1"), ("LAB_12", "lab-12"), ("lab1", "lab-1"), ("Ayasun", "ayasun")],
)
def test_near_miss_gets_a_suggestion(name: str, suggestion: str) -> None:
    with pytest.raises(MotorParameterError, match=f"did you mean '{suggestion}'"):
        get_motor(name)


@pytest.mark.parametrize("name", ["lab-0", "lab-13", "motor"])
def test_far_miss_gets_no_suggestion(name: str) -> None:
    with pytest.raises(MotorParameterError) as info:
        get_motor(name)
    assert "did you mean" not in str(info.value)


@pytest.mark.parametrize("name", [None, 1, b"ayasun"])
def test_non_string_preset_is_refused(name: object) -> None:
    with pytest.raises(MotorParameterError, match="unknown motor preset"):
        get_motor(name)  # type: ignore[arg-type]


@pytest.mark.parametrize("alpha", [0.0, -2.5, math.nan, math.inf, True, "2.5"])
def test_bad_alpha_is_refused(alpha: object) -> None:
    with pytest.raises(MotorParameterError, match=r"^alpha") as info:
        get_motor("lab-1", alpha=alpha)  # type: ignore[arg-type]
    assert isinstance(info.value, ValueError)


def test_alpha_outside_recommended_range_is_accepted() -> None:
    # The document recommends 2..3 but the formula is valid for any α > 0.
    inductance = get_lab_motor(1, alpha=1.0).L_A
    assert inductance == pytest.approx(11.0 / 585.0 / 2.5, rel=1e-12)


@pytest.mark.parametrize("voltage", [28.47, 10.0, -220.0, math.nan, None])
def test_bad_rated_voltage_is_refused(voltage: object) -> None:
    # Lab-1's drop I_load·R_AΣ = 28.47 V: at or below it KΦ would be ≤ 0.
    with pytest.raises(MotorParameterError, match=r"^rated_voltage \(V\)"):
        get_lab_motor(1, rated_voltage=voltage)  # type: ignore[arg-type]


@pytest.mark.parametrize("variant", [0, 13, -1, True, 1.0, "1"])
def test_bad_variant_is_refused(variant: object) -> None:
    with pytest.raises(MotorParameterError, match=r"variant must be an int in 1\.\.12"):
        get_lab_motor(variant)  # type: ignore[arg-type]


def test_nameplate_is_validated() -> None:
    with pytest.raises(MotorParameterError, match="inertia must be > 0"):
        LabMotorNameplate(1, "P42", 1.5, 750.0, 9.75, 2.92, -0.18, 5.1, 4)
    with pytest.raises(MotorParameterError, match="r_armature_ohm must be finite"):
        LabMotorNameplate(1, "P42", 1.5, 750.0, 9.75, math.nan, 0.18, 5.1, 4)
    with pytest.raises(MotorParameterError, match="two_p must be a positive int"):
        LabMotorNameplate(1, "P42", 1.5, 750.0, 9.75, 2.92, 0.18, 5.1, 0)
    with pytest.raises(MotorParameterError, match="nameplate must be a LabMotorNameplate"):
        SeparatelyExcitedMotor(TABLE_3_1[0])  # type: ignore[arg-type]
