"""Tests of the event-driven exact motor simulator (dc_motor_sim.simulator).

Tolerances (float64 eps ≈ 2.2e-16):

- Closed-form discretization vs ``zoh_discretize`` (scipy ``expm``): 1e-12 relative to
  the largest entry of each column.  Both are exact methods; measured differences on
  these motors are below 4e-13 (about a thousand eps, mostly expm's own error, which
  grows with ``‖A‖·h``).
- Event-driven results vs one advance or vs a composition of exact transitions: 1e-12
  relative.  Each event adds a few eps of rounding; a few hundred events stay far below.
- Simulation vs scipy.signal / the analytic step response: 1e-9 relative to the
  steady-state speed (the brief's figure), with ~1e-13 actually observed: both sides are
  exact, only rounding differs.
- Steady states after ≥ 40 slow time constants (transient < e^-40 ≈ 4e-18): 1e-9.
- Noise statistics: two-sided 99.9 % intervals (chi-square for the variance, normal
  for the mean), with a fixed seed so the test is deterministic.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.signal
import scipy.stats

from dc_motor_sim.discretize import discretize_motor
from dc_motor_sim.load import LoadSchedule, scenario
from dc_motor_sim.model import AYASUN_2013, DCMotorParams, MotorParameterError, zoh_discretize
from dc_motor_sim.presets import get_lab_motor, get_motor
from dc_motor_sim.simulator import MotorSimulator, Sample

MS = 1_000_000  # ns
S = 1_000_000_000  # ns

P = AYASUN_2013


def _critical(p: DCMotorParams, factor: float = 1.0) -> DCMotorParams:
    """``p`` with Ra chosen so that the two eigenvalues coincide (times ``factor``)."""
    ra = p.La * (2.0 * math.sqrt(p.K * p.Ka / (p.J * p.La)) + p.B / p.J)
    return DCMotorParams(J=p.J, La=p.La, Ra=ra * factor, B=p.B, K=p.K, Ka=p.Ka)


# Motors covering every branch of the closed form: overdamped (Ayasun, lab motors),
# underdamped (small Ra: complex eigenvalues), critically and nearly critically damped
# (repeated eigenvalues: scaling and squaring) and stiff (|λ₁| ≪ |λ₂|).
MOTORS = {
    "ayasun": P,
    **{f"lab-{v}": get_motor(f"lab-{v}") for v in range(1, 13)},
    "underdamped": DCMotorParams(J=P.J, La=P.La, Ra=0.5, B=P.B, K=P.K, Ka=P.Ka),
    "critical": _critical(P),
    "near-critical": _critical(P, 1.0 + 1e-7),
    "stiff": DCMotorParams(J=1.0, La=1e-4, Ra=1.0, B=0.0, K=0.05, Ka=0.05),
}
INTERVALS = np.geomspace(1e-9, 10.0, 43)


def _eigen(p: DCMotorParams) -> tuple[float, float]:
    """Real eigenvalues (1/s) of the (ω, i_a) block, via numpy (for analytic responses)."""
    _, den = p.transfer_function()
    lam1, lam2 = np.roots(den)
    assert abs(lam1.imag) < 1e-12
    assert abs(lam2.imag) < 1e-12
    return float(lam1.real), float(lam2.real)


def _unit_step_speed(p: DCMotorParams, t: np.ndarray) -> np.ndarray:
    """Analytic speed response (rad/s) to a 1 V step at t = 0 from rest (distinct real poles)."""
    lam1, lam2 = _eigen(p)
    t = np.maximum(t, 0.0)
    return p.dc_gain() * (1.0 + (lam2 * np.exp(lam1 * t) - lam1 * np.exp(lam2 * t)) / (lam1 - lam2))


def _rel_col_err(a: np.ndarray, ref: np.ndarray) -> float:
    """Largest error relative to the largest entry of its column."""
    return float(np.max(np.abs(a - ref) / np.abs(ref).max(axis=0)))


# ---------------------------------------------------------------- the exact transition


@pytest.mark.parametrize("name", list(MOTORS))
def test_closed_form_matches_zoh_discretize(name: str) -> None:
    p = MOTORS[name]
    ss = p.state_space(with_position=True)
    inputs = np.hstack([ss.B, ss.E])
    worst = 0.0
    for h in INTERVALS:
        phi, gamma = discretize_motor(p, float(h))
        phi_ref, gamma_ref = zoh_discretize(ss.A, inputs, float(h))
        worst = max(worst, _rel_col_err(phi, phi_ref), _rel_col_err(gamma, gamma_ref))
    assert worst < 1e-12, worst


def test_zero_interval_is_identity() -> None:
    phi, gamma = discretize_motor(P, 0.0)
    assert np.array_equal(phi, np.eye(3))
    assert np.array_equal(gamma, np.zeros((3, 2)))


@pytest.mark.parametrize("h", [-1e-3, math.nan, math.inf])
def test_discretize_refuses_bad_interval(h: float) -> None:
    with pytest.raises(MotorParameterError, match="h"):
        discretize_motor(P, h)


def test_advance_applies_the_transition() -> None:
    x0 = np.array([3.0, -0.5, 1.0])
    sim = MotorSimulator(P, x0=x0, load=LoadSchedule(((0.0, 2e-3),)))
    sim.set_voltage(0, 7.0)
    sim.advance(47 * MS + 123)
    phi, gamma = discretize_motor(P, (47 * MS + 123) * 1e-9)
    expected = phi @ x0 + gamma @ np.array([7.0, 2e-3])
    np.testing.assert_allclose(sim.state, expected, rtol=1e-12)


# ---------------------------------------------------------------- event-driven exactness


def test_arbitrary_splits_equal_one_advance() -> None:
    # "Integrates exactly between events": the same end state however the interval is cut.
    rng = np.random.default_rng(42)
    end = 300 * MS
    cuts = np.unique(rng.integers(1, end, size=400)).tolist()
    load = LoadSchedule(((0.05, 1e-3), (0.1234567891, -2e-3), (0.2, 0.0)))
    whole = MotorSimulator(P, load=load, x0=[1.0, 0.2, 0.0])
    split = MotorSimulator(P, load=load, x0=[1.0, 0.2, 0.0])
    whole.set_voltage(0, 12.0)
    split.set_voltage(0, 12.0)
    whole.advance(end)
    for t in cuts:
        split.advance(t)
    split.advance(end)
    np.testing.assert_allclose(split.state, whole.state, rtol=1e-12)


def test_equal_time_is_a_no_op_and_backwards_is_refused() -> None:
    sim = MotorSimulator(P, start_ns=10 * MS)
    sim.set_voltage(10 * MS, 5.0)
    sim.advance(20 * MS)
    before = sim.state
    sim.advance(20 * MS)
    assert np.array_equal(sim.state, before)
    assert sim.time_ns == 20 * MS
    with pytest.raises(ValueError, match="backwards"):
        sim.advance(20 * MS - 1)
    with pytest.raises(ValueError, match="backwards"):
        sim.sample(0)
    assert sim.time_ns == 20 * MS


def test_times_must_be_integers() -> None:
    sim = MotorSimulator(P)
    with pytest.raises(TypeError, match="t_ns"):
        sim.advance(1.5e6)  # type: ignore[arg-type]
    sim.advance(np.int64(MS))  # numpy integers are fine
    assert sim.time_ns == MS


def test_step_response_matches_scipy_signal_and_steady_state() -> None:
    u = 12.0
    t = np.linspace(0.0, 2.0, 2001)  # 1 ms grid
    sim = MotorSimulator(P)
    sim.set_voltage(0, u)
    samples = [sim.sample(k * MS) for k in range(t.size)]
    omega = np.array([s.velocity for s in samples])
    current = np.array([s.current for s in samples])
    omega_ss, current_ss = P.steady_state(u)
    # scipy.signal.step on G(s) of eq. (2); lsim's ZOH/FOH is exact for a step input.
    num, den = P.transfer_function()
    _, omega_ref = scipy.signal.step((num, den), T=t)
    np.testing.assert_allclose(omega, u * omega_ref, rtol=0, atol=1e-9 * omega_ss)
    np.testing.assert_allclose(omega, u * _unit_step_speed(P, t), rtol=0, atol=1e-9 * omega_ss)
    # Current: I(s)/U(s) = (J·s + B)/(J·La·s² + (J·Ra + B·La)·s + Ra·B + K·Ka).
    den_i = [P.J * P.La, P.J * P.Ra + P.B * P.La, P.Ra * P.B + P.K * P.Ka]
    _, current_ref = scipy.signal.step(([P.J, P.B], den_i), T=t)
    scale = np.abs(current).max()
    np.testing.assert_allclose(current, u * current_ref, rtol=0, atol=1e-9 * scale)
    # Steady state: the slow pole is −2.30 1/s, so 20 s is 46 time constants.
    final = sim.sample(20 * S)
    assert final.velocity == pytest.approx(omega_ss, rel=1e-9)
    assert final.current == pytest.approx(current_ss, rel=1e-9)


def test_command_between_samples_takes_effect_at_its_instant() -> None:
    u1, u2 = 6.0, -3.0
    t_cmd = 123_456_789  # ns: between the 123 ms and 124 ms samples
    sim = MotorSimulator(P)
    sim.set_voltage(0, u1)
    samples = []
    for k in range(301):
        if k * MS > t_cmd and sim.time_ns < t_cmd:
            assert sim.set_voltage(t_cmd, u2) == u2
        samples.append(sim.sample(k * MS))
    t = np.array([s.t_ns for s in samples]) * 1e-9
    omega = np.array([s.velocity for s in samples])
    # Superposition: a step of u1 at 0 and a step of (u2 − u1) at the command instant.
    expected = u1 * _unit_step_speed(P, t) + (u2 - u1) * np.where(
        t >= t_cmd * 1e-9, _unit_step_speed(P, t - t_cmd * 1e-9), 0.0
    )
    scale = np.abs(expected).max()
    np.testing.assert_allclose(omega, expected, rtol=0, atol=1e-12 * scale)
    # The test discriminates: applying the command at the next sample would differ.
    late = u1 * _unit_step_speed(P, t) + (u2 - u1) * np.where(
        t >= 0.124, _unit_step_speed(P, t - 0.124), 0.0
    )
    assert np.abs(late - expected).max() > 1e-4 * scale
    assert samples[123].voltage == u1
    assert samples[124].voltage == u2


# ---------------------------------------------------------------- load schedule


def test_advance_across_a_load_step_equals_advance_to_it_then_on() -> None:
    t_step = 0.0471234567  # s
    load = LoadSchedule(((t_step, 5e-3),))
    sim = MotorSimulator(P, load=load, start_ns=7 * MS)
    sim.set_voltage(7 * MS, 10.0)
    sim.advance(7 * MS + 100 * MS)
    # By hand: exact transition to the step instant with T_l = 0, then with T_l = 5e-3.
    t1 = round(t_step * 1e9)
    phi1, gamma1 = discretize_motor(P, t1 * 1e-9)
    phi2, gamma2 = discretize_motor(P, (100 * MS - t1) * 1e-9)
    x1 = phi1 @ np.zeros(3) + gamma1 @ [10.0, 0.0]
    x2 = phi2 @ x1 + gamma2 @ [10.0, 5e-3]
    np.testing.assert_allclose(sim.state, x2, rtol=1e-12)
    assert sim.load_torque == 5e-3


def test_sample_reports_load_right_continuously() -> None:
    sim = MotorSimulator(P, load=LoadSchedule(((0.0, 1.0), (0.002, 2.0))))
    assert sim.load_torque == 1.0  # a step at t = 0 applies from the start
    assert sim.sample(MS).load_torque == 1.0
    assert sim.sample(2 * MS).load_torque == 2.0


def test_lab_motor_rated_load_drop_is_delta_omega_of_eq_3_21() -> None:
    # Doc 003 §3.6 item 2.3 on lab motor 1: start at the rated 220 V, apply the rated load
    # in steady state, remove it.  Slowest pole −12.3 1/s: 3 s is 37 time constants.
    motor = get_lab_motor(1)
    torque = motor.load_torque_rated()
    sim = MotorSimulator(
        motor.to_params(), load=scenario("load_in_steady_state", torque, t_on=3.0, t_off=6.0)
    )
    sim.set_voltage(0, motor.rated_voltage)
    no_load = sim.sample(3 * S)  # the load switches on at this instant; the state is continuous
    loaded = sim.sample(6 * S - 1)
    unloaded = sim.sample(9 * S)
    assert no_load.velocity == pytest.approx(motor.omega_no_load, rel=1e-9)  # eq. 3.19
    assert loaded.velocity == pytest.approx(motor.omega_load, rel=1e-9)  # eq. 3.18
    drop = no_load.velocity - loaded.velocity
    assert drop == pytest.approx(motor.delta_omega, rel=1e-9)  # eq. 3.21
    assert drop == pytest.approx(motor.k_S * torque, rel=1e-9)  # eq. 3.26
    assert loaded.current == pytest.approx(motor.nameplate.i_load_a, rel=1e-9)
    assert unloaded.velocity == pytest.approx(motor.omega_no_load, rel=1e-9)


def test_lab_motor_load_at_start_reaches_loaded_steady_state() -> None:
    motor = get_lab_motor(1)
    params = motor.to_params()
    torque = motor.load_torque_rated()
    sim = MotorSimulator(params, load=scenario("load_at_start", torque))
    sim.set_voltage(0, motor.rated_voltage)
    omega_ss, current_ss = params.steady_state(motor.rated_voltage, torque)
    final = sim.sample(3 * S)
    assert final.velocity == pytest.approx(omega_ss, rel=1e-9)
    assert final.current == pytest.approx(current_ss, rel=1e-9)


def test_set_load_at_runtime_keeps_the_schedule_origin() -> None:
    sim = MotorSimulator(P, start_ns=S)
    sim.advance(S + 10 * MS)
    sim.set_load(LoadSchedule(((0.005, 1.0), (0.02, 3.0))))  # 5 ms is already past
    assert sim.load_torque == 1.0
    assert sim.sample(S + 20 * MS).load_torque == 3.0
    assert sim.load.steps == ((0.005, 1.0), (0.02, 3.0))


# ---------------------------------------------------------------- saturation and commands


def test_voltage_saturates_to_v_max() -> None:
    sim = MotorSimulator(P, v_max=5.0)
    assert sim.set_voltage(0, 12.0) == 5.0
    assert sim.voltage == 5.0
    assert sim.requested_voltage == 12.0
    assert sim.set_voltage(MS, -12.0) == -5.0
    assert sim.set_voltage(2 * MS, 3.5) == 3.5
    assert sim.sample(3 * MS).voltage == 3.5


def test_set_v_max_resaturates_the_held_command() -> None:
    sim = MotorSimulator(P, v_max=5.0)
    sim.set_voltage(0, 12.0)
    sim.set_v_max(10.0)
    assert sim.voltage == 10.0
    sim.set_v_max(math.inf)
    assert sim.voltage == 12.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_voltage_is_refused_without_advancing(bad: float) -> None:
    sim = MotorSimulator(P)
    sim.set_voltage(0, 2.0)
    with pytest.raises(ValueError, match="finite"):
        sim.set_voltage(5 * MS, bad)
    assert sim.time_ns == 0
    assert sim.voltage == 2.0


@pytest.mark.parametrize("bad", ["1.0", None, True])
def test_non_numeric_voltage_is_refused(bad: object) -> None:
    with pytest.raises(TypeError, match="voltage"):
        MotorSimulator(P).set_voltage(0, bad)  # type: ignore[arg-type]


def test_safe_state_zeroes_voltage_until_the_next_command() -> None:
    sim = MotorSimulator(P, v_max=20.0)
    sim.set_voltage(0, 12.0)
    sim.safe_state(10 * MS)
    assert sim.voltage == 0.0
    assert not sim.tripped
    sim.set_v_max(30.0)  # must not revive the old command
    assert sim.voltage == 0.0
    assert sim.set_voltage(20 * MS, 4.0) == 4.0


# ---------------------------------------------------------------- divergence guard


def test_trip_holds_zero_voltage_until_reset() -> None:
    omega_trip = 50.0
    sim = MotorSimulator(P, omega_trip=omega_trip)
    sim.set_voltage(0, 100.0)  # steady state ≈ 3360 rad/s: far above the guard
    previous = sim.sample(0)
    k = 0
    while not sim.tripped:
        k += 1
        previous, current = sim.sample((k - 1) * MS), sim.sample(k * MS)
    # Detected at the first event where |ω| > omega_trip, and that event's time is recorded.
    assert abs(previous.velocity) <= omega_trip < abs(current.velocity)
    assert sim.trip_time_ns == k * MS
    assert sim.trip_count == 1
    assert current.voltage == 0.0
    assert sim.set_voltage((k + 1) * MS, 100.0) == 0.0  # commands are refused while tripped
    speeds = [sim.sample((k + 1) * MS + j * 100 * MS).velocity for j in range(1, 60)]
    assert all(b < a for a, b in itertools.pairwise(speeds))  # decays
    assert speeds[-1] < 0.01 * omega_trip
    assert sim.tripped  # still tripped although the speed is back below the guard
    sim.reset_trip()
    assert not sim.tripped
    assert sim.trip_time_ns is None
    assert sim.voltage == 0.0  # the stale command is not re-applied
    t = sim.time_ns
    assert sim.set_voltage(t, 1.0) == 1.0
    assert sim.sample(t + 100 * MS).velocity > speeds[-1]


def test_reset_while_still_too_fast_trips_again_at_the_next_advance() -> None:
    sim = MotorSimulator(P, omega_trip=10.0)
    sim.set_voltage(0, 100.0)
    sim.advance(100 * MS)
    assert sim.tripped
    sim.reset_trip()
    sim.advance(100 * MS)  # equal time: no-op, no re-check
    assert not sim.tripped
    sim.advance(100 * MS + 1)
    assert sim.tripped
    assert sim.trip_time_ns == 100 * MS + 1
    assert sim.trip_count == 2


def test_set_omega_trip_applies_at_next_advance() -> None:
    sim = MotorSimulator(P)
    sim.set_voltage(0, 12.0)
    sim.advance(S)
    sim.set_omega_trip(1.0)
    assert not sim.tripped
    sim.advance(S + 1)
    assert sim.tripped


# ---------------------------------------------------------------- noise


def test_velocity_noise_statistics() -> None:
    std, n = 0.25, 4000
    sim = MotorSimulator(P, noise_std=std, seed=1234)
    sim.set_voltage(0, 12.0)
    residual = np.empty(n)
    for k in range(n):
        sample = sim.sample(k * MS)
        residual[k] = sample.velocity - sim.state[0]
    chi2 = (n - 1) * residual.var(ddof=1) / std**2
    lo, hi = scipy.stats.chi2.ppf([0.0005, 0.9995], n - 1)
    assert lo < chi2 < hi
    assert abs(residual.mean()) < scipy.stats.norm.ppf(0.9995) * std / math.sqrt(n)


def _run(sim: MotorSimulator, n: int = 600) -> list[Sample]:
    sim.set_voltage(0, 12.0)
    out = []
    for k in range(1, n + 1):
        if k == 300:
            sim.set_voltage(k * MS - 250_000, -4.0)
        out.append(sim.sample(k * MS))
    return out


def test_noise_is_deterministic_under_a_seed() -> None:
    a = _run(MotorSimulator(P, noise_std=0.1, seed=7))
    b = _run(MotorSimulator(P, noise_std=0.1, seed=7))
    c = _run(MotorSimulator(P, noise_std=0.1, seed=8))
    assert a == b
    assert [s.velocity for s in a] != [s.velocity for s in c]


def test_noise_never_enters_the_state() -> None:
    noisy_sim = MotorSimulator(P, noise_std=5.0, seed=3)
    clean_sim = MotorSimulator(P)
    noisy, clean = _run(noisy_sim), _run(clean_sim)
    assert np.array_equal(noisy_sim.state, clean_sim.state)  # bit for bit
    for a, b in zip(noisy, clean, strict=True):
        assert (a.position, a.current, a.voltage) == (b.position, b.current, b.voltage)
    assert any(a.velocity != b.velocity for a, b in zip(noisy, clean, strict=True))


def test_set_noise_reseeds_and_changes_std() -> None:
    sim = MotorSimulator(P, noise_std=0.1, seed=1)
    _run(sim, 50)
    sim.set_noise(0.2, seed=9)
    fresh = MotorSimulator(P, noise_std=0.2, seed=9)
    fresh.advance(sim.time_ns)
    t = sim.time_ns + MS
    a, b = sim.sample(t), fresh.sample(t)
    # Same draw scaled by the same std; the subtraction rounds at the scale of ω (~20 rad/s).
    assert a.velocity - sim.state[0] == pytest.approx(b.velocity - fresh.state[0], abs=1e-13)
    sim.set_noise(0.0)
    assert sim.sample(t + MS).velocity == sim.state[0]
    assert sim.noise_std == 0.0


# ---------------------------------------------------------------- runtime parameters and cache


def test_set_params_applies_from_the_current_time() -> None:
    lab = get_motor("lab-3")
    sim = MotorSimulator(P)
    sim.set_voltage(0, 12.0)
    sim.advance(50 * MS)
    x1 = sim.state
    sim.set_params(lab)
    assert sim.cache_info()[0] == 0
    sim.advance(80 * MS)
    phi, gamma = discretize_motor(lab, 30 * MS * 1e-9)
    np.testing.assert_allclose(sim.state, phi @ x1 + gamma @ [12.0, 0.0], rtol=1e-12)
    assert sim.params is lab


def test_cache_is_bounded_lru_and_hits_are_exact() -> None:
    sim = MotorSimulator(P, cache_size=2)
    ref = MotorSimulator(P, cache_size=1)
    sim.set_voltage(0, 3.0)
    ref.set_voltage(0, 3.0)
    t = 0
    for dt in [MS, 2 * MS, MS, 3 * MS, MS, 2 * MS] * 5:
        t += dt
        sim.advance(t)
        ref.advance(t)
        assert sim.cache_info()[0] <= 2
    assert sim.cache_info() == (2, 2)
    assert np.array_equal(sim.state, ref.state)


def test_initial_state_and_properties() -> None:
    sim = MotorSimulator(P, x0=(1.0, 2.0, 3.0), start_ns=-5)
    assert sim.time_ns == -5
    assert sim.start_ns == -5
    state = sim.state
    state[0] = 99.0  # a copy: the simulator is unaffected
    assert sim.state.tolist() == [1.0, 2.0, 3.0]
    sample = sim.sample(-5)
    assert sample == Sample(-5, 3.0, 1.0, 2.0, 0.0, 0.0)
    assert (sim.v_max, sim.omega_trip, sim.noise_std) == (math.inf, math.inf, 0.0)


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"v_max": 0.0}, "v_max"),
        ({"v_max": -1.0}, "v_max"),
        ({"v_max": math.nan}, "v_max"),
        ({"v_max": "12"}, "v_max"),
        ({"v_max": True}, "v_max"),
        ({"noise_std": -0.1}, "noise_std"),
        ({"noise_std": math.nan}, "noise_std"),
        ({"noise_std": math.inf}, "noise_std"),
        ({"omega_trip": 0.0}, "omega_trip"),
        ({"omega_trip": -5.0}, "omega_trip"),
        ({"omega_trip": math.nan}, "omega_trip"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": True}, "seed"),
        ({"load": [(0.0, 1.0)]}, "load"),
        ({"start_ns": 1.5}, "start_ns"),
        ({"x0": [1.0, 2.0]}, "x0"),
        ({"x0": [1.0, math.nan, 0.0]}, "x0"),
        ({"x0": "abc"}, "x0"),
        ({"cache_size": 0}, "cache_size"),
    ],
)
def test_bad_constructor_argument_names_it(kwargs: dict, name: str) -> None:
    with pytest.raises(MotorParameterError, match=name):
        MotorSimulator(P, **kwargs)


def test_bad_params_names_it() -> None:
    with pytest.raises(MotorParameterError, match="params"):
        MotorSimulator("ayasun")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("setter", "args", "name"),
    [
        ("set_v_max", (0.0,), "v_max"),
        ("set_noise", (-1.0,), "noise_std"),
        ("set_noise", (0.1, -3), "seed"),
        ("set_omega_trip", (math.nan,), "omega_trip"),
        ("set_params", (None,), "params"),
        ("set_load", ((1.0, 2.0),), "load"),
    ],
)
def test_bad_runtime_setting_names_it_and_changes_nothing(
    setter: str, args: tuple, name: str
) -> None:
    sim = MotorSimulator(P, v_max=10.0, noise_std=0.5, omega_trip=100.0)
    with pytest.raises(MotorParameterError, match=name):
        getattr(sim, setter)(*args)
    assert (sim.v_max, sim.noise_std, sim.omega_trip, sim.params) == (10.0, 0.5, 100.0, P)
