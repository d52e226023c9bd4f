"""Dominant-mode fit (matrix pencil) on synthetic records with known σ and ω.

Tolerances. Noise-free records are exact sums of exponentials, so the pencil recovers the poles
to rounding (observed ≤ 1e-12); the tests ask for 1e-6, the brief's bound. With white noise the
reference is the Cramér–Rao bound (CRB) of σ for A·e^{σt}·cos(ωt + φ) + c: at 40 dB SNR over
10 s at 1 ms it is 3.5e-5 1/s (σ = 0) to 1.0e-4 1/s (σ = ±0.5), and the pencil's spread over
60 seeds stays within 1.8× the CRB (largest error seen 4.9e-4). The noisy tolerance 2e-3 1/s is
thus more than 10 of the pencil's standard deviations: the seeded tests are not fragile if the
seed or the numerics change, and a real loss of accuracy (10× worse than now) still fails.
"""

import json
import math
import time

import numpy as np
import pytest

from ncs_testbed.experiments.modefit import ModeFit, fit_dominant_mode

H = 1e-3  # sample period of every record, s
W = 18.944  # reference loop's crossing frequency, rad/s
OFFSET = 10.0  # steady speed, rad/s
SIGMAS = [-0.5, -0.01, 0.0, 0.01, 0.5]
NOISY_TOL = 2e-3  # 1/s and rad/s: > 10 pencil std at 40 dB, see the module docstring


def times(duration: float) -> np.ndarray:
    return np.arange(round(duration / H)) * H


def mode(t, sigma, omega=W, amp=1.0, phase=0.3):
    return amp * np.exp(sigma * t) * np.cos(omega * t + phase)


def noise_40db(signal, rng):
    """White noise 40 dB below the rms of ``signal`` (the oscillatory part, offset excluded)."""
    return rng.normal(0.0, np.sqrt(np.mean(signal**2)) / 100.0, signal.size)


def extra_modes(t):
    """A slow real mode and a faster-decaying second oscillatory mode."""
    return 2.0 * np.exp(-3.489 * t) + 1.5 * np.exp(-12.5 * t) * np.cos(20.6 * t + 1.0)


@pytest.mark.parametrize("sigma", SIGMAS)
def test_noise_free_mode_is_exact(sigma):
    t = times(10.0)
    fit = fit_dominant_mode(t, OFFSET + mode(t, sigma))
    assert fit.accepted, fit.reason
    assert fit.reason == ""
    assert abs(fit.sigma - sigma) <= 1e-6
    assert fit.omega == pytest.approx(W, rel=1e-6)
    # amplitude and offset are linear LS on exact poles: rounding level, 1e-8 is generous
    assert fit.amplitude == pytest.approx(1.0, rel=1e-8)
    assert fit.offset == pytest.approx(OFFSET, rel=1e-8)
    assert fit.quality > 1.0 - 1e-8
    assert fit.order == 2  # one pair; the offset is not counted
    assert (fit.t_start, fit.t_end) == (t[0], t[-1])


@pytest.mark.parametrize("sigma", SIGMAS)
def test_noisy_mode_within_tolerance(sigma):
    t = times(10.0)
    osc = mode(t, sigma)
    fit = fit_dominant_mode(t, OFFSET + osc + noise_40db(osc, np.random.default_rng(7)))
    assert fit.accepted, fit.reason
    assert abs(fit.sigma - sigma) <= NOISY_TOL
    assert abs(fit.omega - W) <= NOISY_TOL
    # 40 dB: ‖noise‖/‖y − offset‖ = 0.01, so the quality is 0.99 up to the fit error
    assert fit.quality == pytest.approx(0.99, abs=2e-3)


@pytest.mark.parametrize("sigma", SIGMAS)
def test_dominant_found_among_other_modes(sigma):
    t = times(10.0)
    y = OFFSET + mode(t, sigma) + extra_modes(t)
    fit = fit_dominant_mode(t, y)
    assert fit.accepted, fit.reason
    assert abs(fit.sigma - sigma) <= 1e-6
    assert fit.omega == pytest.approx(W, rel=1e-6)
    osc = mode(t, sigma)
    noisy = y + noise_40db(osc, np.random.default_rng(11))
    fit = fit_dominant_mode(t, noisy)
    assert fit.accepted, fit.reason
    assert abs(fit.sigma - sigma) <= NOISY_TOL
    assert abs(fit.omega - W) <= NOISY_TOL


@pytest.mark.parametrize("sigma", [-0.002, 0.002])
def test_sign_of_tiny_sigma(sigma):
    # The onset search needs sign(σ). The CRB of σ here is 3.4e-5 1/s, so |σ| = 0.002 is ~30
    # pencil standard deviations: the sign must come out right for every seed, with the other
    # modes present, and the value within NOISY_TOL/2 (still > 10 std).
    t = times(10.0)
    osc = mode(t, sigma)
    for seed in range(3):
        y = OFFSET + osc + extra_modes(t) + noise_40db(osc, np.random.default_rng(seed))
        fit = fit_dominant_mode(t, y)
        assert fit.accepted, fit.reason
        assert math.copysign(1.0, fit.sigma) == math.copysign(1.0, sigma)
        assert abs(fit.sigma - sigma) <= NOISY_TOL / 2


def test_decimated_long_record():
    # 20 s at 1 ms = 20 000 samples, block means of 10: the poles (z → z^10) and, after dividing
    # out the block gain, the amplitude are still exact, so the noise-free bounds hold.
    t = times(20.0)
    fit = fit_dominant_mode(t, OFFSET + mode(t, 0.05, amp=2.0) + extra_modes(t))
    assert fit.accepted, fit.reason
    assert abs(fit.sigma - 0.05) <= 1e-6
    assert fit.omega == pytest.approx(W, rel=1e-6)
    assert fit.amplitude == pytest.approx(2.0, rel=1e-8)


def test_fit_is_fast_on_20000_samples():
    # Budget 50 ms (about 20 ms measured); the bound is 10× the budget so that a slow CI runner
    # does not fail, while a complexity regression (an O(N³) pencil takes seconds) does.
    t = times(20.0)
    osc = mode(t, 0.01)
    y = OFFSET + osc + extra_modes(t) + noise_40db(osc, np.random.default_rng(0))
    fit_dominant_mode(t, y)
    spent = []
    for _ in range(2):
        start = time.perf_counter()
        fit_dominant_mode(t, y)
        spent.append(time.perf_counter() - start)
    assert min(spent) < 0.5


def test_a_weak_pole_beside_the_mode_is_not_taken_for_it():
    # A wall run's fit placed a pole beside the loop's mode with about 1 % of its rms and a
    # larger σ. Here it grows from 5e-4 to 1.5e-2 over the 3 s record (under 2 % of the mode's
    # rms): the loop's own mode is the dominant one. Noise-free, so exact to 1e-6 (module
    # docstring); a second mode with a tenth or more of the rms still wins on σ (below).
    t = times(3.0)
    band = (0.6 * W, 1.5 * W)
    y = OFFSET + mode(t, -0.47) + mode(t, 1.1, omega=1.07 * W, amp=5e-4)
    fit = fit_dominant_mode(t, y, omega_band=band)
    assert fit.accepted, fit.reason
    assert abs(fit.sigma + 0.47) <= 1e-6
    assert fit.omega == pytest.approx(W, rel=1e-6)
    strong = OFFSET + mode(t, -0.47) + mode(t, 0.2, omega=1.07 * W, amp=0.3)
    fit = fit_dominant_mode(t, strong, omega_band=band)
    assert abs(fit.sigma - 0.2) <= 1e-6


def test_omega_band_selects_the_mode():
    t = times(6.0)
    y = OFFSET + mode(t, 0.01) + mode(t, 0.2, omega=60.0, amp=0.5)
    assert fit_dominant_mode(t, y).omega == pytest.approx(60.0, rel=1e-6)  # largest σ wins
    fit = fit_dominant_mode(t, y, omega_band=(10.0, 30.0))
    assert fit.accepted, fit.reason
    assert abs(fit.sigma - 0.01) <= 1e-6
    assert fit.omega == pytest.approx(W, rel=1e-6)
    fit = fit_dominant_mode(t, y, omega_band=(100.0, 200.0))
    assert not fit.accepted
    assert "no oscillatory mode" in fit.reason
    assert math.isnan(fit.sigma)


# Saturation: a growing oscillation (σ = 0.5, amplitude 1 at t = 0) clipped at ±level.
SAT_SIGMA = 0.5


def clipped(level):
    t = times(6.0)
    x = mode(t, SAT_SIGMA)
    return t, OFFSET + np.clip(x, -level, level), np.abs(x) >= level


@pytest.mark.parametrize("level", [2.0, 3.0, 4.5])
@pytest.mark.parametrize("use_mask", [True, False])
def test_clipped_growth_gives_pre_saturation_sigma(level, use_mask):
    # With the mask the cut is exact. Without it the first clipped peak may be clipped for
    # fewer than 3 samples and so stay in the window; such a peak is off by at most
    # A·(ωh)²/2 ≈ 2e-4·A on 1–2 samples out of > 1000, which moves σ by < 1e-6 (worst seen
    # over a sweep of clip levels: 4e-7). Tolerance 1e-5.
    t, y, sat = clipped(level)
    fit = fit_dominant_mode(t, y, saturated=sat if use_mask else None)
    assert fit.accepted, fit.reason
    assert abs(fit.sigma - SAT_SIGMA) <= 1e-5
    assert fit.omega == pytest.approx(W, rel=1e-5)
    first = int(np.argmax(sat))
    if use_mask:
        assert fit.t_end == t[first - 1]  # the last sample before the first saturated one
    else:  # at the first clipped peak, or the next one (half a period on) if it was too brief
        assert t[first - 1] <= fit.t_end < t[first] + math.pi / W


def test_clipped_noisy_growth():
    # Noise 0.01 rad/s, clipped after the noise as a sensor would be: the flat tops are exact.
    # The fitted window is only 2.3 s, where the CRB of σ is 2.6e-4 1/s; 3e-3 is > 10 of it.
    t, _, _ = clipped(3.0)
    x = mode(t, SAT_SIGMA) + np.random.default_rng(3).normal(0.0, 0.01, t.size)
    fit = fit_dominant_mode(t, OFFSET + np.clip(x, -3.0, 3.0))
    assert fit.accepted, fit.reason
    assert abs(fit.sigma - SAT_SIGMA) <= 3e-3


@pytest.mark.parametrize("use_mask", [True, False])
def test_too_short_before_saturation_is_rejected(use_mask):
    # Clipped at 1.05 the record saturates after 0.14 s, less than half a period (0.33 s).
    t, y, sat = clipped(1.05)
    fit = fit_dominant_mode(t, y, saturated=sat if use_mask else None)
    assert not fit.accepted
    assert "saturat" in fit.reason
    # saturated from the very first sample: nothing left at all
    fit = fit_dominant_mode(t, y, saturated=np.ones(t.size, dtype=bool))
    assert not fit.accepted
    assert "too short" in fit.reason
    assert "saturat" in fit.reason


def test_rest_before_motion_is_skipped():
    # The loop delay holds the speed at rest for 50 ms; the hold is not part of the model.
    t = times(6.0)
    u = t - 0.05
    y = np.where(u < 0, 0.0, OFFSET + mode(u, -0.3) - 10.3 * np.exp(-5.0 * u))
    fit = fit_dominant_mode(t, y)
    assert fit.accepted, fit.reason
    assert fit.t_start == pytest.approx(0.05, abs=H)
    assert abs(fit.sigma + 0.3) <= 1e-6


def test_pure_noise_is_rejected():
    t = times(10.0)
    for seed in range(3):
        fit = fit_dominant_mode(t, np.random.default_rng(seed).normal(size=t.size))
        assert not fit.accepted
        assert "no oscillatory mode" in fit.reason
        assert math.isnan(fit.sigma)


def test_constant_signal_is_rejected():
    t = times(3.0)
    fit = fit_dominant_mode(t, np.full(t.size, OFFSET))
    assert not fit.accepted
    assert "constant" in fit.reason


def test_weak_mode_is_negligible():
    # A 2e-3 rad/s oscillation under 0.01 rad/s noise, next to a large non-exponential trend:
    # the pencil still returns the pair, but it is not clear of the noise.
    t = times(10.0)
    y = OFFSET + 5.0 / (1.0 + t) + 2e-3 * np.cos(W * t)
    fit = fit_dominant_mode(t, y + np.random.default_rng(0).normal(0.0, 0.01, t.size))
    assert not fit.accepted
    assert "negligible" in fit.reason
    assert math.isfinite(fit.sigma)  # the best estimate is still returned


def test_poor_fit_is_rejected_for_quality():
    # Coloured (AR(2)) noise: modes are found, but no small model explains the record.
    t = times(6.0)
    e = np.random.default_rng(0).normal(size=t.size)
    y = np.zeros(t.size)
    for i in range(2, t.size):
        y[i] = 1.9 * y[i - 1] - 0.95 * y[i - 2] + e[i]
    fit = fit_dominant_mode(t, y)
    assert not fit.accepted
    assert "quality" in fit.reason
    assert fit.quality < 0.9


def test_short_windows_are_rejected():
    t = times(3.0)
    y = OFFSET + mode(t, 0.0)
    fit = fit_dominant_mode(t, y, t_end=0.03)  # 31 samples < 4·12 + 1
    assert not fit.accepted
    assert "too short" in fit.reason
    fit = fit_dominant_mode(t, y, t_end=0.2)  # 0.6 of a period
    assert not fit.accepted
    assert "period" in fit.reason
    assert abs(fit.sigma) <= 1e-6  # the estimate is still there, and right
    fit = fit_dominant_mode(t, y, t_start=1.0, t_end=2.5)
    assert fit.accepted, fit.reason
    assert (fit.t_start, fit.t_end) == pytest.approx((1.0, 2.5))


def test_as_dict_is_json_ready():
    t = times(3.0)
    fit = fit_dominant_mode(t, OFFSET + mode(t, -0.5))
    d = fit.as_dict()
    assert list(d) == [f for f in ModeFit.__dataclass_fields__]
    assert json.loads(json.dumps(d))["accepted"] is True


@pytest.mark.parametrize(
    ("t", "y", "match"),
    [
        (times(1.0), np.r_[np.zeros(999), np.nan], "finite"),
        (np.r_[times(1.0)[:-1], np.inf], np.zeros(1000), "finite"),
        (times(1.0), np.zeros(999), "equal length"),
        (np.r_[times(0.5), 0.5 + 0.02 * H + times(0.5)], np.zeros(1000), "uniform"),
        (times(1.0)[::-1], np.zeros(1000), "uniform"),
    ],
)
def test_bad_input_raises(t, y, match):
    with pytest.raises(ValueError, match=match):
        fit_dominant_mode(t, y)


def test_bad_window_and_mask_raise():
    t = times(1.0)
    y = OFFSET + mode(t, 0.0)
    with pytest.raises(ValueError, match="saturated"):
        fit_dominant_mode(t, y, saturated=np.zeros(10, dtype=bool))
    with pytest.raises(ValueError, match="no sample"):
        fit_dominant_mode(t, y, t_start=0.8, t_end=0.2)
