"""The static characteristic of the lab motors (document 003 §3.6 items 3 and 6).

The reference is the equilibrium of the motor's state space, ``A·x = −(B·u + E·T_l)`` with
``T_l = KΦ·I_S``, solved here with numpy from ``DCMotorParams.state_space()``: a different
route (matrices of document 000's model, a linear solve) from the code's closed form
``ω = U/KΦ − I_S·R_AΣ/KΦ``.

Tolerances. The solve's error is at most cond(A)·eps·‖x‖ with cond(A) < 2e3 for every variant
(lab-12: 1.6e3) and ‖x‖ ≤ 1.7 × the no-load speed (lab-12: 103 A against 167 rad/s), so below
7.5e-13 of the rated no-load speed; the comparison allows 1e-11 of it (an absolute tolerance,
since the speed at U = 0 and no load is 0). Values of the closed form against each other
(a few flops, no solve) are held to relative 1e-12.
"""

from __future__ import annotations

import math

import matplotlib.image
import numpy as np
import pytest

from dc_motor_sim import AYASUN_2013, MotorParameterError, get_lab_motor
from dc_motor_sim.static import (
    STATIC_LOAD_FRACTIONS,
    speed_drop,
    static_family,
    static_speed,
    steady_state_under_load,
)
from ncs_testbed.experiments.lab_figures import plot_static_family

VARIANTS = range(1, 13)
VOLTAGES = (0.0, 55.0, 110.0, 165.0, 220.0, 250.0)
FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)


def equilibrium(variant: int, voltage: float, load_current: float) -> np.ndarray:
    """``[ω (rad/s), i_a (A)]`` solving ``A·x = −(B·u + E·T_l)`` of the state space."""
    motor = get_lab_motor(variant)
    ss = motor.to_params().state_space()
    forcing = ss.B * voltage + ss.E * motor.load_torque(load_current)
    return np.linalg.solve(ss.A, -forcing)[:, 0]


@pytest.mark.parametrize("variant", VARIANTS)
def test_static_speed_is_the_state_space_equilibrium(variant: int) -> None:
    motor = get_lab_motor(variant)
    tolerance = 1e-11 * motor.omega_no_load  # rad/s, see the module docstring
    for voltage in VOLTAGES:
        for fraction in FRACTIONS:
            load_current = fraction * motor.nameplate.i_load_a
            omega, current = equilibrium(variant, voltage, load_current)
            assert static_speed(motor, voltage, load_current) == pytest.approx(
                omega, abs=tolerance
            ), (voltage, fraction)
            # The static current balances the load (no friction): i_a = I_S, a
            # steady state of eq. 3.4 with dω/dt = 0.
            assert current == pytest.approx(load_current, abs=1e-11 * motor.nameplate.i_load_a)


@pytest.mark.parametrize("variant", VARIANTS)
def test_drop_at_rated_load_is_eq_3_21_and_lands_on_the_rated_speed(variant: int) -> None:
    # Relative 1e-12: a few flops on each side.
    motor = get_lab_motor(variant)
    i_load = motor.nameplate.i_load_a
    assert speed_drop(motor, i_load) == pytest.approx(motor.delta_omega, rel=1e-12)
    idle = static_speed(motor, motor.rated_voltage, 0.0)
    loaded = static_speed(motor, motor.rated_voltage, i_load)
    assert idle - loaded == pytest.approx(motor.delta_omega, rel=1e-12)
    assert idle == pytest.approx(motor.omega_no_load, rel=1e-12)  # eq. 3.19
    assert loaded == pytest.approx(motor.omega_load, rel=1e-12)  # eqs. 3.18, 3.20


@pytest.mark.parametrize("variant", [1, 6, 12])
def test_family_lines_are_parallel_with_slope_k_m(variant: int) -> None:
    motor = get_lab_motor(variant)
    family = static_family(motor)
    assert family.load_fractions.tolist() == list(STATIC_LOAD_FRACTIONS)
    np.testing.assert_allclose(
        family.load_currents, np.array(FRACTIONS) * motor.nameplate.i_load_a, rtol=1e-15
    )
    # Default axis: 0 to U_rated in 5 % steps.
    np.testing.assert_allclose(
        family.voltages, np.arange(21) * motor.rated_voltage / 20, rtol=1e-15
    )
    assert family.speeds.shape == (5, 21)
    # Each line against the state-space equilibrium (tolerance as in the module docstring).
    for k, load_current in enumerate(family.load_currents):
        expected = [equilibrium(variant, u, load_current)[0] for u in family.voltages]
        np.testing.assert_allclose(family.speeds[k], expected, atol=1e-11 * motor.omega_no_load)
    # Slope dω/dU = k_M (eq. 3.25) on every line, and the lines are spaced by the drop of
    # 0.25·I_load. Relative 1e-10: differences of speeds ~100 rad/s lose up to 2 digits.
    slopes = np.diff(family.speeds, axis=1) / np.diff(family.voltages)
    np.testing.assert_allclose(slopes, motor.k_M, rtol=1e-10)
    spacing = -np.diff(family.speeds, axis=0)
    np.testing.assert_allclose(spacing, 0.25 * motor.delta_omega, rtol=1e-10)


def test_static_characteristic_does_not_depend_on_the_inductance() -> None:
    # α enters L_A only (eq. 3.22), which the static equation has lost with its derivatives.
    low, high = get_lab_motor(3, alpha=2.0), get_lab_motor(3, alpha=3.0)
    for voltage in VOLTAGES:
        assert static_speed(low, voltage, 10.0) == static_speed(high, voltage, 10.0)


@pytest.mark.parametrize("variant", VARIANTS)
def test_open_loop_error_under_each_load_is_k_s_times_the_torque(variant: int) -> None:
    motor = get_lab_motor(variant)
    ss = motor.to_params().state_space()
    # Disturbance static gain from the state space: ω_ss/T_l = −C·A⁻¹·E (rad/s per N·m).
    per_torque = -(ss.C @ np.linalg.solve(ss.A, ss.E))[0, 0]
    idle = equilibrium(variant, motor.rated_voltage, 0.0)[0]
    points = steady_state_under_load(motor)
    assert [p.fraction for p in points] == list(STATIC_LOAD_FRACTIONS)
    for point in points:
        load_current = point.fraction * motor.nameplate.i_load_a
        assert point.load_current == pytest.approx(load_current, rel=1e-15)
        assert point.load_torque == pytest.approx(motor.k_phi * load_current, rel=1e-15)
        speed = equilibrium(variant, motor.rated_voltage, load_current)[0]
        assert point.speed == pytest.approx(speed, abs=1e-11 * motor.omega_no_load)
        # Eq. 3.14 at s = 0: the error is k_S·M_R; from the state space, −(ω/T_l)·M_R.
        assert point.error == pytest.approx(motor.k_S * point.load_torque, abs=1e-12 * idle)
        assert point.error == pytest.approx(-per_torque * point.load_torque, abs=1e-11 * idle)
        assert point.relative_error == pytest.approx(point.error / idle, abs=1e-12)
    # At rated load the relative error is I·R/U, the share of the voltage lost in R_AΣ.
    rated = points[-1]
    drop = motor.nameplate.i_load_a * motor.nameplate.r_armature_ohm
    assert rated.relative_error == pytest.approx(drop / motor.rated_voltage, rel=1e-12)


def test_arrays_in_arrays_out() -> None:
    motor = get_lab_motor(1)
    grid = np.array([[0.0, 110.0], [220.0, 330.0]])
    out = static_speed(motor, grid, 5.0)
    assert isinstance(out, np.ndarray)
    assert out.shape == (2, 2)
    assert isinstance(static_speed(motor, 220.0, 5.0), float)
    assert out[1, 0] == static_speed(motor, 220.0, 5.0)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda m: static_speed(AYASUN_2013, 24.0, 0.0), "SeparatelyExcitedMotor"),
        (lambda m: static_speed(m, math.nan, 0.0), r"voltage \(V\) must be finite"),
        (lambda m: static_speed(m, [220.0, math.inf], 0.0), r"voltage \(V\) must be finite"),
        (lambda m: static_speed(m, "220", 0.0), r"voltage \(V\) must be a real number"),
        (lambda m: static_speed(m, True, 0.0), r"voltage \(V\) must be a real number"),
        (lambda m: static_speed(m, 220.0, math.inf), r"load_current \(A\) must be finite"),
        (lambda m: speed_drop(m, None), r"load_current \(A\) must be a real number"),
        (lambda m: static_family(m, voltages=[]), "non-empty 1-D"),
        (lambda m: static_family(m, fractions=[[0.5]]), "non-empty 1-D"),
        (lambda m: static_family(m, fractions=[0.5, math.nan]), "fractions"),
        (lambda m: steady_state_under_load(m, voltage=0.0), r"voltage \(V\) must be > 0"),
        (lambda m: steady_state_under_load(m, fractions=()), "non-empty 1-D"),
    ],
)
def test_bad_input_is_refused_with_a_reason(call, message: str) -> None:
    with pytest.raises(MotorParameterError, match=message):
        call(get_lab_motor(1))


def test_family_figure_is_a_png_and_refuses_bad_paths(tmp_path) -> None:
    # The figure is drawn from the family: a valid PNG of a sensible size (100 dpi, 7 × 4.5 in).
    family = static_family(get_lab_motor(1))
    path = plot_static_family(tmp_path / "sub" / "family.png", family, title="lab-1")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert matplotlib.image.imread(path).shape[:2] == (450, 700)
    with pytest.raises(ValueError, match=r"must end in \.png"):
        plot_static_family(tmp_path / "family.pdf", family)
