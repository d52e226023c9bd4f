"""Sampled-data delay margin τ*_h (ncs_testbed.margins.sampled).

The reference loop throughout is document 000's: the Ayasun motor under Kp = 0.3, Ki = 1.0, whose
continuous margin is τ* = 47.123 ms at ω_c = 18.944 rad/s.
"""

from __future__ import annotations

import collections
import itertools
import math

import numpy as np
import pytest
import scipy.linalg

from dc_motor_sim.model import AYASUN_2013, DCMotorParams, zoh_discretize
from dc_motor_sim.simulator import MotorSimulator
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.sampled import (
    METHODS,
    SampledMargin,
    hold_matrices,
    initial_state,
    sampled_delay_margin,
    sampled_loop_matrix,
    spectral_radius,
    split_delay,
)
from ncs_testbed.margins.sampled.crossing import _complex_candidates, _Crossings
from ncs_testbed.margins.sampled.margin import _controller
from pi_controller.law import INTEGRATORS, PILaw, discrete_state_space

MOTOR = AYASUN_2013
KP, KI = 0.3, 1.0
PERIODS = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4)


def continuous(kp: float = KP, ki: float = KI) -> tuple[float, float]:
    """(τ*, ω_c) of the continuous loop."""
    r = delay_margin(loop_equation(MOTOR, kp, ki))
    return r.tau_star, r.omega_c


@pytest.fixture(scope="module")
def margins() -> dict[tuple[str, float], SampledMargin]:
    """τ*_h of the reference loop for every integrator and period (about 2 ms each)."""
    return {
        (integ, h): sampled_delay_margin(MOTOR, KP, KI, h=h, integrator=integ)
        for integ in INTEGRATORS
        for h in PERIODS
    }


# ---------------------------------------------------------------- building blocks


def test_split_delay():
    assert split_delay(0.0, 1e-3) == (0, 0.0)
    assert split_delay(3e-3, 1e-3) == (3, 0.0)  # 3e-3/1e-3 rounds to 2.9999999999999996
    assert split_delay(47.25e-3, 1e-3) == (47, pytest.approx(0.25, abs=1e-12))
    d, f = split_delay(0.3e-3, 1e-3)
    assert d == 0
    assert f == pytest.approx(0.3, abs=1e-15)


@pytest.mark.parametrize("f", [0.0, 0.1, 0.5, 0.93, 1.0])
def test_hold_matrices_are_the_integrals_of_the_docstring(f):
    h = 1e-3
    ss = MOTOR.state_space()
    phi, g0, g1 = hold_matrices(MOTOR, h, f)
    # Independent evaluation with scipy's expm (zoh_discretize), straight from the definitions.
    phi_ref, gamma = zoh_discretize(ss.A, ss.B, h)
    _, g0_ref = zoh_discretize(ss.A, ss.B, (1 - f) * h)
    _, g_old = zoh_discretize(ss.A, ss.B, f * h)
    g1_ref = scipy.linalg.expm(ss.A * (1 - f) * h) @ g_old
    # 1e-12 of each column's scale: the closed form and expm agree to about 4e-13 (simulator docs).
    np.testing.assert_allclose(phi, phi_ref, rtol=0, atol=1e-12)
    scale = np.abs(gamma).max(axis=0)
    np.testing.assert_allclose(g0, g0_ref[:, 0], rtol=0, atol=1e-12 * scale[0])
    np.testing.assert_allclose(g1, g1_ref[:, 0], rtol=0, atol=1e-12 * scale[0])
    # Γ0 + Γ1 = Γ: the two parts of one period's hold.
    np.testing.assert_allclose(g0 + g1, gamma[:, 0], rtol=0, atol=1e-12 * scale[0])
    if f == 0.0:
        assert not g1.any()
    if f == 1.0:
        assert not g0.any()


def test_matrix_layout():
    h = 1e-3
    m = sampled_loop_matrix(MOTOR, KP, KI, "backward", h, 12.25e-3)
    assert m.shape == (2 + 1 + 13, 2 + 1 + 13)  # x, z, u_{k-1} ... u_{k-13}
    m0 = sampled_loop_matrix(MOTOR, KP, 0.0, "backward", h, 12.25e-3)
    assert m0.shape == (2 + 13, 2 + 13)  # no integrator state when Ki = 0
    # The register is a pure shift.
    np.testing.assert_array_equal(np.diag(m[4:, 3:-1]), np.ones(12))


def _char_poly_value(integ: str, h: float, tau: float, z: complex) -> complex:
    """χ(z) = z^n·P(z) + Q_f(z) in plain powers of z (module docstring), n = d + 1."""
    a_c, b_c, c_c, d_c = discrete_state_space(KP, KI, integ, h)
    d, f = split_delay(tau, h)
    phi, g0, g1 = hold_matrices(MOTOR, h, f)
    det = np.linalg.det(z * np.eye(2) - phi)
    adj_row = np.array([z - phi[1, 1], phi[0, 1]])  # first row of adj(zI − Φ)
    p = (z - a_c) * det
    q = (d_c * (z - a_c) + c_c * b_c) * (adj_row @ (g0 * z + g1))
    return z ** (d + 1) * p + q


@pytest.mark.parametrize("integ", INTEGRATORS)
@pytest.mark.parametrize("tau", [0.0, 4e-3, 10e-3, 23e-3, 57.5e-3])
def test_characteristic_polynomial_is_det_of_the_loop_matrix(integ, tau):
    """det(zI − M) = z^n·P(z) + Q_f(z): the equation that the crossing method solves."""
    h = 10e-3
    m = sampled_loop_matrix(MOTOR, KP, KI, integ, h, tau)
    for z in (0.7 + 0.2j, -0.5 + 0.8j, 1.1j, 0.99 - 0.05j):
        lhs = np.linalg.det(z * np.eye(m.shape[0]) - m)
        rhs = _char_poly_value(integ, h, tau, z)
        # Both are sums of products of O(1) entries: agreement to 1e-12 of |z|^n is rounding.
        assert abs(lhs - rhs) <= 1e-12 * max(1.0, abs(z)) ** m.shape[0]


def test_rho_is_continuous_across_segment_boundaries():
    """The limit f → 1 in segment d is the model of segment d + 1 at f = 0 (module docstring)."""
    h = 1e-3
    for d in (1, 10, 47):
        below = spectral_radius(MOTOR, KP, KI, "backward", h, d * h * (1 - 1e-10))
        at = spectral_radius(MOTOR, KP, KI, "backward", h, d * h)
        # dρ/dτ is about 0.14 /s here, so a step of d·h·1e-10 moves ρ by < 1e-12.
        assert abs(below - at) < 1e-11
        m_below = sampled_loop_matrix(MOTOR, KP, KI, "backward", h, d * h * (1 - 1e-13))
        m_at = sampled_loop_matrix(MOTOR, KP, KI, "backward", h, d * h)
        ev_below = np.sort_complex(np.linalg.eigvals(m_below))
        ev_at = np.linalg.eigvals(m_at)
        # The extra register slot only adds an eigenvalue 0.
        ev_at = np.sort_complex(np.delete(ev_at, np.argmin(np.abs(ev_at))))
        np.testing.assert_allclose(ev_below, ev_at, atol=1e-9)


# ---------------------------------------------------------------- timing semantics


def simulate(integ: str, h_ns: int, tau_ns: int, x0: tuple[float, float], steps: int, kp=KP, ki=KI):
    """The loop of the module's timing contract, event by event, with the pure cores.

    The motor (MotorSimulator, exact between events) is sampled at t_k = k·h; the PI law
    computes u_k at once from e_k = 0 − ω(t_k) with h_k = h; u_k is applied at t_k + τ (integer
    ns) and held until the next command arrives. Returns ω(t_k) and i_a(t_k).
    """
    sim = MotorSimulator(MOTOR, x0=(x0[0], x0[1], 0.0))
    law = PILaw(kp, ki, integrator=integ)
    h = h_ns / 1e9
    pending: collections.deque[tuple[int, float]] = collections.deque()
    omega = np.empty(steps)
    current = np.empty(steps)
    for k in range(steps):
        t = k * h_ns
        # Commands due at or before this sample take effect first (at equal times the order
        # does not change ω(t_k): ω is continuous).
        while pending and pending[0][0] <= t:
            sim.set_voltage(*pending.popleft())
        sample = sim.sample(t)
        omega[k], current[k] = sample.velocity, sample.current
        u = law.update(0.0 - sample.velocity, h)
        if tau_ns == 0:
            sim.set_voltage(t, u)
        else:
            pending.append((t + tau_ns, u))
    return omega, current


def iterate(integ: str, h: float, tau: float, x0: tuple[float, float], steps: int, kp=KP, ki=KI):
    """ω(t_k) and i_a(t_k) by ξ_{k+1} = M·ξ_k from initial_state."""
    m = sampled_loop_matrix(MOTOR, kp, ki, integ, h, tau)
    xi = initial_state(kp, ki, integ, h, tau, x0)
    out = np.empty((steps, 2))
    for k in range(steps):
        out[k] = xi[:2]
        xi = m @ xi
    return out[:, 0], out[:, 1]


# (h, τ) in ns: τ = 0; d = 0 with f = 0.3; f = 0 with d = 3 (arrivals coincide with samples);
# d = 12, f = 0.25; just below the onset (d = 46, f = 0.5); beyond it (unstable, d = 60); and a
# longer period with d = 1, f = 0.5.
SEMANTICS_CASES = [
    (1_000_000, 0),
    (1_000_000, 300_000),
    (1_000_000, 3_000_000),
    (1_000_000, 12_250_000),
    (1_000_000, 46_500_000),
    (1_000_000, 60_000_000),
    (5_000_000, 7_500_000),
]


@pytest.mark.parametrize("integ", INTEGRATORS)
@pytest.mark.parametrize(("h_ns", "tau_ns"), SEMANTICS_CASES)
def test_loop_model_follows_the_timing_contract(integ, h_ns, tau_ns):
    """The event-driven simulation of the cores and the iteration of M give the same samples.

    Both use the same closed-form motor coefficients, so they differ by rounding only: about
    1e-15 per step, amplified at most by the loop's growth over 400 steps. 1e-9 of the
    trajectory's scale leaves a wide margin while still failing for any change of timing (the
    last check: a model with τ off by a tenth of a period is far outside it).
    """
    x0 = (10.0, 0.1)
    steps = 400
    h, tau = h_ns / 1e9, tau_ns / 1e9
    w_sim, i_sim = simulate(integ, h_ns, tau_ns, x0, steps)
    w_mod, i_mod = iterate(integ, h, tau, x0, steps)
    np.testing.assert_allclose(w_mod, w_sim, rtol=0, atol=1e-9 * np.abs(w_sim).max())
    np.testing.assert_allclose(i_mod, i_sim, rtol=0, atol=1e-9 * np.abs(i_sim).max())
    w_off, _ = iterate(integ, h, tau + 0.1 * h, x0, steps)
    assert np.abs(w_off - w_sim).max() > 1e-6 * np.abs(w_sim).max()


@pytest.mark.parametrize("tau_ns", [0, 2_500_000, 55_000_000])
def test_loop_model_follows_the_timing_contract_without_integrator(tau_ns):
    """P control (Ki = 0): the law's integral stays 0 and the model has no integrator state."""
    x0, steps, h_ns = (10.0, 0.1), 400, 1_000_000
    w_sim, _ = simulate("backward", h_ns, tau_ns, x0, steps, ki=0.0)
    w_mod, _ = iterate("backward", h_ns / 1e9, tau_ns / 1e9, x0, steps, ki=0.0)
    np.testing.assert_allclose(w_mod, w_sim, rtol=0, atol=1e-9 * np.abs(w_sim).max())


# ---------------------------------------------------------------- the margin


@pytest.mark.parametrize("integ", INTEGRATORS)
def test_rho_straddles_one_at_the_margin(integ, margins):
    h = 1e-3
    tau = margins[integ, h].tau_star_sampled
    below = spectral_radius(MOTOR, KP, KI, integ, h, tau * (1 - 1e-4))
    above = spectral_radius(MOTOR, KP, KI, integ, h, tau * (1 + 1e-4))
    # dρ/dτ ≈ 0.14 /s, so ±1e-4·τ moves ρ by about ±6e-7, far above the eigenvalue error (1e-15).
    assert below < 1.0 < above
    assert spectral_radius(MOTOR, KP, KI, integ, h, tau) == pytest.approx(1.0, abs=1e-12)
    assert margins[integ, h].rho_at_zero < 1.0


# Crossing method against the direct definition (scan of ρ(M), then brentq), on loops where the
# scan is cheap: P-only, weak and strong integral action, low and high gain.
SCAN_CASES = [
    (MOTOR, 0.3, 1.0, 4e-3),
    (MOTOR, 0.1, 0.0, 4e-3),
    (MOTOR, 0.9, 3.0, 4e-3),
    (MOTOR, 0.1, 2.0, 10e-3),
    (MOTOR, 0.5, 1.5, 20e-3),
    (MOTOR, 0.9, 0.2, 10e-3),
]


@pytest.mark.parametrize("integ", INTEGRATORS)
@pytest.mark.parametrize(("motor", "kp", "ki", "h"), SCAN_CASES)
def test_crossing_method_agrees_with_the_spectral_radius_scan(integ, motor, kp, ki, h):
    fast = sampled_delay_margin(motor, kp, ki, h=h, integrator=integ)
    assert math.isfinite(fast.tau_star_sampled)
    ref = sampled_delay_margin(
        motor, kp, ki, h=h, integrator=integ, method="scan", tau_max=1.5 * fast.tau_star_sampled
    )
    # The scan's accuracy is that of ρ near 1 (~1e-15) over dρ/dτ (~0.1–1 /s here): ~1e-14 s.
    # 1e-11 s relative to τ*_h leaves room for the steeper or flatter cases.
    assert ref.tau_star_sampled == pytest.approx(fast.tau_star_sampled, rel=1e-11, abs=1e-13)
    assert ref.omega == pytest.approx(fast.omega, rel=1e-8)
    assert 0.0 < fast.omega * h <= math.pi


def test_crossing_method_finds_the_first_of_several_passages_in_one_cell():
    """A hard case found by a randomized comparison with the scan.

    h is 36 electrical time constants, so Γ0 and Γ1 change sharply as f → 1, and the branch
    passes the same integer several times within one cell of the coarse grid. The first passage
    opens a window of instability only 2 ms wide (6.3111–6.3131 s); the loop is unstable again
    from 6.3276 s. The scan, at 8·|λ|·h = 288 points per period here (3.7 ms), agrees.
    """
    motor = DCMotorParams(
        J=3.07715064236846e-05,
        La=0.007342463377087308,
        Ra=0.24856545283323697,
        B=1.3682515169265708e-06,
        K=0.0700954731987279,
        Ka=0.4041679627557582,
    )
    ki, h = 0.08962478749034236, 1.0756983589596683
    fast = sampled_delay_margin(motor, 0.0, ki, h=h, integrator="forward")
    tau = fast.tau_star_sampled
    assert tau == pytest.approx(6.3110995337701, rel=1e-11)

    def rho(t: float) -> float:
        return spectral_radius(motor, 0.0, ki, "forward", h, t)

    assert rho(tau * (1 - 1e-6)) < 1.0 < rho(tau * (1 + 1e-6))
    assert rho(6.3131) < 1.0 < rho(6.3276 * (1 + 1e-6))  # the window closes, then reopens
    ref = sampled_delay_margin(
        motor, 0.0, ki, h=h, integrator="forward", method="scan", tau_max=6.4
    )
    assert ref.tau_star_sampled == pytest.approx(tau, rel=1e-11)


# A fast plant (|λ|·h = 5.2) with a high proportional gain: the sampled loop oscillates at the
# Nyquist frequency.
NYQUIST_MOTOR = DCMotorParams(
    J=0.00019478440321226342,
    La=0.00021530306743701647,
    Ra=0.17465478600321033,
    B=0.0,
    K=0.029909547801112036,
    Ka=0.988658814883066,
)
NYQUIST_KP, NYQUIST_KI, NYQUIST_H = 0.8466387928403729, 0.11914561816915364, 0.006188471617407782


@pytest.mark.parametrize("integ", INTEGRATORS)
def test_real_root_through_minus_one(integ):
    """A loop whose first crossing is a real root through z = −1 (ω = π/h), at d = 0.

    Checked against the scan, as in the test above.
    """
    motor, kp, ki, h = NYQUIST_MOTOR, NYQUIST_KP, NYQUIST_KI, NYQUIST_H
    fast = sampled_delay_margin(motor, kp, ki, h=h, integrator=integ)
    assert fast.omega * h == pytest.approx(math.pi, rel=1e-12)
    assert fast.delay_periods == 0
    ref = sampled_delay_margin(
        motor, kp, ki, h=h, integrator=integ, method="scan", tau_max=2 * fast.tau_star_sampled
    )
    assert ref.tau_star_sampled == pytest.approx(fast.tau_star_sampled, rel=1e-11)
    assert ref.omega * h == pytest.approx(math.pi, rel=1e-9)


@pytest.mark.parametrize("integ", INTEGRATORS)
def test_a_branch_matched_across_its_birth_leaves_few_candidates(integ):
    """The work of the crossing method stays bounded when a cell's parabola means nothing.

    With the tustin form, two leaf cells of the loop above (each 7e-7 wide in f) pair a branch
    at ϑ ≈ π with one at ϑ ≈ 0.0014, where a real root leaves the unit circle through z = −1.
    Their parabola's bow grows with r faster than φ, so the widened range alone made every r up
    to the scan's limit a candidate passage of n = 1: 200 124 candidates, each refined (39 s).
    The lower bound φ_r >= (ψ_min − π + 2πr)/ϑ_max (see ``_phi_range``) ends the scan over r
    at r <= 1 here, 66 candidates; the margin found is the same (the test above). Bounds: twice
    the most r seen in any of the three forms, and 15 times the most candidates (83).
    """
    ctrl = _controller(NYQUIST_KP, NYQUIST_KI, integ, NYQUIST_H)
    candidates = _complex_candidates(_Crossings(NYQUIST_MOTOR, ctrl), math.inf)
    assert 0 < len(candidates) <= 1250
    assert max(c.r for c in candidates) <= 2


def _random_loops(count: int, seed: int) -> list[tuple[DCMotorParams, float, float, float, str]]:
    """Random motors, gains, periods and forms where the scan is cheap and well resolved."""
    rng = np.random.default_rng(seed)
    out: list[tuple[DCMotorParams, float, float, float, str]] = []
    while len(out) < count:
        motor = DCMotorParams(
            J=10 ** rng.uniform(-5, -1),
            La=10 ** rng.uniform(-4, -0.5),
            Ra=10 ** rng.uniform(-1, 1),
            B=10 ** rng.uniform(-6, -2) * rng.integers(0, 2),
            K=10 ** rng.uniform(-2, 0),
            Ka=10 ** rng.uniform(-2, 0),
        )
        kp = 10 ** rng.uniform(-2, 1) * rng.integers(0, 2)
        ki = 10 ** rng.uniform(-2, 2) * (1 if kp == 0 else rng.integers(0, 2))
        result = delay_margin(loop_equation(motor, kp, ki))
        if not (math.isfinite(result.tau_star) and result.tau_star > 0):
            continue
        h = result.tau_star / rng.uniform(0.5, 12)
        if np.abs(np.linalg.eigvals(motor.state_space().A)).max() * h > 3:
            continue  # keep the scan at 4–24 points per period
        out.append((motor, float(kp), float(ki), float(h), str(rng.choice(INTEGRATORS))))
    return out


@pytest.mark.parametrize(("motor", "kp", "ki", "h", "integ"), _random_loops(12, seed=2024))
def test_crossing_method_agrees_with_the_scan_on_random_loops(motor, kp, ki, h, integ):
    """Seeded random loops (the longer randomized comparison is described in the module)."""
    fast = sampled_delay_margin(motor, kp, ki, h=h, integrator=integ)
    if fast.tau_star_sampled == 0.0:
        ref = sampled_delay_margin(motor, kp, ki, h=h, integrator=integ, method="scan")
        assert ref.tau_star_sampled == 0.0
        return
    assert math.isfinite(fast.tau_star_sampled)
    ref = sampled_delay_margin(
        motor, kp, ki, h=h, integrator=integ, method="scan", tau_max=1.2 * fast.tau_star_sampled
    )
    assert ref.tau_star_sampled == pytest.approx(fast.tau_star_sampled, rel=1e-9)


def test_first_order_prediction(margins):
    """τ*_h = τ*(Kp_eff) − h/2 + O(h²) and ω = ω_c(Kp_eff) + O(h²) (module docstring).

    Kp_eff = Kp + Ki·h/2 (backward), Kp − Ki·h/2 (forward), Kp (tustin). The residuals measured
    here are 1.08·h²/s for τ and 11.7·h²/s² (relative) for ω, for all three forms and every
    h from 4 ms down to 0.125 ms; the bounds check that they are second order, with headroom.
    """
    shift = {"backward": 0.5, "forward": -0.5, "tustin": 0.0}
    for (integ, h), r in margins.items():
        tau_eff, omega_eff = continuous(KP + shift[integ] * KI * h)
        assert abs(r.tau_star_sampled - (tau_eff - h / 2)) <= 1.5 * h * h
        assert abs(r.omega / omega_eff - 1.0) <= 15.0 * h * h


def test_gap_tends_to_h_over_two_plus_the_integrators_share(margins):
    """gap/(h/2) → 1 − Ki·∂τ*/∂Kp (backward), 1 + Ki·∂τ*/∂Kp (forward), 1 (tustin), as O(h).

    ∂τ*/∂Kp = −0.1354 s per V·s/rad here, so the limits are 1.135, 0.865 and 1. The error of
    the limit is about 2.2–2.3·h/s (second-order terms of the gap), halving with h.
    """
    tau_star, _ = continuous()
    dkp = 1e-4
    slope = (continuous(KP + dkp)[0] - continuous(KP - dkp)[0]) / (2 * dkp)
    assert slope == pytest.approx(-0.1354, abs=1e-4)
    limit = {"backward": 1 - KI * slope, "forward": 1 + KI * slope, "tustin": 1.0}
    for integ in INTEGRATORS:
        errors = []
        for h in PERIODS:
            tau_h = margins[integ, h].tau_star_sampled
            assert tau_h < tau_star
            ratio = (tau_star - tau_h) / (h / 2)
            errors.append(ratio - limit[integ])
            assert abs(ratio - limit[integ]) <= 3.0 * h
        # O(h): each halving of h halves the error (to 1 %, measured 1.998–2.013).
        for coarse, fine in itertools.pairwise(errors):
            assert coarse / fine == pytest.approx(2.0, rel=0.01)


def test_issue_claim_at_one_millisecond(margins):
    """At h = 1 ms the gap is h/2 (tustin, within 0.3 %) plus the integral path's Ki·h/2.

    The issue expects the gap to be close to h/2. That is exact to first order for tustin only:
    backward's extra Ki·h·e_k acts as a proportional gain Kp + Ki·h/2, which costs another
    0.135·h/2 here (gap = 1.133·h/2), and forward's −Ki·h/2 gives it back (0.862·h/2).
    """
    tau_star, omega_c = continuous()
    h = 1e-3
    ratio = {i: (tau_star - margins[i, h].tau_star_sampled) / (h / 2) for i in INTEGRATORS}
    assert ratio["tustin"] == pytest.approx(1.0, abs=3e-3)
    assert ratio["backward"] == pytest.approx(1.1331, abs=1e-3)
    assert ratio["forward"] == pytest.approx(0.8623, abs=1e-3)
    for integ in INTEGRATORS:
        # ω shifts by ω_c·(±Ki·h/2)/(Kp·1.36) ≈ 0.12 % for backward/forward (the gain shift over
        # the loop's magnitude slope at ω_c), and by O(h²) only for tustin.
        assert margins[integ, h].omega == pytest.approx(omega_c, rel=1.5e-3)
    assert margins["tustin", h].omega == pytest.approx(omega_c, rel=2e-5)


def test_tau_star_sampled_tends_to_tau_star(margins):
    tau_star, _ = continuous()
    for integ in INTEGRATORS:
        gaps = [tau_star - margins[integ, h].tau_star_sampled for h in PERIODS]
        assert all(0 < g < 0.6 * h for g, h in zip(gaps, PERIODS, strict=True))
        assert gaps == sorted(gaps, reverse=True)
        assert gaps[-1] < 1e-4


def test_result_fields(margins):
    r = margins["backward", 1e-3]
    assert r.h == 1e-3
    assert r.integrator == "backward"
    assert r.method == "crossing"
    assert r.tau_max == math.inf
    d, f = split_delay(r.tau_star_sampled, r.h)
    assert (r.delay_periods, r.fraction) == (d, f) == (46, pytest.approx(f))
    assert set(r.to_dict()) == {
        "tau_star_sampled",
        "omega",
        "h",
        "integrator",
        "rho_at_zero",
        "delay_periods",
        "fraction",
        "tau_max",
        "method",
    }
    assert METHODS == ("crossing", "scan")


def test_unstable_at_zero_delay():
    r = sampled_delay_margin(MOTOR, 10.0, 1.0, h=0.02)
    assert r.rho_at_zero > 1.0
    assert r.tau_star_sampled == 0.0
    assert math.isnan(r.omega)


def test_delay_independent_loop():
    """Kp·G(0) = 0.34 < 1 under P control: stable for every delay, sampled or not."""
    assert delay_margin(loop_equation(MOTOR, 0.01, 0.0)).classification == "delay-independent"
    r = sampled_delay_margin(MOTOR, 0.01, 0.0, h=4e-3)
    assert r.tau_star_sampled == math.inf
    assert math.isnan(r.omega)
    scan = sampled_delay_margin(MOTOR, 0.01, 0.0, h=4e-3, method="scan", tau_max=0.1)
    assert scan.tau_star_sampled == math.inf
    bounded = sampled_delay_margin(MOTOR, KP, KI, h=1e-3, tau_max=0.04)
    assert bounded.tau_star_sampled == math.inf  # the onset at 46.6 ms is beyond tau_max


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "kwargs",
    [
        {"h": 0.0},
        {"h": -1e-3},
        {"h": math.nan},
        {"h": math.inf},
        {"h": True},
        {"h": "1e-3"},
        {"integrator": "euler"},
        {"kp": -0.3},
        {"ki": math.nan},
        {"kp": 0.0, "ki": 0.0},
        {"motor": "ayasun"},
        {"tau_max": 0.0},
        {"tau_max": -1.0},
        {"tau_max": math.nan},
        {"method": "bisect"},
        {"method": "scan", "tau_max": math.inf},
    ],
)
def test_bad_margin_input(kwargs):
    args = {"motor": MOTOR, "kp": KP, "ki": KI, "h": 1e-3} | kwargs
    motor, kp, ki = args.pop("motor"), args.pop("kp"), args.pop("ki")
    with pytest.raises(MarginError):
        sampled_delay_margin(motor, kp, ki, **args)
    assert issubclass(MarginError, ValueError)


@pytest.mark.parametrize("tau", [-1e-3, math.nan, math.inf, None])
def test_bad_delay(tau):
    with pytest.raises(MarginError):
        spectral_radius(MOTOR, KP, KI, "backward", 1e-3, tau)
    with pytest.raises(MarginError):
        sampled_loop_matrix(MOTOR, KP, KI, "backward", 1e-3, tau)


def test_bad_hold_and_initial_state():
    with pytest.raises(MarginError):
        hold_matrices(MOTOR, 1e-3, 1.5)
    with pytest.raises(MarginError):
        hold_matrices(MOTOR, 0.0, 0.5)
    with pytest.raises(MarginError):
        initial_state(KP, 0.0, "backward", 1e-3, 0.0, (1.0, 0.0), integral0=1.0)
    with pytest.raises(MarginError):
        initial_state(KP, KI, "backward", 1e-3, 0.0, (math.nan, 0.0))
    with pytest.raises(MarginError):
        initial_state(KP, KI, "backward", 1e-3, 0.0, (1.0, 0.0, 0.0))
    with pytest.raises(MarginError):
        initial_state(KP, KI, "backward", 1e-3, 0.0, (math.inf, 0.0))
