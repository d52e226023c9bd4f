"""Unit-circle crossings of the sampled loop's characteristic equation: the fast τ*_h method.

The loop, its matrix M(τ) and its timing contract are those of
:mod:`ncs_testbed.margins.sampled.model`.

Characteristic equation and the crossing method
-----------------------------------------------
With n = d + 1 and K(z) = D_c + C_c·B_c/(z − A_c) the controller's pulse transfer function,
det(zI − M) = χ(z) = z^n·P(z) + Q_f(z), where P(z) = (z − 1)·det(zI − Φ) and
Q_f(z) = (D_c·(z − 1) + C_c·B_c)·c·adj(zI − Φ)·(Γ0·z + Γ1), c = [1, 0] (both of degree 3; without
the integrator, P = det(zI − Φ) and Q_f = Kp·c·adj(zI − Φ)·(Γ0·z + Γ1)). ρ = 1 exactly when a root
is on the unit circle, z = e^{jϑ}:

* |P(e^{jϑ})| = |Q_f(e^{jϑ})|: this depends on f but not on d. Under the bilinear map
  z = (1 + s·h/2)/(1 − s·h/2) the unit circle becomes s = jν, ν = (2/h)·tan(ϑ/2), and the
  condition becomes W_f(ν²) = |P̂(jν)|² − |Q̂_f(jν)|² = 0 with W_f a cubic in ν², as in the
  continuous direct method. P̂ and Q̂_f are built from quantities computed without cancellation
  (det(I − Φ) = det(A)·det(∫_0^h e^{As} ds), 1 − det Φ = −expm1(tr(A)·h), ...), so they tend to
  the continuous P(s) and Q(s) as h → 0 and stay well conditioned at any h (the coefficients of
  P in powers of z tend to those of (z − 1)³ and would lose every digit).
* n·ϑ ≡ ψ_f(ϑ) (mod 2π), ψ_f = arg(−Q_f/P): the phase condition, where the integer n enters.

For each crossing branch ϑ(f), φ_r(f) = (ψ_f + 2πr)/ϑ is a "virtual delay" in samples, and a
root is on the unit circle at τ = (n − 1 + f)·h exactly when φ_r(f) = n. Since Q_1 = Q_0/z,
φ_r(1) = φ_r(0) − 1: over each segment φ sweeps one unit, so each branch typically gives one
crossing per r, and only the first r that gives φ >= 1 matters for the margin. Real roots through
z = −1 satisfy (−1)^n·P(−1) + Q_f(−1) = 0 and are found separately (z = 1 is never a root:
Q_f(1) ≠ 0 = P(1) with an integrator, and 1 + Kp·G(0) > 0 without).

Resolution. The branches are evaluated on a grid of f with 8 cells, or 2·|λ|·h cells when the
plant's fastest mode λ changes a lot within one period (Γ0 and Γ1 contain e^{A(1−f)h}), up to
4096. A cell is bisected (up to 16 times, 40 where the number of branches changes) until each
branch that may hold the first crossing is within 0.05 samples of its chord; the parabola
through each leaf cell's three points then bounds φ, so that a shallow dip through an integer
(a window of instability narrower than a cell) is refined too, by brentq from the first sign
change. A window narrower than this resolves, or a tangential touch of the unit circle, can be
missed. The crossing method was compared with the scan on about 23 000 random motors, gains,
integrators and periods (h from τ*/25 to 3·τ*, |λ|·h <= 20): they agree to 1e-6 relative (mostly
1e-12) except in three cases, all failures of the scan: two nearly degenerate loops
(ρ(0) = 1 − 1e-9), where the crossing result matches the O(h²) asymptotics below and the scan's
does not, and one window of instability narrower than the scan's step.

Cost. A few ms whatever h and d (the work does not grow with d), whereas one eigenvalue
computation of M costs 0.5 ms at d = 47 and 60 ms at d = 400 (the cost of each step of the
scan of :mod:`ncs_testbed.margins.sampled.scan`, the reference this method is tested against).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numpy.polynomial import polynomial as npoly

from dc_motor_sim.model import DCMotorParams
from ncs_testbed.margins.sampled.model import _Controller, _hold, _plant

__all__: list[str] = []

_EPS = np.finfo(float).eps

_TWO_PI = 2.0 * math.pi
# Coarse grid of the fraction f for the crossing method. Each branch's φ sweeps one unit over
# [0, 1], so 8 cells keep each cell's sweep near 1/8; cells where the number of branches changes,
# or a branch moves a lot, are bisected further.
_F_CELLS = 8
_F_CELLS_MAX = 4096
_MAX_DEPTH_SMOOTH = 16
_MAX_DEPTH_COUNT = 40
# Largest deviation of φ from its chord over a cell (samples) for the cell to count as linear.
_LINEAR_TOL = 0.05
# Samples of the branch inside a candidate cell before brentq (to start at the first root).
_REFINE_SAMPLES = 4
# A root x = ν² of W counts as real when |Im x| is below this fraction of |x|. Simple real roots
# of a well-conditioned cubic come out with an imaginary part of zero or a few ulps.
_REAL_TOL = 1e-9
_NEWTON_STEPS = 3
# Roots x = ν² of W below this fraction of the largest are the DC point (see _compute_points):
# ν below 1e-6 of the fastest unit-circle frequency.
_ZERO_ROOT = 1e-12
# Branch indices r scanned per block, and the largest r searched (when a branch never passes an
# integer below it, the delay margin is beyond about _R_LIMIT oscillation periods: inf).
_R_CHUNK = 64
_R_LIMIT = 100_000


# ---------------------------------------------------------------- crossing method


def _abs2_in_x(p: np.ndarray) -> np.ndarray:
    """|p(jν)|² as a polynomial in x = ν², ascending (p real, ascending in s)."""
    mirror = p * (-1.0) ** np.arange(p.size)
    pp = np.convolve(p, mirror)[::2]  # even powers s^{2k} = (−x)^k
    return pp * (-1.0) ** np.arange(pp.size)


class _Crossings:
    """Unit-circle crossings of χ(z) = z^n·P(z) + Q_f(z) for one loop (module docstring)."""

    def __init__(self, motor: DCMotorParams, ctrl: _Controller) -> None:
        self.motor = motor
        self.ctrl = ctrl
        self.h = ctrl.h
        plant = _plant(motor, ctrl.h)
        self.phi = plant.phi
        h = ctrl.h
        if ctrl.has_state:
            # (z − 1)·(1 − sh/2)/h = s; the controller numerator D(z − 1) + C·B becomes
            # h·(D·s + Ki·(1 − sh/2)) with C·B = Ki·h.
            self.p_hat = np.concatenate(([0.0], plant.p_quad))
            cb = ctrl.c * ctrl.b
            self.k_hat = np.array([cb / h, ctrl.d - cb / 2.0])
            self.p_m1 = -2.0 * plant.p_minus_one  # P(−1) = (−2)·det(−I − Φ)
            self.k_m1 = -2.0 * ctrl.d + cb  # D·(−1 − 1) + C·B
        else:
            self.p_hat = plant.p_quad.copy()
            self.k_hat = np.array([ctrl.d])
            self.p_m1 = plant.p_minus_one
            self.k_m1 = ctrl.d
        self.w_p = _abs2_in_x(self.p_hat)
        self._points: dict[float, np.ndarray] = {}
        # |λ|·h of the fastest plant mode: how much Γ0, Γ1 change with f (see _f_grid).
        self.stiffness = float(np.max(np.abs(np.linalg.eigvals(motor.state_space().A)))) * h

    def _n_coefficients(self, f: float) -> tuple[float, float, float]:
        """N(z) = c·adj(zI − Φ)·(Γ0·z + Γ1) = a·z² + b·z + c, for fraction f."""
        _, g0, g1 = _hold(self.motor, self.h, f)
        (p00, p01), (_, p11) = self.phi
        del p00
        return (
            float(g0[0]),
            float(g1[0] - p11 * g0[0] + p01 * g0[1]),
            float(-p11 * g1[0] + p01 * g1[1]),
        )

    def q_hat(self, f: float) -> np.ndarray:
        """Q_f under the bilinear map, scaled like p_hat, ascending in s."""
        a, b, c = self._n_coefficients(f)
        h = self.h
        # N(z)·(1 − sh/2)²/h² with z·(1 − sh/2) = 1 + sh/2.
        n_hat = np.array([(a + b + c) / (h * h), (a - c) / h, (a - b + c) / 4.0])
        return np.convolve(self.k_hat, n_hat)

    def points(self, f: float) -> np.ndarray:
        """(ϑ, ψ) of every unit-circle point of |P| = |Q_f|, ascending ϑ in (0, π); shape (k, 2)."""
        cached = self._points.get(f)
        if cached is None:
            cached = self._points[f] = self._compute_points(f)
        return cached

    def _compute_points(self, f: float) -> np.ndarray:
        q = self.q_hat(f)
        w = self.w_p.copy()
        wq = _abs2_in_x(q)
        w[: wq.size] -= wq
        w = np.trim_zeros(w, "b")
        if w.size < 2:
            return np.empty((0, 2))
        roots = npoly.polyroots(w)
        # A root at x = 0 is the point z = 1, where z^{-n} = 1 for every delay: no crossing can
        # happen there. When |P| = |Q| at DC (a loop gain of exactly 1) W has that root, and
        # rounding puts it just above or below 0 from one f to the next: counted, it makes the
        # number of branches flicker and the bisection below explode.
        floor = _ZERO_ROOT * float(np.max(np.abs(roots)))
        real = (np.abs(roots.imag) <= _REAL_TOL * np.abs(roots)) & (roots.real > floor)
        if not real.any():
            return np.empty((0, 2))
        # The eigenvalue solver gives each root to about eps times the largest one; Newton on
        # W itself makes a small root (a slow mode) accurate to its own size as well. (Scalar
        # Horner: the polynomials have at most 4 coefficients.)
        wc = w[::-1].tolist()
        dc = [c * k for c, k in zip(wc[:-1], range(len(wc) - 1, 0, -1), strict=True)]
        out = []
        pc = self.p_hat[::-1].tolist()
        qc = q[::-1].tolist()
        h = self.h
        for x in sorted(roots.real[real].tolist()):
            for _ in range(_NEWTON_STEPS):
                value = slope = 0.0
                for c in wc:
                    value = value * x + c
                for c in dc:
                    slope = slope * x + c
                if slope == 0.0:
                    break
                step = value / slope
                if not abs(step) < 0.1 * x:
                    break
                x -= step
            nu = math.sqrt(x)
            s_ = 1j * nu
            pv = qv = 0j
            for c in pc:
                pv = pv * s_ + c
            for c in qc:
                qv = qv * s_ + c
            ratio = -qv / pv
            out.append(
                (2.0 * math.atan(nu * h / 2.0), math.atan2(ratio.imag, ratio.real) % _TWO_PI)
            )
        return np.array(out)

    def minus_one_ratio(self, f: float) -> float:
        """Q_f(−1)/P(−1): z = −1 is a root iff this is −(−1)^n."""
        a, b, c = self._n_coefficients(f)
        return self.k_m1 * (a - b + c) / self.p_m1


@dataclass(frozen=True)
class _Cell:
    """One branch over a leaf cell [fa, fb]: (ϑ, ψ) at fa, the midpoint and fb, ψ continuous."""

    fa: float
    fb: float
    theta: tuple[float, float, float]
    psi: tuple[float, float, float]

    def interpolate(self, f: float) -> tuple[float, float]:
        """(ϑ, ψ) at f by the parabola through the three points."""
        t = (f - self.fa) / (self.fb - self.fa) if self.fb > self.fa else 0.0
        return _parabola(self.theta, t), _parabola(self.psi, t)


@dataclass(frozen=True)
class _Candidate:
    """A cell in which branch φ_r may pass the integer n (τ/h in [n − 1 + fa, n − 1 + fb])."""

    n: int
    r: int
    cell: _Cell

    @property
    def lower(self) -> float:
        """Lower bound of τ/h in this cell."""
        return self.n - 1 + self.cell.fa


def _wrap(x: float) -> float:
    """Reduce the angle x (rad) to (−π, π]."""
    return x - _TWO_PI * math.floor((x + math.pi) / _TWO_PI)


def _parabola(y: tuple[float, float, float], t: float) -> float:
    """The parabola through (0, y0), (1/2, y1), (1, y2), at t."""
    c1 = -3.0 * y[0] + 4.0 * y[1] - y[2]
    c2 = 2.0 * y[0] - 4.0 * y[1] + 2.0 * y[2]
    return y[0] + t * (c1 + t * c2)


def _parabola_range(
    ya: np.ndarray, ym: np.ndarray, yb: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(min, max, bow) over t in [0, 1] of the parabolas through (0, ya), (1/2, ym), (1, yb).

    The bow is ym − (ya + yb)/2, the parabola's departure from its chord at the midpoint.
    """
    c1 = -3.0 * ya + 4.0 * ym - yb
    c2 = 2.0 * ya - 4.0 * ym + 2.0 * yb
    with np.errstate(divide="ignore", invalid="ignore"):
        tv = np.where(c2 != 0.0, -c1 / (2.0 * c2), -1.0)
    inside = (tv > 0.0) & (tv < 1.0)
    yv = np.where(inside, ya + tv * (c1 + tv * c2), ya)
    lo = np.minimum(np.minimum(ya, yb), yv)
    hi = np.maximum(np.maximum(ya, yb), yv)
    return lo, hi, ym - 0.5 * (ya + yb)


def _phi_range(
    pa: np.ndarray,
    pm: np.ndarray,
    pb: np.ndarray,
    ta: np.ndarray,
    tm: np.ndarray,
    tb: np.ndarray,
    r: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of φ_r over each cell from its parabola through the three points.

    The range is widened by half the parabola's bow (plus 0.02 samples) to allow for the model's
    error, so that a shallow dip of φ through an integer between the points is not missed; a
    false alarm only costs one refinement that finds no root.

    The parabola says nothing where a branch's ϑ changes by a large factor over the cell (a
    branch matched across its birth or death, :func:`_match`): its bow, and so the widened
    range, then grows with r faster than φ does, and every r would look like a passage of n = 1
    (and be refined). φ is also bounded below by ϑ alone: ϑ < ϑ_max (π, or the ϑ parabola's
    maximum if that is larger), and :func:`_refine` takes ψ within π of its parabola, so
    φ_r >= (ψ_min − π + 2πr)/ϑ_max whenever the numerator is positive. That bound grows like
    2r and ends the scan over r for such a cell too.
    """
    ya = (pa + _TWO_PI * r) / ta
    ym = (pm + _TWO_PI * r) / tm
    yb = (pb + _TWO_PI * r) / tb
    lo, hi, bow = _parabola_range(ya, ym, yb)
    margin = 0.02 + 0.5 * np.abs(bow)
    psi_min = _parabola_range(pa, pm, pb)[0] - math.pi
    theta_max = np.maximum(math.pi, _parabola_range(ta, tm, tb)[1])
    numerator = psi_min + _TWO_PI * r
    floor = np.where(numerator > 0.0, numerator / theta_max, -np.inf)
    return np.maximum(lo - margin, floor), hi + margin


def _passages(cells: list[_Cell], n_cap: float) -> list[_Candidate]:
    """Every (cell, r, n) where φ_r = (ψ + 2πr)/ϑ may pass an integer n >= 1 that may be first.

    The branch index r is scanned in blocks for all cells at once; φ_r grows by 2π/ϑ >= 2 per
    step of r, so the scan stops as soon as every cell's φ is beyond the smallest n found.
    """
    if not cells:
        return []
    th = np.array([c.theta for c in cells])
    ps = np.array([c.psi for c in cells])
    ta, tm, tb = (th[:, k, None] for k in range(3))
    pa, pm, pb = (ps[:, k, None] for k in range(3))
    out: list[_Candidate] = []
    best = n_cap
    r0 = -1  # ψ may have been unwrapped above 2π, so r = −1 can still give φ > 0
    while r0 <= _R_LIMIT:
        r = np.arange(r0, r0 + _R_CHUNK, dtype=float)[None, :]
        lo, hi = _phi_range(pa, pm, pb, ta, tm, tb, r)
        n = np.maximum(1.0, np.ceil(lo))
        hit = (n <= hi) & (n <= best)
        for i, j in zip(*np.nonzero(hit), strict=True):
            out.append(_Candidate(int(n[i, j]), int(r[0, j]), cells[i]))
        if out:
            # A candidate may turn out empty, so keep those up to one beyond the smallest n.
            best = min(best, min(c.n for c in out) + 1)
        if np.all(lo[:, -1] > best):
            break
        r0 += _R_CHUNK
    return [c for c in out if c.n <= best]


def _f_grid(cx: _Crossings) -> np.ndarray:
    """Base grid of f: 8 cells, or more when the plant moves a lot within one period.

    Γ0 and Γ1 contain e^{A(1−f)h}, so they vary in f on the scale 1/(|λ|·h) of the plant's
    fastest mode λ. Two cells per unit of |λ|·h resolve that (up to 4096 cells, where h is
    hundreds of plant time constants and the sampled loop is an extreme case anyway).
    """
    cells = int(min(_F_CELLS_MAX, max(_F_CELLS, math.ceil(2.0 * cx.stiffness))))
    return np.linspace(0.0, 1.0, cells + 1)


def _first_phi(p: np.ndarray) -> np.ndarray:
    """φ_r = (ψ + 2πr)/ϑ of each branch for the first r that gives φ >= 1."""
    r = np.maximum(-1.0, np.ceil((p[:, 0] - p[:, 1]) / _TWO_PI))
    return (p[:, 1] + _TWO_PI * r) / p[:, 0]


def _n_hint(pts: list[np.ndarray]) -> float:
    """An n by which the first crossing has surely happened, from the base grid (or inf).

    A branch that exists over all of [0, 1] sweeps its φ down by one unit over the segment, so it
    passes an integer n <= max_f φ_{r*}(f) + 1. Branches whose φ stays beyond the smallest such
    bound cannot hold the first crossing, and need no refinement.
    """
    counts = {len(p) for p in pts}
    if len(counts) != 1 or 0 in counts:
        return math.inf
    phi = np.array([_first_phi(p) for p in pts])  # (grid points, branches), ascending ϑ
    return float(np.min(np.max(phi, axis=0))) + 1.0


def _smooth(a: np.ndarray, m: np.ndarray, b: np.ndarray, n_hint: float) -> bool:
    """Whether one branch is nearly linear over a cell: ends a, b and midpoint m, each (ϑ, ψ)."""
    psi_m = a[1] + _wrap(m[1] - a[1])
    psi_b = psi_m + _wrap(b[1] - psi_m)
    if abs(psi_m - a[1]) > math.pi / 2 or abs(psi_b - psi_m) > math.pi / 2:
        return False
    if abs(b[0] - a[0]) > 0.25 * max(a[0], b[0]):
        return False
    # φ_r of the first r that reaches φ >= 1 must be close to its chord (0.05 samples), so that
    # the parabola through the three points models it well (see _phi_range).
    r = max(-1, math.ceil((m[0] - psi_m) / _TWO_PI))
    phi_a = (a[1] + _TWO_PI * r) / a[0]
    phi_m = (psi_m + _TWO_PI * r) / m[0]
    phi_b = (psi_b + _TWO_PI * r) / b[0]
    if min(phi_a, phi_m, phi_b) > n_hint + 1.0:
        return True  # beyond the first crossing: its shape does not matter
    return abs(phi_m - 0.5 * (phi_a + phi_b)) <= _LINEAR_TOL


def _match(pa: np.ndarray, pb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pair the branches at two ends of a cell; an end with more keeps the nearest ones."""
    if len(pa) == len(pb):
        return pa, pb
    # A branch is born or dies inside a cell narrower than 2^-40: it is matched to the nearest
    # one that survives, and the unmatched end is dropped.
    short, long_ = (pa, pb) if len(pa) < len(pb) else (pb, pa)
    long_ = long_[[int(np.argmin(np.abs(long_[:, 0] - p[0]))) for p in short]]
    return (short, long_) if short is pa else (long_, short)


def _cell(fa: float, fb: float, a: np.ndarray, m: np.ndarray | None, b: np.ndarray) -> _Cell:
    """A leaf cell of one branch, ψ unwrapped along it (m None: no matched midpoint, linear)."""
    if m is None:
        m = 0.5 * (a + b)
        m[1] = a[1] + 0.5 * _wrap(b[1] - a[1])
    psi_m = a[1] + _wrap(m[1] - a[1])
    psi_b = psi_m + _wrap(b[1] - psi_m)
    return _Cell(fa, fb, (float(a[0]), float(m[0]), float(b[0])), (float(a[1]), psi_m, psi_b))


def _complex_candidates(cx: _Crossings, n_cap: float) -> list[_Candidate]:
    """Grid f, bisect where branches change or bend, and list each branch's integer passages."""
    fs = _f_grid(cx)
    pts = [cx.points(float(f)) for f in fs]
    n_hint = _n_hint(pts)
    stack = [(float(fs[j]), pts[j], float(fs[j + 1]), pts[j + 1], 0) for j in range(fs.size - 1)]
    cells: list[_Cell] = []
    while stack:
        fa, pa, fb, pb, depth = stack.pop()
        fm = 0.5 * (fa + fb)
        pm = cx.points(fm)
        same = len(pa) == len(pm) == len(pb)
        smooth = same and all(_smooth(a, m, b, n_hint) for a, m, b in zip(pa, pm, pb, strict=True))
        if not smooth and depth < (_MAX_DEPTH_SMOOTH if same else _MAX_DEPTH_COUNT):
            stack.append((fa, pa, fm, pm, depth + 1))
            stack.append((fm, pm, fb, pb, depth + 1))
            continue
        if same:
            cells.extend(_cell(fa, fb, a, m, b) for a, m, b in zip(pa, pm, pb, strict=True))
        else:
            cells.extend(_cell(fa, fb, a, None, b) for a, b in zip(*_match(pa, pb), strict=True))
    return _passages(cells, min(n_cap, n_hint + 1.0))


def _refine(cx: _Crossings, c: _Candidate) -> tuple[float, float] | None:
    """The first root of φ_r(f) = n in the cell, by brentq: (τ (s), ϑ (rad)), or None."""
    cell = c.cell

    def branch(f: float) -> tuple[float, float]:
        theta_i, psi_i = cell.interpolate(f)
        pts = cx.points(f)
        if len(pts) == 0:  # the branch vanished inside the cell (see _match)
            return theta_i, psi_i
        k = int(np.argmin(np.abs(pts[:, 0] - theta_i)))
        return float(pts[k, 0]), psi_i + _wrap(float(pts[k, 1]) - psi_i)

    def g(f: float) -> float:
        theta, psi = branch(f)
        return (psi + _TWO_PI * c.r) / theta - c.n

    fs = list(np.linspace(cell.fa, cell.fb, _REFINE_SAMPLES + 1))
    gs = [g(float(f)) for f in fs]
    # If the end values are on the same side of n, look for a dip through n at the extremum.
    if gs[0] * gs[-1] > 0.0 and all(x * gs[0] > 0.0 for x in gs):
        sign = 1.0 if gs[0] > 0.0 else -1.0
        ext = scipy.optimize.minimize_scalar(
            lambda f: sign * g(f),
            bounds=(cell.fa, cell.fb),
            method="bounded",
            options={"xatol": 1e-12 * max(1.0, cell.fb)},
        )
        if sign * ext.fun >= 0.0:
            return None  # φ stays on one side of n: a false alarm of _phi_range
        k = int(np.searchsorted(fs, ext.x))
        fs.insert(k, float(ext.x))
        gs.insert(k, float(ext.fun) * sign)
    for j in range(len(fs) - 1):
        if gs[j] == 0.0:
            f_root = float(fs[j])
            break
        if gs[j] * gs[j + 1] < 0.0:
            f_root = scipy.optimize.brentq(
                g, fs[j], fs[j + 1], xtol=1e-15, rtol=4.0 * _EPS, maxiter=200
            )
            break
    else:
        if gs[-1] != 0.0:
            return None
        f_root = float(fs[-1])
    theta, _ = branch(f_root)
    return (c.n - 1 + f_root) * cx.h, theta


def _minus_one_crossings(cx: _Crossings, n_cap: float) -> list[tuple[float, float]]:
    """Real roots through z = −1: Q_f(−1)/P(−1) = ∓1, at the first n of the right parity."""
    fs = _f_grid(cx)
    fs = np.linspace(0.0, 1.0, 2 * (fs.size - 1) + 1)
    s = np.array([cx.minus_one_ratio(float(f)) for f in fs])
    out = []
    for target, n in ((1.0, 1), (-1.0, 2)):  # s = 1 needs n odd, s = −1 needs n even
        if n > n_cap:
            continue
        g = s - target
        for j in range(fs.size - 1):
            if g[j] == 0.0 or g[j] * g[j + 1] < 0.0:
                f = float(fs[j])
                if g[j] != 0.0:
                    f = scipy.optimize.brentq(
                        lambda x, t=target: cx.minus_one_ratio(x) - t,
                        fs[j],
                        fs[j + 1],
                        xtol=1e-15,
                        rtol=4.0 * _EPS,
                    )
                out.append(((n - 1 + f) * cx.h, math.pi))
                break
    return out


def _first_crossing(cx: _Crossings, tau_max: float) -> tuple[float, float]:
    """Smallest τ >= 0 at which χ has a root on the unit circle: (τ (s), ϑ (rad)) or (inf, nan)."""
    n_cap = tau_max / cx.h + 1.0 if math.isfinite(tau_max) else math.inf
    found = _minus_one_crossings(cx, n_cap)
    best = min(found) if found else (math.inf, math.nan)
    for c in sorted(_complex_candidates(cx, n_cap), key=lambda c: c.lower):
        if c.lower * cx.h > best[0]:
            break  # every later candidate starts beyond the best crossing found
        found_c = _refine(cx, c)
        if found_c is not None and found_c[0] < best[0]:
            best = found_c
    if best[0] > tau_max:
        return math.inf, math.nan
    return best
