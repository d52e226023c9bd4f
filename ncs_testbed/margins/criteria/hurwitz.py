"""The Hurwitz stability criterion for a characteristic polynomial (document 003, eqs. 3.31–3.33).

The characteristic polynomial is written as in eq. (3.31) of document 003,

    D(s) = a0·s^n + a1·s^(n−1) + … + a(n−1)·s + an,

coefficients numbered from the highest power. The Hurwitz matrix (eq. 3.32) has a1 … an on its
diagonal; entry (i, j) (1-based) is a_(2j−i), zero outside 0 … n. Its leading principal minors
are the Hurwitz determinants Δ1 … Δn, and since its last column holds only an,
Δn = an·Δ(n−1) (eq. 3.33). With a0 > 0 the polynomial is stable (every root in Re s < 0) if and
only if every Δk > 0. A polynomial with a0 < 0 has the same roots as −D(s), so the test is run on
−D(s); the result says so (``normalised``).

The criterion is for polynomials. A loop with a delay T > 0 has the transcendental
characteristic equation P(s) + Q(s)·e^{−sT} = 0; for it the result is marked not applicable
instead of silently testing the T = 0 polynomial.

The determinants are computed exactly, in rational arithmetic on the binary values of the
coefficients, so their signs carry no rounding. A determinant is taken as zero when
|Δk| ≤ rtol·Σ_j |a_j·∂Δk/∂a_j|: a relative change of at most ``rtol`` in the coefficients (to
first order) could make it vanish. That scale is homogeneous like Δk under s → λs and a → μa, so
the test depends neither on the units of s nor on the normalisation of D.

Some Δk = 0 means the polynomial is not asymptotically stable; it is on the stability boundary
when, in addition, no root lies in the open right half-plane. The determinants alone do not say
which (Δ(n−1) = 0 both for a pair ±jω and for a pair ±a of real roots), so in that case the test
is repeated on D(s + ε), whose roots are those of D moved left by ε (10⁻⁶ of the root scale): it
passes exactly when every root of D has Re s ≤ 0, up to ε. For a repeated root on the imaginary
axis the shifted determinants are of order ε² or smaller, comparable with the rounding of the
shifted coefficients, so such a polynomial may be reported unstable rather than on the boundary.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.polynomial import Polynomial

from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.rational import DelayedLoop

__all__ = ["HurwitzResult", "delay_free_polynomial", "hurwitz", "hurwitz_matrix"]

# A determinant counts as zero when a relative change of the coefficients of at most this much
# (to first order) can make it vanish (see _sensitivity_scales). The determinants are exact for
# the given binary coefficients, so this only has to cover the rounding the coefficients already
# carry (a few 1e-16 when they come from products of polynomials); 1e-9 is far above that and far
# below any change of a coefficient that matters.
DEFAULT_RTOL = 1e-9
# Leftward shift ε of the boundary test, relative to the root scale max_k |a_k/a0|^(1/k)
# (all roots have modulus below twice that scale, Fujiwara's bound).
_SHIFT = 1e-6


def delay_free_polynomial(system: object) -> tuple[np.ndarray | None, str]:
    """Descending coefficients a0 … an of a characteristic polynomial, or why there is none.

    Parameters
    ----------
    system : sequence of float or DelayedLoop
        Coefficients in descending powers of s (s in rad/s), as eq. (3.31) of document 003
        numbers them; or a loop, whose characteristic polynomial P(s) + Q(s) is used when its
        delay T is 0.

    Returns
    -------
    coefficients : numpy.ndarray or None
        a0 … an with leading zeros dropped; None when the loop has a delay T > 0.
    reason : str
        Empty, or why a polynomial criterion does not apply.

    Raises
    ------
    MarginError
        If the coefficients are not finite numbers, are all zero, or describe a constant (a
        polynomial of degree 0 has no roots to test).
    """
    if isinstance(system, DelayedLoop):
        if system.delay > 0.0:
            return None, (
                f"the loop has a delay T = {system.delay:g} s: its characteristic equation "
                "P(s) + Q(s)·e^(-sT) = 0 is transcendental, not a polynomial, so a polynomial "
                "criterion does not apply; use the Nyquist criterion with the delay or the "
                "direct method"
            )
        coefficients: object = system.characteristic_polynomial()[::-1]
    elif isinstance(system, (str, bytes, dict)):
        raise MarginError(f"expected polynomial coefficients or a DelayedLoop, got {system!r}")
    else:
        coefficients = system
    try:
        arr = np.atleast_1d(np.asarray(coefficients, dtype=float))
    except (TypeError, ValueError) as exc:
        raise MarginError(f"polynomial coefficients must be numbers, got {system!r}") from exc
    if arr.ndim != 1 or arr.size == 0:
        raise MarginError("expected a non-empty 1-D list of polynomial coefficients")
    if not np.all(np.isfinite(arr)):
        raise MarginError(f"polynomial coefficients must be finite, got {arr.tolist()}")
    nonzero = np.flatnonzero(arr)
    if nonzero.size == 0:
        raise MarginError("the characteristic polynomial is identically zero")
    arr = arr[nonzero[0] :].copy()
    if arr.size < 2:
        raise MarginError(
            f"the characteristic polynomial {arr[0]:g} is a constant: it has no roots to test"
        )
    return arr, ""


def hurwitz_matrix(coefficients: Sequence[float] | np.ndarray) -> np.ndarray:
    """The n×n Hurwitz matrix of eq. (3.32), document 003: entry (i, j) is a_(2j−i), 1-based.

    Parameters
    ----------
    coefficients : sequence of float
        a0 … an, descending powers of s.

    Returns
    -------
    numpy.ndarray
        Shape (n, n); a_k multiplies s^(n−k), so entries carry the units of the coefficients.
    """
    a = np.asarray(coefficients, dtype=float)
    n = a.size - 1
    h = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            k = 2 * (j + 1) - (i + 1)
            if 0 <= k <= n:
                h[i, j] = a[k]
    return h


@dataclass(frozen=True)
class HurwitzResult:
    """The Hurwitz test of one characteristic polynomial.

    Attributes
    ----------
    coefficients : tuple of float
        a0 … an as given (descending powers of s, s in rad/s); empty when not applicable.
    normalised : bool
        True when a0 < 0 and the test was run on −D(s) (same roots).
    matrix : tuple of tuple of float
        The Hurwitz matrix of the (normalised) coefficients, eq. (3.32).
    determinants : tuple of float
        Δ1 … Δn, the leading principal minors; Δk is a sum of products of k coefficients.
    scales : tuple of float
        The scale against which ``rtol`` is applied to each Δk: Σ_j |a_j·∂Δk/∂a_j|, its
        first-order change under unit relative changes of the coefficients (units of Δk).
    stable : bool or None
        True when every Δk > 0 (beyond the tolerance); None when not applicable.
    boundary : bool
        Not stable, some Δk = 0 within the tolerance, and every root in Re s ≤ 0 (the shifted
        test of the module notes): on the stability boundary.
    applicable : bool
        False for a loop with a delay T > 0.
    reason : str
        Why the test does not apply (empty when it does).
    verdict : str
        One line for reports.
    rtol : float
        The relative tolerance used for Δk = 0.
    """

    coefficients: tuple[float, ...]
    normalised: bool
    matrix: tuple[tuple[float, ...], ...]
    determinants: tuple[float, ...]
    scales: tuple[float, ...]
    stable: bool | None
    boundary: bool
    applicable: bool
    reason: str
    verdict: str
    rtol: float

    @property
    def order(self) -> int:
        """n, the degree of the characteristic polynomial (0 when not applicable)."""
        return max(len(self.coefficients) - 1, 0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (non-finite numbers become null), with the units."""
        return finite_or_none(
            {
                "criterion": "hurwitz",
                "applicable": self.applicable,
                "reason": self.reason,
                "coefficients_descending": list(self.coefficients),
                "normalised": self.normalised,
                "matrix": [list(row) for row in self.matrix],
                "determinants": list(self.determinants),
                "scales": list(self.scales),
                "stable": self.stable,
                "boundary": self.boundary,
                "verdict": self.verdict,
                "rtol": self.rtol,
                "units": {
                    "coefficients_descending": "a_k multiplies s^(n-k), s in rad/s",
                    "determinants": "Δk is a sum of products of k coefficients",
                    "rtol": "relative change of the coefficients that makes Δk vanish",
                },
            }
        )


def hurwitz(system: object, *, rtol: float = DEFAULT_RTOL) -> HurwitzResult:
    """The Hurwitz criterion, eqs. (3.31)–(3.33) of document 003.

    Parameters
    ----------
    system : sequence of float or DelayedLoop
        Characteristic polynomial coefficients a0 … an in descending powers of s (rad/s), or a
        loop (its polynomial P(s) + Q(s) when T = 0; not applicable when T > 0).
    rtol : float, optional
        A determinant with |Δk| ≤ rtol·Σ_j |a_j·∂Δk/∂a_j| (it vanishes under a relative change
        of the coefficients of at most rtol, to first order) is taken as zero.

    Returns
    -------
    HurwitzResult

    Raises
    ------
    MarginError
        If the coefficients are not a polynomial of degree ≥ 1 with finite values, or ``rtol``
        is not in (0, 1).
    """
    if not (isinstance(rtol, (int, float)) and 0.0 < rtol < 1.0):
        raise MarginError(f"rtol must be a number in (0, 1), got {rtol!r}")
    given, reason = delay_free_polynomial(system)
    if given is None:
        return HurwitzResult(
            (), False, (), (), (), None, False, False, reason, f"not applicable: {reason}", rtol
        )
    normalised = bool(given[0] < 0.0)
    a = -given if normalised else given
    h = hurwitz_matrix(a)
    exact = _exact_minors(a)
    dets = [_to_float(d) for d in exact]
    # The cofactors are computed on b_k = a_k/(a0·ρ^k), ρ the geometric mean of the nonzero root
    # moduli, whose Hurwitz matrix has entries of comparable size (an SVD of the given matrix
    # resolves small cofactors only to about 1e-16 of the largest). Δk and its scale both gain
    # a0^k·ρ^(k(k+1)/2) under that change, which is added back as a logarithm.
    n = a.size - 1
    last = int(np.flatnonzero(a)[-1])
    rho = abs(a[last] / a[0]) ** (1.0 / last) if last > 0 else 1.0
    b = a / (a[0] * rho ** np.arange(n + 1))
    log_scales = [
        ls + k * math.log(a[0]) + 0.5 * k * (k + 1) * math.log(rho)
        for k, ls in enumerate(_log_sensitivity_scales(b, hurwitz_matrix(b)), start=1)
    ]
    zero = [
        d == 0 or _log_abs(d) <= math.log(rtol) + ls
        for d, ls in zip(exact, log_scales, strict=True)
    ]
    negative = [d < 0 and not z for d, z in zip(exact, zero, strict=True)]
    scales = [math.exp(ls) if ls < 709.0 else math.inf for ls in log_scales]
    stable = not any(zero) and not any(negative)
    boundary = (not stable) and not any(negative) and _shifted_passes(a)
    note = " (a0 < 0: tested on -D(s), which has the same roots)" if normalised else ""
    if stable:
        verdict = f"stable: all Hurwitz determinants Δ1…Δ{len(dets)} are positive{note}"
    else:
        bad = next(k for k in range(len(dets)) if zero[k] or negative[k])
        what = "= 0 (within tolerance)" if zero[bad] else f"= {dets[bad]:.6g} < 0"
        if boundary:
            verdict = (
                f"on the stability boundary: Δ{bad + 1} {what}, and no root lies in the open "
                f"right half-plane{note}"
            )
        else:
            verdict = f"unstable: Δ{bad + 1} {what}{note}"
    return HurwitzResult(
        coefficients=tuple(float(c) for c in given),
        normalised=normalised,
        matrix=tuple(tuple(float(x) for x in row) for row in h),
        determinants=tuple(dets),
        scales=tuple(scales),
        stable=stable,
        boundary=boundary,
        applicable=True,
        reason="",
        verdict=verdict,
        rtol=float(rtol),
    )


def _exact_minors(a: np.ndarray) -> list[Fraction]:
    """Δ1 … Δn exactly, in rational arithmetic on the binary values of the coefficients.

    Each leading minor is reduced by Gaussian elimination on :class:`fractions.Fraction`
    entries, so its sign is that of the given floating-point polynomial without rounding.
    """
    n = a.size - 1
    h = [[Fraction(0)] * n for _ in range(n)]
    for i in range(n):
        for j in range(n):
            k = 2 * (j + 1) - (i + 1)
            if 0 <= k <= n:
                h[i][j] = Fraction(float(a[k]))
    return [_exact_det([row[:k] for row in h[:k]]) for k in range(1, n + 1)]


def _to_float(x: Fraction) -> float:
    """The nearest float, ±inf beyond the float range (a determinant of huge coefficients)."""
    try:
        return float(x)
    except OverflowError:
        return math.inf if x > 0 else -math.inf


def _exact_det(m: list[list[Fraction]]) -> Fraction:
    """Determinant of a square Fraction matrix by elimination with row exchanges."""
    m = [row[:] for row in m]
    size = len(m)
    det = Fraction(1)
    for col in range(size):
        pivot = next((r for r in range(col, size) if m[r][col] != 0), None)
        if pivot is None:
            return Fraction(0)
        if pivot != col:
            m[col], m[pivot] = m[pivot], m[col]
            det = -det
        det *= m[col][col]
        for r in range(col + 1, size):
            f = m[r][col] / m[col][col]
            if f:
                m[r] = [x - f * y for x, y in zip(m[r], m[col], strict=True)]
    return det


def _log_sensitivity_scales(a: np.ndarray, h: np.ndarray) -> list[float]:
    """The logarithm of Σ_j |a_j·∂Δk/∂a_j| for each k (−inf when the sum is 0).

    |Δk| ≤ rtol·Σ_j |a_j·∂Δk/∂a_j| means that changing the coefficients by at most rtol
    (relative, to first order) can make Δk vanish. Δk is homogeneous of degree k in the
    coefficients, so the sum is at least k·|Δk| (Euler), and it scales like Δk under s → λs.
    ∂Δk/∂a_j is the sum of the cofactors of the entries of H_k that hold a_j; the cofactors come
    from the adjugate, formed from the singular value decomposition so that it stays accurate
    for a singular H_k (where the tolerance matters), with the products of singular values kept
    as logarithms so that badly scaled coefficients neither overflow nor underflow.
    """
    n = a.size - 1
    index = np.array([[2 * (j + 1) - (i + 1) for j in range(n)] for i in range(n)])
    out = []
    for k in range(1, n + 1):
        log_factor, adj = _scaled_adjugate(h[:k, :k])
        idx = index[:k, :k]
        total = 0.0
        for j in range(n + 1):
            where = idx == j
            if a[j] != 0.0 and np.any(where):
                # ∂Δk/∂H_il is the cofactor C_il = adj_li.
                total += abs(a[j] * float(np.sum(adj.T[where])))
        out.append(log_factor + math.log(total) if total > 0.0 else -math.inf)
    return out


def _scaled_adjugate(m: np.ndarray) -> tuple[float, np.ndarray]:
    """(L, A) with adj(M) = e^L·A, from M = U·diag(σ)·Vᵀ: adj(M) = ±V·diag(Π_{j≠i} σ_j)·Uᵀ."""
    k = m.shape[0]
    if k == 1:
        return 0.0, np.ones((1, 1))
    u, sigma, vt = np.linalg.svd(m)
    with np.errstate(divide="ignore"):
        logs = np.log(sigma)
    products = np.array([np.sum(np.delete(logs, i)) for i in range(k)])
    top = float(np.max(products))
    if not np.isfinite(top):
        return 0.0, np.zeros((k, k))  # rank ≤ k − 2: every cofactor vanishes
    sign = float(np.sign(np.linalg.det(u) * np.linalg.det(vt)))
    return top, sign * (vt.T * np.exp(products - top)) @ u.T


def _log_abs(x: Fraction) -> float:
    """The logarithm of |x| for a nonzero Fraction (from its integers: no overflow)."""
    return math.log(abs(x.numerator)) - math.log(x.denominator)


def _root_scale(a: np.ndarray) -> float:
    """ρ = max_k |a_k/a0|^(1/k) (rad/s): every root has modulus below 2ρ (Fujiwara).

    D = a0·s^n has every root at 0 and ρ = 0; 1 is returned then, as any scale will do.
    """
    n = a.size - 1
    rho = max(abs(a[k] / a[0]) ** (1.0 / k) for k in range(1, n + 1))
    return float(rho) if rho > 0.0 else 1.0


def _shifted_passes(a: np.ndarray) -> bool:
    """Whether D(s + ε) passes the Hurwitz test by the exact signs of its determinants (a0 > 0)."""
    n = a.size - 1
    eps = _SHIFT * _root_scale(a)
    shifted = Polynomial(a[::-1])(Polynomial([eps, 1.0])).coef
    shifted = np.pad(shifted, (0, n + 1 - shifted.size))[::-1]
    return all(d > 0 for d in _exact_minors(shifted))
