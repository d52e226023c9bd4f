"""Rational approximations of the delay e^{-sτ} and the stability limits they predict.

Source document 002 (Liang 1971), chapter I §1.2: the Padé approximands N_{u,v}/D_{u,v}
(eqs. 1.3–1.8) and the cascaded lag 1/(1 + τs/n)^n (eqs. 1.9–1.14). Replacing e^{-sτ} by
N(τ; s)/D(τ; s) in P(s) + Q(s)·e^{-sτ} gives the characteristic polynomial
P(s)·D(τ; s) + Q(s)·N(τ; s), whose first loss of stability as τ grows is the delay margin that
the approximation predicts (document 002, ch. IV). :func:`approximation_table` compares those
limits with an exact delay margin τ*.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

import numpy as np
import numpy.polynomial.polynomial as npp
from numpy.polynomial import Polynomial
from scipy.optimize import brentq

from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial

__all__ = [
    "ApproximationLimit",
    "approximation_table",
    "cascaded_lag",
    "pade",
    "stability_limit",
]

Kind = Literal["pade", "lag"]

# Scan in τ: first point, largest and smallest step as fractions of tau_max.
_TAU_START = 1e-6
_MAX_STEP = 1.0 / 200.0
_MIN_STEP = 1e-4
# Fraction of the first-order time for the nearest root to reach the imaginary axis.
_STEP_SAFETY = 0.5


@dataclass(frozen=True)
class ApproximationLimit:
    """Stability limit predicted by one delay approximation, against an exact delay margin.

    Parameters
    ----------
    kind : {"pade", "lag"}
        Padé approximand (document 002, eqs. 1.4–1.5 with u = v = order) or cascaded lag
        (eq. 1.14).
    order : int
        n, the degree of the approximation.
    tau_limit : float
        Smallest delay at which the approximated loop has a root with Re s ≥ 0, s;
        ``math.inf`` if it stays stable over the searched range.
    omega : float
        Imaginary part (≥ 0) of the crossing root at `tau_limit`, rad/s; ``nan`` if none.
    tau_star : float
        The exact delay margin it is compared with, s.
    error : float
        tau_limit − tau_star, s (positive: the approximation overestimates the margin).
    relative_error : float
        error / tau_star, dimensionless.
    """

    kind: Kind
    order: int
    tau_limit: float
    omega: float
    tau_star: float
    error: float
    relative_error: float

    def to_dict(self) -> dict[str, object]:
        """Dictionary for JSON (``inf``/``nan`` stay floats: ``Infinity``/``NaN`` in json)."""
        return {
            "kind": self.kind,
            "order": int(self.order),
            "tau_limit": float(self.tau_limit),
            "omega": float(self.omega),
            "tau_star": float(self.tau_star),
            "error": float(self.error),
            "relative_error": float(self.relative_error),
        }


def pade(order: int, tau: float) -> tuple[Polynomial, Polynomial]:
    """Diagonal Padé approximand N(s)/D(s) ≈ e^{-sτ} (document 002, eqs. 1.4–1.5, u = v = n).

    Parameters
    ----------
    order : int
        n ≥ 1, the degree of N and D. Any order is accepted; beyond about 10 the polynomials
        become badly conditioned in floating point.
    tau : float
        Delay τ ≥ 0, s.

    Returns
    -------
    N, D : numpy.polynomial.Polynomial
        Numerator and denominator in s (ascending coefficients), normalised to N(0) = D(0) = 1.
        The coefficient of s^k is c_k·τ^k with
        c_k = (−1)^k · n(n−1)…(n−k+1) / [2n(2n−1)…(2n−k+1) · k!] in N, and |c_k| in D.

    Raises
    ------
    MarginError
        If `order` is not an integer ≥ 1, or `tau` is negative or not finite.

    Notes
    -----
    D_{u,v}(x) = N_{v,u}(−x): all coefficients of D are positive (compare eq. 1.8). The
    transcription of eq. 1.5 in document 002 prints the linear term of D with a minus sign,
    which contradicts eqs. 1.6–1.8; the signs here follow 1.6–1.8.
    """
    n = _check_order(order)
    t = _check_tau(tau)
    num, den = _pade_fractions(n, n)
    return _scaled(num, t), _scaled(den, t)


def cascaded_lag(order: int, tau: float) -> tuple[Polynomial, Polynomial]:
    """Cascaded lag 1/(1 + τs/n)^n ≈ e^{-sτ} (document 002, eqs. 1.9–1.14).

    Parameters
    ----------
    order : int
        n ≥ 1, the number of equal first-order lags.
    tau : float
        Delay τ ≥ 0, s.

    Returns
    -------
    N, D : numpy.polynomial.Polynomial
        N = 1 and D = Σ_k C(n, k)·(τ/n)^k·s^k, ascending coefficients in s.

    Raises
    ------
    MarginError
        If `order` is not an integer ≥ 1, or `tau` is negative or not finite.
    """
    n = _check_order(order)
    t = _check_tau(tau)
    num, den = _lag_fractions(n)
    return _scaled(num, t), _scaled(den, t)


def stability_limit(
    qp: QuasiPolynomial,
    kind: Kind,
    order: int,
    tau_max: float,
) -> tuple[float, float]:
    """First delay at which the approximated characteristic polynomial loses stability.

    Parameters
    ----------
    qp : QuasiPolynomial
        P(s) + Q(s)·e^{-sτ}, stable at τ = 0 (P + Q Hurwitz).
    kind : {"pade", "lag"}
        Which approximation replaces e^{-sτ}: :func:`pade` or :func:`cascaded_lag`.
    order : int
        Its order n ≥ 1.
    tau_max : float
        End of the searched delay range, s (> 0).

    Returns
    -------
    tau_limit : float
        Smallest τ in (0, tau_max] at which P·D(τ) + Q·N(τ) has a root with Re s ≥ 0, s;
        ``math.inf`` if there is none.
    omega : float
        |Im s| of that root, rad/s; ``nan`` if there is none.

    Raises
    ------
    MarginError
        On bad arguments, or if the loop is not stable as τ → 0⁺ (P + Q not Hurwitz).

    Notes
    -----
    The spectral abscissa α(τ) = max Re(roots) (numpy's companion-matrix roots) is scanned from
    τ = 10⁻⁶·tau_max upwards. Each step is at most tau_max/200, and at most half the time the
    nearest root would need, moving at its present velocity ds/dτ = −(∂C/∂τ)/(∂C/∂s), to reach
    the imaginary axis: min_i |Re s_i| / |ds_i/dτ| / 2. So a root cannot cross to first order
    between two scan points, and the step grows geometrically from the start (the extra roots
    near −1/τ have Re s/(ds/dτ) ≈ τ). The step is never below 10⁻⁴·tau_max (which bounds the
    work near double roots, where the velocity is infinite); an unstable window shorter than
    that could be missed. The first scan point with α ≥ 0 is refined by brentq on α(τ) to
    min(10⁻¹², 10⁻¹³·tau_max) s. No crossing at s = 0 is possible, since
    C(τ; 0) = P(0) + Q(0) for every τ.
    """
    if not isinstance(qp, QuasiPolynomial):
        raise MarginError(f"expected a QuasiPolynomial, got {type(qp).__name__}")
    n = _check_order(order)
    t_max = _check_tau(tau_max)
    if t_max == 0.0:
        raise MarginError("tau_max must be positive")
    num, den = _unit_approximant(kind, n)
    p, q = qp.p.coef, qp.q.coef

    free = qp.delay_free_roots()
    if free.size and np.max(free.real) >= 0.0:
        raise MarginError(
            "the loop is not stable at τ = 0 (P + Q has a root with Re ≥ 0): no delay margin"
        )

    def roots_at(tau: float) -> np.ndarray:
        return npp.polyroots(_characteristic(p, q, num, den, tau))

    def abscissa(tau: float) -> float:
        return float(np.max(roots_at(tau).real))

    tau = _TAU_START * t_max
    if abscissa(tau) >= 0.0:
        raise MarginError(f"the {kind}({n}) approximated loop is unstable already at τ = {tau:g} s")
    while tau < t_max:
        roots = roots_at(tau)
        # A double root (C_s = 0) has an unbounded velocity: treat it as infinitely fast.
        speed = np.nan_to_num(np.abs(_root_velocity(p, q, num, den, tau, roots)), nan=np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            reach = np.where(speed > 0, -roots.real / speed, np.inf)
        step = min(_MAX_STEP * t_max, max(_MIN_STEP * t_max, _STEP_SAFETY * float(reach.min())))
        nxt = min(tau + step, t_max)
        if abscissa(nxt) >= 0.0:
            xtol = min(1e-12, 1e-13 * t_max)
            limit = float(brentq(abscissa, tau, nxt, xtol=xtol, rtol=4 * np.finfo(float).eps))
            crossing = roots_at(limit)
            return limit, float(abs(crossing[np.argmax(crossing.real)].imag))
        tau = nxt
    return math.inf, math.nan


def approximation_table(
    qp: QuasiPolynomial,
    tau_star: float,
    *,
    pade_orders: range | list[int] = range(1, 7),
    lag_orders: range | list[int] = range(1, 11),
    tau_max: float | None = None,
) -> list[ApproximationLimit]:
    """Stability limits of Padé and cascaded-lag approximations against the exact τ*.

    Parameters
    ----------
    qp : QuasiPolynomial
        P(s) + Q(s)·e^{-sτ}, stable at τ = 0.
    tau_star : float
        The exact delay margin, s (> 0, finite), e.g. from the direct method.
    pade_orders, lag_orders : iterable of int
        Orders of the Padé approximands and of the cascaded lags to evaluate.
    tau_max : float, optional
        End of the searched delay range, s; default 5·tau_star. A limit beyond it is reported
        as ``math.inf``.

    Returns
    -------
    list of ApproximationLimit
        Padé rows first, then lag rows, each in the order given.

    Raises
    ------
    MarginError
        On a bad `tau_star` or `tau_max`, or as :func:`stability_limit`.
    """
    t_star = _check_tau(tau_star)
    if t_star == 0.0:
        raise MarginError("tau_star must be positive")
    t_max = 5.0 * t_star if tau_max is None else _check_tau(tau_max)
    rows: list[ApproximationLimit] = []
    for kind, orders in (("pade", pade_orders), ("lag", lag_orders)):
        for order in orders:
            limit, omega = stability_limit(qp, kind, order, t_max)
            error = limit - t_star
            rows.append(
                ApproximationLimit(kind, int(order), limit, omega, t_star, error, error / t_star)
            )
    return rows


def _check_order(order: object) -> int:
    """The order as an int ≥ 1 (bool and non-integers refused)."""
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
        raise MarginError(f"order must be an integer >= 1, got {order!r}")
    return int(order)


def _check_tau(tau: object) -> float:
    """The delay as a finite float ≥ 0, s."""
    try:
        t = float(tau)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise MarginError(f"delay must be a real number, got {tau!r}") from exc
    if not math.isfinite(t) or t < 0.0:
        raise MarginError(f"delay must be finite and >= 0, got {tau!r}")
    return t


def _pade_fractions(u: int, v: int) -> tuple[list[Fraction], list[Fraction]]:
    """Exact coefficients of N_{u,v}(x), D_{u,v}(x) in x = τs (eqs. 1.4–1.5; D with + signs)."""

    def coefficient(m: int, k: int) -> Fraction:
        # m(m−1)…(m−k+1) / [(u+v)(u+v−1)…(u+v−k+1) · k!]
        return Fraction(math.perm(m, k), math.perm(u + v, k) * math.factorial(k))

    num = [(-1) ** k * coefficient(u, k) for k in range(u + 1)]
    den = [coefficient(v, k) for k in range(v + 1)]
    return num, den


def _lag_fractions(n: int) -> tuple[list[Fraction], list[Fraction]]:
    """Exact coefficients of 1 and (1 + x/n)^n = Σ C(n, k)·x^k/n^k in x = τs (eq. 1.14)."""
    return [Fraction(1)], [Fraction(math.comb(n, k), n**k) for k in range(n + 1)]


def _unit_approximant(kind: object, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Float coefficients of n(x), d(x) with e^{-sτ} ≈ n(τs)/d(τs)."""
    if kind == "pade":
        num, den = _pade_fractions(order, order)
    elif kind == "lag":
        num, den = _lag_fractions(order)
    else:
        raise MarginError(f"kind must be 'pade' or 'lag', got {kind!r}")
    return np.array([float(c) for c in num]), np.array([float(c) for c in den])


def _scaled(coefficients: list[Fraction], tau: float) -> Polynomial:
    """Σ c_k·τ^k·s^k from exact c_k in x = τs."""
    return Polynomial([float(c) * tau**k for k, c in enumerate(coefficients)])


def _in_s(coef: np.ndarray, tau: float) -> np.ndarray:
    """Coefficients in s of r(τs) from those of r(x): c_k·τ^k."""
    return coef * tau ** np.arange(coef.size)


def _characteristic(
    p: np.ndarray, q: np.ndarray, num: np.ndarray, den: np.ndarray, tau: float
) -> np.ndarray:
    """Ascending coefficients of C(τ; s) = P(s)·d(τs) + Q(s)·n(τs)."""
    return npp.polyadd(npp.polymul(p, _in_s(den, tau)), npp.polymul(q, _in_s(num, tau)))


def _root_velocity(
    p: np.ndarray,
    q: np.ndarray,
    num: np.ndarray,
    den: np.ndarray,
    tau: float,
    roots: np.ndarray,
) -> np.ndarray:
    """ds/dτ = −C_τ/C_s at the roots, with C_τ(s) = s·[P(s)·d'(τs) + Q(s)·n'(τs)]."""
    dnum, dden = npp.polyder(num), npp.polyder(den)
    c_tau = npp.polymul(
        [0.0, 1.0],
        npp.polyadd(npp.polymul(p, _in_s(dden, tau)), npp.polymul(q, _in_s(dnum, tau))),
    )
    c_s = npp.polyder(_characteristic(p, q, num, den, tau))
    with np.errstate(divide="ignore", invalid="ignore"):
        return -npp.polyval(roots, c_tau) / npp.polyval(roots, c_s)
