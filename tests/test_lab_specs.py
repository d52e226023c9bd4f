"""Time-domain specifications and steady-state errors of the lab motors (document 003 §3.6, 6–7).

Independent references, each stated where it is used:

- textbook closed forms: overshoot ``exp(−πξ/sqrt(1 − ξ²))`` and peak time
  ``π/(ω_n·sqrt(1 − ξ²))`` for ξ < 1; for ξ = 1 the rise and settling instants solve
  ``(1 + x)e^{−x} = c``, i.e. ``x = −1 − W₋₁(−c/e)`` (Lambert W, scipy.special);
- the classical step-response formulas (cos/sin for ξ < 1, two exponentials for ξ > 1), written
  here, not imported: the instants returned must be roots of them, with the response inside the
  band afterwards;
- a fine simulation of the motor's state space (document 000's matrices,
  ``DCMotorParams.state_space()``) by ``scipy.signal.step``, exact at its samples, read
  between them by a cubic spline (whose error falls as dt⁴); and ``step_quality`` (the
  project's sample-based measures, linear interpolation) on such samples;
- for the load errors: the closed-loop poles and equilibrium of the speed loop's state space
  augmented with the integrator, and a time simulation of it.
"""

from __future__ import annotations

import math

import matplotlib.image
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal
from scipy.interpolate import CubicSpline
from scipy.linalg import expm
from scipy.special import lambertw

from dc_motor_sim import AYASUN_2013, MotorParameterError, get_lab_motor
from ncs_testbed.experiments.lab_figures import plot_start
from ncs_testbed.experiments.lab_specs import (
    armature_current_step,
    load_disturbance_transfer,
    motor_speed_step,
    motor_step_specs,
    second_order_impulse,
    second_order_step,
    settling_time,
    starting_current,
    steady_state_load_error,
    step_specs,
)
from ncs_testbed.experiments.response import step_quality
from ncs_testbed.margins.quasipoly import MarginError

VARIANTS = range(1, 13)
# The regimes of the lab motors: α = 2.5 makes all 12 overdamped; α = 3 (the top of the
# document's range 2–3) makes lab-9 underdamped (ξ = 0.9908).
LAB_CASES = [(v, 2.5) for v in VARIANTS] + [(9, 3.0), (7, 3.0)]


def textbook_step(t: np.ndarray, T: float, xi: float) -> np.ndarray:
    """Unit step response of 1/(T²s² + 2ξTs + 1), the classical formulas (ξ ≠ 1)."""
    if xi < 1.0:
        wd = math.sqrt(1.0 - xi**2) / T
        return 1.0 - np.exp(-xi * t / T) * (
            np.cos(wd * t) + xi / math.sqrt(1.0 - xi**2) * np.sin(wd * t)
        )
    p1, p2 = (-xi + math.sqrt(xi**2 - 1.0)) / T, (-xi - math.sqrt(xi**2 - 1.0)) / T
    return 1.0 + (p2 * np.exp(p1 * t) - p1 * np.exp(p2 * t)) / (p1 - p2)


def crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time the sampled ``y`` reaches ``level``, from its cubic spline, s."""
    return float(CubicSpline(t, y - level).roots(extrapolate=False)[0])


def last_exit(t: np.ndarray, y: np.ndarray, final: float, band: float) -> float:
    """Last time the sampled ``y`` leaves ``final·(1 ± band)``, from its cubic spline, s."""
    spline = CubicSpline(t, y)
    edges = [spline.solve(final * (1.0 + side * band), extrapolate=False) for side in (1, -1)]
    return float(np.max(np.concatenate(edges)))


def first_peak(t: np.ndarray, y: np.ndarray, after: float) -> float:
    """Time of the first maximum of the sampled ``y`` after ``after`` s, from its spline, s."""
    slope = CubicSpline(t, y).derivative()
    turns = slope.roots(extrapolate=False)
    return float(turns[turns > after][0])


def simulated_speed(variant: int, alpha: float, t: np.ndarray) -> np.ndarray:
    """Speed after a rated-voltage step, by scipy.signal.step on the state space, rad/s."""
    motor = get_lab_motor(variant, alpha=alpha)
    ss = motor.to_params().state_space()
    system = signal.StateSpace(ss.A, ss.B * motor.rated_voltage, ss.C, np.zeros((1, 1)))
    return signal.step(system, T=t)[1]


# ---------------------------------------------------------------- the second-order measures


@pytest.mark.parametrize("xi", [0.05, 0.2, 0.5, 0.7, 0.9, 0.99])
def test_underdamped_overshoot_and_peak_time_match_the_closed_forms(xi: float) -> None:
    T, gain = 0.02, 3.0
    specs = step_specs(gain, T, xi, amplitude=2.0)
    root = math.sqrt(1.0 - xi**2)
    # Peak time: a Brent root found to 1e-13·T, ≥ πT here, so relative 1e-12 holds with margin.
    assert specs.peak_time == pytest.approx(math.pi * T / root, rel=1e-12)
    # Overshoot: the response's error term at that root, a few flops of float error (the value
    # is stationary at the peak, so the time error does not enter); the reference's exponent
    # πξ/sqrt(1 − ξ²), up to 22 at ξ = 0.99, scales its rounding 22-fold. Measured ≤ 8e-15;
    # relative 1e-11 is generous yet far below any formula slip.
    assert specs.overshoot == pytest.approx(100.0 * math.exp(-math.pi * xi / root), rel=1e-11)
    assert specs.peak_value == pytest.approx(6.0 * (1.0 + specs.overshoot / 100.0), rel=1e-15)
    assert specs.final_value == 6.0
    assert specs.regime == "underdamped"


@pytest.mark.parametrize("xi", [1.2, 2.0, 5.0])
def test_overdamped_response_has_no_peak(xi: float) -> None:
    specs = step_specs(1.0, 0.01, xi)
    assert specs.overshoot == 0.0
    assert math.isnan(specs.peak_time)
    assert specs.peak_value == specs.final_value
    assert specs.regime == "overdamped"


def test_critically_damped_instants_match_lambert_w() -> None:
    # y = 1 − (1 + x)e^{−x}, x = t/T. Relative 1e-11: lambertw is accurate to ~1e-15 and the
    # Brent roots to 1e-13·T.
    T = 0.03
    specs = step_specs(1.0, T, 1.0)

    def solve(c: float) -> float:  # (1 + x)e^{−x} = c, the root x > 0
        return T * float(-1.0 - lambertw(-c / math.e, k=-1).real)

    assert specs.regime == "critically damped"
    assert specs.overshoot == 0.0
    assert specs.rise_start == pytest.approx(solve(0.9), rel=1e-11)
    assert specs.rise_end == pytest.approx(solve(0.1), rel=1e-11)
    assert specs.settling_time_5 == pytest.approx(solve(0.05), rel=1e-11)
    assert specs.settling_time_2 == pytest.approx(solve(0.02), rel=1e-11)


def test_the_three_regimes_meet_continuously_at_xi_one() -> None:
    # The closed forms for ξ < 1, = 1, > 1 are different expressions; at ξ = 1 ± 1e-9 they
    # must agree with ξ = 1 to first order in the change (the instants move by ~1e-9 relative).
    t = np.linspace(0.0, 0.2, 401)
    at_one = second_order_step(t, 1.0, 0.01, 1.0)
    for xi in (1.0 - 1e-9, 1.0 + 1e-9):
        np.testing.assert_allclose(second_order_step(t, 1.0, 0.01, xi), at_one, atol=1e-8)
        assert settling_time(0.01, xi, 0.02) == pytest.approx(
            settling_time(0.01, 1.0, 0.02), rel=1e-8
        )


@settings(max_examples=60, deadline=None)
@given(
    xi=st.floats(0.03, 6.0).filter(lambda x: abs(x - 1.0) > 1e-3),
    band=st.sampled_from([0.05, 0.02, 0.01, 0.1]),
)
def test_settling_time_is_the_last_exit_from_the_band(xi: float, band: float) -> None:
    # Checked on the textbook formula (written independently above), not the code's:
    # |e(t_s)| = band to 1e-10 (the formula's own float error is ~1e-15, the root's time error
    # 1e-13·T times a slope ≤ 1/T); just before t_s (1e-6 relative earlier) the response is
    # outside the band, and it stays inside on a fine grid from just after t_s to 5·t_s.
    T = 0.02
    t_s = settling_time(T, xi, band)
    error = lambda t: 1.0 - textbook_step(np.asarray(t, dtype=float), T, xi)  # noqa: E731
    assert abs(abs(float(error(t_s))) - band) < 1e-10
    assert abs(float(error(t_s * (1.0 - 1e-6)))) > band
    after = np.linspace(t_s * (1.0 + 1e-6), 5.0 * t_s, 20001)
    assert np.max(np.abs(error(after))) <= band


@pytest.mark.parametrize("xi", [0.1, 0.4, 0.8, 1.5, 3.0])
def test_generic_second_order_against_a_fine_simulation(xi: float) -> None:
    # scipy.signal.step on tf(gain, [T², 2ξT, 1]): 2001 samples over 1.5·t_2%, exact at the
    # samples (scipy discretises by the matrix exponential), read by a cubic spline. Measured
    # spline error of the instants: ≤ 7e-10 relative (and ÷ 16 per halving of dt, the dt⁴
    # law); relative 1e-8 leaves a 14× margin. The peak value is stationary, so its error is
    # the spline's value error (measured ≤ 6e-10 relative); the peak time, a flat turn, is
    # found less sharply (measured ≤ 5e-8), relative 1e-6.
    T, gain = 0.05, 2.0
    specs = step_specs(gain, T, xi)
    t = np.linspace(0.0, 1.5 * specs.settling_time_2, 2001)
    y = signal.step(([gain], [T**2, 2.0 * xi * T, 1.0]), T=t)[1]
    assert specs.rise_start == pytest.approx(crossing(t, y, 0.1 * gain), rel=1e-8)
    assert specs.rise_end == pytest.approx(crossing(t, y, 0.9 * gain), rel=1e-8)
    assert specs.settling_time_5 == pytest.approx(last_exit(t, y, gain, 0.05), rel=1e-8)
    assert specs.settling_time_2 == pytest.approx(last_exit(t, y, gain, 0.02), rel=1e-8)
    if xi < 1.0:
        # The slope is 0 at t = 0 too; the first peak is the first turn after T/2.
        t_peak = first_peak(t, y, 0.5 * T)
        assert specs.peak_time == pytest.approx(t_peak, rel=1e-6)
        assert specs.peak_value == pytest.approx(float(CubicSpline(t, y)(t_peak)), rel=1e-8)


def test_impulse_is_the_derivative_of_the_step() -> None:
    # Central differences with h = 1e-6·T: truncation ~h²|y'''| ≈ 1e-12 relative, rounding
    # ~eps/h·T ≈ 1e-10 relative to the slope scale gain/T; 1e-7 allows both.
    T, gain = 0.02, 4.0
    t = np.linspace(0.001, 0.2, 50)
    h = 1e-6 * T
    for xi in (0.3, 1.0, 2.5):
        slope = (second_order_step(t + h, gain, T, xi) - second_order_step(t - h, gain, T, xi)) / (
            2.0 * h
        )
        np.testing.assert_allclose(
            second_order_impulse(t, gain, T, xi), slope, rtol=0.0, atol=1e-7 * gain / T
        )


# ---------------------------------------------------------------- the lab motors


@pytest.mark.parametrize(("variant", "alpha"), LAB_CASES)
def test_lab_motor_specs_against_a_state_space_simulation(variant: int, alpha: float) -> None:
    # The simulation runs document 000's state space (ω, i_a), not eq. 3.13: an independent
    # route to the same response, 2001 samples over 1.5·t_2%, read by a cubic spline as in the
    # generic test (measured ≤ 5e-10 relative); relative 1e-8.
    motor = get_lab_motor(variant, alpha=alpha)
    specs = motor_step_specs(motor)
    ss = motor.to_params().state_space()
    # Final value: the state space's static gain −C·A⁻¹·B times U (relative 1e-12, a 2×2 solve).
    dc = -(ss.C @ np.linalg.solve(ss.A, ss.B))[0, 0] * motor.rated_voltage
    assert specs.final_value == pytest.approx(dc, rel=1e-12)
    assert specs.xi == motor.xi
    t = np.linspace(0.0, 1.5 * specs.settling_time_2, 2001)
    y = simulated_speed(variant, alpha, t)
    final = specs.final_value
    assert specs.rise_start == pytest.approx(crossing(t, y, 0.1 * final), rel=1e-8)
    assert specs.rise_end == pytest.approx(crossing(t, y, 0.9 * final), rel=1e-8)
    assert specs.settling_time_5 == pytest.approx(last_exit(t, y, final, 0.05), rel=1e-8)
    assert specs.settling_time_2 == pytest.approx(last_exit(t, y, final, 0.02), rel=1e-8)
    # The speed function is the same closed form as the specifications; against the samples
    # (exact to ~1e-13 relative) 1e-10 of the final value.
    np.testing.assert_allclose(motor_speed_step(motor, t), y, rtol=0.0, atol=1e-10 * final)


@pytest.mark.parametrize(("variant", "alpha"), [(1, 2.5), (9, 3.0)])
def test_lab_motor_specs_against_step_quality(variant: int, alpha: float) -> None:
    # The project's sample-based measures (2 % band, final value the mean of the last tenth)
    # on a record of 6·t_2% (so the tail has settled to < 1e-9 of the final value), 20 001
    # samples (dt ≤ 1e-4 s). Their linear interpolation errs by ≤ dt²·|y''|/(8|y'|): at the
    # 10 % crossing, where y grows like t², about (dt/t)²/8 ≤ 1e-5 of t ≈ 0.011 s, i.e.
    # ≤ 1e-6 of the rise time; less at the later crossings (measured ≤ 1.2e-7). Relative 1e-5.
    motor = get_lab_motor(variant, alpha=alpha)
    specs = motor_step_specs(motor)
    t = np.linspace(0.0, 6.0 * specs.settling_time_2, 20001)
    y = simulated_speed(variant, alpha, t)
    q = step_quality(t, y, reference=specs.final_value, band=0.02, tail=0.1 * float(t[-1]))
    assert q.settled
    assert q.settling_time == pytest.approx(specs.settling_time_2, rel=1e-5)
    assert q.rise_time == pytest.approx(specs.rise_time, rel=1e-5)
    assert abs(q.steady_state_error) < 1e-9 * specs.final_value


def test_lab_regimes() -> None:
    # α = 2.5: no lab motor overshoots. α = 3: lab-9 is underdamped, with the textbook overshoot
    # (relative 1e-12: the overshoot is ~1e-10 of the final value, and is taken from the error
    # term itself, so it keeps ~14 significant digits; measured 1.9e-14).
    for variant in VARIANTS:
        specs = motor_step_specs(get_lab_motor(variant))
        assert specs.regime == "overdamped"
        assert specs.overshoot == 0.0
    motor = get_lab_motor(9, alpha=3.0)
    specs = motor_step_specs(motor)
    xi = motor.xi
    assert specs.regime == "underdamped"
    root = math.sqrt(1.0 - xi**2)
    assert specs.overshoot == pytest.approx(100.0 * math.exp(-math.pi * xi / root), rel=1e-12)
    assert specs.peak_time == pytest.approx(math.pi * motor.T / root, rel=1e-12)


# ---------------------------------------------------------------- the armature current


def current_closed_form(motor, t: np.ndarray) -> np.ndarray:
    """i_a(t) = (U/L_A)·h(t), h the impulse response of 1/(T_A·T_M s² + T_M s + 1)·T_A·T_M.

    From eq. 3.4 with M_R = 0: I_A = (J/KΦ)·dω/dt, and dω/dt is k_M·U times the impulse
    response of eq. 3.13; J·k_M/(KΦ·T_A·T_M) = 1/L_A.
    """
    p = np.roots([motor.T_A * motor.T_M, motor.T_M, 1.0])
    u = motor.rated_voltage
    if np.all(p.imag == 0.0):
        p1, p2 = p.real
        return u / motor.L_A * (np.exp(p1 * t) - np.exp(p2 * t)) / (p1 - p2)
    sigma, wd = -p[0].real, abs(p[0].imag)
    return u / motor.L_A * np.exp(-sigma * t) * np.sin(wd * t) / wd


def current_peak_closed_form(motor) -> float:
    """Time of the current's peak: ln(p2/p1)/(p1 − p2) (real poles), atan2(ω_d, σ)/ω_d."""
    p = np.roots([motor.T_A * motor.T_M, motor.T_M, 1.0])
    if np.all(p.imag == 0.0):
        p1, p2 = p.real
        return math.log(p2 / p1) / (p1 - p2)
    sigma, wd = -p[0].real, abs(p[0].imag)
    return math.atan2(wd, sigma) / wd


@pytest.mark.parametrize(("variant", "alpha"), LAB_CASES)
def test_starting_current_matches_the_closed_form(variant: int, alpha: float) -> None:
    # The code works on the state space by expm; the reference is eq. 3.4's closed form.
    # 1e-12 of the peak on the waveform (expm of a 3×3 to ~1e-14; np.roots to ~1e-15; the
    # difference of exponentials loses at most p2/(p2 − p1) ≤ 4 of it; measured 1.6e-14),
    # relative 1e-10 on the peak instant (a Brent root to 1e-13 of the grid step; measured
    # 2e-14) and 1e-12 on the peak value (stationary there, so only float error enters).
    motor = get_lab_motor(variant, alpha=alpha)
    t = np.linspace(0.0, 0.3, 301)
    i = armature_current_step(motor, t, motor.rated_voltage)
    reference = current_closed_form(motor, t)
    np.testing.assert_allclose(i, reference, rtol=0.0, atol=1e-12 * float(np.max(reference)))
    peak = starting_current(motor, motor.rated_voltage)
    t_peak = current_peak_closed_form(motor)
    assert peak.time == pytest.approx(t_peak, rel=1e-10)
    assert peak.peak == pytest.approx(
        float(current_closed_form(motor, np.array([t_peak]))[0]), rel=1e-12
    )
    assert peak.final == pytest.approx(0.0, abs=1e-12 * peak.peak)  # no friction: no idle current
    # The start is limited by the inductance, not by the resistance: below U/R_AΣ.
    assert peak.peak < motor.rated_voltage / motor.nameplate.r_armature_ohm


def test_starting_current_with_load_and_with_friction() -> None:
    # With the rated load the current settles at I_load (eq. 3.4); with friction (Ayasun's
    # motor, B > 0) at the equilibrium current of DCMotorParams.steady_state. Relative 1e-9:
    # a 2×2 solve.
    motor = get_lab_motor(4)
    loaded = starting_current(motor, motor.rated_voltage, motor.load_torque_rated())
    assert loaded.final == pytest.approx(motor.nameplate.i_load_a, rel=1e-9)
    assert loaded.peak > loaded.final
    late = armature_current_step(motor, 5.0, motor.rated_voltage, motor.load_torque_rated())
    assert late == pytest.approx(motor.nameplate.i_load_a, rel=1e-9)
    friction = starting_current(AYASUN_2013, 24.0)
    assert friction.final == pytest.approx(AYASUN_2013.steady_state(24.0)[1], rel=1e-9)
    assert friction.peak > friction.final


# ---------------------------------------------------------------- steady-state error under load


def closed_loop_matrices(motor, kp: float, ki: float) -> tuple[np.ndarray, np.ndarray]:
    """State matrix and load column of the speed loop with the PI, states [ω, i_a, z].

    z is the integral of the speed error r − ω (r = 0), u = Kp·(−ω) + Ki·z.
    """
    ss = motor.to_params().state_space()
    a = np.zeros((3, 3))
    a[:2, :2] = ss.A
    a[:2, :2] += ss.B @ np.array([[-kp, 0.0]])
    a[:2, 2] = ss.B[:, 0] * ki
    a[2, 0] = -1.0
    e = np.zeros(3)
    e[:2] = ss.E[:, 0]
    return a, e


GAINS = [(10.0, 100.0), (2.0, 50.0), (10.0, 0.0), (0.5, 0.0)]  # (Kp V·s/rad, Ki V/rad)


@pytest.mark.parametrize("variant", [1, 9, 12])
@pytest.mark.parametrize(("kp", "ki"), GAINS)
def test_disturbance_transfer_function_is_the_closed_loop(variant: int, kp: float, ki: float):
    motor = get_lab_motor(variant)
    closed = load_disturbance_transfer(motor, kp, ki)
    # Against the closed loop's state space, C·(sI − A_cl)⁻¹·E (states ω, i_a and, with an
    # integrator, z), and against −k_S(T_A s + 1)/(D + k_M·C), D the denominator of eq. 3.13.
    # Relative 1e-12: a 3×3 complex solve (cond ≲ 1e5 at these s) against a few flops.
    a, e = closed_loop_matrices(motor, kp, ki)
    n = 3 if ki else 2
    for s in (0.3j, 5.0 + 40.0j, 300.0j, -2.0 + 1.0j):
        state_space = np.linalg.solve(s * np.eye(n) - a[:n, :n], e[:n])[0]
        d = motor.T_A * motor.T_M * s**2 + motor.T_M * s + 1.0
        c = kp + ki / s
        closed_form = -motor.k_S * (motor.T_A * s + 1.0) / (d + motor.k_M * c)
        assert complex(closed(s)) == pytest.approx(closed_form, rel=1e-12)
        assert complex(closed(s)) == pytest.approx(state_space, rel=1e-10)
    # Eq. 3.14's open-loop k_S/D (no zero) is the constant-load simplification: at s = 0 it
    # agrees, at s = 300j (where T_A·s is ~2) it does not.
    d = motor.T_A * motor.T_M * (300j) ** 2 + motor.T_M * 300j + 1.0
    eq_3_14 = -(motor.k_S / d) / (1.0 + (kp + ki / 300j) * motor.k_M / d)
    assert abs(complex(closed(300j)) - eq_3_14) > 0.1 * abs(eq_3_14)
    # Its poles are the eigenvalues of the closed loop's state matrix (P: the first two
    # states only); relative 1e-9 (both are well-conditioned simple roots).
    eig = np.linalg.eigvals(a[:n, :n])
    np.testing.assert_allclose(np.sort_complex(closed.poles()), np.sort_complex(eig), rtol=1e-9)


@pytest.mark.parametrize("variant", VARIANTS)
def test_integrator_removes_the_load_error_and_p_control_leaves_k_s_over_1_plus_kp_k_m(variant):
    motor = get_lab_motor(variant)
    torque = motor.load_torque_rated()
    kp, ki = 10.0, 100.0
    pi = load_disturbance_transfer(motor, kp, ki)
    # Final value theorem with an integrator: the numerator has the factor s exactly, so the
    # DC gain is exactly 0.
    assert pi.num[0] == 0.0
    assert pi.dc_gain() == 0.0
    assert steady_state_load_error(motor, kp, ki) == 0.0
    # P only: −k_S/(1 + Kp·k_M); relative 1e-12 (a few flops).
    p_only = load_disturbance_transfer(motor, kp)
    assert p_only.dc_gain() == pytest.approx(-motor.k_S / (1.0 + kp * motor.k_M), rel=1e-12)
    error = steady_state_load_error(motor, kp)
    assert error == pytest.approx(motor.k_S * torque / (1.0 + kp * motor.k_M), rel=1e-12)
    # Both against the closed loop's equilibrium A_cl·x = −E·M (relative 1e-10 of the open-loop
    # drop k_S·M: a 3×3 solve with cond ≲ 1e5).
    scale = motor.k_S * torque
    for gain_i, expected in ((ki, 0.0), (0.0, error)):
        a, e = closed_loop_matrices(motor, kp, gain_i)
        if gain_i:
            omega = np.linalg.solve(a, -e * torque)[0]
        else:
            omega = np.linalg.solve(a[:2, :2], -e[:2] * torque)[0]
        assert -omega == pytest.approx(expected, abs=1e-10 * scale)
    # P control reduces the open-loop error k_S·M_R by 1 + Kp·k_M.
    assert error < scale


def test_load_step_response_settles_at_the_final_value() -> None:
    # The theorem's premise, seen in time: exp of the closed-loop matrix over 40 of its slowest
    # time constants leaves e^{−40} ≈ 4e-18 of the transient, so the simulated speed at the end
    # equals the predicted deviation to 1e-9 of the open-loop drop (float error of expm).
    motor = get_lab_motor(1)
    torque = motor.load_torque_rated()
    for kp, ki in ((10.0, 100.0), (10.0, 0.0)):
        a, e = closed_loop_matrices(motor, kp, ki)
        n = 3 if ki else 2
        a, e = a[:n, :n], e[:n]
        t_end = 40.0 / float(np.min(np.abs(np.linalg.eigvals(a).real)))
        augmented = np.zeros((n + 1, n + 1))
        augmented[:n, :n] = a
        augmented[:n, n] = e * torque
        omega = expm(augmented * t_end)[0, n]
        expected = -steady_state_load_error(motor, kp, ki)
        assert omega == pytest.approx(expected, abs=1e-9 * motor.k_S * torque)


def test_unstable_loop_is_refused() -> None:
    # Hurwitz for T_A·T_M·s³ + T_M·s² + (Kp + KΦ)s + Ki: stable iff Ki < (Kp + KΦ)/T_A.
    motor = get_lab_motor(1)
    limit = (10.0 + motor.k_phi) / motor.T_A
    assert steady_state_load_error(motor, 10.0, 0.99 * limit) == 0.0
    with pytest.raises(ValueError, match="not stable"):
        steady_state_load_error(motor, 10.0, 1.01 * limit)


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (lambda: step_specs(1.0, 0.0, 0.5), ValueError, r"T \(s\) must be > 0"),
        (lambda: step_specs(1.0, 0.1, 0.0), ValueError, "ξ = 0 never settles"),
        (lambda: step_specs(1.0, 0.1, math.nan), ValueError, "xi"),
        (lambda: step_specs(1.0, 0.1, 1e-5), ValueError, r"must be >= 0\.0001"),
        (lambda: second_order_step(0.1, "2", 0.1, 0.5), ValueError, "gain"),
        (lambda: step_specs(0.0, 0.1, 0.5), ValueError, "gain must be a finite number"),
        (lambda: step_specs(1.0, 0.1, 0.5, math.inf), ValueError, "amplitude"),
        (lambda: step_specs(True, 0.1, 0.5), ValueError, "gain"),
        (lambda: settling_time(0.1, 0.5, 1.0), ValueError, r"band must be a fraction in \(0, 1\)"),
        (lambda: motor_step_specs(AYASUN_2013), MotorParameterError, "SeparatelyExcitedMotor"),
        (lambda: motor_step_specs(get_lab_motor(1), 0.0), MotorParameterError, "must not be 0"),
        (lambda: starting_current(get_lab_motor(1), -5.0), MotorParameterError, "> 0"),
        (lambda: starting_current("lab-1", 220.0), MotorParameterError, "DCMotorParams"),
        (
            lambda: armature_current_step(get_lab_motor(1), -1.0, 220.0),
            MotorParameterError,
            r"t \(s\) must be finite and >= 0",
        ),
        (
            lambda: steady_state_load_error(get_lab_motor(1), 1.0, 0.0, math.nan),
            MotorParameterError,
            "load_torque",
        ),
        (lambda: load_disturbance_transfer(get_lab_motor(1), 0.0, 0.0), MarginError, "all zero"),
    ],
)
def test_bad_input_is_refused_with_a_reason(call, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        call()


def test_start_figure_is_a_png_and_refuses_mismatched_data(tmp_path) -> None:
    for variant, alpha in ((1, 2.5), (9, 3.0)):  # without and with a peak to mark
        motor = get_lab_motor(variant, alpha=alpha)
        specs = motor_step_specs(motor)
        t = np.linspace(0.0, 0.4, 201)
        speed = motor_speed_step(motor, t)
        current = armature_current_step(motor, t, motor.rated_voltage)
        peak = starting_current(motor, motor.rated_voltage)
        path = plot_start(tmp_path / f"start{variant}.png", t, speed, current, specs, peak)
        # 100 dpi, 7.5 × 6 in.
        assert matplotlib.image.imread(path).shape[:2] == (600, 750)
    with pytest.raises(ValueError, match="current has 200 values, expected 201"):
        plot_start(tmp_path / "x.png", t, speed, current[:-1], specs, peak)
    with pytest.raises(ValueError, match="speed must be finite"):
        plot_start(tmp_path / "x.png", t, np.full_like(t, np.nan), current, specs, peak)
