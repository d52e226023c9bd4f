"""Sampled-data margins of the structure loop (ncs_testbed.margins.structure.sampled_*; pure).

The loop is document 001's (Udwadia & Kumar 1994) shear frame under delayed PID control, run as
the timing contract of :mod:`ncs_testbed.margins.structure.sampled_model` states: sampled at h,
every channel's PI on its own arrivals, zero-order hold of each command from its arrival. The
examples are those of document 001 §6 on the 5-storey frame with the Table's damping
(``udwadia5``) unless said otherwise: Ex. 6.1 (actuator and sensor at storey 4, a_4 = 1,
τ_c(s) = s, T_4 = 0.018 s) and Ex. 6.2 (actuator 4, sensor 5, a_5 = 1, τ_c(s) = s,
T_5 = 0.04 s). Their continuous margins (μ* = 42.950 and 39.218, tests/test_structure_theory.py)
are the limits h → 0 checked here.
"""

from __future__ import annotations

import heapq
import itertools
import json
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from ncs_testbed.margins.structure import (
    SampledDelayScaling,
    SampledGainMargin,
    hold_matrices,
    initial_state,
    loop_spectral_radius,
    sampled_delay_margin_scaled,
    sampled_gain_margin,
    sampled_loop,
    sampled_loop_matrix,
    split_delay,
)
from ncs_testbed.margins.structure.characteristic import characteristic
from ncs_testbed.margins.structure.counting import rhp_count
from ncs_testbed.margins.structure.gain_margin import gain_margin
from ncs_testbed.margins.structure.layout import LayoutError, Pid, Sensor, StructureLayout
from ncs_testbed.margins.structure.sampled_model import (
    deflated_loop_matrix,
    dominant_eigenvalue,
    fixed_mode_basis,
    fixed_mode_count,
)
from pi_controller.law import INTEGRATORS, PILaw
from shear_frame_sim.model import ShearFrame, get_frame

DAMPED = get_frame("udwadia5")
UNDAMPED = get_frame("udwadia5-undamped")
VELOCITY = Pid(K1=1.0)
PERIODS = (4e-3, 2e-3, 1e-3, 5e-4)


def ex61(frame: ShearFrame = DAMPED, t4: float = 0.018) -> StructureLayout:
    """Document 001 Ex. 6.1: actuator and sensor at storey 4, a_4 = 1, τ_c = s, delay T_4."""
    return StructureLayout(frame, 4, (Sensor(4, 1.0, t4),), VELOCITY)


def ex62(frame: ShearFrame = DAMPED, t5: float = 0.04) -> StructureLayout:
    """Document 001 Ex. 6.2 (Figs. 8–9): actuator 4, sensor 5 alone, a_5 = 1, delay T_5."""
    return StructureLayout(frame, 4, (Sensor(5, 1.0, t5),), VELOCITY)


PID = Pid(K0=50.0, K1=1.0, K2=300.0)


def three_fractions(pid: Pid = PID) -> StructureLayout:
    """Document 001 Fig. 13's sensors (storeys 2, 4, 5; a = 1, −1, 1; actuator 3), later delays.

    The delays are 25.3, 83.5 and 55.7 ms: with T_u = 0.2 ms at h = 1 ms the fractions are 0.5,
    0.7 and 0.9.
    """
    sensors = (Sensor(2, 1.0, 0.0253), Sensor(4, -1.0, 0.0835), Sensor(5, 1.0, 0.0557))
    return StructureLayout(DAMPED, 3, sensors, pid)


def eigen_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Hausdorff distance between two sets of eigenvalues."""
    d = np.abs(a[:, None] - b[None, :])
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


# ---------------------------------------------------------------- an independent simulation


def simulate(
    layout: StructureLayout,
    mu: float,
    h_ns: int,
    t_u_ns: int,
    integrator: str,
    x0: np.ndarray,
    v0: np.ndarray,
    steps: int,
) -> np.ndarray:
    """The timing contract event by event, built from scratch: ξ(t_i) for i < steps, (steps, 2n).

    The plant ξ' = Aξ + b·u is integrated exactly from event to event (scipy's expm of
    [[A, b], [0, 0]]·Δt, Δt in whole ns). Events at one instant are taken in the order sample,
    channel arrival, command arrival (the order cannot change ξ(t_i): ξ is continuous, and a
    command only changes its derivative). Every sample goes into each channel's queue with that
    channel's exact delay; on each arrival the channel's own PILaw is updated with e = x_s and
    h_i = h, the controller publishes −μ·Σ of the latest contributions, and the command reaches
    the plant T_u later and is held until the next one.
    """
    fr = layout.frame
    n = fr.n
    minv = 1.0 / np.asarray(fr.masses)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv[:, None] * fr.stiffness_matrix
    a[n:, n:] = -minv[:, None] * fr.damping_matrix
    aug = np.zeros((2 * n + 1, 2 * n + 1))
    aug[: 2 * n, : 2 * n] = a
    aug[n + layout.actuator - 1, 2 * n] = minv[layout.actuator - 1]
    flows: dict[int, np.ndarray] = {}

    def advance(xi: np.ndarray, force: float, dt_ns: int) -> np.ndarray:
        if dt_ns not in flows:
            flows[dt_ns] = scipy.linalg.expm(aug * (dt_ns * 1e-9))
        e = flows[dt_ns]
        return e[: 2 * n, : 2 * n] @ xi + e[: 2 * n, 2 * n] * force

    pid = layout.pid
    laws = [PILaw(pid.K0, pid.K2, integrator=integrator) for _ in layout.sensors]
    delays = [round(s.delay * 1e9) for s in layout.sensors]
    latest = [0.0] * len(laws)  # a channel not yet heard contributes 0
    queue: list[tuple[int, int, int, tuple]] = []
    seq = 0

    def push(t: int, rank: int, event: tuple) -> None:
        nonlocal seq
        heapq.heappush(queue, (t, rank, seq, event))
        seq += 1

    for i in range(steps):
        push(i * h_ns, 0, ("sample",))
    xi = np.concatenate((x0, v0)).astype(float)
    t, force = 0, 0.0
    out = []
    while queue and len(out) <= steps:
        te, _, _, event = heapq.heappop(queue)
        if te > t:
            xi, t = advance(xi, force, te - t), te
        if event[0] == "sample":
            out.append(xi.copy())
            for k, s in enumerate(layout.sensors):
                push(t + delays[k], 1, ("arrival", k, xi[s.storey - 1], xi[n + s.storey - 1]))
        elif event[0] == "arrival":
            _, k, x, v = event
            latest[k] = layout.sensors[k].weight * (laws[k].update(x, h_ns * 1e-9) + pid.K1 * v)
            push(t + t_u_ns, 2, ("command", -mu * sum(latest)))
        else:
            force = event[1]
    return np.array(out[:steps])


def iterate(loop, mu: float, x0: np.ndarray, v0: np.ndarray, steps: int) -> np.ndarray:
    """ξ(t_i) for i < steps by ξ_aug,i+1 = M(μ)·ξ_aug,i from initial_state."""
    m = sampled_loop_matrix(loop, mu)
    xi = initial_state(loop, x0, v0)
    n2 = 2 * loop.layout.frame.n
    out = np.empty((steps, n2))
    for i in range(steps):
        out[i] = xi[:n2]
        xi = m @ xi
    return out


X0 = np.array([0.01, 0.02, -0.01, 0.005, 0.0])
V0 = np.array([0.1, 0.0, -0.2, 0.0, 0.05])

# (layout, μ, h ns, T_u ns): one channel with a half-sample fraction; three channels with the
# unequal fractions 0.5, 0.7, 0.9; two channels without any delay (d = 0, f = 0); at h = 2 ms
# two sub-sample delays (D = 0.7 and 0.4 ms: d = 0, f = 0.35 and 0.2) and one of exactly one
# period (D = 2 ms: d = 1, f = 0, arrivals at the sampling instants).
CONTRACT_CASES = {
    "one_channel_f_half": (
        StructureLayout(DAMPED, 4, (Sensor(4, 1.0, 0.018),), Pid(K0=200.0, K1=1.0, K2=500.0)),
        10.0,
        1_000_000,
        500_000,
    ),
    "three_unequal_fractions": (three_fractions(), 10.0, 1_000_000, 200_000),
    "no_delay": (
        StructureLayout(
            DAMPED, 4, (Sensor(4, 1.0, 0.0), Sensor(2, 0.5, 0.0)), Pid(K0=100.0, K1=1.0, K2=200.0)
        ),
        5.0,
        1_000_000,
        0,
    ),
    "sub_sample_and_whole_period": (
        StructureLayout(
            DAMPED,
            4,
            (Sensor(4, 1.0, 0.0003), Sensor(5, 1.0, 0.0), Sensor(2, -0.5, 0.0016)),
            Pid(K0=100.0, K1=1.0, K2=100.0),
        ),
        5.0,
        2_000_000,
        400_000,
    ),
}


@pytest.mark.parametrize("integ", INTEGRATORS)
@pytest.mark.parametrize("case", sorted(CONTRACT_CASES))
def test_loop_model_follows_the_timing_contract(case, integ):
    """The augmented model and the event-driven simulation give the same samples.

    The two share only the plant's matrices: the simulation integrates from event to event
    (up to 2p + 1 pieces per period), the model uses the per-channel hold matrices and the
    state-space form of the law. Rounding differs at about 1e-16 per step, amplified by the
    loop's growth over 300 steps; 1e-9 of the trajectory's size leaves a wide margin (measured:
    2e-14), while a model whose command delay is off by a tenth of a period is far outside it.
    """
    layout, mu, h_ns, t_u_ns = CONTRACT_CASES[case]
    steps = 300
    sim = simulate(layout, mu, h_ns, t_u_ns, integ, X0, V0, steps)
    loop = sampled_loop(layout, h_ns * 1e-9, integrator=integ, t_u=t_u_ns * 1e-9)
    scale = np.abs(sim).max()
    np.testing.assert_allclose(iterate(loop, mu, X0, V0, steps), sim, rtol=0, atol=1e-9 * scale)
    off = sampled_loop(layout, h_ns * 1e-9, integrator=integ, t_u=(t_u_ns + h_ns // 10) * 1e-9)
    assert np.abs(iterate(off, mu, X0, V0, steps) - sim).max() > 1e-6 * scale


def test_loop_model_follows_the_timing_contract_without_integral_on_the_undamped_frame():
    """K2 = 0 (no integral states) and the undamped frame (the plant's modes on the circle)."""
    layout = ex62(UNDAMPED)
    steps, h_ns, t_u_ns = 300, 1_000_000, 250_000
    sim = simulate(layout, 10.0, h_ns, t_u_ns, "backward", X0, V0, steps)
    loop = sampled_loop(layout, 1e-3, t_u=t_u_ns * 1e-9)
    assert loop.size == 10 + 41  # x, ẋ and c(i − 1) … c(i − d − 1): D = 40.25 ms, d = 40
    got = iterate(loop, 10.0, X0, V0, steps)
    np.testing.assert_allclose(got, sim, rtol=0, atol=1e-9 * np.abs(sim).max())


# ---------------------------------------------------------------- building blocks


def test_split_delay_is_exact_in_whole_ns():
    assert split_delay(18_000_000, 1_000_000) == (18, 0.0)
    assert split_delay(18_500_000, 1_000_000) == (18, 0.5)
    assert split_delay(0, 1_000_000) == (0, 0.0)
    assert split_delay(700_000, 2_000_000) == (0, 0.35)
    # A scaled (non-integral) delay is split in floating point, snapping to whole periods.
    assert split_delay(2.9999999999999996e6, 1_000_000) == (3, 0.0)
    d, f = split_delay(1.25e6 + 0.5, 1_000_000)
    assert d == 1
    assert f == pytest.approx(0.2500005, abs=1e-15)
    loop = sampled_loop(three_fractions(), 1e-3, t_u=2e-4)
    assert loop.split == ((25, 0.5), (83, 0.7), (55, 0.9))
    assert loop.delays_ns == (25_500_000.0, 83_700_000.0, 55_900_000.0)


@pytest.mark.parametrize("frame", [DAMPED, UNDAMPED])
@pytest.mark.parametrize("f", [0.0, 0.25, 0.7, 1.0])
def test_hold_matrices_are_the_integrals_of_the_docstring(frame, f):
    h = 1e-3
    phi, g0, g1 = hold_matrices(frame, 4, h, f)
    n = frame.n
    minv = np.diag(1.0 / np.asarray(frame.masses))
    a = np.block(
        [
            [np.zeros((n, n)), np.eye(n)],
            [-minv @ frame.stiffness_matrix, -minv @ frame.damping_matrix],
        ]
    )
    b = np.zeros(2 * n)
    b[n + 3] = 1.0

    def gamma(tau: float) -> np.ndarray:
        # Γ(τ) = A⁻¹(e^{Aτ} − I)·b: A is invertible (K is), an independent closed form.
        return np.linalg.solve(a, (scipy.linalg.expm(a * tau) - np.eye(2 * n)) @ b)

    np.testing.assert_allclose(phi, scipy.linalg.expm(a * h), rtol=0, atol=1e-13)
    scale = np.abs(gamma(h)).max()
    # The closed form loses a few digits to cancellation in e^{Aτ} − I (τ·|A| ≤ 0.08): 1e-10.
    np.testing.assert_allclose(g0, gamma((1 - f) * h), rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(
        g1, scipy.linalg.expm(a * (1 - f) * h) @ gamma(f * h), rtol=0, atol=1e-10 * scale
    )
    np.testing.assert_allclose(g0 + g1, gamma(h), rtol=0, atol=1e-10 * scale)
    if f == 0.0:
        assert not g1.any()
    if f == 1.0:
        assert not g0.any()  # the f → 1 limit: Γ0 = 0, Γ1 = Γ(h) (the next segment at f = 0)


def log_char(m: np.ndarray, z: complex) -> complex:
    """The logarithm of det(zI − M), from LU (backward stable, unlike the interior eigenvalues)."""
    sign, logabs = np.linalg.slogdet(z * np.eye(m.shape[0]) - m)
    return complex(np.log(sign) + logabs)


def same_angle(a: complex, b: complex) -> float:
    """|a − b| with the imaginary parts compared modulo 2π."""
    d = a - b
    return abs(complex(d.real, (d.imag + math.pi) % (2 * math.pi) - math.pi))


# Points of the unit circle (away from z = 1) where characteristic functions are compared.
CIRCLE = np.exp(1j * np.array([0.3, 1.1, 2.0, 3.0]))


def test_integral_offsets_that_cancel_are_fixed_modes_and_are_deflated():
    """With K2 ≠ 0 and p = 3 channels, M has the eigenvalue 1 twice whatever μ (docstring).

    Checked without computing M's interior eigenvalues, which are ill-conditioned (the registers
    are long nilpotent blocks, whose computed eigenvalues scatter to radius ~eps^{1/d}): the
    basis vectors are eigenvectors to rounding, det(zI − M) = (z − 1)²·det(zI − M_loop) on the
    unit circle to 1e-9 in its logarithm, and the well-conditioned eigenvalues (|λ| > 0.8) agree.
    """
    loop = sampled_loop(three_fractions(), 1e-3, t_u=2e-4)
    v = fixed_mode_basis(loop)
    assert v.shape == (loop.size, 2)
    assert fixed_mode_count(loop) == 2
    for mu in (0.0, 3.0, 10.0):
        m = sampled_loop_matrix(loop, mu)
        np.testing.assert_allclose(m @ v, v, rtol=0, atol=1e-14)
        m_loop = deflated_loop_matrix(loop, mu)
        assert m_loop.shape[0] == loop.size - 2
        for z in CIRCLE:
            lhs = log_char(m, z)
            rhs = 2 * np.log(z - 1) + log_char(m_loop, z)
            assert same_angle(lhs, rhs) < 1e-9
        if mu > 0:
            ev = np.linalg.eigvals(m)
            ev_loop = np.concatenate((np.linalg.eigvals(m_loop), [1.0, 1.0]))
            assert eigen_distance(ev[np.abs(ev) > 0.8], ev_loop[np.abs(ev_loop) > 0.8]) < 1e-9
    # One channel, or no integral: nothing to deflate.
    assert fixed_mode_count(sampled_loop(ex61(), 1e-3)) == 0
    assert fixed_mode_count(sampled_loop(three_fractions(VELOCITY), 1e-3)) == 0


# ---------------------------------------------------------------- continuity across segments


@pytest.mark.parametrize(
    ("layout", "mu", "t_u", "boundaries"),
    [
        (ex61(), 20.0, 0.0, [(0, 1.0), (0, 11 / 18), (0, 20 / 18)]),
        # Channel k reaches d·h at α = d·h/D_k0: the next whole period of each channel.
        (three_fractions(), 10.0, 2e-4, [(0, 26 / 25.5), (1, 84 / 83.7), (2, 56 / 55.9)]),
    ],
)
def test_rho_is_continuous_across_segment_boundaries(layout, mu, t_u, boundaries):
    """As a channel's fraction → 1 its model becomes the next segment's at f = 0 (docstring).

    α·(1 − 1e-12) moves every delay by ~1e-13 s, so ρ (dρ/dα = O(1) here) moves by ~1e-12.
    The whole spectrum is compared through the characteristic function on the unit circle,
    det(zI − M_below) = det(zI − M_at)/z (the new register slot adds the eigenvalue 0), and
    the well-conditioned eigenvalues (|λ| > 0.8) directly; both agree to 1e-9, whereas moving α
    by 1e-3 (a few hundredths of a period) changes the first by more than 1e-7.
    """
    loop = sampled_loop(layout, 1e-3, t_u=t_u)
    for channel, alpha in boundaries:
        at = loop.scaled(alpha)
        below = loop.scaled(alpha * (1 - 1e-12))
        d_at, f_at = at.split[channel]
        d_below, f_below = below.split[channel]
        assert f_at == 0.0
        assert d_below == d_at - 1
        assert f_below > 1.0 - 1e-9
        assert below.size == at.size - 1
        assert abs(loop_spectral_radius(below, mu) - loop_spectral_radius(at, mu)) < 1e-9
        m_below = deflated_loop_matrix(below, mu)
        m_at = deflated_loop_matrix(at, mu)
        m_next = deflated_loop_matrix(loop.scaled(alpha * (1 + 1e-3)), mu)
        for z in CIRCLE:
            assert same_angle(log_char(m_below, z), log_char(m_at, z) - np.log(z)) < 1e-9
            assert same_angle(log_char(m_next, z), log_char(m_at, z)) > 1e-7
        ev_below, ev_at = np.linalg.eigvals(m_below), np.linalg.eigvals(m_at)
        big_below, big_at = ev_below[np.abs(ev_below) > 0.8], ev_at[np.abs(ev_at) > 0.8]
        assert big_below.size == big_at.size > 0
        assert eigen_distance(big_below, big_at) < 1e-9


# ---------------------------------------------------------------- the gain margin


def assert_first_crossing(layout, result: SampledGainMargin, *, t_u: float = 0.0, integ="backward"):
    """ρ < 1 below μ*_h (on a grid, and just below), > 1 just above, and e^{jθ} is an eigenvalue."""
    loop = sampled_loop(layout, result.h, integrator=integ, t_u=t_u)
    mu = result.mu_star
    # d|z|/dμ is ~1e-3 per unit gain here, so ±1e-6·μ moves ρ by ≥ 1e-9, far above rounding.
    assert (
        loop_spectral_radius(loop, mu * (1 - 1e-6))
        < 1.0
        < loop_spectral_radius(loop, mu * (1 + 1e-6))
    )
    assert all(loop_spectral_radius(loop, x) < 1.0 for x in mu * np.linspace(0.02, 0.98, 25))
    ev = np.linalg.eigvals(deflated_loop_matrix(loop, mu))
    assert np.min(np.abs(ev - np.exp(1j * result.theta))) < 1e-8
    assert result.eta == pytest.approx(result.theta / result.h, rel=1e-15)


@pytest.mark.parametrize("layout", [ex61(), ex62()], ids=["ex61", "ex62"])
def test_gain_margin_is_the_first_crossing(layout):
    result = sampled_gain_margin(layout, 1e-3)
    assert not result.small_gain_unstable
    expected = ((18, 0.0),) if layout.sensors[0].storey == 4 else ((40, 0.0),)
    assert result.split == expected
    assert_first_crossing(layout, result)


@pytest.mark.parametrize("integ", INTEGRATORS)
def test_gain_margin_with_three_fractions_and_integral_action(integ):
    """Three fractions on three storeys (k = 3), with two fixed modes.

    The crossing is at low frequency, near the first mode (11.39 rad/s), where F is nearly of
    rank one.
    """
    layout = three_fractions()
    result = sampled_gain_margin(layout, 1e-3, integrator=integ, t_u=2e-4)
    assert result.fixed_modes == 2
    assert 11.0 < result.eta < 12.0
    assert_first_crossing(layout, result, t_u=2e-4, integ=integ)
    # The continuous loop with D_k = T_k + T_u loses stability at the same mode, 2 % higher.
    cont = gain_margin(layout.with_delays(tuple(s.delay + 2e-4 for s in layout.sensors)))
    assert cont.mu_star == pytest.approx(result.mu_star, rel=0.05)


def test_gain_margin_through_z_equal_one_without_integral():
    """Negative position feedback (K0 = −500, collocated) loses stability through z = 1.

    A real eigenvalue passes z = 1 at the static gain μ = 1/(500·[K⁻¹]_44), as s = 0 does in the
    continuous loop, whatever h.
    """
    layout = StructureLayout(DAMPED, 4, (Sensor(4, 1.0, 0.01),), Pid(K0=-500.0))
    result = sampled_gain_margin(layout, 1e-3)
    expected = 1.0 / (500.0 * np.linalg.inv(DAMPED.stiffness_matrix)[3, 3])
    assert result.theta == 0.0
    assert result.mu_star == pytest.approx(expected, rel=1e-12)
    assert_first_crossing(layout, result)


def test_integrator_form_does_not_matter_without_position_feedback():
    """K0 = K2 = 0: every form has D = K0 = 0 and B = 0, so the loop and μ*_h are identical."""
    for layout in (ex61(), ex62()):
        results = [sampled_gain_margin(layout, 1e-3, integrator=i) for i in INTEGRATORS]
        assert len({r.mu_star for r in results}) == 1
        assert len({r.theta for r in results}) == 1


@pytest.mark.parametrize(("layout", "t"), [(ex61(), 0.018), (ex62(), 0.04)], ids=["ex61", "ex62"])
def test_gain_margin_tends_to_the_continuous_one_linearly_in_h(layout, t):
    """μ*_h = μ*(T + h/2) + O(h²): the error is linear in h.

    Sampler and hold add h/2 of delay, so μ*_h − μ* ≈ c·h with c = ½·∂μ*/∂T (document 001's
    loop, eq. 18, gain_margin.py).

    Measured: (μ*_h − μ*)/h − c = 474, 178, 81, 39 (Ex. 6.1, c = −4144) and 214, 107, 54, 27
    (Ex. 6.2, c = −632) for h = 4, 2, 1, 0.5 ms: it halves with h (O(h)), so the error is
    linear in h. The residual μ*_h − μ*(T + h/2) is at most 2500·h² for h ≤ 2 ms; at 4 ms the
    steep μ*(T) of Ex. 6.1 near T = π/(2λ_max) = 20.5 ms gives 11 500·h².
    """
    cont = gain_margin(layout)
    dt = 1e-6
    slope = (
        gain_margin(layout.with_delays((t + dt,))).mu_star
        - gain_margin(layout.with_delays((t - dt,))).mu_star
    ) / (2 * dt)
    c = slope / 2
    deviations = []
    for h in PERIODS:
        r = sampled_gain_margin(layout, h)
        assert r.mu_star < cont.mu_star
        deviations.append((r.mu_star - cont.mu_star) / h - c)
        shifted = gain_margin(layout.with_delays((t + h / 2,)))
        if h <= 2e-3:
            assert abs(r.mu_star - shifted.mu_star) <= 3000.0 * h * h
            # The onset frequency is η*(T + h/2) to second order as well (measured ≤ 650·h²).
            assert abs(r.eta - shifted.eta) <= 1000.0 * h * h
    ratios = [a / b for a, b in itertools.pairwise(deviations)]
    assert all(1.8 <= q <= 2.8 for q in ratios)
    assert abs(deviations[-1]) <= 0.1 * abs(c)


def test_reported_values_at_one_millisecond():
    """μ*_h and η_h at h = 1 ms, backward form, T_u = 0 (document 001 Exs. 6.1 and 6.2, damped).

    Computed, not fed in: pinned to 1e-9 relative so that a change in the model shows here, and
    each is confirmed by the spectral radius of the augmented model (first-crossing test above).
    Continuous: 42.9504 at 89.694 rad/s and 39.2179 at 39.336 rad/s.
    """
    r61 = sampled_gain_margin(ex61(), 1e-3)
    r62 = sampled_gain_margin(ex62(), 1e-3)
    assert r61.mu_star == pytest.approx(38.8874103656, rel=1e-9)
    assert r61.eta == pytest.approx(87.688716, rel=1e-6)
    assert r62.mu_star == pytest.approx(38.5319751188, rel=1e-9)
    assert r62.eta == pytest.approx(38.897380, rel=1e-6)


# ---------------------------------------------------------------- small gain


def test_undamped_long_delay_is_unstable_for_every_small_gain():
    # Document 001 Ex. 6.1, Fig. 2: T_4 = 0.025 s > π/(2λ_max) is unstable for every μ > 0
    # on the undamped frame; the sampled loop too (its extra h/2 only lengthens the delay).
    layout = ex61(UNDAMPED, 0.025)
    result = sampled_gain_margin(layout, 1e-3)
    assert result.small_gain_unstable
    assert result.mu_star == 0.0
    # The lowest mode that moves out is mode 4, as in the continuous loop.
    assert result.eta == pytest.approx(gain_margin(layout).eta, rel=1e-12)
    assert result.eta == pytest.approx(UNDAMPED.modes.frequencies[3], rel=1e-12)
    assert loop_spectral_radius(sampled_loop(layout, 1e-3), 1e-3) > 1.0


def test_undamped_non_collocated_without_delay_is_unstable_for_small_gain():
    # Document 001 Result 5.6, Fig. 8: sensor 5, actuator 4, T_5 = 0, undamped.
    result = sampled_gain_margin(ex62(UNDAMPED, 0.0), 1e-3)
    assert result.small_gain_unstable
    assert loop_spectral_radius(sampled_loop(ex62(UNDAMPED, 0.0), 1e-3), 1e-3) > 1.0


def test_undamped_collocated_short_delay_is_stable_for_small_gain():
    # Document 001 Ex. 6.1, Fig. 3: T_4 = 0.018 s, stable below μ = 37.9 (undamped); sampled
    # at 1 ms the margin is lower (the extra h/2 of delay), and still a true first crossing.
    layout = ex61(UNDAMPED, 0.018)
    result = sampled_gain_margin(layout, 1e-3)
    assert not result.small_gain_unstable
    assert 30.0 < result.mu_star < gain_margin(layout).mu_star
    assert_first_crossing(layout, result)


def test_a_mode_hidden_from_the_sensors_stays_on_the_circle():
    # Document 001 Remark 4.2 (eq. 23): Σ a_k t^(M)_{s_k,1} = 0 leaves mode 1 unobservable.
    phi = UNDAMPED.modes.shapes
    sensors = (Sensor(4, 1.0, 0.0), Sensor(5, float(-phi[3, 0] / phi[4, 0]), 0.0))
    result = sampled_gain_margin(StructureLayout(UNDAMPED, 4, sensors, VELOCITY), 1e-3)
    assert result.mu_star == 0.0
    assert result.fixed == pytest.approx((UNDAMPED.modes.frequencies[0] * 1e-3,), rel=1e-12)


def test_an_integral_that_cancels_in_the_static_deflection_stays_at_one():
    """Two channels on storey 4 with a = 1 and −1 (and different delays), integral action.

    Σ a_k (K⁻¹)_{s_k j} = 0: the loop's integral is not moved (first order, and exactly: the
    channels' integrals drift along the fixed modes only), so the loop is never asymptotically
    stable, as the continuous loop keeps its root at s = 0 (Q(0) = 0).
    """
    sensors = (Sensor(4, 1.0, 0.0), Sensor(4, -1.0, 0.0103))
    layout = StructureLayout(DAMPED, 4, sensors, Pid(K1=1.0, K2=30.0))
    result = sampled_gain_margin(layout, 1e-3)
    assert result.mu_star == 0.0
    assert result.fixed == (0.0,)
    assert not result.small_gain_unstable
    assert gain_margin(layout).fixed == (0.0,)
    ev = np.linalg.eigvals(deflated_loop_matrix(sampled_loop(layout, 1e-3), 5.0))
    assert np.min(np.abs(ev - 1.0)) < 1e-10


@pytest.mark.parametrize(("weight", "unstable"), [(1.0, False), (-1.0, True)])
def test_the_integral_moves_in_or_out_with_the_sign_of_the_static_loop_gain(weight, unstable):
    # Document 001 eq. 20 at s = 0 (K2 ≠ 0), sampled: dz/dμ = −K2·h·a·[K⁻¹]_44 at z = 1.
    layout = StructureLayout(DAMPED, 4, (Sensor(4, weight, 0.01),), Pid(K1=1.0, K2=30.0))
    result = sampled_gain_margin(layout, 1e-3)
    assert result.small_gain_unstable is unstable
    rho = loop_spectral_radius(sampled_loop(layout, 1e-3), 1e-3)
    assert (rho > 1.0) is unstable
    if not unstable:
        assert_first_crossing(layout, result)


# ---------------------------------------------------------------- delay scaling


def continuous_alpha(layout: StructureLayout, mu: float, bracket: tuple[float, float]) -> float:
    """α at which the continuous margin μ*(α·T) equals μ (the onset of the continuous loop)."""
    t = tuple(s.delay for s in layout.sensors)

    def gap(alpha: float) -> float:
        return gain_margin(layout.with_delays(tuple(alpha * x for x in t))).mu_star - mu

    return scipy.optimize.brentq(gap, *bracket, xtol=1e-13)


@pytest.mark.parametrize(
    ("layout", "mu", "t", "upper", "lower"),
    [
        # Document 001 Fig. 4 (μ = 20, stable) and Fig. 10 (μ = 10, stable) gains.
        (ex61(), 20.0, 0.018, (1.02, 1.42), None),
        (ex62(), 10.0, 0.04, (1.02, 1.42), (0.42, 0.62)),
    ],
    ids=["ex61", "ex62"],
)
def test_delay_scaling_tends_to_the_continuous_one_linearly_in_h(layout, mu, t, upper, lower):
    """α*_h = α* − h/(2T) + O(h²): the extra h/2 of delay is h/(2T) of the scale.

    Measured residuals: ≤ 100·h² (Ex. 6.1), 15·h² (Ex. 6.2, upper end) and 38·h² (lower
    end). The continuous α* is confirmed by the argument principle on either side, and μ*_h at
    the delays α*_h·T is μ (the two sampled margins agree; 1e-6 allows for rounding the delays
    to whole ns).
    """
    alpha = continuous_alpha(layout, mu, upper)
    char_lo = characteristic(layout.with_delays((alpha * (1 - 1e-4) * t,)))
    char_hi = characteristic(layout.with_delays((alpha * (1 + 1e-4) * t,)))
    assert rhp_count(char_lo, mu) == 0 < rhp_count(char_hi, mu)
    alpha_lo = continuous_alpha(layout, mu, lower) if lower else 0.0
    for h in PERIODS:
        r = sampled_delay_margin_scaled(layout, mu, h)
        assert r.stable_at_nominal
        assert abs(r.alpha_star - (alpha - h / (2 * t))) <= 150.0 * h * h
        if lower:
            assert abs(r.alpha_lower - (alpha_lo - h / (2 * t))) <= 50.0 * h * h
        else:
            assert r.alpha_lower == 0.0
        loop = sampled_loop(layout, h)
        below = loop_spectral_radius(loop.scaled(r.alpha_star * (1 - 1e-7)), mu)
        above = loop_spectral_radius(loop.scaled(r.alpha_star * (1 + 1e-7)), mu)
        assert below < 1.0 < above
        z = dominant_eigenvalue(loop.scaled(r.alpha_star), mu)
        assert abs(z) == pytest.approx(1.0, abs=1e-10)
        assert r.theta == pytest.approx(abs(np.angle(z)), rel=1e-12)
        gm = sampled_gain_margin(layout.with_delays((r.alpha_star * t,)), h)
        assert gm.mu_star == pytest.approx(mu, rel=1e-6)


def test_delay_scaling_unstable_at_nominal_and_without_onset():
    unstable = sampled_delay_margin_scaled(ex61(), 50.0, 1e-3)  # μ = 50 > μ*_h (Fig. 6)
    assert not unstable.stable_at_nominal
    assert unstable.alpha_star == 0.0
    assert math.isnan(unstable.alpha_lower)
    # Collocated velocity feedback without delay is stable for every gain, and stays so when
    # the delay grows to 1.2 times 1 ms (ρ < 1 all the way).
    short = sampled_delay_margin_scaled(ex61(t4=0.001), 5.0, 1e-3, alpha_max=1.2)
    assert short.alpha_star == math.inf
    assert short.alpha_lower == 0.0


# ---------------------------------------------------------------- results and inputs


def test_results_are_json_ready():
    gm = sampled_gain_margin(ex61(), 1e-3)
    data = json.loads(json.dumps(gm.as_dict(), allow_nan=False))
    assert data["mu_star"] == gm.mu_star
    assert data["split"] == [[18, 0.0]]
    none = sampled_gain_margin(ex61(t4=0.0), 1e-3, mu_max=10.0).as_dict()
    assert none["mu_star"] is None
    assert none["theta"] is None
    ds = sampled_delay_margin_scaled(ex61(t4=0.001), 5.0, 1e-3, alpha_max=1.2)
    assert isinstance(ds, SampledDelayScaling)
    data = json.loads(json.dumps(ds.as_dict(), allow_nan=False))
    assert data["alpha_star"] is None
    assert data["stable_at_nominal"] is True


def test_bad_input_is_refused_with_a_reason():
    layout = ex61()
    with pytest.raises(LayoutError, match="h"):
        sampled_gain_margin(layout, 0.0)
    with pytest.raises(LayoutError, match="h"):
        sampled_gain_margin(layout, math.nan)
    with pytest.raises(LayoutError, match="t_u"):
        sampled_gain_margin(layout, 1e-3, t_u=-1e-3)
    with pytest.raises(LayoutError, match="integrator"):
        sampled_gain_margin(layout, 1e-3, integrator="euler")
    with pytest.raises(LayoutError, match="mu_max"):
        sampled_gain_margin(layout, 1e-3, mu_max=0.0)
    with pytest.raises(LayoutError, match="mu"):
        sampled_delay_margin_scaled(layout, -1.0, 1e-3)
    with pytest.raises(LayoutError, match="alpha_max"):
        sampled_delay_margin_scaled(layout, 10.0, 1e-3, alpha_max=1.0)
    with pytest.raises(LayoutError, match="nothing to scale"):
        sampled_delay_margin_scaled(ex61(t4=0.0), 10.0, 1e-3)
    with pytest.raises(LayoutError, match="x0"):
        initial_state(sampled_loop(layout, 1e-3), np.zeros(4), np.zeros(5))
