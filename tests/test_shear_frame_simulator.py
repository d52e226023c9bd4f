"""Tests of the event-driven exact shear-frame simulator (shear_frame_sim.simulator).

The simulator integrates M·x'' + C·x' + K·x = e_j·u − M·1·a_g exactly between events with one
matrix exponential per interval length. It is checked against two independent solutions:

- scipy's ``solve_ivp`` (DOP853, rtol 1e-13, atol 1e-16), integrating the same first-order
  system piece by piece between the same events (so that no step straddles a jump of the
  inputs);
- modal superposition: each mode of the frame (``ShearFrame.modes``) as a damped oscillator
  with a closed-form response to a constant load, written here from scratch.

Tolerances (float64 eps ≈ 2.2e-16):

- Simulation vs either independent solution: 1e-9 relative to the largest |state| of the run
  (the brief's figure). Both sides are exact up to rounding and the integrator's tolerance;
  measured differences are near 1e-13.
- Transition matrices vs the modal closed form: 1e-10 relative to the largest entry (expm's
  own error grows with ‖A‖·h, about 80·h here; at h = 10 s this is still far below).
- Splitting an interval: 1e-12 relative (a few eps of rounding per event).
- Static deflection after 4000 s: the slowest mode decays as exp(−ζ₁λ₁t) = exp(−0.0018 ·
  11.385 · 4000) ≈ e^-82, so the transient is far below the 1e-9 tolerance.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shear_frame_sim.ground import GroundMotion
from shear_frame_sim.model import ShearFrame, ShearFrameError, get_frame
from shear_frame_sim.simulator import (
    FrameSample,
    ShearFrameSimulator,
    discretize_frame,
    state_matrices,
)

MS = 1_000_000  # ns
S = 1_000_000_000  # ns

DAMPED = get_frame("udwadia5")
UNDAMPED = get_frame("udwadia5-undamped")
# An irregular frame: unequal masses and stiffnesses, different modal damping.
IRREGULAR = ShearFrame((2.0, 1.5, 1.0), (3000.0, 2000.0, 900.0), (0.02, 0.05, 0.01), "irregular")
FRAMES = {"udwadia5": DAMPED, "udwadia5-undamped": UNDAMPED, "irregular": IRREGULAR}


# ---------------------------------------------------------------- independent references


def _modal_step(
    frame: ShearFrame, x: np.ndarray, v: np.ndarray, load: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Advance by ``dt`` s under the constant nodal load ``load`` (N), by modal superposition.

    With mass-normalised shapes Φ (Φᵀ M Φ = I), q = Φᵀ M x obeys q'' + 2ζλ q' + λ² q = Φᵀ·load,
    mode by mode: q(t) = p/λ² + e^{−ζλt}[e·cos λ_d t + (q'₀ + ζλ e)/λ_d·sin λ_d t],
    e = q₀ − p/λ², λ_d = λ√(1 − ζ²).
    """
    md = frame.modes
    phi = md.shapes
    m = frame.mass_matrix
    q0 = phi.T @ m @ x
    dq0 = phi.T @ m @ v
    p = phi.T @ load
    lam, zeta = md.frequencies, md.ratios
    lam_d = lam * np.sqrt(1.0 - zeta**2)
    qs = p / lam**2
    e = q0 - qs
    decay = np.exp(-zeta * lam * dt)
    c, s = np.cos(lam_d * dt), np.sin(lam_d * dt)
    q = qs + decay * (e * c + (dq0 + zeta * lam * e) / lam_d * s)
    dq = decay * (dq0 * c - (lam**2 * e + zeta * lam * dq0) / lam_d * s)
    return phi @ q, phi @ dq


def _modal_transition(frame: ShearFrame, actuator: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Φ and Γ = [γ_u γ_g] over ``h`` built column by column from :func:`_modal_step`."""
    n = frame.n
    phi = np.zeros((2 * n, 2 * n))
    for k in range(2 * n):
        z = np.zeros(2 * n)
        z[k] = 1.0
        x, v = _modal_step(frame, z[:n], z[n:], np.zeros(n), h)
        phi[:, k] = np.concatenate((x, v))
    e_j = np.zeros(n)
    e_j[actuator - 1] = 1.0
    ground = -frame.mass_matrix @ np.ones(n)  # −M·1 per m/s² of a_g
    gamma = np.zeros((2 * n, 2))
    for col, load in enumerate((e_j, ground)):
        x, v = _modal_step(frame, np.zeros(n), np.zeros(n), load, h)
        gamma[:, col] = np.concatenate((x, v))
    return phi, gamma


def _events(seed: int, end_ns: int, count: int) -> list[int]:
    rng = np.random.default_rng(seed)
    return sorted({int(t) for t in rng.integers(1, end_ns, count)})


def _reference(
    frame: ShearFrame,
    actuator: int,
    commands: dict[int, float],
    ground: GroundMotion | None,
    ground_start_ns: int,
    end_ns: int,
    *,
    x0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    method: str,
) -> np.ndarray:
    """The state at ``end_ns`` from 0, piecewise between every input change, independently."""
    n = frame.n
    changes = set(commands) | {0, end_ns}
    values: dict[int, float] = {}
    if ground is not None:
        # Breakpoints by index (no float search): value k on [t_k, t_{k+1}), 0 from the end.
        for k, t in enumerate(ground.times.tolist()):
            values[ground_start_ns + round(t * 1e9)] = float(ground.accel[k])
        values[ground_start_ns + round(ground.end * 1e9)] = 0.0
        changes |= {t for t in values if t <= end_ns}
    times = sorted(t for t in changes if 0 <= t <= end_ns)
    x = np.zeros(n) if x0 is None else np.asarray(x0, float)
    v = np.zeros(n) if v0 is None else np.asarray(v0, float)
    u = ag = 0.0
    a, b = state_matrices(frame, actuator)
    e_j = np.zeros(n)
    e_j[actuator - 1] = 1.0
    for t0, t1 in itertools.pairwise(times):
        u = commands.get(t0, u)
        ag = values.get(t0, ag)
        dt = (t1 - t0) * 1e-9
        if method == "modal":
            load = e_j * u - frame.mass_matrix @ np.ones(n) * ag
            x, v = _modal_step(frame, x, v, load, dt)
        else:
            inputs = np.array([u, ag])
            sol = solve_ivp(
                lambda _t, z, inputs=inputs: a @ z + b @ inputs,
                (0.0, dt),
                np.concatenate((x, v)),
                method="DOP853",
                rtol=1e-13,
                atol=1e-16,
            )
            x, v = sol.y[:n, -1], sol.y[n:, -1]
    return np.concatenate((x, v))


def _ground(seed: int = 7, samples: int = 250, dt: float = 0.01) -> GroundMotion:
    rng = np.random.default_rng(seed)
    return GroundMotion.uniform(dt, 3.0 * rng.standard_normal(samples), "test")


def _run(sim: ShearFrameSimulator, commands: dict[int, float], samples: list[int]) -> None:
    for t in sorted(set(commands) | set(samples)):
        if t in samples:
            sim.sample(t)
        if t in commands:
            sim.set_force(t, commands[t])


# ---------------------------------------------------------------- transition matrices


@pytest.mark.parametrize("name", sorted(FRAMES))
@pytest.mark.parametrize("h", [1e-6, 1e-3, 0.004, 0.1, 1.0, 10.0])
def test_transition_matches_modal_closed_form(name: str, h: float) -> None:
    frame = FRAMES[name]
    phi, gamma = discretize_frame(frame, 2, h)
    ref_phi, ref_gamma = _modal_transition(frame, 2, h)
    assert np.max(np.abs(phi - ref_phi)) <= 1e-10 * np.max(np.abs(ref_phi))
    for col in range(2):
        scale = np.max(np.abs(ref_gamma[:, col]))
        assert np.max(np.abs(gamma[:, col] - ref_gamma[:, col])) <= 1e-10 * scale


def test_zero_interval_is_identity() -> None:
    phi, gamma = discretize_frame(DAMPED, 4, 0.0)
    np.testing.assert_array_equal(phi, np.eye(10))
    np.testing.assert_array_equal(gamma, np.zeros((10, 2)))


@pytest.mark.parametrize("h", [-1e-3, math.inf, math.nan, True])
def test_discretize_refuses_bad_interval(h: float) -> None:
    with pytest.raises(ShearFrameError, match="h"):
        discretize_frame(DAMPED, 4, h)


def test_state_matrices_are_the_frame_equation() -> None:
    # z' = A z + B [u, a_g], z = [x, x']: the lower block row is M⁻¹(e_j u − M1 a_g − C x' − K x).
    a, b = state_matrices(IRREGULAR, 2)
    m_inv = np.linalg.inv(IRREGULAR.mass_matrix)
    np.testing.assert_allclose(a[3:, :3], -m_inv @ IRREGULAR.stiffness_matrix, rtol=1e-15)
    np.testing.assert_allclose(a[3:, 3:], -m_inv @ IRREGULAR.damping_matrix, rtol=1e-15)
    np.testing.assert_array_equal(a[:3, 3:], np.eye(3))
    np.testing.assert_array_equal(b[:, 0], [0, 0, 0, 0, 1 / 1.5, 0])
    np.testing.assert_array_equal(b[:, 1], [0, 0, 0, -1, -1, -1])
    with pytest.raises(ShearFrameError, match="actuator storey 4"):
        state_matrices(IRREGULAR, 4)


# ---------------------------------------------------------------- against independent solutions


@pytest.mark.parametrize("name", sorted(FRAMES))
@pytest.mark.parametrize("method", ["modal", "solve_ivp"])
def test_events_with_commands_and_ground_match_independent_solutions(
    name: str, method: str
) -> None:
    frame = FRAMES[name]
    end = 1 * S if method == "solve_ivp" else 3 * S
    ground = _ground(samples=150 if method == "solve_ivp" else 400)
    g0 = 123_456_789  # not on the sample grid
    rng = np.random.default_rng(11)
    commands = {t: float(rng.normal(0.0, 50.0)) for t in _events(1, end, 40)}
    samples = list(range(MS, end + 1, MS)) if method == "modal" else list(range(MS, end, 7 * MS))
    sim = ShearFrameSimulator(frame, 3, ground=ground, ground_start_ns=g0)
    _run(sim, commands, samples)
    sim.advance(end)
    ref = _reference(frame, 3, commands, ground, g0, end, method=method)
    assert np.max(np.abs(ref)) > 1e-3  # the run moved the frame
    assert np.max(np.abs(sim.state - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_free_vibration_from_initial_vectors_matches_modal_solution() -> None:
    x0 = np.array([0.01, -0.02, 0.0, 0.005, 0.03])
    v0 = np.array([0.0, 0.1, -0.2, 0.0, 0.05])
    sim = ShearFrameSimulator(UNDAMPED, 4, x0=x0, v0=v0)
    np.testing.assert_array_equal(sim.state, np.concatenate((x0, v0)))
    for t in range(MS, 2 * S + 1, MS):
        sim.sample(t)
    x, v = _modal_step(UNDAMPED, x0, v0, np.zeros(5), 2.0)
    ref = np.concatenate((x, v))
    assert np.max(np.abs(sim.state - ref)) <= 1e-9 * np.max(np.abs(ref))
    # Undamped: the energy ½x'ᵀMx' + ½xᵀKx is conserved.
    k = UNDAMPED.stiffness_matrix

    def energy(z: np.ndarray) -> float:
        return 0.5 * z[5:] @ z[5:] + 0.5 * z[:5] @ k @ z[:5]

    assert energy(sim.state) == pytest.approx(energy(np.concatenate((x0, v0))), rel=1e-10)


def test_constant_force_and_ground_reach_the_static_deflection() -> None:
    # Static: K x = e_j u − M 1 a_g.
    u, ag = 25.0, -0.4
    ground = GroundMotion(np.array([0.0]), np.array([ag]), 1e5)
    sim = ShearFrameSimulator(DAMPED, 4, ground=ground, start_ns=0)
    sim.set_force(0, u)
    for t in range(S, 4000 * S + 1, S):
        sim.advance(t)
    e_j = np.zeros(5)
    e_j[3] = 1.0
    x_static = np.linalg.solve(DAMPED.stiffness_matrix, e_j * u - np.ones(5) * ag)
    np.testing.assert_allclose(sim.state[:5], x_static, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sim.state[5:], 0.0, atol=1e-12)


# ---------------------------------------------------------------- events and splitting


def test_arbitrary_splits_equal_one_advance() -> None:
    ground = _ground(samples=60)
    one = ShearFrameSimulator(DAMPED, 4, ground=ground, ground_start_ns=5 * MS, x0=[0.01] * 5)
    many = ShearFrameSimulator(DAMPED, 4, ground=ground, ground_start_ns=5 * MS, x0=[0.01] * 5)
    one.set_force(0, 10.0)
    many.set_force(0, 10.0)
    end = 700 * MS
    one.advance(end)
    for t in _events(3, end, 500):
        many.advance(t)
    many.advance(end)
    scale = np.max(np.abs(one.state))
    assert np.max(np.abs(one.state - many.state)) <= 1e-12 * scale


def test_equal_time_is_a_no_op_and_backwards_is_refused() -> None:
    sim = ShearFrameSimulator(DAMPED, 4, x0=[0.01] * 5, start_ns=10 * MS)
    before = sim.state
    sim.advance(10 * MS)
    np.testing.assert_array_equal(sim.state, before)
    sim.advance(20 * MS)
    with pytest.raises(ValueError, match="backwards"):
        sim.advance(19 * MS)
    with pytest.raises(ValueError, match="backwards"):
        sim.set_force(19 * MS, 1.0)
    assert sim.time_ns == 20 * MS


@pytest.mark.parametrize("bad", [1.5, True, "1", None])
def test_times_must_be_integers(bad: object) -> None:
    sim = ShearFrameSimulator(DAMPED, 4)
    with pytest.raises(TypeError, match="integer number of ns"):
        sim.advance(bad)  # type: ignore[arg-type]
    sim.advance(np.int64(5))
    assert sim.time_ns == 5


def test_command_between_samples_takes_effect_at_its_instant() -> None:
    sim = ShearFrameSimulator(DAMPED, 4)
    sim.sample(MS)
    applied_at = MS + 400_000  # 0.4 ms after the sample
    assert sim.set_force(applied_at, 20.0) == 20.0
    sample = sim.sample(2 * MS)
    ref = _reference(DAMPED, 4, {applied_at: 20.0}, None, 0, 2 * MS, method="modal")
    # Relative to the largest entry: the modal formula cancels for the storeys far from the
    # force (p/λ² minus a nearly equal term), so their own relative error is not 1e-9.
    scale = np.max(np.abs(ref[:5]))
    assert np.max(np.abs(sample.position - ref[:5])) <= 1e-9 * scale
    # The force acts on storey 4 only: over 0.6 ms its acceleration dominates.
    assert np.argmax(np.abs(sample.velocity)) == 3
    assert sample.force == 20.0


def test_ground_breakpoints_are_events_and_sampled_right_continuously() -> None:
    ground = GroundMotion(np.array([0.0, 0.01, 0.02]), np.array([1.0, -2.0, 0.5]), 0.03)
    g0 = 100 * MS
    sim = ShearFrameSimulator(DAMPED, 4, ground=ground, ground_start_ns=g0, ground_scale=2.0)
    assert sim.ground_breakpoints_ns == (g0, g0 + 10 * MS, g0 + 20 * MS, g0 + 30 * MS)
    assert sim.sample(g0 - 1).ground_accel == 0.0  # before the record
    np.testing.assert_array_equal(sim.state, np.zeros(10))  # the ground was at rest
    assert sim.sample(g0).ground_accel == 2.0  # at the instant: the new value (x 2)
    assert sim.sample(g0 + 10 * MS - 1).ground_accel == 2.0
    assert sim.sample(g0 + 10 * MS).ground_accel == -4.0
    assert sim.sample(g0 + 25 * MS).ground_accel == 1.0
    assert sim.sample(g0 + 30 * MS).ground_accel == 0.0  # the end: at rest again
    # One advance across all breakpoints equals the piecewise reference.
    one = ShearFrameSimulator(DAMPED, 4, ground=ground, ground_start_ns=g0, ground_scale=2.0)
    one.advance(g0 + 45 * MS)
    sim.advance(g0 + 45 * MS)
    ref = _reference(DAMPED, 4, {}, ground.scaled(2.0), g0, g0 + 45 * MS, method="modal")
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(one.state - ref)) <= 1e-9 * scale
    assert np.max(np.abs(sim.state - ref)) <= 1e-9 * scale


def test_ground_acts_as_the_incoming_force_minus_m_ag() -> None:
    # Document 001 §6: the incoming force per storey is −m_i·a_g. A uniform ground acceleration
    # and the equivalent nodal forces give the same motion (here on the irregular frame, where
    # the masses differ).
    ag = 1.5
    ground = GroundMotion(np.array([0.0]), np.array([ag]), 10.0)
    by_ground = ShearFrameSimulator(IRREGULAR, 1, ground=ground)
    by_ground.advance(S)
    x, v = _modal_step(IRREGULAR, np.zeros(3), np.zeros(3), -np.array(IRREGULAR.masses) * ag, 1.0)
    ref = np.concatenate((x, v))
    assert np.max(np.abs(by_ground.state - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_set_ground_scale_applies_from_the_current_time() -> None:
    ground = GroundMotion(np.array([0.0]), np.array([1.0]), 10.0)
    sim = ShearFrameSimulator(DAMPED, 4, ground=ground)
    sim.advance(300 * MS)
    sim.set_ground_scale(-3.0)
    assert sim.ground_accel == -3.0
    sim.advance(700 * MS)
    x, v = _modal_step(DAMPED, np.zeros(5), np.zeros(5), -np.ones(5) * 1.0, 0.3)
    x, v = _modal_step(DAMPED, x, v, np.ones(5) * 3.0, 0.4)
    ref = np.concatenate((x, v))
    assert np.max(np.abs(sim.state - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_set_ground_replaces_the_record_and_keeps_its_origin() -> None:
    sim = ShearFrameSimulator(DAMPED, 4, ground_start_ns=50 * MS)
    sim.advance(60 * MS)
    ground = GroundMotion.uniform(0.02, [1.0, 2.0, 3.0])
    sim.set_ground(ground)
    assert sim.ground is ground
    assert sim.ground_accel == 1.0  # 10 ms into the record's first interval
    sim.advance(70 * MS)
    assert sim.ground_accel == 2.0
    sim.set_ground(None)
    assert sim.ground_accel == 0.0
    assert sim.ground_breakpoints_ns == ()


def test_record_instants_closer_than_a_ns_are_refused() -> None:
    ground = GroundMotion(np.array([0.0, 2e-10]), np.array([1.0, 2.0]), 1e-9)
    with pytest.raises(ShearFrameError, match="1 ns apart"):
        ShearFrameSimulator(DAMPED, 4, ground=ground)


# ---------------------------------------------------------------- force, limit, safe state, trip


def test_force_is_clipped_to_the_limit_and_set_force_limit_reclips() -> None:
    sim = ShearFrameSimulator(DAMPED, 4, force_limit=100.0)
    assert sim.set_force(0, 250.0) == 100.0
    assert sim.requested_force == 250.0
    assert sim.set_force(1, -250.0) == -100.0
    sim.set_force_limit(300.0)
    assert sim.force == -250.0
    sim.set_force_limit(math.inf)
    assert sim.set_force(2, 1e8) == 1e8


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_force_is_refused_without_advancing(bad: float) -> None:
    sim = ShearFrameSimulator(DAMPED, 4)
    sim.set_force(0, 5.0)
    with pytest.raises(ValueError, match="finite"):
        sim.set_force(MS, bad)
    assert sim.time_ns == 0
    assert sim.force == 5.0


@pytest.mark.parametrize("bad", ["1", None, True, [1.0]])
def test_non_numeric_force_is_refused(bad: object) -> None:
    sim = ShearFrameSimulator(DAMPED, 4)
    with pytest.raises(TypeError, match="real number"):
        sim.set_force(0, bad)  # type: ignore[arg-type]


def test_safe_state_zeroes_the_force_until_the_next_command() -> None:
    sim = ShearFrameSimulator(DAMPED, 4)
    sim.set_force(0, 30.0)
    sim.safe_state(10 * MS)
    assert sim.force == 0.0
    assert sim.requested_force == 0.0
    assert not sim.tripped
    sim.advance(20 * MS)
    ref = _reference(DAMPED, 4, {0: 30.0, 10 * MS: 0.0}, None, 0, 20 * MS, method="modal")
    assert np.max(np.abs(sim.state - ref)) <= 1e-9 * np.max(np.abs(ref))
    assert sim.set_force(20 * MS, 7.0) == 7.0


def test_trip_holds_zero_force_until_reset() -> None:
    sim = ShearFrameSimulator(UNDAMPED, 5, x_trip=0.05)
    sim.set_force(0, 200.0)  # static top deflection 200·5/1600 = 0.625 m: it will trip
    t = 0
    while not sim.tripped:
        t += MS
        sample = sim.sample(t)
    assert sim.trip_time_ns == t
    assert sim.trip_count == 1
    assert np.max(np.abs(sample.position)) > 0.05
    assert sample.force == 0.0
    assert sim.force == 0.0
    assert sim.set_force(t + MS, 200.0) == 0.0  # refused while tripped
    # Held: the frame now vibrates freely; still beyond the threshold, it stays tripped.
    sim.advance(t + 2 * MS)
    assert sim.tripped
    assert sim.trip_count == 1
    sim.reset_trip()
    assert not sim.tripped
    assert sim.trip_time_ns is None
    assert sim.force == 0.0
    assert sim.requested_force == 0.0
    sim.advance(t + 3 * MS)  # still beyond 0.05 m: trips again at the next advance
    assert sim.tripped
    assert sim.trip_count == 2
    assert sim.trip_time_ns == t + 3 * MS


def test_set_x_trip_applies_at_the_next_advance() -> None:
    sim = ShearFrameSimulator(DAMPED, 4, x0=[0.0, 0.0, 0.0, 0.2, 0.0])
    sim.set_x_trip(0.1)
    assert not sim.tripped
    sim.advance(1)
    assert sim.tripped
    sim.reset_trip()
    sim.set_x_trip(math.inf)
    sim.advance(2)
    assert not sim.tripped


def test_sample_fields_and_copies() -> None:
    sim = ShearFrameSimulator(DAMPED, 2, x0=[1e-3] * 5, start_ns=3 * MS)
    sim.set_force(3 * MS, -4.0)
    sample = sim.sample(4 * MS)
    assert isinstance(sample, FrameSample)
    assert sample.t_ns == 4 * MS
    assert sample.force == -4.0
    assert sample.ground_accel == 0.0
    np.testing.assert_array_equal(sample.position, sim.state[:5])
    np.testing.assert_array_equal(sample.velocity, sim.state[5:])
    sample.position[:] = 99.0  # a copy: the simulator's state is untouched
    assert np.all(sim.state[:5] < 1.0)


def test_cache_is_bounded_lru_and_hits_are_exact() -> None:
    a = ShearFrameSimulator(DAMPED, 4, cache_size=3, x0=[0.01] * 5)
    b = ShearFrameSimulator(DAMPED, 4, cache_size=3, x0=[0.01] * 5)
    t = 0
    for dt in (MS, 2 * MS, 3 * MS, 4 * MS, MS, MS):
        t += dt
        a.advance(t)
        b.advance(t)
        assert a.cache_info()[0] <= 3
    assert a.cache_info() == (3, 3)
    np.testing.assert_array_equal(a.state, b.state)
    # A hit gives the very same transition as a fresh computation.
    fresh = ShearFrameSimulator(DAMPED, 4, cache_size=1, x0=a.state[:5].tolist(), v0=a.state[5:])
    fresh.advance(MS)
    a.advance(t + MS)
    np.testing.assert_array_equal(a.state, fresh.state)


def test_properties() -> None:
    ground = _ground()
    sim = ShearFrameSimulator(
        DAMPED, 3, force_limit=50.0, x_trip=2.0, ground=ground, ground_scale=0.5, start_ns=7
    )
    assert sim.frame is DAMPED
    assert sim.actuator == 3
    assert sim.n == 5
    assert sim.start_ns == 7
    assert sim.time_ns == 7
    assert sim.ground_start_ns == 7
    assert sim.force_limit == 50.0
    assert sim.x_trip == 2.0
    assert sim.ground is ground
    assert sim.ground_scale == 0.5
    assert sim.ground_accel == pytest.approx(0.5 * ground.accel[0], rel=1e-15)
    assert not sim.tripped
    assert sim.trip_count == 0


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"force_limit": 0.0}, "force_limit"),
        ({"force_limit": math.nan}, "force_limit"),
        ({"x_trip": -1.0}, "x_trip"),
        ({"ground_scale": math.inf}, "ground_scale"),
        ({"start_ns": 1.5}, "start_ns"),
        ({"x0": [0.0] * 4}, "x0"),
        ({"x0": [0.0, 0.0, 0.0, 0.0, math.nan]}, "x0"),
        ({"v0": ["a"] * 5}, "v0"),
        ({"cache_size": 0}, "cache_size"),
        ({"ground": [1.0, 2.0]}, "ground"),
    ],
)
def test_bad_constructor_argument_names_it(kwargs: dict, name: str) -> None:
    with pytest.raises(ShearFrameError, match=name):
        ShearFrameSimulator(DAMPED, 4, **kwargs)


def test_bad_frame_or_actuator_is_refused() -> None:
    with pytest.raises(ShearFrameError, match="ShearFrame"):
        ShearFrameSimulator("udwadia5", 4)  # type: ignore[arg-type]
    for bad in (0, 6, 2.0, True):
        with pytest.raises(ShearFrameError, match="actuator storey"):
            ShearFrameSimulator(DAMPED, bad)  # type: ignore[arg-type]


def test_empty_initial_vectors_mean_rest() -> None:
    sim = ShearFrameSimulator(DAMPED, 4, x0=[], v0=())
    np.testing.assert_array_equal(sim.state, np.zeros(10))


@pytest.mark.parametrize(
    ("setter", "value"),
    [("set_force_limit", -1.0), ("set_x_trip", 0.0), ("set_ground_scale", math.nan)],
)
def test_bad_runtime_setting_is_refused_and_changes_nothing(setter: str, value: float) -> None:
    sim = ShearFrameSimulator(DAMPED, 4, force_limit=10.0, x_trip=1.0)
    before = (sim.force_limit, sim.x_trip, sim.ground_scale)
    with pytest.raises(ShearFrameError):
        getattr(sim, setter)(value)
    assert (sim.force_limit, sim.x_trip, sim.ground_scale) == before
