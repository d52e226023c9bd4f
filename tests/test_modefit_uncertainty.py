"""Standard errors of the dominant-mode fit, against the spread over noisy realisations.

Records: a growing or decaying sinusoid at the loop's crossing frequency on an offset, sampled at
1 kHz, with white or AR(1) noise at a given SNR (noise rms against the rms of the oscillation).
Each case is fitted over seeded realisations and the median reported standard error is
compared with the sample standard deviation of the estimates.

Tolerance. The sample std of n roughly Gaussian estimates has a relative error of 1/√(2(n − 1)),
5 % at n = 200, 7 % at n = 100. The median of the reported se varies much less (each se spreads
by about 10 %, so the median of 100 by about 1 %). The first-order se is exact up to terms of
the order of the noise: at 40 dB the estimates follow their linearisation to 0.05 % of their
spread (checked). Over 600 realisations the measured ratios are 0.96–1.05 (white) and 0.90–1.01
(AR(1), φ = 0.5). The band [0.8, 1.2] is thus at least 2.5 sampling errors wide on either side
(n = 100 only where the ratio is measured within 4 % of 1): a seed change is unlikely to fail
it, whereas the Gauss–Newton formula (ratio about 0.5, the pencil being less efficient than
least squares) or the white-noise formula under AR(1) noise (about 0.7) does.

Speed. One fit of the 4 s main record takes about 10 ms, so only the main case (σ = 0, the
onset, default settings) has 200 realisations of 4 s. The others use 3 s records with block means
of 6 (``max_samples=500``, 5 ms a fit; white noise, 100 realisations) or of 3 (1000, 7 ms; AR(1)
noise, whose colour more averaging would wash out; 200 realisations, 100 for φ = 0.9). This also
covers three decimation factors.

AR(1) with φ = 0.9 puts much of the noise power near ω and the pencil fills all 12 poles with
noise modes. Its estimates then have heavy tails: when a noise pole falls near the dominant one,
the error and the reported se are both large (se up to 20 × its median), so the plain std is
driven by a few realisations and is no measure of a typical run. There the calibration is
checked realisation by realisation: the rms of (estimate − truth)/se, measured 0.80–0.92 on
4 s records (first order overstates the error when a noise pole is close) and 1.04–1.07 on the
3 s records here, must lie in [0.7, 1.2]. Its sampling error is about 7 % at n = 100 (six seed
sets of 100 on 4 s records: 0.80–1.00); a se 17 % too small, or 43 % too large, fails.
"""

import functools
import json
import math

import numpy as np
import pytest
from scipy.signal import lfilter

from ncs_testbed.experiments.modefit import ModeFit, fit_dominant_mode

H = 1e-3  # sample period, s
W = 18.944  # reference loop's crossing frequency, rad/s
OFFSET = 10.0  # steady speed, rad/s
PHASE = 0.3  # rad
DURATION = 4.0  # s
BAND = (0.6 * W, 1.5 * W)  # the onset search's ω band, rad/s
N_REAL = 200  # realisations per case
WHITE = {"duration": 3.0, "max_samples": 500}  # cheaper records for the σ = ±0.5 cases
COLOURED = {"duration": 3.0, "max_samples": 1000}  # block means of 3: the colour survives them


def times(duration: float = DURATION, h: float = H) -> np.ndarray:
    return np.arange(round(duration / h)) * h


def oscillation(t: np.ndarray, sigma: float) -> np.ndarray:
    return np.exp(sigma * t) * np.cos(W * t + PHASE)


def noise(rng, shape: tuple[int, int], sd: float, phi: float = 0.0) -> np.ndarray:
    """Rows of stationary AR(1) noise of std ``sd`` (white for φ = 0)."""
    e = rng.normal(0.0, sd * math.sqrt(1.0 - phi**2), shape)
    if phi == 0.0:
        return e
    start = phi * rng.normal(0.0, sd, (shape[0], 1))  # the state before the first sample
    return lfilter([1.0], [1.0, -phi], e, axis=1, zi=start)[0]


def noise_sd(osc: np.ndarray, snr_db: float) -> float:
    return float(np.sqrt(np.mean(osc**2)) / 10 ** (snr_db / 20))


@functools.cache
def monte_carlo(
    sigma: float,
    snr_db: float,
    phi: float = 0.0,
    n: int = N_REAL,
    duration: float = DURATION,
    max_samples: int = 2000,
) -> dict[str, np.ndarray]:
    """Estimates and standard errors over ``n`` realisations (seeded by the case)."""
    t = times(duration)
    osc = oscillation(t, sigma)
    seed = [round(1000 * sigma) + 1000, round(snr_db), round(100 * phi), n, round(duration)]
    y = OFFSET + osc + noise(np.random.default_rng(seed), (n, t.size), noise_sd(osc, snr_db), phi)
    fits = [fit_dominant_mode(t, row, omega_band=BAND, max_samples=max_samples) for row in y]
    assert all(f.accepted for f in fits), {f.reason for f in fits if not f.accepted}
    return {k: np.array([getattr(f, k) for f in fits]) for k in ModeFit.__dataclass_fields__}


def gauss_newton_se(sigma: float, snr_db: float) -> tuple[float, float]:
    """Cramér–Rao bound of σ and ω for white noise: s·√diag((JᵀJ)⁻¹) at the true parameters."""
    t = times()
    env, arg = np.exp(sigma * t), W * t + PHASE
    dsigma, domega = t * env * np.cos(arg), -t * env * np.sin(arg)
    J = np.stack([dsigma, domega, env * np.cos(arg), env * np.sin(arg), np.ones_like(t)], axis=1)
    cov = np.linalg.inv(J.T @ J) * noise_sd(oscillation(t, sigma), snr_db) ** 2
    return math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])


def ratios(mc: dict[str, np.ndarray]) -> tuple[float, float]:
    """Median reported se over the sample std, for σ and ω."""
    return (
        float(np.median(mc["sigma_se"]) / np.std(mc["sigma"], ddof=1)),
        float(np.median(mc["omega_se"]) / np.std(mc["omega"], ddof=1)),
    )


def test_se_matches_spread_at_the_onset():
    mc = monte_carlo(0.0, 40.0)
    r_sigma, r_omega = ratios(mc)  # measured 1.01, 1.01
    assert 0.8 <= r_sigma <= 1.2
    assert 0.8 <= r_omega <= 1.2
    # The pencil is less precise than least squares: its se is above the Cramér–Rao bound
    # (measured 1.8× and 1.9× it), so a formula that gives the bound would understate.
    crb_sigma, crb_omega = gauss_newton_se(0.0, 40.0)
    assert np.median(mc["sigma_se"]) > 1.3 * crb_sigma
    assert np.median(mc["omega_se"]) > 1.3 * crb_omega


@pytest.mark.parametrize("sigma", [-0.5, 0.5])
def test_se_matches_spread_growing_and_decaying(sigma):
    # 26 dB: about the lowest SNR at which the fit quality (about 1 − 10^(−26/20) = 0.95) passes
    # the default min_quality 0.9 for every realisation.
    # measured 0.89–1.02 on these 100 realisations, 0.96–1.03 on 600
    r_sigma, r_omega = ratios(monte_carlo(sigma, 26.0, n=100, **WHITE))
    assert 0.8 <= r_sigma <= 1.2
    assert 0.8 <= r_omega <= 1.2


def test_se_matches_spread_with_coloured_noise():
    phi = 0.5
    coloured = monte_carlo(0.0, 40.0, phi, **COLOURED)
    r_sigma, r_omega = ratios(coloured)  # measured 0.91, 0.93
    assert 0.8 <= r_sigma <= 1.2
    assert 0.8 <= r_omega <= 1.2
    # Against white noise of the same variance, the noise density near ω (next to 0 at 1 kHz)
    # is (1 + φ)/(1 − φ) = 3 times higher, so the se must be √3 times larger; the white-noise
    # formula would see only the rise of the residual variance after the block means of 3
    # (√1.83 = 1.35). Measured 8 % under √3: the exact first-order value (true AR covariance)
    # is 1 % under it, the lag-window estimate runs 3.5 % under that (the fit removes part of
    # the noise near ω with its own mode), and the medians carry about 2 % sampling error.
    # Band −15 %/+10 %, which still excludes the white-noise formula.
    white = monte_carlo(0.0, 40.0, n=50, **COLOURED)
    for key in ("sigma_se", "omega_se"):
        rise = np.median(coloured[key]) / np.median(white[key])
        assert 0.85 * math.sqrt(3.0) <= rise <= 1.1 * math.sqrt(3.0)  # measured 1.59, 1.59


def test_se_tracks_heavy_tailed_errors_with_strongly_coloured_noise():
    mc = monte_carlo(0.0, 40.0, 0.9, n=100, **COLOURED)
    for est, se, truth in (("sigma", "sigma_se", 0.0), ("omega", "omega_se", W)):
        z_rms = math.sqrt(np.mean(((mc[est] - truth) / mc[se]) ** 2))
        assert 0.7 <= z_rms <= 1.2  # measured 1.04 (σ), 1.07 (ω)


def median_se(t: np.ndarray, sd: float, seeds: int) -> np.ndarray:
    """Median (σ_se, ω_se) over seeded white-noise realisations of the σ = 0 record."""
    y = OFFSET + oscillation(t, 0.0) + noise(np.random.default_rng(5), (seeds, t.size), sd)
    se = [(f.sigma_se, f.omega_se) for f in (fit_dominant_mode(t, row) for row in y)]
    return np.median(np.array(se), axis=0)


def test_se_shrinks_as_one_over_root_n():
    # Four times the samples over the same 4 s, same noise per sample: the fit's block means of
    # 8 instead of 2 leave the same 2000 samples with a quarter of the noise variance, so the se
    # halves. Each se spreads by about 10 %, a median of 10 by about 4 %: tolerance 10 %.
    coarse = median_se(times(), 0.01, 10)
    fine = median_se(times(h=H / 4), 0.01, 10)
    assert coarse / fine == pytest.approx([2.0, 2.0], rel=0.1)


def test_se_shrinks_with_record_length():
    # At σ = 0 the information on σ and ω grows as T³, so doubling T cuts an efficient
    # estimator's se by 2^1.5 = 2.8; the pencil also gains efficiency as its fixed L covers
    # more time after coarser block means: measured 2.8 (σ) and 3.0 (ω). The bound 2.0 is
    # well above the √2 of averaging alone.
    short = median_se(times(4.0), 0.01, 10)
    long = median_se(times(8.0), 0.01, 10)
    assert np.all(short / long > 2.0)


def test_noise_free_se_is_rounding():
    t = times()
    fit = fit_dominant_mode(t, OFFSET + oscillation(t, 0.2))
    assert fit.accepted, fit.reason
    # residuals are rounding (1e-15 of the offset): the se is of that order, far below any noise
    assert 0.0 <= fit.sigma_se < 1e-9
    assert 0.0 <= fit.omega_se < 1e-9


def test_se_is_nan_when_rejected():
    t = times()
    pure = fit_dominant_mode(t, np.random.default_rng(0).normal(size=t.size))
    assert not pure.accepted
    assert math.isnan(pure.sigma_se)
    assert math.isnan(pure.omega_se)
    # rejected with an estimate: 0.6 of a period is too short, the σ is there but not its se
    short = fit_dominant_mode(t, OFFSET + oscillation(t, 0.0), t_end=0.2)
    assert not short.accepted
    assert math.isfinite(short.sigma)
    assert math.isnan(short.sigma_se)
    assert math.isnan(short.omega_se)


def test_as_dict_has_the_standard_errors():
    t = times()
    y = OFFSET + oscillation(t, -0.5) + noise(np.random.default_rng(2), (1, t.size), 0.01)[0]
    fit = fit_dominant_mode(t, y)
    d = json.loads(json.dumps(fit.as_dict()))
    assert d["sigma_se"] == fit.sigma_se > 0.0
    assert d["omega_se"] == fit.omega_se > 0.0


def test_positional_construction_defaults_to_nan():
    fit = ModeFit(0.1, 19.0, 1.0, 10.0, 0.99, 2, 0.0, 4.0, True, "")
    assert math.isnan(fit.sigma_se)
    assert math.isnan(fit.omega_se)
