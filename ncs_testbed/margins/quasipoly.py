"""Retarded quasi-polynomials P(s) + Q(s)·e^{-sτ} with real coefficients.

This is the characteristic function of a single-delay LTI loop, eq. (5) of Ayasun (2013)
(source document 000). Every delay-margin method in :mod:`ncs_testbed` takes one of these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Polynomial

__all__ = ["MarginError", "QuasiPolynomial", "horner"]


class MarginError(ValueError):
    """A characteristic equation that the delay-margin methods cannot analyse."""


def _as_polynomial(name: str, coefficients: object) -> Polynomial:
    """Trimmed real polynomial from ascending coefficients, refusing NaN and infinities."""
    arr = np.atleast_1d(np.asarray(coefficients, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise MarginError(f"{name}: expected a non-empty 1-D list of coefficients")
    if not np.all(np.isfinite(arr)):
        raise MarginError(f"{name}: coefficients must be finite, got {arr.tolist()}")
    return Polynomial(arr).trim()


def horner(coef: np.ndarray, s: complex | np.ndarray) -> complex | np.ndarray:
    """Σ coef[k]·s^k by Horner's rule (ascending coefficients; s scalar or array)."""
    out = np.zeros_like(s, dtype=complex) if isinstance(s, np.ndarray) else 0.0
    for c in coef[::-1]:
        out = out * s + c
    return out


@dataclass(frozen=True)
class QuasiPolynomial:
    """Δ(s, τ) = P(s) + Q(s)·e^{-sτ}, retarded (deg Q < deg P), real coefficients.

    Parameters
    ----------
    p, q : numpy.polynomial.Polynomial
        P and Q. Use :meth:`from_ascending` or :meth:`from_descending` to build one from
        plain coefficient lists; both validate.

    Raises
    ------
    MarginError
        If Q is identically zero (no delay term), or deg Q ≥ deg P (a neutral equation,
        whose margin is not given by the methods here).
    """

    p: Polynomial
    q: Polynomial

    def __post_init__(self) -> None:
        p = _as_polynomial("P", self.p.coef)
        q = _as_polynomial("Q", self.q.coef)
        if not np.any(q.coef):
            raise MarginError("Q(s) is identically zero: the equation has no delay term")
        if not np.any(p.coef):
            raise MarginError("P(s) is identically zero")
        if q.degree() >= p.degree():
            raise MarginError(
                f"deg Q = {q.degree()} >= deg P = {p.degree()}: the equation is not retarded "
                "(neutral or advanced); only retarded equations are supported"
            )
        object.__setattr__(self, "p", p)
        object.__setattr__(self, "q", q)
        # Plain coefficient arrays for the hot paths (Newton steps, root polishing): evaluating
        # through Polynomial objects costs several µs per call in domain mapping alone.
        object.__setattr__(self, "_p", p.coef.copy())
        object.__setattr__(self, "_q", q.coef.copy())
        object.__setattr__(self, "_dp", p.deriv().coef.copy())
        object.__setattr__(self, "_dq", q.deriv().coef.copy())

    @classmethod
    def from_ascending(cls, p: object, q: object) -> QuasiPolynomial:
        """Build from coefficient lists in ascending powers, ``[c0, c1, ...]``."""
        return cls(_as_polynomial("P", p), _as_polynomial("Q", q))

    @classmethod
    def from_descending(cls, p: object, q: object) -> QuasiPolynomial:
        """Build from coefficient lists in descending powers (numpy/MATLAB order)."""
        return cls.from_ascending(
            np.asarray(p, dtype=float)[::-1], np.asarray(q, dtype=float)[::-1]
        )

    @property
    def order(self) -> int:
        """Degree of P: the number of characteristic roots at τ = 0."""
        return int(self.p.degree())

    def __call__(self, s: complex | np.ndarray, tau: float) -> complex | np.ndarray:
        """Δ(s, τ), with s in rad/s and τ in s."""
        return horner(self._p, s) + horner(self._q, s) * np.exp(-s * tau)

    def ds(self, s: complex | np.ndarray, tau: float) -> complex | np.ndarray:
        """∂Δ/∂s = P'(s) + (Q'(s) − τ·Q(s))·e^{-sτ}."""
        q = horner(self._q, s)
        return horner(self._dp, s) + (horner(self._dq, s) - tau * q) * np.exp(-s * tau)

    def p_at(self, s: complex | np.ndarray) -> complex | np.ndarray:
        """P(s)."""
        return horner(self._p, s)

    def q_at(self, s: complex | np.ndarray) -> complex | np.ndarray:
        """Q(s)."""
        return horner(self._q, s)

    def delay_free_roots(self) -> np.ndarray:
        """Roots of P(s) + Q(s), the characteristic roots at τ = 0 (rad/s)."""
        return np.sort_complex((self.p + self.q).roots())

    def describe(self, digits: int = 3) -> str:
        """Human-readable form, e.g. ``(s^3 + 28.583s^2) + (608.948s + 2029.826)·e^(-sτ)``."""
        return f"({_format(self.p, digits)}) + ({_format(self.q, digits)})·e^(-sτ)"


def _format(poly: Polynomial, digits: int) -> str:
    """Descending-power text of a polynomial in s."""
    terms = []
    for power in range(poly.degree(), -1, -1):
        c = poly.coef[power]
        if c == 0:
            continue
        mag = abs(c)
        body = "" if (mag == 1 and power > 0) else f"{mag:.{digits}f}"
        var = "" if power == 0 else ("s" if power == 1 else f"s^{power}")
        sign = "-" if c < 0 else "+"
        terms.append((sign, body + var))
    if not terms:
        return "0"
    text = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    for sign, body in terms[1:]:
        text += f" {sign} {body}"
    return text
