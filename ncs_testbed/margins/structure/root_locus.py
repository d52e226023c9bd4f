"""The exact closed-loop root locus of the frame's delayed loop against the gain μ (pure).

Document 001 draws the closed-loop poles for μ from 0 to 100 (Figs. 2, 3, 7, 8, 9 and 13).
Here they are the zeros of Δ(s; μ) = P0(s) + μ Q(s) (:mod:`.characteristic`) in a box of the
upper half plane, −σ_min ≤ Re s, 0 ≤ Im s ≤ ω_max (the lower half is its mirror image: Δ has
real coefficients), on a grid of gains:

- at μ = 0 the roots are the open-loop poles, the roots of P0 (eq. 6, and 0 with integral
  action), computed as a polynomial's;
- from one gain to the next each root is followed by a predictor, ds/dμ = −Q/Δ_s (eq. 20 at
  any μ), and Newton's method on Δ; a step whose Newton correction is not small against the
  predicted move, or that moves the root by more than half its distance to the nearest other
  root, is halved until it is (so that a root does not jump to its neighbour's branch);
- every ``discover_every`` gains (and at the last) the rightmost roots are found afresh by
  Chebyshev collocation of the DDE (:mod:`.spectral`) and Newton-polished; a root in the box that
  no branch holds is a root that came in (from Re s = −∞ for a retarded loop, or across the
  box's edge) and is followed back to the gains before, as long as it stays in the box.

The imaginary-axis crossings are where a branch's real part changes sign between two gains;
each is refined by Newton's method on Re, Im Δ(iη; μ) = 0 in (η, μ), and its direction is the
sign of Re ds/dμ there. A root that touches the axis and returns between two grid gains is not
seen; :func:`~ncs_testbed.margins.structure.gain_margin.gain_margin` lists every crossing
independently of any grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npoly

from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.structure.characteristic import Characteristic, characteristic
from ncs_testbed.margins.structure.layout import LayoutError, StructureLayout
from ncs_testbed.margins.structure.spectral import _eigenvalues

__all__ = ["LocusCrossing", "RootLocus", "root_locus"]

_NEWTON_STEPS = 30
_MAX_HALVINGS = 20
# Two roots closer than this (relative to max(|s|, 1 rad/s)) are one.
_SAME_ROOT = 1e-7


@dataclass(frozen=True)
class LocusCrossing:
    """A branch of the locus on the imaginary axis.

    Attributes
    ----------
    mu : float
        The gain at which the root is at ±iη.
    eta : float
        Its frequency, rad/s (≥ 0; 0 for a real root through the origin).
    direction : int
        +1 into the right half plane as μ grows, −1 out of it, 0 touching (to rounding).
    branch : int
        Column of :attr:`RootLocus.roots` that crosses.
    """

    mu: float
    eta: float
    direction: int
    branch: int

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return {"mu": self.mu, "eta": self.eta, "direction": self.direction, "branch": self.branch}


@dataclass(frozen=True, eq=False)
class RootLocus:
    """Closed-loop roots against the gain, one column per continuously followed branch.

    Attributes
    ----------
    mu : numpy.ndarray
        The gains, ascending, shape (m,).
    roots : numpy.ndarray
        Complex roots (rad/s), shape (m, b): column b is one branch, NaN where that branch is
        outside the box at that gain. Only Im s ≥ 0; the conjugates are the rest
        (:meth:`all_roots`).
    crossings : tuple of LocusCrossing
        Every sign change of a branch's real part between grid gains (μ > 0), refined.
    sigma_min : float
        The box's left edge is Re s = −sigma_min (1/s).
    omega_max : float
        The box's top edge is Im s = omega_max (rad/s).
    """

    mu: np.ndarray
    roots: np.ndarray
    crossings: tuple[LocusCrossing, ...]
    sigma_min: float
    omega_max: float

    def all_roots(self) -> np.ndarray:
        """Both halves: :attr:`roots` followed by the conjugates of the non-real branches."""
        real = np.all(np.isnan(self.roots) | (np.abs(self.roots.imag) <= 0), axis=0)
        return np.concatenate((self.roots, np.conj(self.roots[:, ~real])), axis=1)

    def rhp_count(self, index: int) -> int:
        """Roots in the box with Re s > 0 at gain ``mu[index]`` (a complex pair counts two)."""
        row = self.roots[index]
        right = row[np.isfinite(row) & (row.real > _SAME_ROOT * np.maximum(np.abs(row), 1.0))]
        return int(sum(1 if r.imag <= _SAME_ROOT * max(abs(r), 1.0) else 2 for r in right))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields: real and imaginary parts apart, None where a branch is absent."""
        return finite_or_none(
            {
                "mu": self.mu,
                "roots_real": self.roots.real,
                "roots_imag": self.roots.imag,
                "crossings": [c.as_dict() for c in self.crossings],
                "sigma_min": self.sigma_min,
                "omega_max": self.omega_max,
            }
        )


def root_locus(
    layout: StructureLayout,
    *,
    mu_max: float = 100.0,
    points: int = 201,
    mu: np.ndarray | None = None,
    sigma_min: float | None = None,
    omega_max: float | None = None,
    discover_every: int = 10,
) -> RootLocus:
    """The closed-loop roots in a box against the gain μ (module docstring).

    Parameters
    ----------
    layout : StructureLayout
        The loop (delays fixed).
    mu_max : float
        Largest gain, when ``mu`` is not given (document 001 §6: 100).
    points : int
        Number of equally spaced gains from 0 to ``mu_max``, when ``mu`` is not given.
    mu : array_like, optional
        The gains (≥ 0, strictly increasing) instead.
    sigma_min : float, optional
        Box's left edge −sigma_min (1/s, > 0); by default λ_max/4.
    omega_max : float, optional
        Box's top edge (rad/s, > 0); by default 1.5·λ_max.
    discover_every : int
        Collocation looks for roots entering the box every this many gains (≥ 1).

    Returns
    -------
    RootLocus

    Raises
    ------
    LayoutError
        For a bad grid or box.
    """
    grid = _grid(mu, mu_max, points)
    lam_max = float(layout.frame.modes.frequencies.max())
    sigma = lam_max / 4.0 if sigma_min is None else float(sigma_min)
    omega = 1.5 * lam_max if omega_max is None else float(omega_max)
    for name, v in (("sigma_min", sigma), ("omega_max", omega)):
        if not (math.isfinite(v) and v > 0):
            raise LayoutError(f"{name} must be finite and > 0, got {v!r}")
    if isinstance(discover_every, bool) or not isinstance(discover_every, int):
        raise LayoutError(f"discover_every must be an integer >= 1, got {discover_every!r}")
    if discover_every < 1:
        raise LayoutError(f"discover_every must be an integer >= 1, got {discover_every!r}")
    char = characteristic(layout)
    delta = _Delta(char)
    # Followed a little beyond the box, so that a root on its edge is not lost and found again.
    box = _Box(-1.2 * sigma - 1.0, 1.1 * omega + 1.0)
    m = grid.size
    columns: list[np.ndarray] = []

    def start(i: int, values: np.ndarray) -> None:
        for r in values:
            col = np.full(m, complex(math.nan, math.nan))
            col[i] = r
            columns.append(col)

    if grid[0] == 0:
        start(0, _upper(npoly.polyroots(char.p0), box))
    else:
        start(0, _discover(layout, delta, grid[0], box))
    for i in range(m - 1):
        live = [b for b, col in enumerate(columns) if np.isfinite(col[i])]
        if live:
            current = np.array([columns[b][i] for b in live])
            moved = _advance(delta, current, grid[i], grid[i + 1], box)
            for b, r in zip(live, moved, strict=True):
                columns[b][i + 1] = r
        _drop_duplicates(columns, i + 1)
        if (i + 1) % discover_every == 0 or i + 1 == m - 1:
            held = np.array([c[i + 1] for c in columns if np.isfinite(c[i + 1])])
            for r in _discover(layout, delta, grid[i + 1], box):
                if held.size and np.min(np.abs(held - r)) <= _SAME_ROOT * max(abs(r), 1.0):
                    continue
                start(i + 1, np.array([r]))
                _follow_back(delta, columns, len(columns) - 1, i + 1, grid, box)
    roots = np.array(columns).T if columns else np.zeros((m, 0), dtype=complex)
    inside = (roots.real >= -sigma) & (roots.imag <= omega)
    roots = np.where(inside, roots, complex(math.nan, math.nan))
    keep = np.any(np.isfinite(roots), axis=0)
    roots = roots[:, keep]
    crossings = _crossings(char, grid, roots)
    return RootLocus(grid, roots, crossings, sigma, omega)


@dataclass(frozen=True)
class _Box:
    """Re s ≥ left and 0 ≤ Im s ≤ top (rad/s): where branches are followed."""

    left: float
    top: float

    def holds(self, s: np.ndarray) -> np.ndarray:
        return np.isfinite(s) & (s.real >= self.left) & (s.imag <= self.top)


def _grid(mu: np.ndarray | None, mu_max: float, points: int) -> np.ndarray:
    if mu is None:
        if not (math.isfinite(mu_max) and mu_max > 0):
            raise LayoutError(f"mu_max must be finite and > 0, got {mu_max!r}")
        if isinstance(points, bool) or not isinstance(points, int) or points < 2:
            raise LayoutError(f"points must be an integer >= 2, got {points!r}")
        return np.linspace(0.0, float(mu_max), points)
    grid = np.asarray(mu, dtype=float).ravel()
    if grid.size < 2 or not np.all(np.isfinite(grid)) or grid[0] < 0:
        raise LayoutError("mu must hold at least two finite gains >= 0")
    if np.any(np.diff(grid) <= 0):
        raise LayoutError("mu must be strictly increasing")
    return grid


def _upper(s: np.ndarray, box: _Box) -> np.ndarray:
    """Roots with Im s ≥ 0 (conjugates folded up), distinct, inside ``box``."""
    s = np.where(s.imag < 0, np.conj(s), s)
    out: list[complex] = []
    for r in s[box.holds(s)]:
        if all(abs(r - k) > _SAME_ROOT * max(abs(r), 1.0) for k in out):
            out.append(complex(r))
    return np.array(out, dtype=complex)


class _Delta:
    """Δ(s; μ), ∂Δ/∂s and Q(s) together, from precomputed coefficients (descending order)."""

    def __init__(self, char: Characteristic) -> None:
        self.char = char
        self.p0 = char.p0[::-1]
        self.dp0 = npoly.polyder(char.p0)[::-1]
        self.pk = [c[::-1] for c in char.pk]
        self.dpk = [npoly.polyder(c)[::-1] for c in char.pk]

    def __call__(self, s: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = np.zeros_like(s)
        dq = np.zeros_like(s)
        for a, t, c, dc in zip(self.char.weights, self.char.delays, self.pk, self.dpk, strict=True):
            e = a * np.exp(-s * t)
            v = np.polyval(c, s)
            q = q + e * v
            dq = dq + e * (np.polyval(dc, s) - t * v)
        return np.polyval(self.p0, s) + mu * q, np.polyval(self.dp0, s) + mu * dq, q


def _newton(delta: _Delta, s: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Newton's method on Δ(·; μ) from every start in s at once: (roots, converged)."""
    s = np.array(s, dtype=complex)
    done = np.zeros(s.shape, dtype=bool)
    for _ in range(_NEWTON_STEPS):
        idx = np.flatnonzero(~done)
        if idx.size == 0:
            break
        x = s[idx]
        f, df, _ = delta(x, mu)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = f / df
        bad = ~np.isfinite(step)
        s[idx] = np.where(bad, complex(math.nan, math.nan), x - step)
        small = np.abs(step) <= 1e-13 * np.maximum(np.abs(x), 1.0)
        done[idx[small | bad]] = True
    return s, done & np.isfinite(s)


def _rate(delta: _Delta, s: np.ndarray, mu: float) -> np.ndarray:
    """ds/dμ = −Q(s)/Δ_s(s; μ) along a branch."""
    _, df, q = delta(s, mu)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -q / df


def _step(
    delta: _Delta, s: np.ndarray, mu0: float, mu1: float, spacing: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Predictor and Newton corrector from μ0 to μ1: (roots folded to Im ≥ 0, trusted)."""
    pred = s + (mu1 - mu0) * _rate(delta, s, mu0)
    new, ok = _newton(delta, pred, mu1)
    new = np.where(new.imag < 0, np.conj(new), new)
    return new, ok & _trusted(s, pred, new, spacing)


def _advance(delta: _Delta, s: np.ndarray, mu0: float, mu1: float, box: _Box) -> np.ndarray:
    """The roots at μ1 continuing ``s`` at μ0 (NaN for a branch that left the box or was lost)."""
    spacing = _spacing(s)
    out, good = _step(delta, s, mu0, mu1, spacing)
    out = np.where(good, out, complex(math.nan, math.nan))
    for i in np.flatnonzero(~good):
        out[i] = _advance_one(delta, complex(s[i]), mu0, mu1, float(spacing[i]))
    return np.where(box.holds(out) & (out.imag >= 0), out, complex(math.nan, math.nan))


def _advance_one(delta: _Delta, s: complex, mu0: float, mu1: float, spacing: float) -> complex:
    """One branch from μ0 to μ1 in steps halved on failure (NaN when even small ones fail)."""
    smallest = abs(mu1 - mu0) * 2.0**-_MAX_HALVINGS
    h = 0.5 * (mu1 - mu0)
    mu, x = mu0, np.array([s])
    while mu != mu1:
        if abs(h) < smallest:
            return complex(math.nan, math.nan)
        nxt = mu1 if abs(mu1 - mu) <= abs(h) else mu + h
        new, ok = _step(delta, x, mu, nxt, np.array([spacing]))
        if ok[0]:
            mu, x = nxt, new
            h *= 2.0
        else:
            h *= 0.5
    return complex(x[0])


def _spacing(s: np.ndarray) -> np.ndarray:
    """Each root's distance to the nearest other root of the set or its conjugates."""
    if s.size == 0:
        return np.zeros(0)
    pool = np.concatenate((s, np.conj(s)))
    d = np.abs(s[:, None] - pool[None, :])
    d[np.arange(s.size), np.arange(s.size)] = np.inf
    own = np.abs(s.imag) > 0
    d[np.arange(s.size)[~own], s.size + np.arange(s.size)[~own]] = np.inf  # real: its own mirror
    return d.min(axis=1)


def _trusted(s: np.ndarray, pred: np.ndarray, new: np.ndarray, spacing: np.ndarray) -> np.ndarray:
    """A step stays on its branch: small Newton correction, a move well inside the spacing."""
    scale = np.maximum(np.abs(s), 1.0)
    correction = np.abs(new - pred)
    predicted = np.abs(pred - s)
    small = (correction <= 0.3 * predicted + 1e-9 * scale) | (correction <= 1e-9 * scale)
    return small & (np.abs(new - s) <= 0.5 * spacing)


def _drop_duplicates(columns: list[np.ndarray], i: int) -> None:
    """Two branches that reached the same root: the later one ends (collocation refinds it)."""
    seen: list[complex] = []
    for col in columns:
        r = col[i]
        if not np.isfinite(r):
            continue
        if any(abs(r - k) <= _SAME_ROOT * max(abs(r), 1.0) for k in seen):
            col[i:] = complex(math.nan, math.nan)
        else:
            seen.append(complex(r))


def _discover(layout: StructureLayout, delta: _Delta, mu: float, box: _Box) -> np.ndarray:
    """Every root in ``box`` at gain μ, from collocation, Newton-polished on Δ."""
    tmax = float(delta.char.delays.max())
    reach = math.hypot(box.left, box.top)
    nodes = 12 + math.ceil(1.5 * reach * tmax) if tmax > 0 else None
    raw = _eigenvalues(layout, float(mu), nodes)
    near = raw[(raw.real >= 1.5 * box.left) & (np.abs(raw.imag) <= 1.5 * box.top)]
    polished, ok = _newton(delta, near, float(mu))
    return _upper(polished[ok], box)


def _follow_back(
    delta: _Delta, columns: list[np.ndarray], b: int, i: int, grid: np.ndarray, box: _Box
) -> None:
    """Extend branch b from gain index i to earlier gains while it stays in the box."""
    col = columns[b]
    for k in range(i - 1, -1, -1):
        prev = _advance(delta, np.array([col[k + 1]]), grid[k + 1], grid[k], box)[0]
        if not np.isfinite(prev):
            break
        others = np.array([c[k] for c in columns if c is not col and np.isfinite(c[k])])
        if others.size and np.min(np.abs(others - prev)) <= _SAME_ROOT * max(abs(prev), 1.0):
            break  # another branch holds it there
        col[k] = prev


def _crossings(
    char: Characteristic, grid: np.ndarray, roots: np.ndarray
) -> tuple[LocusCrossing, ...]:
    """Sign changes of each branch's real part between grid gains, refined by Newton."""
    out: list[LocusCrossing] = []
    for b in range(roots.shape[1]):
        col = roots[:, b]
        for i in range(grid.size - 1):
            r0, r1 = col[i], col[i + 1]
            if grid[i] == 0 or not (np.isfinite(r0) and np.isfinite(r1)):
                continue
            if (r0.real < 0) == (r1.real < 0):
                continue
            f = r0.real / (r0.real - r1.real)
            eta0 = max((r0 + f * (r1 - r0)).imag, 0.0)
            mu0 = grid[i] + f * (grid[i + 1] - grid[i])
            sol = _axis_newton(char, eta0, mu0)
            if sol is None:
                continue
            eta, mu = sol
            dmu = grid[i + 1] - grid[i]
            if not grid[i] - dmu <= mu <= grid[i + 1] + dmu:
                continue
            rate = complex(_rate(_Delta(char), np.array([1j * eta]), mu)[0])
            d = 0 if abs(rate.real) <= 1e-9 * abs(rate) else (1 if rate.real > 0 else -1)
            out.append(LocusCrossing(float(mu), float(abs(eta)), d, b))
    out.sort(key=lambda c: (c.mu, c.eta))
    return tuple(out)


def _axis_newton(char: Characteristic, eta: float, mu: float) -> tuple[float, float] | None:
    """Newton's method on Re, Im Δ(iη; μ) = 0 in the real unknowns (η, μ)."""
    for _ in range(50):
        s = 1j * eta
        f = complex(char(s, mu))
        d_eta = 1j * complex(char.ds(s, mu))  # ∂Δ/∂η = i ∂Δ/∂s
        d_mu = complex(char.q_at(s))
        det = d_eta.real * d_mu.imag - d_mu.real * d_eta.imag
        if det == 0 or not math.isfinite(det):
            return None
        step_eta = (-f.real * d_mu.imag + f.imag * d_mu.real) / det
        step_mu = (-f.imag * d_eta.real + f.real * d_eta.imag) / det
        eta, mu = eta + step_eta, mu + step_mu
        if not (math.isfinite(eta) and math.isfinite(mu)):
            return None
        if abs(step_eta) <= 1e-13 * max(abs(eta), 1.0) and abs(step_mu) <= 1e-13 * max(mu, 1.0):
            return float(eta), float(mu)
    return None
