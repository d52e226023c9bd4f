"""Dominant closed-loop mode of a recorded speed signal, by the matrix-pencil method.

Near its delay margin τ* the loop rings at about the crossing frequency with an envelope e^{σt}
that decays below τ* and grows above it. This module estimates σ (1/s) and ω (rad/s) from a
uniformly sampled record, with a fit-quality figure, and rejects poor fits with a reason.

Over the window the signal is modelled as a constant plus M complex exponentials,
y_n = c_0 + Σ_k a_k·z_k^n, z_k = e^{s_k·h}, s_k = σ_k + jω_k. The poles come from the matrix
pencil of Hua & Sarkar (IEEE Trans. ASSP 38 (1990) 814–824): the Hankel matrix Y[i, j] = y_{i+j}
is reduced to its M dominant right singular vectors V (SVD order truncation: M counts the
singular values clear of the noise floor, at most ``max_order``) and the poles are the
eigenvalues of pinv(V[:-1])·V[1:]. The offset (the pole z = 1) is taken out exactly: removing
the mean of each column of Y annihilates the constant and keeps the shift structure of the rows.
The amplitudes and c_0 follow by linear least squares; the dominant mode is the oscillatory pair
(ω > 0) with the largest σ among the modes whose contribution stands clear of the noise and
is at least a tenth of the strongest oscillation's (``_SHARE``).

Why the matrix pencil: unlike Prony's method it needs no linear prediction and no rooting of a
high-order polynomial (both very sensitive to noise), and the SVD truncation discards most of
the noise subspace before the poles are formed: σ and ω stay within 2× the Cramér–Rao bound at
40 dB SNR (measured). Unlike fitting the peaks of the envelope it uses every sample, not one or
two per period, copes with an offset, a slow drift and faster modes, and gives ω exactly, as the
angle of a pole.

Decimation. Above ``max_samples`` samples, each block of k samples is replaced by its mean. For
a sum of exponentials this is exact: the block mean of z^n is an exponential with pole z^k and
amplitude times G(s) = mean_{j<k} e^{s·j·h}, which is divided out. Unlike plain subsampling it
also lowers the white-noise variance by k; modes must stay below the new Nyquist rate π/(k·h).

Standard errors. The pencil is a smooth function of the samples, so to first order the dominant
pole moves by δs = gᵀδy for a sensitivity vector g over the (decimated) samples, and
Var σ = aᵀΣ_e a with a = Re g (Im g for ω) and Σ_e the noise covariance. For a least-squares
fit g is a row of (JᵀJ)⁻¹Jᵀ (J the Jacobian of the model in σ, ω, amplitudes, offset) and this is
the Gauss–Newton covariance s²·(JᵀJ)⁻¹; that formula is not used because the pencil is not the
least-squares estimator: with L capped its spread is 1.6–2.1× the Gauss–Newton value (measured,
1 kHz, 4 s, σ = −0.5 to 0.5 1/s), so it would understate the error by half. g follows from the
perturbation of the signal subspace (as in Hua & Sarkar's own analysis), see
:func:`_pole_sensitivity`. Σ_e is estimated from the residuals two ways, and the larger variance
is reported (see :func:`_standard_errors`): white, s²·‖a‖² with s² = ‖r‖²/(N − p); and coloured,
Σ_τ w_τ·γ̂(τ)·ρ_a(τ) over lags |τ| ≤ N/10 (γ̂ the residual autocovariance, ρ_a the
autocorrelation of a, w the Bartlett window), the lag-window form of aᵀΣ_e a. Both rest on the
residuals standing for the noise: modelling error left in them is counted as noise.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

__all__ = ["ModeFit", "fit_dominant_mode"]

_PENCIL_CAP = 120  # largest pencil parameter L: the SVD is O(N·L²); see _pencil_poles
_NOISE_FACTOR = 2.0  # singular values above this multiple of the median tail are signal
_RTOL = 1e-10  # singular values below this fraction of the largest are rounding
_MIN_RUN = 3  # a flat run of this many equal samples at an extreme is clipping
# A mode fitted to white noise of std σ_n over N samples contributes an rms of order σ_n/√N.
# Forcing order 12 on 40 records of pure white noise, the fitted pairs had rms·√N/σ_n of median
# 1.7, 99th percentile 5.6, largest 10: a real mode must stand above this multiple.
_AMP_FACTOR = 10.0
# Of the modes above the noise, the dominant one is looked for among those carrying at least this
# fraction of the rms of the strongest oscillation in the band. A wall-clock run is driven by its
# timing jitter, whose response is not a sum of exponentials over the window, and the pencil
# places extra poles to follow it: in wall runs of the Kp = 0.6, Ki = 0.8 loop one of them landed
# in the band beside the loop's mode with 0.1–1.3 % of its rms and a larger σ (its σ_se 10–30
# 1/s), and would have been taken for the dominant mode. A second mode of the loop that carries
# a tenth of the strongest one's rms over the window is still found.
_SHARE = 0.1
# Lag window of the coloured-noise variance, as a fraction of the record: it must span the noise
# correlation time (the Bartlett bias is about 2·ℓ/M for a correlation time of ℓ samples) and stay
# short against the record (the variance estimate has a relative spread of about √(2M/3N), 26 %
# at M = N/10, so 13 % on the standard error).
_LAG_FRACTION = 10


@dataclass(frozen=True)
class ModeFit:
    """Result of :func:`fit_dominant_mode`.

    Attributes
    ----------
    sigma : float
        Growth rate of the dominant oscillatory mode (1/s); NaN when no estimate exists.
    omega : float
        Its angular frequency (rad/s); NaN when no estimate exists.
    amplitude : float
        Its amplitude at the window start, the A of A·e^{σt}·cos(ωt + φ) (unit of y).
    offset : float
        Fitted constant level (unit of y).
    quality : float
        Fit quality in [0, 1], 1 − ‖residual‖/‖y − offset‖ over the samples of the window.
    order : int
        Number of exponential modes kept by the SVD truncation (the constant not counted).
    t_start, t_end : float
        First and last sample time of the window actually fitted (s), after the cuts at
        saturation.
    accepted : bool
        True when the fit passed every check.
    reason : str
        Empty when accepted, otherwise a one-line reason for the rejection.
    sigma_se, omega_se : float
        Standard errors of ``sigma`` (1/s) and ``omega`` (rad/s), first order in the noise, from
        the residuals (see the module notes); NaN unless accepted.
    """

    sigma: float
    omega: float
    amplitude: float
    offset: float
    quality: float
    order: int
    t_start: float
    t_end: float
    accepted: bool
    reason: str
    sigma_se: float = math.nan
    omega_se: float = math.nan

    def as_dict(self) -> dict[str, float | int | bool | str]:
        """JSON-ready form, one key per attribute."""
        return asdict(self)


def fit_dominant_mode(
    t: np.ndarray,
    y: np.ndarray,
    *,
    t_start: float | None = None,
    t_end: float | None = None,
    saturated: np.ndarray | None = None,
    max_order: int = 12,
    min_quality: float = 0.9,
    max_samples: int = 2000,
    omega_band: tuple[float, float] | None = None,
) -> ModeFit:
    """Estimate σ and ω of the dominant oscillatory mode of a uniformly sampled signal.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (s), increasing and uniform to within 1 % of the median step h.
    y : numpy.ndarray
        Signal, e.g. the motor speed (rad/s), same length as ``t``.
    t_start, t_end : float, optional
        Window to fit (s), inclusive; the whole record by default.
    saturated : numpy.ndarray, optional
        Boolean mask, True where the actuator was saturated. Only the samples before the first
        saturated one in the window are used. Independently, a flat run of at least three equal
        samples at the window's maximum or minimum (clipping) cuts the window where it starts,
        and a flat run at the very start of the window (rest before the motion) is skipped.
    max_order : int
        Largest number of exponential modes kept (≥ 2). A window needs at least
        4·``max_order`` + 1 samples.
    min_quality : float
        Fits with a lower quality (see :class:`ModeFit`) are rejected.
    max_samples : int
        Longer windows are decimated by block means of an integer factor (see the module notes).
    omega_band : tuple of float, optional
        (low, high) in rad/s: only oscillatory modes with ω in this band are candidates.

    Returns
    -------
    ModeFit
        The estimate, with its standard errors when accepted. When rejected, ``sigma`` and
        ``omega`` still hold the best estimate there is (NaN when there is none) and ``reason``
        says why.

    Raises
    ------
    ValueError
        On non-finite samples, mismatched lengths, a non-uniform or non-increasing time base, an
        empty or inverted window, or invalid parameters.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    h = _check_record(t, y, max_order, max_samples)
    i0, i1, cut = _window(t, y, h, t_start, t_end, saturated)
    need = 4 * max_order + 1
    if i1 - i0 < need:
        why = f"window too short: {i1 - i0} samples, need {need}"
        return _rejected(t, i0, i1, why + (f" ({cut})" if cut else ""))
    if np.ptp(y[i0:i1]) <= 1e-12 * np.max(np.abs(y[i0:i1])):
        return _rejected(t, i0, i1, "signal is constant over the window: no mode to fit")
    k = math.ceil((i1 - i0) / max_samples)
    i1 = i0 + (i1 - i0) // k * k  # whole blocks only: drops fewer than k trailing samples
    tw, yw = t[i0:i1], y[i0:i1]
    yd = yw.reshape(-1, k).mean(axis=1)
    pencil = _pencil_poles(yd, max_order)
    fit = _amplitudes(yd, np.log(pencil.z.astype(complex)) / (k * h), h, k)
    span = (float(tw[0]), float(tw[-1]))
    found, i = _judge(fit, yw, h, pencil.order, span, min_quality, omega_band)
    if found.accepted and i is not None:
        try:
            grad = _pole_sensitivity(pencil, complex(pencil.z[i])) / (pencil.z[i] * k * h)
        except np.linalg.LinAlgError:  # defective pencil (repeated poles): no first-order se
            return found
        se = _standard_errors(grad, fit["resid"], 2 * pencil.z.size + 1)
        return replace(found, sigma_se=se[0], omega_se=se[1])
    if cut and not found.accepted:
        return replace(found, reason=f"{found.reason} ({cut})")
    return found


def _check_record(t: np.ndarray, y: np.ndarray, max_order: int, max_samples: int) -> float:
    """Validate the inputs; return the sample period h (s)."""
    if t.ndim != 1 or y.shape != t.shape:
        raise ValueError(f"t and y must be 1-D of equal length, got {t.shape} and {y.shape}")
    if t.size < 2:
        raise ValueError("need at least two samples")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("t and y must be finite: the record contains NaN or inf")
    if max_order < 2 or max_samples < 8 * max_order:
        raise ValueError("need max_order >= 2 and max_samples >= 8*max_order")
    dt = np.diff(t)
    h = float(np.median(dt))
    if h <= 0.0 or np.max(np.abs(dt - h)) > 0.01 * h:
        raise ValueError(
            f"t is not uniformly sampled within 1 %: steps span [{dt.min():g}, {dt.max():g}] s"
        )
    return h


def _window(
    t: np.ndarray,
    y: np.ndarray,
    h: float,
    t_start: float | None,
    t_end: float | None,
    saturated: np.ndarray | None,
) -> tuple[int, int, str]:
    """Sample range [i0, i1) to fit, and why it was cut short ("" when it was not).

    The requested window is cut at the first saturated sample, a leading hold (rest before the
    motion: ≥ _MIN_RUN equal samples) is skipped, and the rest is cut where the signal first
    sits flat for ≥ _MIN_RUN samples at its maximum or minimum (clipping).
    """
    lo = t[0] if t_start is None else t_start
    hi = t[-1] if t_end is None else t_end
    inside = np.flatnonzero((t >= lo - 1e-6 * h) & (t <= hi + 1e-6 * h))
    if inside.size == 0:
        raise ValueError(f"window [{lo}, {hi}] s contains no sample")
    i0, i1, cut = int(inside[0]), int(inside[-1]) + 1, ""
    if saturated is not None:
        saturated = np.asarray(saturated, dtype=bool)
        if saturated.shape != t.shape:
            raise ValueError(f"saturated has shape {saturated.shape}, t has {t.shape}")
        hits = np.flatnonzero(saturated[i0:i1])
        if hits.size:
            i1 = i0 + int(hits[0])
            cut = f"window cut by saturation: actuator saturated from t = {t[i1]:.6g} s"
    seg = y[i0:i1]
    if seg.size <= _MIN_RUN or np.ptp(seg) <= 1e-12 * np.max(np.abs(seg)):
        return i0, i1, cut  # constant or tiny: left to the callers' checks
    tol = 1e-12 * np.abs(seg)  # "equal" is relative to the level itself, not to the range
    moving = np.flatnonzero(np.abs(np.diff(seg)) > tol[1:])
    if moving[0] + 1 >= _MIN_RUN:  # leading hold: skip it
        i0 += int(moving[0]) + 1
        seg = y[i0:i1]
    starts = [i1 - i0]
    for level in (seg.max(), seg.min()):
        flat = np.abs(seg - level) <= 1e-12 * abs(level)
        if seg.size >= _MIN_RUN:
            run = sliding_window_view(flat, _MIN_RUN).all(axis=1)
            run[1:] &= ~flat[: run.size - 1]  # first sample of the run
            starts.extend(np.flatnonzero(run)[:1].tolist())
    if min(starts) < i1 - i0:
        i1 = i0 + min(starts)
        cut = f"window cut by saturation: signal flat at its extreme from t = {t[i1]:.6g} s"
    return i0, i1, cut


class _Pencil(NamedTuple):
    """The poles of a matrix pencil and what their first-order sensitivity needs."""

    z: np.ndarray  # poles per decimated sample
    order: int  # M
    hankel: np.ndarray  # column-centred Hankel matrix, (N − L) × (L + 1)
    basis: np.ndarray  # V, its M dominant right singular vectors, (L + 1) × M
    sv: np.ndarray  # their singular values, (M,)
    shift: np.ndarray  # pinv(V[:-1])·V[1:], M × M, whose eigenvalues are the poles


def _pencil_poles(y: np.ndarray, max_order: int) -> _Pencil:
    """Matrix-pencil poles of y (per decimated sample) after removing the constant, and M.

    L = N/3 is the variance-optimal pencil parameter (Hua & Sarkar), capped at _PENCIL_CAP so
    that the QR of the (N − L) × (L + 1) Hankel matrix stays a few ms; the loss of accuracy is
    small (measured: σ and ω within 2× the Cramér–Rao bound at 40 dB SNR, N = 10 000).
    """
    L = min(max(y.size // 3, 2 * max_order), _PENCIL_CAP)
    H = sliding_window_view(y, L + 1)
    H = H - H.mean(axis=0)  # annihilates the z = 1 term exactly, keeps the row shift structure
    _, s, vt = np.linalg.svd(np.linalg.qr(H, mode="r"))  # R has the singular triplets of H
    floor = max(_NOISE_FACTOR * float(np.median(s[max_order:])), _RTOL * float(s[0]))
    order = min(int(np.count_nonzero(s > floor)), max_order)
    V = vt[:order].T
    if order == 0:
        return _Pencil(np.empty(0, dtype=complex), 0, H, V, s[:0], np.empty((0, 0)))
    shift = np.linalg.lstsq(V[:-1], V[1:], rcond=None)[0]
    z = np.linalg.eigvals(shift)
    z = z[np.abs(z) > 1e-12]  # a pole at 0 is gone after one sample (and has no log)
    return _Pencil(z, order, H, V, s[:order], shift)


def _pole_sensitivity(pencil: _Pencil, zi: complex) -> np.ndarray:
    """Sensitivity g of the pole ``zi`` of ``pencil``: δz = Σ_n g_n·δy_n to first order.

    With the centred Hankel matrix H = UΣVᵀ (its M dominant triplets), the subspace moves by
    δV = (I − VVᵀ)·δHᵀ·UΣ⁻¹, up to a rotation within it that leaves the poles unchanged. With
    F = V₁⁺V₂ (V₁ = V[:-1], V₂ = V[1:]), its eigenvector r and left eigenvector l (lᵀr = 1) of
    the eigenvalue z, δz = lᵀV₁⁺(δV₂ − z·δV₁)r = cᵀ·δH·(I − VVᵀ)q, with q = (J₂ − zJ₁)ᵀV₁⁺ᵀl
    (J₁, J₂ the row selections giving V₁, V₂) and c = UΣ⁻¹r = HVΣ⁻²r. The column centring of H
    drops out because c has zero mean, and δH[m, j] = δy[m + j], so g = c ∗ (I − VVᵀ)q (full
    convolution, length N). The noise in the trailing singular values and the misfit of V₁F to
    V₂ are left out: both enter at second order (a finite-difference check agrees to about 1 %).
    """
    w, right = np.linalg.eig(pencil.shift)
    j = int(np.argmin(np.abs(w - zi)))  # eig and eigvals may order the same poles differently
    left = np.linalg.inv(right)[j]
    V = pencil.basis
    a = np.linalg.pinv(V[:-1]).T @ left
    q = np.zeros(V.shape[0], dtype=complex)
    q[1:] += a
    q[:-1] -= w[j] * a
    q -= V @ (V.T @ q)
    c = pencil.hankel @ (V @ (right[:, j] / pencil.sv**2))
    return np.convolve(c, q)


def _standard_errors(grad: np.ndarray, resid: np.ndarray, n_par: int) -> tuple[float, float]:
    """Standard errors of σ and ω (1/s, rad/s) from their sensitivities and the residuals.

    Parameters
    ----------
    grad : numpy.ndarray
        Complex sensitivity of the continuous pole, δs = Σ_n grad_n·δy_n (1/s per unit of y).
    resid : numpy.ndarray
        Residuals of the fit on the same samples (unit of y).
    n_par : int
        Number of real parameters fitted, for the degrees of freedom of the noise variance.

    Returns
    -------
    tuple of float
        (sigma_se, omega_se), NaN when not finite.

    Notes
    -----
    Var = Σ_{|τ|≤M} w_τ·γ̂(τ)·ρ(τ), with γ̂(τ) = Σ_n r_n r_{n+τ}/(N − n_par), ρ(τ) = Σ_n a_n a_{n+τ}
    for a = Re grad (σ) or Im grad (ω), Bartlett weights w_τ = 1 − |τ|/(M + 1) and M = N/10. It
    is aᵀΣ_e a with the noise covariance Σ_e, taken as stationary, estimated through a Bartlett
    lag window: the lag-window counterpart of a split-record (batch-means) check with batches of
    M samples. It counts the noise correlation within M samples, which the lag-0 (white) term
    s²·‖a‖² alone misses. The larger of the two is reported. For white noise the lags τ ≥ 1 add
    only estimation noise of zero mean, so taking the larger keeps the white value in the median
    (measured 0.7 % above it) and removes half of that noise; noise positively correlated near ω
    makes the lag-window value the larger. Scores gathered block by block (Σ_b (a_bᵀr_b)²) would
    not do: the residuals are orthogonal to a in sum (the fit reproduces any change of its own
    model), which biases such an estimate low by half (measured), whereas the products of
    averages in γ̂·ρ are unaffected.
    """
    n = resid.size
    lags = max(n // _LAG_FRACTION, 1)
    size = 1 << (2 * n - 1).bit_length()  # zero padding: no circular wrap for lags < n
    spec = np.abs(np.fft.rfft(np.stack([resid, grad.real, grad.imag]), size, axis=1)) ** 2
    acov = np.fft.irfft(spec, size, axis=1)[:, : lags + 1]
    gamma = acov[0] / max(n - n_par, 1)
    weight = 1.0 - np.arange(lags + 1) / (lags + 1)
    weight[1:] *= 2.0  # the lags −τ and τ
    white = gamma[0] * acov[1:, 0]
    coloured = acov[1:] @ (weight * gamma)
    var = np.maximum(white, coloured)
    se = [float(math.sqrt(v)) if math.isfinite(v) and v >= 0.0 else math.nan for v in var]
    return se[0], se[1]


def _amplitudes(yd: np.ndarray, s: np.ndarray, h: float, k: int) -> dict[str, np.ndarray]:
    """Least-squares constant and mode amplitudes on the block means of k samples.

    ``s`` are the continuous poles (1/s). Growing columns are referred to the last sample, so
    that no column overflows; ``ref`` gives the full-rate sample index each amplitude refers to.
    """
    m = np.arange(yd.size)
    ref = np.where(s.real > 0, yd.size - 1, 0)
    B = np.ones((yd.size, s.size + 1), dtype=complex)
    B[:, 1:] = np.exp(np.subtract.outer(m, ref) * (s * k * h))
    coef = np.linalg.lstsq(B, yd.astype(complex), rcond=None)[0]
    resid = yd - (B @ coef).real
    pair = np.where(s.imag != 0.0, math.sqrt(2.0), 1.0)  # a pair's real part carries √2 × |term|
    rms = np.sqrt(np.mean(np.abs(B[:, 1:] * coef[1:]) ** 2, axis=0)) * pair
    gain = np.exp(np.outer(s, h * np.arange(k))).mean(axis=1)  # block mean of e^{s·j·h}
    offset = float(coef[0].real)
    return {
        "s": s,
        "a": coef[1:] / gain,
        "ref": ref * k,
        "offset": offset,
        "rms": rms,
        "resid": resid,
    }


def _judge(
    fit: dict[str, np.ndarray],
    yw: np.ndarray,
    h: float,
    order: int,
    span: tuple[float, float],
    min_quality: float,
    omega_band: tuple[float, float] | None,
) -> tuple[ModeFit, int | None]:
    """Pick the dominant oscillatory mode, compute the quality, accept or reject.

    Returns the fit and the index of the dominant mode in ``fit["s"]`` (None when there is none).
    """
    s, a, ref, offset = fit["s"], fit["a"], fit["ref"], fit["offset"]
    n = np.arange(yw.size)
    model = np.full(yw.size, offset)
    for sk, ak, rk in zip(s, a, ref, strict=True):
        model += (ak * np.exp(sk * h * (n - rk))).real
    resid = yw - model
    quality = float(np.clip(1.0 - np.linalg.norm(resid) / np.linalg.norm(yw - offset), 0.0, 1.0))
    duration = span[1] - span[0]
    up = s.imag > 0.0  # one pole of each oscillatory pair
    if omega_band is not None:
        up &= (s.imag >= omega_band[0]) & (s.imag <= omega_band[1])
    osc = up & (s.imag * duration >= math.pi)  # slower "oscillations" are part of the trend
    noise = _AMP_FACTOR * float(np.std(resid)) / math.sqrt(yw.size)
    big = osc & (fit["rms"] > max(noise, 1e-7 * float(np.std(yw))))  # 1e-7: rounding, no noise

    def result(i: int | None, accepted: bool, reason: str) -> tuple[ModeFit, int | None]:
        sig = om = amp = math.nan
        if i is not None:
            sig, om = float(s[i].real), float(s[i].imag)
            amp = float(2.0 * abs(a[i] * np.exp(-s[i] * h * ref[i])))
        return ModeFit(sig, om, amp, offset, quality, order, *span, accepted, reason), i

    if not np.any(osc):
        if np.any(up):
            return result(None, False, "window too short: under half a period of any oscillation")
        band = "" if omega_band is None else f" in band {omega_band} rad/s"
        why = " above the noise floor" if order == 0 else f"{band} among {order} poles"
        return result(None, False, f"no oscillatory mode found{why}")
    if not np.any(big):
        i = int(np.flatnonzero(osc)[np.argmax(fit["rms"][osc])])
        return result(i, False, "dominant mode amplitude negligible relative to noise")
    big &= fit["rms"] >= _SHARE * float(np.max(fit["rms"][big]))
    i = int(np.flatnonzero(big)[np.argmax(s.real[big])])
    cycles = s[i].imag * duration / (2.0 * math.pi)
    if cycles < 1.0:
        return result(i, False, f"window too short: {cycles:.2f} periods of the dominant mode")
    if quality < min_quality:
        return result(i, False, f"fit quality {quality:.3f} below min_quality {min_quality}")
    return result(i, True, "")


def _rejected(t: np.ndarray, i0: int, i1: int, reason: str) -> ModeFit:
    """A rejection with no estimate, for the window [i0, i1)."""
    span = (float(t[i0]), float(t[max(i1 - 1, i0)]))
    return ModeFit(math.nan, math.nan, math.nan, math.nan, math.nan, 0, *span, False, reason)
