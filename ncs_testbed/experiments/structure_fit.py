"""The closed-loop mode of a shear frame that crosses the imaginary axis, fitted from its storeys.

Near its gain margin μ* (or its delay margin) the frame's loop has one closed-loop pole pair
s = σ ± jω close to the axis at ω ≈ η, the crossing frequency of the theory
(:func:`ncs_testbed.margins.structure.gain_margin.gain_margin`); every other pole lies well to the
left. This module estimates σ (1/s) and ω (rad/s) of that pair from the uniformly sampled storey
displacements x (m) and velocities ẋ (m/s) of a run, and says which open-loop modes it lives in.

Which signal. The unstable pair may come from any open-loop mode (the fifth in document 001
Ex. 6.1, j = s_1 = 4, T_4 = 0.018 s, η ≈ 87 rad/s; the second in Ex. 6.2, j = 4, s_1 = 5,
T_5 = 0.04 s, η ≈ 39 rad/s), and the feedback mixes the modes: at the exact crossing the
closed-loop eigenvector v (null vector of A1(jη) of eq. 8, :func:`crossing_mode`) projected on
the open-loop modal coordinates q = Φᵀ M x (Φ mass-normalised) puts these shares |q_r|²/‖q‖²
on modes 1…5 (damped preset ``udwadia5``, velocity feedback K1 = 1, a = 1):

- Ex. 6.1 (μ* = 42.950, η = 89.694 rad/s): 5.8, 0.7, 4.6, 34.9, 54.0 %;
- Ex. 6.2 (μ* = 39.218, η = 39.336 rad/s): 35.5, 34.9, 17.6, 9.5, 2.6 %.

So no single coordinate isolates the crossing mode: in Ex. 6.2 the branch that starts at mode 2
has as much of its energy in coordinate 1 as in 2, and in Ex. 6.1 coordinate 5 holds only half
of it, beside 38 % of the next closed-loop pole's (−1.28 + 72.3j, 0.81 η). Fitting one
coordinate would throw half the signal away, and which one to fit depends on the layout.
Instead all coordinates are fitted **jointly**: the 2n channels q_r and q̇_r/η (the velocity
scaled by η carries the crossing mode at the displacement's size) share one set of poles, and
the pole picked is the one nearest jη (not the one growing fastest, which far from the onset
can be another). With 40 dB of white noise on every x and ẋ (the sampled loops of Ex. 6.1 and
6.2 at their margins, 8 s at 1 ms), σ scatters by 2.2e-5 and 2.8e-5 1/s (std over 30 seeds),
half of what modefit gives on the single strongest coordinate (4.5e-5 and 5.4e-5 1/s).
Projecting on q changes nothing in the poles when the masses are equal (Φᵀ M = Tᵀ is then a
rotation, which leaves the stacked Hankel Gram matrix unchanged); it makes the channels
energy-weighted for any M, and it gives each fitted mode its modal shares, which are reported
(and in the tests match the simulated loop's own eigenvector to 1e-6). Which open-loop mode a
crossing branch starts from is the theory's to say (:func:`crossing_mode`, by continuation of
the root locus down to μ = 0): the largest share need not be it (Ex. 6.2 above).

The joint fit is :mod:`ncs_testbed.experiments.modefit`'s matrix pencil with the channels'
Hankel matrices stacked (a multi-output pencil, Hua & Sarkar 1990; its constants are modefit's):
every row of every channel's Hankel matrix y_c[i … i+L] is a combination of the same Vandermonde
rows [z_k^0 … z_k^L], so the right singular vectors of the stack share the shift structure and
the poles are the eigenvalues of pinv(V[:-1])·V[1:], as for one channel. The per-channel mean is
removed column by column (each channel's constant, a static deflection, is annihilated). The
amplitudes and offsets follow by linear least squares, one column of coefficients per channel.
Decimation by block means is modefit's, applied to every channel.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ncs_testbed.experiments.modefit import _AMP_FACTOR, _NOISE_FACTOR, _PENCIL_CAP, _RTOL
from ncs_testbed.margins.structure.characteristic import characteristic
from ncs_testbed.margins.structure.layout import LayoutError, StructureLayout
from shear_frame_sim.model import ShearFrame

__all__ = ["CrossingFit", "CrossingMode", "crossing_mode", "fit_crossing_mode", "modal_shares"]


@dataclass(frozen=True)
class CrossingFit:
    """Result of :func:`fit_crossing_mode`.

    Attributes
    ----------
    sigma : float
        Growth rate of the picked closed-loop mode (1/s); NaN when no estimate exists.
    omega : float
        Its angular frequency (rad/s); NaN when no estimate exists.
    eta : float
        The expected crossing frequency the pole was picked near (rad/s).
    coordinate : int
        The open-loop modal coordinate (1-based, lowest mode first) with the largest share of the
        picked mode; 0 when there is no estimate.
    shares : tuple of float
        The picked mode's energy share |q_r|²/Σ|q|² in each modal coordinate (sum 1); empty
        when there is no estimate.
    picked : str
        Why this pole: its distance to jη and that of the next candidate.
    quality : float
        Fit quality in [0, 1]: 1 − ‖residual‖/‖Y − offsets‖ over every channel and sample.
    residual : float
        Root-mean-square residual over every channel and sample, m·kg^{1/2} (the channels are
        the modal coordinates q_r = (Φᵀ M x)_r and q̇_r/η; m for unit masses).
    order : int
        Number of exponential modes kept by the SVD truncation (constants not counted).
    t_start, t_end : float
        First and last sample time of the window fitted (s).
    accepted : bool
        True when the fit passed every check.
    reason : str
        Empty when accepted, otherwise a one-line reason for the rejection.
    """

    sigma: float
    omega: float
    eta: float
    coordinate: int
    shares: tuple[float, ...]
    picked: str
    quality: float
    residual: float
    order: int
    t_start: float
    t_end: float
    accepted: bool
    reason: str

    def as_dict(self) -> dict[str, float | int | bool | str | list[float]]:
        """JSON-ready form, one key per attribute (``shares`` as a list)."""
        out = asdict(self)
        out["shares"] = list(self.shares)
        return out


@dataclass(frozen=True)
class CrossingMode:
    """The theory's crossing mode: where the root-locus branch starts and its modal shares.

    Attributes
    ----------
    branch : int
        The open-loop mode (1-based) whose pole the crossing branch starts from at μ = 0
        (document 001 Ex. 6.1: "the fifth pole crosses"; Ex. 6.2: "the second pole").
    shares : numpy.ndarray
        Energy shares of the closed-loop eigenvector at the crossing in the open-loop modal
        coordinates (sum 1), lowest mode first.
    eigenvector : numpy.ndarray
        The null vector v of A1(jη) (complex, unit norm, storey displacements).
    """

    branch: int
    shares: np.ndarray
    eigenvector: np.ndarray


def modal_shares(frame: ShearFrame, vector: np.ndarray) -> np.ndarray:
    """Energy shares |q_r|²/Σ|q|² of a (complex) storey vector in modal coordinates q = Φᵀ M x."""
    q = frame.modes.shapes.T @ frame.mass_matrix @ np.asarray(vector)
    power = np.abs(q) ** 2
    return power / power.sum()


def crossing_mode(
    layout: StructureLayout, mu: float, eta: float, *, steps: int = 200
) -> CrossingMode:
    """The closed-loop mode at a crossing (μ, jη): its eigenvector and the branch it lies on.

    The eigenvector is the right singular vector of A1(jη; μ) (eq. 8) for its smallest
    singular value. The branch is followed from s = jη at μ down to μ = 0 in ``steps`` equal
    gain steps, each an Euler predictor ds/dμ = −Q(s)/∂Δ/∂s (eq. 20) and Newton corrector on
    Δ(s; μ) = 0; it ends on an open-loop pole −ξ_q + jλ_q(1 − ζ_q²)^{1/2}, whose mode is the
    branch.

    Parameters
    ----------
    layout : StructureLayout
        The loop.
    mu : float
        The gain at the crossing (for example ``gain_margin(layout).mu_star``), > 0.
    eta : float
        The crossing frequency, rad/s (> 0).
    steps : int
        Gain steps of the continuation.

    Raises
    ------
    LayoutError
        If μ or η is not positive and finite, or the continuation does not end on an open-loop
        pole (within 1e-6 of its modulus).
    """
    if not (math.isfinite(mu) and mu > 0 and math.isfinite(eta) and eta > 0):
        raise LayoutError(f"need a crossing with mu > 0 and eta > 0, got mu={mu!r}, eta={eta!r}")
    char = characteristic(layout)
    _, _, vh = np.linalg.svd(char.closed_loop_matrix(1j * eta, mu))
    v = vh[-1].conj()
    s = complex(1j * eta)
    gains = mu * (1.0 - np.arange(steps + 1) / steps)
    for m0, m1 in itertools.pairwise(gains):
        s += complex(-char.q_at(s) / char.ds(s, m0)) * (m1 - m0)
        for _ in range(50):
            step = complex(char(s, m1) / char.ds(s, m1))
            s -= step
            if abs(step) <= 1e-13 * abs(s):
                break
    md = layout.frame.modes
    xi = md.decay_rates
    poles = -xi + 1j * np.sqrt(md.frequencies**2 - xi**2)
    r = int(np.argmin(np.abs(poles - s)))
    if abs(poles[r] - s) > 1e-6 * abs(poles[r]):
        raise LayoutError(
            f"the branch from s = j{eta:.6g} at mu = {mu:.6g} ended at s = {s:.6g}, "
            "on no open-loop pole: use more steps"
        )
    return CrossingMode(branch=r + 1, shares=modal_shares(layout.frame, v), eigenvector=v)


def fit_crossing_mode(
    t: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    frame: ShearFrame,
    eta: float,
    *,
    t_start: float | None = None,
    t_end: float | None = None,
    saturated: np.ndarray | None = None,
    band: tuple[float, float] = (0.6, 1.5),
    max_order: int = 16,
    min_quality: float = 0.9,
    max_samples: int = 2000,
) -> CrossingFit:
    """Estimate σ and ω of the closed-loop mode nearest jη from storey displacements and velocities.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (s), shape (N,), increasing and uniform to within 1 % of the median step.
    x : numpy.ndarray
        Storey displacements relative to the base (m), shape (N, n), storey 1 first.
    v : numpy.ndarray
        Storey velocities (m/s), shape (N, n).
    frame : ShearFrame
        The frame (its masses and mode shapes give the modal coordinates).
    eta : float
        Expected crossing frequency (rad/s), from the theory.
    t_start, t_end : float, optional
        Window to fit (s), inclusive; start it after any excitation has ended.
    saturated : numpy.ndarray, optional
        Boolean mask, shape (N,), True where the actuator force was limited: the window ends at
        the first saturated sample in it (the loop is no longer linear there).
    band : tuple of float
        (low, high) as fractions of η: only oscillatory poles with ω in [low·η, high·η] are
        candidates. The default is the motor onset's band (0.6–1.5 of the crossing frequency).
    max_order : int
        Largest number of exponential modes kept (≥ 2); 2n + 6 by default for n = 5 (the five
        pairs of the frame plus what the delays add). A window needs 4·``max_order`` + 1 samples.
    min_quality : float
        Fits with a lower quality (see :class:`CrossingFit`) are rejected.
    max_samples : int
        Longer windows are decimated by block means of an integer factor (as in modefit).

    Returns
    -------
    CrossingFit
        The estimate; when rejected, ``sigma`` and ``omega`` still hold the best estimate there
        is (NaN when there is none) and ``reason`` says why.

    Raises
    ------
    ValueError
        On non-finite samples, shapes that do not match each other or the frame, a non-uniform
        time base, an empty window, or invalid parameters.
    """
    t, x, v = (np.asarray(a, dtype=float) for a in (t, x, v))
    h = _check(t, x, v, frame, eta, band, max_order, max_samples)
    i0, i1, cut = _window(t, h, t_start, t_end, saturated)
    span = (float(t[i0]), float(t[max(i1 - 1, i0)]))
    need = 4 * max_order + 1
    if i1 - i0 < need:
        return _empty(eta, span, f"window too short: {i1 - i0} samples, need {need}{cut}")
    q = x[i0:i1] @ frame.mass_matrix @ frame.modes.shapes
    qd = v[i0:i1] @ frame.mass_matrix @ frame.modes.shapes
    y = np.hstack((q, qd / eta))
    if np.max(np.ptp(y, axis=0)) <= 1e-12 * max(float(np.max(np.abs(y))), 1e-300):
        return _empty(eta, span, f"signals are constant over the window: no mode to fit{cut}")
    k = math.ceil((i1 - i0) / max_samples)
    i1 = i0 + (i1 - i0) // k * k  # whole blocks only
    y = y[: i1 - i0]
    span = (float(t[i0]), float(t[i1 - 1]))
    yd = y.reshape(-1, k, y.shape[1]).mean(axis=1)
    z, order = _joint_poles(yd, max_order)
    s = np.log(z.astype(complex)) / (k * h)
    fit = _amplitudes(yd, s, h, k)
    return _judge(fit, y, h, order, span, eta, band, frame.n, min_quality, cut)


def _check(
    t: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    frame: ShearFrame,
    eta: float,
    band: tuple[float, float],
    max_order: int,
    max_samples: int,
) -> float:
    """Validate the inputs; return the sample period h (s)."""
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be 1-D with at least two samples, got shape {t.shape}")
    want = (t.size, frame.n)
    if x.shape != want or v.shape != want:
        raise ValueError(
            f"x and v must have shape (len(t), storeys) = {want}, got {x.shape} and {v.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise ValueError("t, x and v must be finite: the record contains NaN or inf")
    if not (math.isfinite(eta) and eta > 0):
        raise ValueError(f"eta must be a positive frequency in rad/s, got {eta!r}")
    if not (0 <= band[0] < 1 < band[1]):
        raise ValueError(f"band must be (low, high) fractions of eta with low < 1 < high: {band}")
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
    h: float,
    t_start: float | None,
    t_end: float | None,
    saturated: np.ndarray | None,
) -> tuple[int, int, str]:
    """Sample range [i0, i1) to fit, and a note (" (...)") when saturation cut it short."""
    lo = t[0] if t_start is None else t_start
    hi = t[-1] if t_end is None else t_end
    inside = np.flatnonzero((t >= lo - 1e-6 * h) & (t <= hi + 1e-6 * h))
    if inside.size == 0:
        raise ValueError(f"window [{lo}, {hi}] s contains no sample")
    i0, i1 = int(inside[0]), int(inside[-1]) + 1
    if saturated is None:
        return i0, i1, ""
    saturated = np.asarray(saturated, dtype=bool)
    if saturated.shape != t.shape:
        raise ValueError(f"saturated has shape {saturated.shape}, t has {t.shape}")
    hits = np.flatnonzero(saturated[i0:i1])
    if not hits.size:
        return i0, i1, ""
    i1 = i0 + int(hits[0])
    return i0, i1, f" (window cut by saturation from t = {t[i1]:.6g} s)"


def _joint_poles(y: np.ndarray, max_order: int) -> tuple[np.ndarray, int]:
    """Poles (per decimated sample) of the multi-output pencil of y's columns, and the order M.

    modefit's pencil parameter L, noise floor and rounding cut, on the stacked Hankel matrices
    of the channels, each with its column means removed (which annihilates its constant).
    """
    L = min(max(y.shape[0] // 3, 2 * max_order), _PENCIL_CAP)
    stack = np.vstack([_centred_hankel(col, L) for col in y.T])
    _, sv, vt = np.linalg.svd(np.linalg.qr(stack, mode="r"))
    floor = max(_NOISE_FACTOR * float(np.median(sv[max_order:])), _RTOL * float(sv[0]))
    order = min(int(np.count_nonzero(sv > floor)), max_order)
    if order == 0:
        return np.empty(0, dtype=complex), 0
    V = vt[:order].T
    z = np.linalg.eigvals(np.linalg.lstsq(V[:-1], V[1:], rcond=None)[0])
    return z[np.abs(z) > 1e-12], order


def _centred_hankel(y: np.ndarray, L: int) -> np.ndarray:
    """Hankel matrix H[i, j] = y[i + j] (L + 1 columns) minus its column means."""
    H = sliding_window_view(y, L + 1)
    return H - H.mean(axis=0)


def _amplitudes(yd: np.ndarray, s: np.ndarray, h: float, k: int) -> dict[str, np.ndarray]:
    """Least-squares offsets and amplitudes (one column per channel) on the block means.

    As modefit's: growing columns are referred to the last sample (``ref``, full-rate index),
    and the block-mean gain mean_{j<k} e^{s·j·h} is divided out.
    """
    m = np.arange(yd.shape[0])
    ref = np.where(s.real > 0, yd.shape[0] - 1, 0)
    B = np.ones((yd.shape[0], s.size + 1), dtype=complex)
    B[:, 1:] = np.exp(np.subtract.outer(m, ref) * (s * k * h))
    coef = np.linalg.lstsq(B, yd.astype(complex), rcond=None)[0]
    gain = np.exp(np.outer(s, h * np.arange(k))).mean(axis=1)
    return {"s": s, "a": coef[1:] / gain[:, None], "ref": ref * k, "offset": coef[0].real}


def _judge(
    fit: dict[str, np.ndarray],
    y: np.ndarray,
    h: float,
    order: int,
    span: tuple[float, float],
    eta: float,
    band: tuple[float, float],
    n: int,
    min_quality: float,
    cut: str,
) -> CrossingFit:
    """Pick the pole nearest jη among the clear oscillatory ones; quality; accept or reject."""
    s, a, ref, offset = fit["s"], fit["a"], fit["ref"], fit["offset"]
    idx = np.arange(y.shape[0])
    terms = np.exp(np.subtract.outer(idx, ref) * (s * h))  # (N, poles), each at its reference
    model = offset + (terms @ a).real
    resid = y - model
    quality = float(np.clip(1.0 - np.linalg.norm(resid) / np.linalg.norm(y - offset), 0.0, 1.0))
    residual = float(np.sqrt(np.mean(resid**2)))
    duration = span[1] - span[0]
    # rms over all channels of each mode's contribution, a pair's real part carrying √2 × |term|
    pair = np.where(s.imag != 0.0, math.sqrt(2.0), 1.0)
    size = np.sqrt(np.mean(np.abs(terms) ** 2, axis=0) * np.sum(np.abs(a) ** 2, axis=1)) * pair
    noise = _AMP_FACTOR * float(np.std(resid)) * math.sqrt(y.shape[1] / y.shape[0])
    up = s.imag > 0.0
    inband = up & (s.imag >= band[0] * eta) & (s.imag <= band[1] * eta)
    osc = inband & (s.imag * duration >= math.pi)
    big = osc & (size > max(noise, 1e-7 * float(np.std(y))))
    dist = np.abs(s - 1j * eta)

    def result(i: int | None, picked: str, accepted: bool, reason: str) -> CrossingFit:
        if i is None:
            return CrossingFit(
                math.nan,
                math.nan,
                eta,
                0,
                (),
                picked,
                quality,
                residual,
                order,
                *span,
                False,
                reason,
            )
        shares = np.abs(a[i, :n]) ** 2  # the displacement channels q_r
        shares = shares / shares.sum()
        return CrossingFit(
            float(s[i].real),
            float(s[i].imag),
            eta,
            int(np.argmax(shares)) + 1,
            tuple(float(c) for c in shares),
            picked,
            quality,
            residual,
            order,
            *span,
            accepted,
            reason,
        )

    lo, hi = band[0] * eta, band[1] * eta
    if not np.any(osc):
        if np.any(inband):
            return result(None, "", False, f"window too short: under half a period{cut}")
        why = " above the noise floor" if order == 0 else f" in [{lo:.4g}, {hi:.4g}] rad/s"
        return result(None, "", False, f"no oscillatory mode found{why} among {order} poles{cut}")
    if not np.any(big):
        i = int(np.flatnonzero(osc)[np.argmin(dist[osc])])
        return result(i, "", False, f"mode amplitude negligible relative to noise{cut}")
    cand = np.flatnonzero(big)
    cand = cand[np.argsort(dist[cand])]
    i = int(cand[0])
    picked = f"pole nearest j·{eta:.6g} rad/s: {dist[i]:.4g} rad/s away"
    if cand.size > 1:
        picked += f", next candidate at {s[cand[1]].imag:.6g} rad/s ({dist[cand[1]]:.4g} away)"
    else:
        picked += f", the only candidate in [{lo:.4g}, {hi:.4g}] rad/s"
    cycles = s[i].imag * duration / (2.0 * math.pi)
    if cycles < 1.0:
        return result(i, picked, False, f"window too short: {cycles:.2f} periods{cut}")
    if quality < min_quality:
        why = f"fit quality {quality:.3f} below min_quality {min_quality}{cut}"
        return result(i, picked, False, why)
    return result(i, picked, True, "")


def _empty(eta: float, span: tuple[float, float], reason: str) -> CrossingFit:
    """A rejection with no estimate."""
    return CrossingFit(
        math.nan, math.nan, eta, 0, (), "", math.nan, math.nan, 0, *span, False, reason
    )
