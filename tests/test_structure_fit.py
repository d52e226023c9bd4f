"""The crossing-mode fit of a shear frame, on synthetic records and on a simulated sampled loop.

The simulated loop (``loop_matrix``, ``simulate``; also used by test_structure_search.py) is the
structure loop of the timing contract, exactly: the plant sampled at t_i = i·h, each channel k
acting through the total delay D_k = (d_k + f_k)·h with a zero-order hold, so that over
[t_i, t_{i+1}) the force is channel k's value from sample i − d_k − 1 for the first f_k·h and
from sample i − d_k after it. With the matrix exponentials of the frame over those sub-intervals
this is an exact linear recursion Y_{i+1} = A(μ)·Y_i on the state (x, ẋ) and each channel's last
d_k + 1 values; its true margin is where the spectral radius of A(μ) reaches 1 (``sim_margin``),
and the σ, ω of a record are exactly log(z)/h of the eigenvalue z nearest e^{jηh}. As h → 0 its
margin tends to the continuous μ* of gain_margin (checked below by Richardson extrapolation).

Tolerances. Noise-free records are exact sums of exponentials: the fit recovers σ, ω to
rounding (observed ≤ 2e-11 1/s on the simulated loop, ≤ 1e-12 on synthetic records); the tests
ask for 1e-8. With 40 dB white noise on every storey's x and ẋ (Ex. 6.1 and 6.2 at their
sampled margins, 8 s windows at 1 ms) the joint fit's σ has a standard deviation of 2.2e-5 and
2.8e-5 1/s over 30 seeds (the single modal coordinate fitted by modefit: 4.5e-5 and 5.4e-5);
the noisy tolerance 5e-4 1/s is thus about 20 standard deviations, and still 13 times smaller
than the change of σ over ±0.1 % of μ* (6.7e-3 and 1.1e-2 1/s).
"""

import json
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from ncs_testbed.experiments.modefit import fit_dominant_mode
from ncs_testbed.experiments.structure_fit import (
    CrossingFit,
    crossing_mode,
    fit_crossing_mode,
    modal_shares,
)
from ncs_testbed.margins.structure.characteristic import characteristic
from ncs_testbed.margins.structure.gain_margin import gain_margin
from ncs_testbed.margins.structure.layout import LayoutError, Pid, Sensor, StructureLayout
from ncs_testbed.margins.structure.spectral import rightmost_roots
from shear_frame_sim.model import get_frame

DAMPED = get_frame("udwadia5")
UNDAMPED = get_frame("udwadia5-undamped")
H = 1e-3  # sample period of the simulated loop, s (the testbed's 1 kHz)
EXACT = 1e-8  # 1/s and rad/s: noise-free fits (observed ≤ 2e-11, see the module docstring)
NOISY_TOL = 5e-4  # 1/s: ~20 std of the joint fit at 40 dB (module docstring)


# ---------------------------------------------------------------- the test-only sampled loop


def ex61(frame=DAMPED, delay=0.018):
    """Document 001 Ex. 6.1: actuator and sensor at storey 4, a_4 = 1, τ_c(s) = s, T_4."""
    return StructureLayout(frame, 4, (Sensor(4, 1.0, delay),), Pid(K1=1.0))


def ex62(frame=DAMPED, delay=0.04):
    """Document 001 Ex. 6.2 (Fig. 9): actuator at storey 4, sensor at 5, a_5 = 1, τ_c(s) = s."""
    return StructureLayout(frame, 4, (Sensor(5, 1.0, delay),), Pid(K1=1.0))


def _hold(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A·τ}, ∫_0^τ e^{A·σ} dσ · b) from one matrix exponential (Van Loan)."""
    n = a.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = a
    big[:n, n] = b
    e = scipy.linalg.expm(big * tau)
    return e[:n, :n], e[:n, n]


def _plant(layout):
    """A, b (actuator force) and b_g (ground acceleration) of z = (x, ẋ)."""
    fr = layout.frame
    n = fr.n
    minv = np.linalg.inv(fr.mass_matrix)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ fr.stiffness_matrix
    a[n:, n:] = -minv @ fr.damping_matrix
    b = np.zeros(2 * n)
    b[n:] = minv[:, layout.actuator - 1]
    bg = np.zeros(2 * n)
    bg[n:] = -1.0  # M ẍ + C ẋ + K x = −M·1·a_g
    return a, b, bg


def loop_matrix(layout, mu, h):
    """A(μ) of the exact sampled loop Y_{i+1} = A·Y_i (module docstring); PD laws only."""
    if layout.pid.K2 != 0:
        raise ValueError("the test loop has no integrator")
    n = layout.frame.n
    a, b, _ = _plant(layout)
    phi, whole = _hold(a, b, h)
    channels = []
    for s in layout.sensors:
        d = math.floor(s.delay / h + 1e-9)
        f = max(s.delay / h - d, 0.0)
        f = 0.0 if f < 1e-9 else f
        late = _hold(a, b, (1.0 - f) * h)[1]  # the value that arrives at t_i + f·h, held to t_{i+1}
        g = np.zeros(2 * n)
        g[s.storey - 1] = s.weight * layout.pid.K0
        g[n + s.storey - 1] = s.weight * layout.pid.K1
        channels.append((d, g, whole - late, late))
    dim = 2 * n + sum(d + 1 for d, *_ in channels)
    A = np.zeros((dim, dim))
    A[: 2 * n, : 2 * n] = phi
    off = 2 * n  # channel buffer: c_{i-1}, …, c_{i-d-1}
    for d, g, early, late in channels:
        if d == 0:
            A[: 2 * n, : 2 * n] -= mu * np.outer(late, g)
        else:
            A[: 2 * n, off + d - 1] -= mu * late
        A[: 2 * n, off + d] -= mu * early
        A[off, : 2 * n] = g
        for m in range(1, d + 1):
            A[off + m, off + m - 1] = 1.0
        off += d + 1
    return A


def simulate(layout, mu, h, duration, *, v0=1e-3, pulse=(0.0, 0.0)):
    """(t s, x m, ẋ m/s) of the sampled loop from rest with ẋ = v0 on every storey.

    ``pulse`` = (a_g m/s², length s): a ground acceleration held over the first samples.
    """
    n = layout.frame.n
    A = loop_matrix(layout, mu, h)
    a, _, bg = _plant(layout)
    ground = np.zeros(A.shape[0])
    ground[: 2 * n] = _hold(a, bg, h)[1]
    y = np.zeros(A.shape[0])
    y[n : 2 * n] = v0
    steps = round(duration / h) + 1
    out = np.empty((steps, 2 * n))
    accel, length = pulse
    for i in range(steps):
        out[i] = y[: 2 * n]
        y = A @ y
        if i * h < length - 1e-12:
            y = y + accel * ground
    return np.arange(steps) * h, out[:, :n], out[:, n:]


def crossing_root(layout, mu, h, near):
    """The loop's eigenvalue log(z)/h nearest j·near (rad/s), and its eigenvector's x part."""
    z, vec = np.linalg.eig(loop_matrix(layout, mu, h))
    keep = np.abs(z) > 1e-200  # the buffer's nilpotent part: z = 0, no continuous root
    s = np.log(z[keep].astype(complex)) / h
    i = int(np.argmin(np.abs(s - 1j * near)))
    return complex(s[i]), vec[: layout.frame.n, np.flatnonzero(keep)[i]]


def sim_margin(layout, h, near, lo, hi):
    """The sampled loop's own gain margin in [lo, hi]: σ of the root near j·near is 0."""
    return scipy.optimize.brentq(
        lambda mu: crossing_root(layout, mu, h, near)[0].real, lo, hi, xtol=1e-12, rtol=1e-14
    )


def margin_and_sim(layout, h=H):
    """(continuous GainMargin, the sampled loop's μ*_h) for one of the examples."""
    gm = gain_margin(layout)
    # μ*_h lies below μ* by ~9.5 % (Ex. 6.1) and ~1.7 % (Ex. 6.2) per ms of h: bracket wide.
    return gm, sim_margin(layout, h, gm.eta, gm.mu_star * (1 - 150 * h), gm.mu_star * (1 + 5 * h))


# ---------------------------------------------------------------- synthetic records


def synthetic(t, modes, frame=DAMPED, offset=None):
    """x, ẋ of Re Σ c·e^{s t}·Φ u for modes (s, u), u the modal amplitudes (complex, length n)."""
    phi = frame.modes.shapes
    x = np.zeros((t.size, frame.n))
    v = np.zeros_like(x)
    for s, u in modes:
        e = np.exp(np.outer(t, [s]))
        x += (e * (phi @ np.asarray(u))[None, :]).real
        v += (s * e * (phi @ np.asarray(u))[None, :]).real
    if offset is not None:
        x += offset
    return x, v


ETA = 87.0  # rad/s
U_CROSS = np.array([0.3, 0.1, 0.2 + 0.1j, 0.6, 0.7j])  # modal amplitudes of the crossing mode
U_OTHER = np.array([0.0, 0.0, 0.1, 1.0, 0.2])


def shares_of(u):
    p = np.abs(u) ** 2
    return p / p.sum()


@pytest.mark.parametrize("sigma", [-0.05, 0.0, 0.05])
def test_synthetic_crossing_mode_is_exact(sigma):
    t = np.arange(0.0, 8.0, H)
    modes = [
        (sigma + 1j * ETA, U_CROSS),
        (-0.8 + 1j * 72.0, U_OTHER),  # the next closed-loop pole of Ex. 6.1 (0.81 η)
        (-0.5 + 1j * 33.5, np.array([0.2, 1.0, 0.0, 0.0, 0.0])),  # out of band
    ]
    x, v = synthetic(t, modes)
    fit = fit_crossing_mode(t, x, v, DAMPED, ETA)
    assert fit.accepted, fit.reason
    assert fit.reason == ""
    assert abs(fit.sigma - sigma) <= EXACT
    assert abs(fit.omega - ETA) <= EXACT
    assert fit.coordinate == 5
    np.testing.assert_allclose(fit.shares, shares_of(U_CROSS), atol=1e-9)
    assert fit.quality > 1 - 1e-8
    assert fit.residual < 1e-10 * np.std(x)
    assert fit.order == 6  # three pairs
    assert (fit.t_start, fit.t_end) == (t[0], t[-1])
    assert "next candidate at 72" in fit.picked


def test_the_pole_nearest_eta_wins_over_a_faster_growing_one():
    t = np.arange(0.0, 6.0, H)
    modes = [(-0.02 + 1j * ETA, U_CROSS), (0.3 + 1j * 72.0, 5 * U_OTHER)]
    x, v = synthetic(t, modes)
    near = fit_crossing_mode(t, x, v, DAMPED, ETA)
    assert abs(near.sigma + 0.02) <= EXACT
    other = fit_crossing_mode(t, x, v, DAMPED, 72.0)  # the same record, another η
    assert abs(other.sigma - 0.3) <= EXACT
    assert other.coordinate == 4
    # modefit's dominant-mode rule (largest σ in the band) would take the growing one
    q5 = (x @ DAMPED.modes.shapes)[:, 4]
    dominant = fit_dominant_mode(t, q5, omega_band=(0.6 * ETA, 1.5 * ETA))
    assert abs(dominant.sigma - 0.3) <= EXACT


def test_static_deflections_and_decimation_leave_the_poles_exact():
    t = np.arange(0.0, 5.0, 1e-4)  # 50 000 samples: decimated by 25
    x, v = synthetic(t, [(0.01 + 1j * ETA, U_CROSS)], offset=np.linspace(0.01, 0.05, 5))
    fit = fit_crossing_mode(t, x, v, DAMPED, ETA)
    assert fit.accepted, fit.reason
    assert abs(fit.sigma - 0.01) <= EXACT
    assert abs(fit.omega - ETA) <= EXACT
    np.testing.assert_allclose(fit.shares, shares_of(U_CROSS), atol=1e-9)


def test_white_noise_40db():
    t = np.arange(0.0, 8.0, H)
    x, v = synthetic(t, [(0.0 + 1j * ETA, U_CROSS), (-0.8 + 1j * 72.0, U_OTHER)])
    rng = np.random.default_rng(7)
    sx, sv = np.sqrt(np.mean(x**2)) / 100.0, np.sqrt(np.mean(v**2)) / 100.0
    x = x + rng.normal(0.0, sx, x.shape)
    v = v + rng.normal(0.0, sv, v.shape)
    fit = fit_crossing_mode(t, x, v, DAMPED, ETA)
    assert fit.accepted, fit.reason
    assert abs(fit.sigma) <= NOISY_TOL
    assert abs(fit.omega - ETA) <= NOISY_TOL
    assert 0.97 < fit.quality < 0.999  # the noise is 1 % of the signal
    # With unit masses q = Tᵀx is a rotation: the residual is the noise, x's and ẋ/η's channels
    # in equal numbers (the fit takes ~40 of 80 000 degrees of freedom; 5 % is ~20 std).
    assert fit.residual == pytest.approx(math.sqrt((sx**2 + (sv / ETA) ** 2) / 2), rel=0.05)


def test_saturation_cuts_the_window():
    t = np.arange(0.0, 6.0, H)
    x, v = synthetic(t, [(0.1 + 1j * ETA, U_CROSS)])
    sat = t >= 4.0
    fit = fit_crossing_mode(t, x, v, DAMPED, ETA, t_start=1.0, saturated=sat)
    assert fit.accepted, fit.reason
    assert fit.t_start == pytest.approx(1.0)
    assert fit.t_end < 4.0 <= fit.t_end + 2 * H
    short = fit_crossing_mode(t, x, v, DAMPED, ETA, t_start=3.99, saturated=sat)
    assert not short.accepted
    assert "window too short" in short.reason
    assert "saturation" in short.reason


@pytest.mark.parametrize(
    ("modes", "eta", "window", "expect"),
    [
        ([(1j * 33.5, U_CROSS)], ETA, None, "no oscillatory mode found in [52.2, 130.5] rad/s"),
        ([(1j * ETA, U_CROSS)], ETA, (0.0, 0.03), "window too short"),  # 0.4 period, 31 samples
        ([(1j * ETA, U_CROSS)], ETA, (0.0, 0.068), "window too short: 0.94 periods"),
        ([(0j, U_CROSS)], ETA, None, "constant"),
    ],
)
def test_rejections_say_why(modes, eta, window, expect):
    t = np.arange(0.0, 4.0, H)
    x, v = synthetic(t, modes)
    start, end = window if window else (None, None)
    fit = fit_crossing_mode(t, x, v, DAMPED, eta, t_start=start, t_end=end, max_order=4)
    assert not fit.accepted
    assert expect in fit.reason


def test_poor_fit_is_rejected():
    t = np.arange(0.0, 4.0, H)
    x, v = synthetic(t, [(1j * ETA, U_CROSS)])
    rng = np.random.default_rng(3)
    x = x + rng.normal(0.0, 0.5 * np.std(x), x.shape)  # 6 dB: quality ≈ 0.5
    v = v + rng.normal(0.0, 0.5 * np.std(v), v.shape)
    fit = fit_crossing_mode(t, x, v, DAMPED, ETA)
    assert not fit.accepted
    assert "below min_quality" in fit.reason
    assert abs(fit.omega - ETA) < 0.1  # the estimate is still given


def test_bad_input_is_refused():
    t = np.arange(0.0, 1.0, H)
    x, v = synthetic(t, [(1j * ETA, U_CROSS)])
    with pytest.raises(ValueError, match="shape"):
        fit_crossing_mode(t, x[:, :4], v[:, :4], DAMPED, ETA)
    with pytest.raises(ValueError, match="finite"):
        fit_crossing_mode(t, np.where(t[:, None] > 0.5, np.nan, x), v, DAMPED, ETA)
    with pytest.raises(ValueError, match="uniformly"):
        fit_crossing_mode(t**2, x, v, DAMPED, ETA)
    with pytest.raises(ValueError, match="eta"):
        fit_crossing_mode(t, x, v, DAMPED, 0.0)
    with pytest.raises(ValueError, match="band"):
        fit_crossing_mode(t, x, v, DAMPED, ETA, band=(1.1, 1.5))
    with pytest.raises(ValueError, match="contains no sample"):
        fit_crossing_mode(t, x, v, DAMPED, ETA, t_start=2.0)


def test_as_dict_is_json():
    t = np.arange(0.0, 2.0, H)
    x, v = synthetic(t, [(1j * ETA, U_CROSS)])
    fit = fit_crossing_mode(t, x, v, DAMPED, ETA)
    d = json.loads(json.dumps(fit.as_dict()))
    assert set(d) == set(CrossingFit.__dataclass_fields__)
    assert d["shares"] == pytest.approx(list(fit.shares))
    assert d["coordinate"] == 5


# ---------------------------------------------------------------- the theory's crossing mode


@pytest.mark.parametrize("frame", [UNDAMPED, DAMPED])
@pytest.mark.parametrize(("layout", "branch"), [(ex61, 5), (ex62, 2)])
def test_the_crossing_branch_is_the_papers_pole(frame, layout, branch):
    # Document 001 §6: Ex. 6.1 (Fig. 3) "the fifth pole crosses the imaginary axis ... at
    # η = 87.27 rad/s"; Ex. 6.2 (Fig. 9) "the second pole crosses the imaginary axis as
    # η = 39.24 rad/s". The branch is followed from the exact crossing back to μ = 0.
    lay = layout(frame)
    gm = gain_margin(lay)
    mode = crossing_mode(lay, gm.mu_star, gm.eta)
    assert mode.branch == branch
    assert mode.shares.sum() == pytest.approx(1.0, abs=1e-12)
    a1 = characteristic(lay).closed_loop_matrix(1j * gm.eta, gm.mu_star)
    residual = np.linalg.norm(a1 @ mode.eigenvector)
    assert residual < 1e-9 * 1600  # A1 entries are of the storey stiffness, N/m


@pytest.mark.parametrize(
    ("layout", "shares"),
    [
        (ex61, [5.8, 0.7, 4.6, 34.9, 54.0]),  # the structure_fit module docstring
        (ex62, [35.5, 34.9, 17.6, 9.5, 2.6]),
    ],
)
def test_the_docstrings_modal_shares(layout, shares):
    lay = layout(DAMPED)
    gm = gain_margin(lay)
    mode = crossing_mode(lay, gm.mu_star, gm.eta)
    np.testing.assert_allclose(100 * mode.shares, shares, atol=0.05)  # quoted to 0.1 %


def test_the_next_pole_of_ex61_shares_coordinate_5():
    # The structure_fit module docstring: at μ*, the closed-loop pole −1.28 + 72.3j of Ex. 6.1
    # has 38 % of its energy in modal coordinate 5, where the crossing mode has 54 %.
    lay = ex61()
    gm = gain_margin(lay)
    roots = rightmost_roots(lay, gm.mu_star, count=8)
    s = roots[np.argmin(np.abs(roots - 72.3j))]
    assert s == pytest.approx(-1.28 + 72.3j, abs=0.01)
    _, _, vh = np.linalg.svd(characteristic(lay).closed_loop_matrix(s, gm.mu_star))
    assert 100 * modal_shares(lay.frame, vh[-1].conj())[4] == pytest.approx(38.3, abs=0.05)


def test_crossing_mode_refuses_a_non_crossing():
    with pytest.raises(LayoutError, match="mu > 0"):
        crossing_mode(ex61(), 0.0, 87.0)


# ---------------------------------------------------------------- the simulated loop


@pytest.mark.parametrize(
    "layout",
    [ex61, ex62, lambda: ex61(delay=0.0181), lambda: ex62(delay=0.0403)],
    ids=["ex61", "ex62", "ex61-fractional", "ex62-fractional"],
)
def test_the_sampled_loop_tends_to_the_continuous_margin(layout):
    # μ*_h = μ* + c1·h + c2·h² + …: Richardson over h = 1, 0.5, 0.25 ms (whole delays in
    # samples for the examples; 18.1, 36.2, 72.4 and 40.3, 80.6, 161.2 samples for the others).
    # Observed: the first extrapolation is off by 9.8e-4 / 2.3e-4 (Ex. 6.1) and 6.9e-4 / 1.7e-4
    # (Ex. 6.2), four times less at half the step, the second by 1.9e-5 and 5e-7 (fractional:
    # 1.6e-6 and 5e-7). So the simulator is the loop whose continuous limit is eq. 18, not merely
    # close to it; with the two parts of a split sample interval swapped it is not.
    lay = layout()
    gm = gain_margin(lay)
    m = {h: margin_and_sim(lay, h)[1] for h in (1e-3, 5e-4, 2.5e-4)}
    r1 = 2 * m[5e-4] - m[1e-3]
    r2 = 2 * m[2.5e-4] - m[5e-4]
    assert abs(r2 - gm.mu_star) < abs(r1 - gm.mu_star) / 3
    assert abs((4 * r2 - r1) / 3 - gm.mu_star) < 1e-4 * gm.mu_star


@pytest.mark.parametrize(
    ("layout", "h", "branch_coordinate"),
    [
        (ex61, 1e-3, 5),  # T_4 = 18 whole samples
        (ex61, 1.5e-3, 5),  # 12 whole samples
        (ex62, 1e-3, 2),  # T_5 = 40 whole samples
        (ex62, 1.5e-3, 2),  # 26.67 samples: a fractional delay
        (lambda: ex61(delay=0.0175), 1e-3, 5),  # 17.5 samples
    ],
)
def test_sigma_changes_sign_within_a_thousandth_of_the_loops_margin(layout, h, branch_coordinate):
    lay = layout()
    gm, mu_h = margin_and_sim(lay, h)
    sigmas = []
    for mu in (mu_h * (1 - 1e-3), mu_h * (1 + 1e-3)):
        t, x, v = simulate(lay, mu, h, 8.0)
        fit = fit_crossing_mode(t, x, v, lay.frame, gm.eta, t_start=2.0)
        assert fit.accepted, fit.reason
        true, vec = crossing_root(lay, mu, h, gm.eta)
        assert abs(fit.sigma - true.real) <= EXACT
        assert abs(fit.omega - true.imag) <= EXACT
        np.testing.assert_allclose(fit.shares, modal_shares(lay.frame, vec), atol=1e-6)
        assert fit.coordinate == branch_coordinate
        sigmas.append(fit.sigma)
    assert sigmas[0] < 0 < sigmas[1]
    # The secant zero of σ(μ) between the two, far inside the ±0.1 %: it is off only by the
    # curvature of σ(μ) over the 0.2 % step (observed 1.1e-6 to 2.5e-6 relative).
    root = mu_h * (1 - 1e-3) - sigmas[0] * 2e-3 * mu_h / (sigmas[1] - sigmas[0])
    assert abs(root - mu_h) <= 1e-5 * mu_h


def test_a_ground_pulse_excitation_and_the_single_coordinate_fit_agree():
    # Ex. 6.2 at 0.9 μ*_h, excited by a 0.1 s ground pulse; the fit starts after it (and after
    # the fast modes, σ ≤ −9 1/s, have died out). The single modal coordinate 2, fitted by
    # modefit, gives the same pole: two estimators, one answer.
    lay = ex62()
    gm, mu_h = margin_and_sim(lay)
    t, x, v = simulate(lay, 0.9 * mu_h, H, 8.0, v0=0.0, pulse=(1.0, 0.1))
    fit = fit_crossing_mode(t, x, v, lay.frame, gm.eta, t_start=1.5)
    true, _ = crossing_root(lay, 0.9 * mu_h, H, gm.eta)
    assert fit.accepted, fit.reason
    assert fit.sigma < 0
    assert abs(fit.sigma - true.real) <= EXACT
    q2 = (x @ lay.frame.mass_matrix @ lay.frame.modes.shapes)[:, 1]
    single = fit_dominant_mode(t, q2, t_start=1.5, omega_band=(0.6 * gm.eta, 1.5 * gm.eta))
    assert single.accepted, single.reason
    assert abs(single.sigma - true.real) <= EXACT
    assert abs(single.omega - true.imag) <= EXACT


@pytest.mark.parametrize("layout", [ex61, ex62])
def test_noisy_loop_records_keep_the_sign(layout):
    lay = layout()
    gm, mu_h = margin_and_sim(lay)
    rng = np.random.default_rng(11)
    for mu, sign in ((mu_h * (1 - 1e-3), -1), (mu_h * (1 + 1e-3), 1)):
        t, x, v = simulate(lay, mu, H, 8.0)
        w = t >= 2.0
        x = x + rng.normal(0.0, np.sqrt(np.mean(x[w] ** 2)) / 100.0, x.shape)
        v = v + rng.normal(0.0, np.sqrt(np.mean(v[w] ** 2)) / 100.0, v.shape)
        fit = fit_crossing_mode(t, x, v, lay.frame, gm.eta, t_start=2.0)
        true, _ = crossing_root(lay, mu, H, gm.eta)
        assert fit.accepted, fit.reason
        assert abs(fit.sigma - true.real) <= NOISY_TOL
        assert np.sign(fit.sigma) == sign
