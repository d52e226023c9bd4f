"""Exact margins of the sampled structure loop: the gain margin μ*_h and the delay scaling α*_h.

The loop, its timing contract and its augmented-state matrix M(μ) are those of
:mod:`.sampled_model`; μ*_h and α*_h are the margins of *that* loop, to which the continuous
μ* and α* of document 001 eq. 18 (delays D_k = T_k + T_u) are the limits as h → 0.

Gain margin: unit-circle crossings
----------------------------------
Eliminating the integral states and the registers from ξ_aug,i+1 = M(μ)·ξ_aug,i (z-transform,
z = e^{jθ}) leaves the plant with the loop closed through every channel's own hold:

    (zI − Φ)·X = −μ·Σ_k Ĥ(f_k; z)·z^{−d_k}·a_k·(K(z)·x_{s_k} + K1·ẋ_{s_k}),
    Ĥ(f; z) = Γ0(f) + Γ1(f)/z,   K(z) = D + B/(z − 1)   (the discrete PI; K = K0 when K2 = 0).

Channels with the same fraction share Ĥ, and channels on the same storey share the measured
signal y_s(z) = K(z)·x_s + K1·ẋ_s, so with m distinct fractions and r distinct storeys the
return difference is det(I + μ·F(z)), F the k×k matrix (k = min(m, r)) Ωᵀ·G or G·Ωᵀ, with
G_{sb}(z) = y_sᵀ (zI − Φ)⁻¹ Ĥ(f_b; z) (r×m) and Ω_{sb}(z) = Σ a_k z^{−d_k} over the channels on
storey s with fraction f_b. (With one sensor, or a common fraction, k = 1 and F is the scalar
loop gain L(z), μ = −1/L.) A closed-loop eigenvalue is at e^{jθ} for the gain μ exactly when
−1/μ is an eigenvalue of F(e^{jθ}), that is when one of the branches μ_i(θ) = −1/λ_i(F) is real
and positive. The μ_i are bounded and continuous (μ_i → 0, not ∞, at a lightly damped resonance).
(zI − Φ)⁻¹ is evaluated in the modal basis of A (eigenvalues γ = −ζλ ± jλ(1 − ζ²)^{1/2},
eigenvectors [φ; γφ], document 001 eq. 6), so that 1/(z − e^{γh}) is exact near every resonance.

The branches are sampled on (0, π) at most min(h/4, π/(16·(d_max + 2))) apart (the continuous
search's 0.25 rad/s and 1/32 of the longest delay's period, :mod:`.gain_margin`), plus 120
points clustered at each discrete resonance angle and 40 near θ = 0. With k > 1 they are followed
from point to point by the matching of least chordal distance (a metric of the Riemann sphere, so
that a branch through a resonance, or one beyond any gain searched, does not swap with another):
F is often nearly of rank one (the holds of different fractions differ by O(h)), and its small
eigenvalues, whose μ is far beyond μ_max and whose phase is rounding, are then left alone. Each
change of sign of Im μ_i, on a branch within 2·μ_max at one end of the step, is refined by Brent's
method to 1e-15 relative in θ and kept when μ_i is real (|Im μ| ≤ 1e-6·|μ|) and
1e-9·μ_max < μ ≤ μ_max. Real eigenvalues through z = −1 (and z = +1 without integral action)
are read off F(∓1), which is real. With integral action z = 1 is never a loop eigenvalue at μ > 0
(there F(z) → R/(z − 1) with R of rank one, and the other eigenvalues of F → 0), as s = 0 in the
continuous loop. A branch that only touches the real axis and returns (a double root) is not
reported: it does not change the number of unstable eigenvalues. Checked against a scan of ρ
over μ (500 points, then Brent's method on ρ − 1) on 360 random layouts (one to three sensors,
damped and undamped frames, every PID combination, the three forms, h from 0.5 to 5 ms, T_u up
to 1.5 ms): they agree to 1e-7 relative, except in the three layouts whose weights cancel in the
static deflection (below), where the scan took ρ = 1 − 3e-15 (rounding of the eigenvalue 1 that
stays) for stability.

Small gain. At μ = 0 the loop eigenvalues are those of Φ (on the unit circle only for an
undamped mode) and, with integral action, 1 (the loop's integral; the fixed modes are left out).
A simple eigenvalue z_0 moves with dz/dμ = −tr Res_{z_0} F (first-order perturbation): for a
mode q, −u_qᵀ Ω(z_0)ᵀ y_q with y_q, u_q the mode's entries of the measured signals and of the
holds; for the integral, −B·Σ_k a_k (K⁻¹)_{s_k j}, the sampled twin of document 001 eq. 20 at
s = 0. An eigenvalue on the circle that moves out makes the loop unstable for every small μ
(μ*_h = 0, ``small_gain_unstable``); one that the loop cannot move (rate below 1e-10 of the size
of its terms: a mode hidden from the actuator or the sensors) stays there (μ*_h = 0, ``fixed``).
The loop's integral stays at 1 for every μ when Σ_k a_k (K⁻¹)_{s_k j} = 0 (the weights cancel
in the static deflection): an offset of the force then deflects the frame statically, and the
channels' integrals drift along the fixed modes only, as the continuous loop keeps its root at
s = 0 (Q(0) = 0, :mod:`.gain_margin`).

Delay scaling
-------------
α scales every delay of the loop, the sensors' T_k and the command's T_u alike, so that
D_k = α·D_k0. The loop changes with α through every channel's (d_k, f_k), and ρ (of the loop's
eigenvalues, :func:`.sampled_model.loop_spectral_radius`) is continuous in α, also across the
whole-sample boundaries (proved in :mod:`.sampled_model`, tested). α*_h is found from the nominal
delays (α = 1) outwards: ρ is evaluated at ``points_per_period`` points per period of the
longest delay (so that no delay moves by more than h/4 per step), and the first point with
ρ >= 1 is refined by Brent's method on ρ − 1. A window of instability narrower than that step
can be missed.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize

from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.structure.layout import LayoutError, StructureLayout
from ncs_testbed.margins.structure.sampled_model import (
    SampledLoop,
    _hold,
    dominant_eigenvalue,
    fixed_mode_count,
    loop_spectral_radius,
    sampled_loop,
)
from pi_controller.law import DEFAULT_INTEGRATOR

__all__ = [
    "SampledDelayScaling",
    "SampledGainMargin",
    "sampled_delay_margin_scaled",
    "sampled_gain_margin",
]

_TWO_PI = 2.0 * math.pi
# Acceptance of a refined crossing: the eigenvalue μ is real to this fraction of |μ|.
_REAL_TOL = 1e-6
_LOCAL = np.geomspace(1e-7, 0.2, 60)


@dataclass(frozen=True)
class SampledGainMargin:
    """The gain margin of the sampled loop at fixed delays (module docstring).

    Attributes
    ----------
    mu_star : float
        μ*_h: the smallest μ > 0 at which a loop eigenvalue reaches the unit circle; 0 when the
        loop is unstable for every small μ > 0 or keeps an eigenvalue on the circle (``fixed``);
        ``inf`` when no eigenvalue reaches the circle for μ <= μ_max.
    theta : float
        Angle of the crossing eigenvalue e^{jθ} (rad, in [0, π]); at μ*_h = 0 the angle of the
        eigenvalue that moves out or stays; nan for μ*_h = inf.
    eta : float
        θ/h, the frequency of the oscillation at the onset (rad/s).
    h : float
        Sampling period (s, whole ns).
    integrator : str
        Discrete PI form.
    t_u : float
        Command relay delay (s, whole ns).
    small_gain_unstable : bool
        Whether the loop is unstable for every small μ > 0.
    crossings : tuple of (float, float)
        Every (θ rad, μ) with 0 < μ <= μ_max, by increasing μ.
    mu_max : float
        Largest gain searched.
    fixed : tuple of float
        Angles (rad) of eigenvalues on the circle at μ = 0 that the loop does not move.
    split : tuple of (int, float)
        (d_k, f_k) of each channel's total delay D_k = T_k + T_u = (d_k + f_k)·h.
    fixed_modes : int
        Number of eigenvalues 1 left out as fixed modes (integral offsets that cancel).
    """

    mu_star: float
    theta: float
    eta: float
    h: float
    integrator: str
    t_u: float
    small_gain_unstable: bool
    crossings: tuple[tuple[float, float], ...]
    mu_max: float
    fixed: tuple[float, ...]
    split: tuple[tuple[int, float], ...]
    fixed_modes: int

    def as_dict(self) -> dict[str, Any]:
        """Every field as JSON-ready values (inf and nan become None)."""
        return finite_or_none(
            {
                "mu_star": self.mu_star,
                "theta": self.theta,
                "eta": self.eta,
                "h": self.h,
                "integrator": self.integrator,
                "t_u": self.t_u,
                "small_gain_unstable": self.small_gain_unstable,
                "crossings": [list(c) for c in self.crossings],
                "mu_max": self.mu_max,
                "fixed": list(self.fixed),
                "split": [list(s) for s in self.split],
                "fixed_modes": self.fixed_modes,
            }
        )


@dataclass(frozen=True)
class SampledDelayScaling:
    """The delay-scaling margin of the sampled loop at a fixed gain (module docstring).

    Attributes
    ----------
    alpha_star : float
        α*_h: the smallest α > 1 at which ρ = 1 (every delay scaled by α); ``inf`` when the loop
        is stable up to ``alpha_max``; 0 when it is unstable at the nominal delays (α = 1).
    alpha_lower : float
        The largest α < 1 at which ρ = 1; 0 when the loop is stable for every α in [0, 1]; nan
        when it is unstable at α = 1.
    theta : float
        Angle of the critical eigenvalue at α*_h (rad, in [0, π]); nan without an onset.
    eta : float
        θ/h (rad/s).
    mu : float
        The gain.
    h, t_u : float
        Sampling period and nominal command delay (s).
    integrator : str
        Discrete PI form.
    rho_nominal : float
        ρ at α = 1.
    alpha_max : float
        End of the range searched upwards.
    fixed_modes : int
        As for :class:`SampledGainMargin`.
    """

    alpha_star: float
    alpha_lower: float
    theta: float
    eta: float
    mu: float
    h: float
    t_u: float
    integrator: str
    rho_nominal: float
    alpha_max: float
    fixed_modes: int

    @property
    def stable_at_nominal(self) -> bool:
        """Whether the loop is stable at the nominal delays."""
        return self.rho_nominal < 1.0

    def as_dict(self) -> dict[str, Any]:
        """Every field as JSON-ready values (inf and nan become None)."""
        return finite_or_none(
            {
                "alpha_star": self.alpha_star,
                "alpha_lower": self.alpha_lower,
                "theta": self.theta,
                "eta": self.eta,
                "mu": self.mu,
                "h": self.h,
                "t_u": self.t_u,
                "integrator": self.integrator,
                "rho_nominal": self.rho_nominal,
                "alpha_max": self.alpha_max,
                "fixed_modes": self.fixed_modes,
                "stable_at_nominal": self.stable_at_nominal,
            }
        )


# ---------------------------------------------------------------- frequency domain


class _Frequency:
    """F(e^{jθ}) of the module docstring for one loop at fixed delays."""

    def __init__(self, loop: SampledLoop) -> None:
        lay = loop.layout
        fr = lay.frame
        n = fr.n
        self.loop = loop
        self.n = n
        h = loop.h
        md = fr.modes
        zeta, lam = md.ratios, md.frequencies
        # Modal basis of A: γ = −ζλ ± jλ(1 − ζ²)^{1/2}, eigenvectors [φ; γφ].
        gamma = np.concatenate(
            (
                -zeta * lam + 1j * lam * np.sqrt(1 - zeta**2),
                -zeta * lam - 1j * lam * np.sqrt(1 - zeta**2),
            )
        )
        shapes = np.concatenate((md.shapes, md.shapes), axis=1).astype(complex)
        v = np.vstack((shapes, shapes * gamma[None, :]))
        v_inv = np.linalg.inv(v)
        self.poles = np.exp(gamma * h)  # eigenvalues of Φ
        self.on_circle = np.concatenate((zeta == 0.0, np.zeros(n, dtype=bool)))
        # Merge channels with the same storey, d and f; drop those whose weights cancel.
        merged: dict[tuple[int, int, float], float] = {}
        for s, (d, f) in zip(lay.sensors, loop.split, strict=True):
            key = (s.storey, d, f)
            merged[key] = merged.get(key, 0.0) + s.weight
        self.channels = [(s, d, f, a) for (s, d, f), a in merged.items() if a != 0.0]
        fracs = sorted({f for _, _, f, _ in self.channels})
        storeys = sorted({s for s, _, _, _ in self.channels})
        self.m, self.r = len(fracs), len(storeys)
        self.omega_terms = [
            (storeys.index(s), fracs.index(f), d, a) for s, d, f, a in self.channels
        ]
        g0 = np.array([_hold(fr, lay.actuator, h, f)[1] for f in fracs]).T  # (2n, m)
        g1 = np.array([_hold(fr, lay.actuator, h, f)[2] for f in fracs]).T
        self.u0 = v_inv @ g0 if fracs else np.zeros((2 * n, 0))
        self.u1 = v_inv @ g1 if fracs else np.zeros((2 * n, 0))
        idx = np.array([s - 1 for s in storeys], dtype=int)
        self.y_pos = v[idx, :]  # (r, 2n)
        self.y_vel = v[n + idx, :]
        self.k1 = lay.pid.K1
        self.pi_b, self.pi_d = loop.pi_b, loop.pi_d
        self.d_max = max((d for _, d, _, _ in self.channels), default=0)

    def _k(self, z: np.ndarray) -> np.ndarray:
        """K(z) = D + B/(z − 1), the PI on position."""
        if self.pi_b == 0.0:
            return np.full(z.shape, self.pi_d, dtype=complex)
        return self.pi_d + self.pi_b / (z - 1.0)

    def matrix(self, theta: np.ndarray) -> np.ndarray:
        """F(e^{jθ}), shape (len(θ), k, k)."""
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        z = np.exp(1j * theta)
        hit = np.any(z[:, None] == self.poles[None, :], axis=1)
        if hit.any():  # exactly on an undamped pole: one ulp aside, where F is finite
            theta = np.where(hit, np.nextafter(theta, np.inf), theta)
            z = np.exp(1j * theta)
        with np.errstate(divide="ignore", invalid="ignore"):
            y = self._k(z)[:, None, None] * self.y_pos[None] + self.k1 * self.y_vel[None]
            res = 1.0 / (z[:, None] - self.poles[None, :])
            u = self.u0[None] + self.u1[None] / z[:, None, None]
            g = np.einsum("nrq,nq,nqm->nrm", y, res, u)
        om = np.zeros((theta.size, self.r, self.m), dtype=complex)
        for c, b, d, a in self.omega_terms:
            om[:, c, b] += a * np.exp(-1j * d * theta)
        if self.m <= self.r:
            return np.einsum("ncm,nck->nmk", om, g)
        return np.einsum("ncm,nkm->nck", g, om)

    def gains(self, theta: np.ndarray) -> np.ndarray:
        """μ_i(θ) = −1/λ_i(F(e^{jθ})), shape (len(θ), k)."""
        f = self.matrix(theta)
        out = np.full(f.shape[:2], np.nan, dtype=complex)
        ok = np.isfinite(f).all(axis=(1, 2))
        lam = f[ok, 0, :1] if f.shape[1] == 1 else np.linalg.eigvals(f[ok])
        with np.errstate(divide="ignore", invalid="ignore"):
            out[ok] = -1.0 / lam
        return out

    def grid(self) -> np.ndarray:
        """Angles in (0, π) at which g is sampled (module docstring)."""
        h = self.loop.h
        step = min(0.25 * h, math.pi / (16.0 * (self.d_max + 2)))
        uniform = np.linspace(0.0, math.pi, math.ceil(math.pi / step) + 1)[1:-1]
        angles = np.abs(np.angle(self.poles))
        local = (angles[:, None] * (1.0 + np.concatenate((-_LOCAL, _LOCAL))[None, :])).ravel()
        near_zero = np.geomspace(1e-7 * step, step, 40)
        theta = np.unique(np.concatenate((uniform, local, near_zero)))
        return theta[(theta > 0.0) & (theta < math.pi * (1.0 - 1e-12))]


def _chordal(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Chordal distance on the Riemann sphere (bounded, and the same for μ and −1/μ)."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=complex), np.asarray(b, dtype=complex))
    inf_a, inf_b = np.isinf(a), np.isinf(b)
    with np.errstate(invalid="ignore", over="ignore"):
        d = np.abs(a - b) / np.sqrt((1.0 + np.abs(a) ** 2) * (1.0 + np.abs(b) ** 2))
        # The point at infinity (an eigenvalue 0 of F): its distance to b is 1/(1 + |b|²)^{1/2}.
        d = np.where(inf_a & ~inf_b, 1.0 / np.sqrt(1.0 + np.abs(b) ** 2), d)
        d = np.where(inf_b & ~inf_a, 1.0 / np.sqrt(1.0 + np.abs(a) ** 2), d)
    return np.where(inf_a & inf_b, 0.0, d)


def _branches(mus: np.ndarray) -> np.ndarray:
    """Reorder each row of μ_i(θ) so that column b follows one eigenvalue along the grid."""
    n, k = mus.shape
    if k == 1:
        return mus
    perms = np.array(list(itertools.permutations(range(k))))  # (k!, k)
    # Best matching of row i's columns to row i + 1's, for every i at once.
    cost = _chordal(mus[:-1, None, :], mus[1:][:, perms])  # (n − 1, k!, k)
    best = perms[np.argmin(np.nan_to_num(cost, nan=2.0).sum(axis=2), axis=1)]  # (n − 1, k)
    cols = np.empty((n, k), dtype=int)
    cols[0] = np.arange(k)
    for i in range(n - 1):
        cols[i + 1] = best[i][cols[i]]
    return np.take_along_axis(mus, cols, axis=1)


def _crossings(fq: _Frequency, mu_max: float) -> list[tuple[float, float]]:
    """Every (θ, μ) with 0 < μ <= μ_max and a loop eigenvalue at e^{jθ}, by increasing μ."""
    out: list[tuple[float, float]] = []
    if fq.m == 0:
        return out
    lo_mu = 1e-9 * mu_max

    def keep(theta: float, mu: complex) -> None:
        if abs(mu.imag) <= _REAL_TOL * abs(mu) and lo_mu < mu.real <= mu_max:
            out.append((float(theta), float(mu.real)))

    # Real eigenvalues through z = −1, and z = +1 without integral action: F is real there.
    ends = (0.0, math.pi) if fq.pi_b == 0.0 else (math.pi,)
    for end in ends:
        f_end = fq.matrix(np.array([end]))[0].real
        for lam in np.linalg.eigvals(f_end):
            if lam != 0.0 and abs(lam.imag) <= _REAL_TOL * abs(lam):
                keep(end, complex(-1.0 / lam.real))
    theta = fq.grid()
    branch = _branches(fq.gains(theta))
    im = branch.imag
    near = np.abs(branch) <= 2.0 * mu_max
    flips = (im[:-1] * im[1:] < 0.0) & (near[:-1] | near[1:])
    for i, b in zip(*np.nonzero(flips), strict=True):
        ta, tb = float(theta[i]), float(theta[i + 1])
        ma, mb = complex(branch[i, b]), complex(branch[i + 1, b])

        def follow(t: float, ta=ta, tb=tb, ma=ma, mb=mb) -> complex:
            # The eigenvalue at t nearest to the branch's chord between the two grid points.
            guess = ma + (t - ta) / (tb - ta) * (mb - ma)
            mus = fq.gains(np.array([t]))[0]
            if mus.size == 1:
                return complex(mus[0])
            return complex(mus[int(np.nanargmin(_chordal(mus, guess)))])

        root = scipy.optimize.brentq(
            lambda t: follow(t).imag,
            ta,
            tb,
            xtol=1e-15 * tb,
            rtol=4.0 * np.finfo(float).eps,
            maxiter=200,
        )
        keep(root, follow(root))
    # Zeros of Im μ on the grid itself (rare): the point is the root.
    for i, b in zip(*np.nonzero((im == 0.0) & near), strict=True):
        keep(float(theta[i]), complex(branch[i, b]))
    out.sort(key=lambda c: c[1])
    return out


def _small_gain(fq: _Frequency) -> tuple[list[float], list[float]]:
    """Angles of the eigenvalues on the circle at μ = 0 that move out, and that stay."""
    out: list[float] = []
    stay: list[float] = []
    lay = fq.loop.layout
    if fq.pi_b != 0.0:
        # The loop's integral at z = 1: dz/dμ = −B·Σ a_k (K⁻¹)_{s_k j}.
        e_j = np.zeros(fq.n)
        e_j[lay.actuator - 1] = 1.0
        static = np.linalg.solve(lay.frame.stiffness_matrix, e_j)
        terms = [a * static[s - 1] for s, _, _, a in fq.channels]
        rate = -fq.pi_b * sum(terms)
        scale = abs(fq.pi_b) * sum(abs(t) for t in terms)
        if abs(rate) <= 1e-10 * scale or not terms:
            stay.append(0.0)
        elif rate > 0.0:
            out.append(0.0)
    for q in np.flatnonzero(fq.on_circle):
        z0 = complex(fq.poles[q])
        theta = abs(math.atan2(z0.imag, z0.real))
        kz = complex(fq._k(np.array([z0]))[0])
        y = kz * fq.y_pos[:, q] + fq.k1 * fq.y_vel[:, q]
        u = fq.u0[q] + fq.u1[q] / z0
        rate = 0j
        scale = 0.0
        for c, b, d, a in fq.omega_terms:
            term = u[b] * a * z0 ** (-d) * y[c]
            rate -= term
            scale += abs(term)
        if abs(rate) <= 1e-10 * scale or scale == 0.0:
            stay.append(theta)
        elif (z0.conjugate() * rate).real > 1e-9 * abs(rate):
            out.append(theta)
    return out, stay


def _check_mu_max(mu_max: float) -> float:
    if isinstance(mu_max, bool) or not isinstance(mu_max, int | float):
        raise LayoutError(f"mu_max must be a number, got {mu_max!r}")
    if not (math.isfinite(mu_max) and mu_max > 0):
        raise LayoutError(f"mu_max must be finite and > 0, got {mu_max!r}")
    return float(mu_max)


def sampled_gain_margin(
    layout: StructureLayout,
    h: float,
    *,
    integrator: str = DEFAULT_INTEGRATOR,
    t_u: float = 0.0,
    mu_max: float = 1000.0,
) -> SampledGainMargin:
    """μ*_h of the sampled loop at the layout's delays, with its crossing angle (docstring).

    Parameters
    ----------
    layout : StructureLayout
        Frame, actuator j, sensors (storey, a_k, T_k in s) and PID gains.
    h : float
        Sampling period (s), > 0; rounded to whole ns, as are T_k and T_u.
    integrator : str, optional
        Discrete PI form of every channel, one of :data:`pi_controller.law.INTEGRATORS`.
    t_u : float, optional
        Command relay delay T_u (s), >= 0.
    mu_max : float, optional
        Largest gain searched, finite and > 0.

    Returns
    -------
    SampledGainMargin
        μ*_h refined to about 1e-12 relative (the crossing angle to 1e-15).

    Raises
    ------
    LayoutError
        If an argument is invalid (a ValueError).
    """
    mu_max = _check_mu_max(mu_max)
    loop = sampled_loop(layout, h, integrator=integrator, t_u=t_u)
    fq = _Frequency(loop)
    crossings = tuple(_crossings(fq, mu_max))
    out, stay = _small_gain(fq)

    def result(mu: float, theta: float, unstable: bool) -> SampledGainMargin:
        return SampledGainMargin(
            mu_star=float(mu),
            theta=float(theta),
            eta=float(theta / loop.h),
            h=loop.h,
            integrator=integrator,
            t_u=loop.t_u_ns * 1e-9,
            small_gain_unstable=unstable,
            crossings=crossings,
            mu_max=mu_max,
            fixed=tuple(stay),
            split=loop.split,
            fixed_modes=fixed_mode_count(loop),
        )

    if out:
        return result(0.0, out[0], True)
    if stay:
        return result(0.0, stay[0], False)
    if not crossings:
        return result(math.inf, math.nan, False)
    theta, mu = crossings[0]
    return result(mu, theta, False)


# ---------------------------------------------------------------- delay scaling


def sampled_delay_margin_scaled(
    layout: StructureLayout,
    mu: float,
    h: float,
    *,
    integrator: str = DEFAULT_INTEGRATOR,
    t_u: float = 0.0,
    alpha_max: float = 4.0,
    points_per_period: int = 4,
) -> SampledDelayScaling:
    """α*_h: how far every delay can be scaled from the nominal one before ρ reaches 1.

    Parameters
    ----------
    layout : StructureLayout
        The loop; its delays T_k (and T_u) are the nominal ones, α = 1.
    mu : float
        Controller gain μ, finite and > 0.
    h : float
        Sampling period (s), > 0 (whole ns).
    integrator : str, optional
        Discrete PI form.
    t_u : float, optional
        Nominal command relay delay (s), >= 0; scaled with the T_k.
    alpha_max : float, optional
        Largest α searched upwards, > 1.
    points_per_period : int, optional
        ρ evaluations per sample period of the longest delay, >= 1.

    Returns
    -------
    SampledDelayScaling

    Raises
    ------
    LayoutError
        If an argument is invalid, or every delay is 0 (there is nothing to scale).
    """
    if (
        isinstance(mu, bool)
        or not isinstance(mu, int | float)
        or not (math.isfinite(mu) and mu > 0)
    ):
        raise LayoutError(f"mu must be finite and > 0, got {mu!r}")
    if not (isinstance(alpha_max, int | float) and math.isfinite(alpha_max) and alpha_max > 1.0):
        raise LayoutError(f"alpha_max must be finite and > 1, got {alpha_max!r}")
    if isinstance(points_per_period, bool) or not isinstance(points_per_period, int):
        raise LayoutError(f"points_per_period must be an integer, got {points_per_period!r}")
    if points_per_period < 1:
        raise LayoutError(f"points_per_period must be >= 1, got {points_per_period!r}")
    loop = sampled_loop(layout, h, integrator=integrator, t_u=t_u)
    longest = max(loop.delays_ns)
    if longest == 0.0:
        raise LayoutError("every delay is 0: there is nothing to scale")
    step = loop.h_ns / (points_per_period * longest)

    def rho(alpha: float) -> float:
        return loop_spectral_radius(loop.scaled(alpha), mu)

    def onset(direction: float, end: float) -> float:
        """The first α from 1 towards ``end`` at which ρ reaches 1, or nan."""
        prev = 1.0
        count = max(1, math.ceil(abs(end - 1.0) / step))
        for i in range(1, count + 1):
            alpha = 1.0 + direction * min(i * step, abs(end - 1.0))
            if rho(alpha) >= 1.0:
                lo, hi = sorted((prev, alpha))
                return scipy.optimize.brentq(
                    lambda a: rho(a) - 1.0, lo, hi, xtol=1e-15, rtol=4.0 * np.finfo(float).eps
                )
            prev = alpha
        return math.nan

    rho1 = rho(1.0)
    common = {
        "mu": float(mu),
        "h": loop.h,
        "t_u": loop.t_u_ns * 1e-9,
        "integrator": integrator,
        "rho_nominal": rho1,
        "alpha_max": float(alpha_max),
        "fixed_modes": fixed_mode_count(loop),
    }
    if rho1 >= 1.0:
        return SampledDelayScaling(0.0, math.nan, math.nan, math.nan, **common)
    upper = onset(1.0, float(alpha_max))
    lower = onset(-1.0, 0.0)
    if math.isnan(lower):
        lower = 0.0
    if math.isnan(upper):
        return SampledDelayScaling(math.inf, lower, math.nan, math.nan, **common)
    z = dominant_eigenvalue(loop.scaled(upper), mu)
    theta = abs(math.atan2(z.imag, z.real))
    return SampledDelayScaling(upper, lower, theta, theta / loop.h, **common)
