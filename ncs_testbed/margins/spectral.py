"""Rightmost characteristic roots of a delay equation by spectral collocation.

This is the independent check of :mod:`ncs_testbed.margins.direct_method`. It never forms W(ω²): it
computes the roots of P(s) + Q(s)·e^{-sτ} at a given τ from scratch.

The scalar equation is realised as the delay differential equation x' = A0·x(t) + A1·x(t − τ)
with companion matrices, so that det(sI − A0 − A1·e^{-sτ}) = Δ(s, τ)/p_n. Its infinitesimal
generator on C([−τ, 0], Rⁿ) is discretised by Chebyshev collocation (Breda, Maset & Vermiglio,
SIAM J. Sci. Comput. 27 (2005) 482–495): at the N + 1 Chebyshev extremal points
θ_i = τ(cos(iπ/N) − 1)/2 the derivative is the scaled differentiation matrix, and the row at
θ = 0 is the equation itself. The eigenvalues of that n(N+1) matrix converge spectrally to the
characteristic roots of smallest modulus, and each is then polished by Newton's method on Δ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial

__all__ = ["CrossCheck", "crosscheck", "rightmost_roots"]


@dataclass(frozen=True)
class CrossCheck:
    """The spectral method's view of a delay margin.

    Attributes
    ----------
    tau_star : float
        The delay margin being checked (s).
    root : complex
        Rightmost characteristic root (upper half-plane member of the pair) at τ* (rad/s).
    distance : float
        |root − jω_c| (rad/s).
    real_below, real_above : float
        Real part of the rightmost root at τ*(1 − rel) and τ*(1 + rel) (1/s).
    rel : float
        Relative delay step used for the sign check.
    """

    tau_star: float
    root: complex
    distance: float
    real_below: float
    real_above: float
    rel: float

    @property
    def confirms(self) -> bool:
        """True when the root is on the axis at ω_c (1e-8) and its real part changes sign."""
        return self.distance <= 1e-8 and self.real_below < 0.0 < self.real_above

    def to_dict(self) -> dict[str, float | bool]:
        """JSON-ready form: the root as real and imaginary parts."""
        return {
            "root_real": self.root.real,
            "root_imag": self.root.imag,
            "distance": self.distance,
            "real_below": self.real_below,
            "real_above": self.real_above,
            "rel": self.rel,
            "confirms": self.confirms,
        }


def rightmost_roots(
    equation: QuasiPolynomial, tau: float, *, count: int = 4, nodes: int = 24
) -> np.ndarray:
    """The ``count`` rightmost characteristic roots at delay ``tau``, Newton-polished.

    Parameters
    ----------
    equation : QuasiPolynomial
        P(s) + Q(s)·e^{-sτ}.
    tau : float
        Delay (s), ≥ 0. At τ = 0 the roots of P + Q are returned.
    count : int
        How many roots to return (complex pairs count as two).
    nodes : int
        Chebyshev degree N. The default resolves the roots with |s|·τ up to about 20, which
        includes every root near the axis for the loops of this package; the rightmost roots
        are then polished to machine precision, so N only has to locate them.

    Returns
    -------
    numpy.ndarray
        Complex roots (rad/s), sorted by decreasing real part, then decreasing imaginary part.
    """
    if not (math.isfinite(tau) and tau >= 0.0):
        raise MarginError(f"tau must be a finite delay >= 0 s, got {tau}")
    if tau == 0.0:
        roots = (equation.p + equation.q).roots()
    else:
        roots = scipy.linalg.eigvals(_generator(equation, tau, nodes), check_finite=False)
    # Keep finite eigenvalues; polish a few more than asked so that one that Newton moves past
    # another cannot push a true rightmost root out of the list.
    roots = roots[np.isfinite(roots)]
    candidates = roots[np.argsort(-roots.real)][: count + 4]
    polished = [_newton(equation, s, tau) for s in candidates]
    polished = _unique([s for s in polished if _is_root(equation, s, tau)])
    if polished.size == 0:
        raise MarginError(f"no characteristic root converged at tau = {tau} s (nodes = {nodes})")
    order = np.lexsort((-polished.imag, -polished.real))
    return polished[order][:count]


def crosscheck(
    equation: QuasiPolynomial, tau_star: float, omega_c: float, *, rel: float = 1e-4
) -> CrossCheck:
    """Confirm a delay margin: a root on ±jω_c at τ*, and a real part changing sign there.

    Parameters
    ----------
    equation : QuasiPolynomial
        The characteristic equation.
    tau_star : float
        Claimed delay margin (s), > 0.
    omega_c : float
        Claimed crossing frequency (rad/s), > 0.
    rel : float
        Relative delay step for the sign check.

    Returns
    -------
    CrossCheck
    """
    if not (math.isfinite(tau_star) and tau_star > 0 and math.isfinite(omega_c)):
        raise MarginError(f"nothing to cross-check: tau* = {tau_star} s, omega_c = {omega_c}")
    at = rightmost_roots(equation, tau_star, count=2)
    root = complex(at[np.argmax(at.imag)])
    below = rightmost_roots(equation, tau_star * (1.0 - rel), count=1)[0].real
    above = rightmost_roots(equation, tau_star * (1.0 + rel), count=1)[0].real
    return CrossCheck(
        tau_star=tau_star,
        root=root,
        distance=abs(root - 1j * omega_c),
        real_below=float(below),
        real_above=float(above),
        rel=rel,
    )


def _generator(equation: QuasiPolynomial, tau: float, nodes: int) -> np.ndarray:
    """Collocation matrix of the infinitesimal generator of x' = A0 x + A1 x(t − τ)."""
    p = equation.p.coef / equation.p.coef[-1]
    q = np.zeros(len(p) - 1)
    q[: len(equation.q.coef)] = equation.q.coef / equation.p.coef[-1]
    n = len(p) - 1
    a0 = np.zeros((n, n))
    a0[:-1, 1:] = np.eye(n - 1)
    a0[-1, :] = -p[:-1]
    a1 = np.zeros((n, n))
    a1[-1, :] = -q
    d = _cheb_matrix(nodes) * (2.0 / tau)
    big = np.kron(d, np.eye(n))
    # Row block for θ = 0 (Chebyshev point x = 1, index 0) is the equation itself.
    big[:n, :] = 0.0
    big[:n, :n] = a0
    big[:n, -n:] = a1
    return big


def _cheb_matrix(nodes: int) -> np.ndarray:
    """Chebyshev differentiation matrix on x_i = cos(iπ/N), i = 0..N (Trefethen, SMM ch. 6)."""
    x = np.cos(np.pi * np.arange(nodes + 1) / nodes)
    c = np.ones(nodes + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(nodes + 1)
    dx = x[:, None] - x[None, :] + np.eye(nodes + 1)
    d = np.outer(c, 1.0 / c) / dx
    return d - np.diag(d.sum(axis=1))


def _newton(equation: QuasiPolynomial, s: complex, tau: float) -> complex:
    """Newton's method s ← s − Δ(s)/Δ'(s), stopped when the step is at rounding level."""
    for _ in range(30):
        d = equation.ds(s, tau)
        if d == 0:
            break
        step = equation(s, tau) / d
        s = s - step
        if abs(step) <= 1e-15 * max(abs(s), 1.0):
            break
    return complex(s)


def _is_root(equation: QuasiPolynomial, s: complex, tau: float) -> bool:
    """|Δ(s)| is at rounding level relative to the size of its two terms."""
    scale = abs(equation.p_at(s)) + abs(equation.q_at(s) * np.exp(-s * tau))
    return bool(np.isfinite(s) and abs(equation(s, tau)) <= 1e-9 * scale)


def _unique(roots: list[complex]) -> np.ndarray:
    """Drop roots that Newton sent to the same place (within 1e-9 relative)."""
    kept: list[complex] = []
    for r in roots:
        if all(abs(r - k) > 1e-9 * max(abs(r), 1.0) for k in kept):
            kept.append(r)
    return np.array(kept, dtype=complex)
