"""PNG figures of the structure experiments (document 001 §6), and their traces as CSV.

- :func:`plot_storey_response`: a storey's displacement against time, one panel per gain
  (document 001 Figs. 4, 6, 10 and 12 show storey 5 at μ = 0, 20 and 50, or 0, 10 and 42).
- :func:`plot_control_force`: the control force against time, under the incoming force per
  storey −m·a_g when it is given (Figs. 5 and 11).
- :func:`plot_root_locus`: closed-loop roots for a range of gains, Re against Im as in the
  paper's loci (Figs. 2, 3, 7–9 and 13), coloured by μ, with the imaginary-axis crossings found
  in the data (:func:`locus_crossings`) and the observed onsets marked.
- :func:`write_traces_csv`, :func:`read_traces_csv`: named columns of equal length, every
  float written with ``repr`` so that a round trip is exact (NaN and ±inf included).

The figures follow :mod:`ncs_testbed.experiments.figures`: matplotlib's object-oriented API on
the Agg canvas (no pyplot), checked inputs (ValueError), one small PNG at 100 dpi, the parent
folder created; times in s, displacements in m, forces in N, frequencies in rad/s.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import scipy.optimize
from matplotlib import colormaps
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from ncs_testbed.experiments.figures import DPI, png_path, save_png

__all__ = [
    "locus_crossings",
    "plot_control_force",
    "plot_root_locus",
    "plot_storey_response",
    "read_traces_csv",
    "track_branches",
    "write_traces_csv",
]


def plot_storey_response(
    path: str | os.PathLike[str], runs: Sequence[Mapping], *, storey: int = 5
) -> Path:
    """A storey's displacement relative to the base against time, one panel per run.

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    runs : sequence of mapping
        Each ``{"label": str, "mu": float, "t": array (s), "x": array (m)}``: the gain of the
        run and that storey's displacement.
    storey : int
        The storey drawn (for the axis label only).

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If ``runs`` is empty, a run lacks a key, or its ``t`` and ``x`` are empty, not 1-D or of
        different lengths.
    """
    out = png_path(path)
    checked = [
        (str(r["label"]), float(r["mu"]), *_pair(f"run {n}", r["t"], r["x"]))
        for n, r in enumerate(_runs(runs, {"label", "mu", "t", "x"}))
    ]
    fig = Figure(figsize=(7.0, 1.2 + 2.0 * len(checked)), dpi=DPI, layout="constrained")
    axes = fig.subplots(len(checked), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (label, mu, t, x) in zip(axes, checked, strict=True):
        ax.plot(t, x, lw=0.8, color="C0")
        ax.set_title(f"{label}: μ = {mu:g}", fontsize=9)
        ax.set_ylabel(f"x_{storey} (m)")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return save_png(fig, out)


def plot_control_force(
    path: str | os.PathLike[str],
    t: Sequence[float],
    force: Sequence[float],
    *,
    incoming: Sequence[float] | None = None,
    label: str = "",
) -> Path:
    """The control force against time, below the incoming force per storey if given.

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    t : sequence of float
        Times, s.
    force : sequence of float
        Control force u_j applied at the actuator's storey, N.
    incoming : sequence of float, optional
        Incoming force per storey −m·a_g, N, on the same times (document 001 Figs. 5, 11).
    label : str
        Title of the control-force panel (for example the gain).

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If ``t`` and ``force`` (or ``incoming``) are empty, not 1-D or of different lengths.
    """
    out = png_path(path)
    t, u = _pair("control force", t, force)
    panels = [("control force (N)", u, label)]
    if incoming is not None:
        panels.insert(0, ("incoming force (N)", _pair("incoming force", t, incoming)[1], ""))
    fig = Figure(figsize=(7.0, 1.2 + 2.0 * len(panels)), dpi=DPI, layout="constrained")
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (ylabel, y, title) in zip(axes, panels, strict=True):
        ax.plot(t, y, lw=0.8, color="C0")
        ax.set_ylabel(ylabel)
        if title:
            ax.set_title(title, fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return save_png(fig, out)


def track_branches(roots: np.ndarray) -> np.ndarray:
    """Reorder each row's roots so that every column follows one branch of the locus.

    Row i + 1 is matched to row i by the assignment that minimises the summed distance
    Σ|s_{i+1} − s_i| (Hungarian method), so that two branches passing near each other, or a
    solver that returns the roots in another order, do not swap columns. The gain steps must be
    small enough that each root moves less than half its distance to its neighbours.

    Parameters
    ----------
    roots : numpy.ndarray
        Complex roots, rad/s, shape (m gains, r roots), finite.

    Returns
    -------
    numpy.ndarray
        The same roots, shape (m, r), columns tracked.
    """
    z = _roots(roots)
    out = z.copy()
    for i in range(1, z.shape[0]):
        cost = np.abs(z[i][None, :] - out[i - 1][:, None])
        _, cols = scipy.optimize.linear_sum_assignment(cost)
        out[i] = z[i, cols]
    return out


def locus_crossings(
    mu: Sequence[float], roots: np.ndarray, *, tracked: bool = False
) -> list[tuple[float, float, int]]:
    """Imaginary-axis crossings of the locus, interpolated between the gains given.

    Parameters
    ----------
    mu : sequence of float
        Gains, increasing, shape (m,).
    roots : numpy.ndarray
        Complex roots, rad/s, shape (m, r).
    tracked : bool
        Whether the columns already follow the branches (else :func:`track_branches`).

    Returns
    -------
    list of (float, float, int)
        (μ, η rad/s ≥ 0, +1 into the right half plane or −1 out of it), by increasing μ. The
        crossing of a branch is where the linear interpolation of its real part between two
        consecutive gains is 0; η is its imaginary part interpolated there (the upper branch
        of each pair only).
    """
    g = _vector("mu", mu)
    z = _roots(roots, gaps=tracked)
    if z.shape[0] != g.size:
        raise ValueError(f"roots has {z.shape[0]} rows for {g.size} gains")
    if g.size > 1 and np.any(np.diff(g) <= 0):
        raise ValueError("mu must be increasing")
    z = z if tracked else track_branches(z)
    found = []
    re = z.real
    for i in range(g.size - 1):
        # A NaN (a tracked branch outside the computed box) has no sign: no crossing there.
        both = ~(np.isnan(re[i]) | np.isnan(re[i + 1]))
        for r in np.flatnonzero(both & (np.sign(re[i]) != np.sign(re[i + 1]))):
            a, b = re[i, r], re[i + 1, r]
            if a == 0 and i > 0:
                continue  # reached exactly at a gain: counted from the previous interval
            if i == 0 and abs(a) <= 1e-9 * max(1.0, abs(z[0, r])):
                # An open-loop pole on the axis (an undamped frame) leaving it as μ grows from
                # 0: the small-gain behaviour of eq. 26, not a crossing at a positive gain.
                continue
            w = a / (a - b)
            eta = (1 - w) * z[i, r].imag + w * z[i + 1, r].imag
            if eta >= 0:
                found.append((float(g[i] + w * (g[i + 1] - g[i])), float(eta), 1 if b > a else -1))
    return sorted(found)


def plot_root_locus(
    path: str | os.PathLike[str],
    mu: Sequence[float],
    roots: np.ndarray,
    *,
    observed: Sequence[tuple[float, float]] = (),
    title: str = "",
    xlim: tuple[float, float] | None = None,
    tracked: bool = False,
) -> Path:
    """Closed-loop roots for a range of gains: Re against Im, coloured by μ, crossings marked.

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    mu : sequence of float
        Gains, increasing, shape (m,).
    roots : numpy.ndarray
        Complex roots at each gain, rad/s, shape (m, r); columns are tracked with
        :func:`track_branches` before the crossings are found.
    observed : sequence of (float, float)
        Observed onsets (μ_obs, ω_obs rad/s), marked on the imaginary axis at ω_obs.
    title : str
        Figure title.
    xlim : (float, float), optional
        Real-axis range, 1/s (by default all the roots).
    tracked : bool
        Whether the columns already follow the branches (for example
        :attr:`ncs_testbed.margins.structure.root_locus.RootLocus.roots`, NaN where a branch
        is outside its box); they are then drawn as given.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If the shapes do not match, the gains do not increase, or a value is not finite (NaN
        is allowed when ``tracked``).
    """
    out = png_path(path)
    g = _vector("mu", mu)
    z = _roots(roots, gaps=True) if tracked else track_branches(_roots(roots))
    if z.shape[0] != g.size:
        raise ValueError(f"roots has {z.shape[0]} rows for {g.size} gains")
    crossings = locus_crossings(g, z, tracked=True)
    obs = [(float(m), float(w)) for m, w in observed]
    for m, w in obs:
        if not (math.isfinite(m) and math.isfinite(w)):
            raise ValueError(f"observed onsets must be finite, got ({m}, {w})")

    fig = Figure(figsize=(6.4, 5.0), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    norm = Normalize(vmin=float(g.min()), vmax=float(g.max()) if g.size > 1 else float(g[0]) + 1)
    cmap = colormaps["viridis"]
    for r in range(z.shape[1]):
        ax.plot(z[:, r].real, z[:, r].imag, "-", color="0.8", lw=0.6, zorder=1)
    points = ax.scatter(
        z.real.ravel(),
        z.imag.ravel(),
        c=np.repeat(g, z.shape[1]),
        cmap=cmap,
        norm=norm,
        s=6,
        zorder=2,
    )
    fig.colorbar(points, ax=ax, label="gain μ")
    ax.axvline(0.0, color="k", lw=0.8)
    for m, w, direction in crossings:
        ax.plot(0.0, w, "x", color="C3", ms=8, mew=1.5, zorder=3)
        ax.annotate(
            f"μ = {m:.4g}, η = {w:.4g} rad/s" + ("" if direction > 0 else " (back)"),
            (0.0, w),
            xytext=(6, 4),
            textcoords="offset points",
            fontsize=8,
            color="C3",
        )
    for m, w in obs:
        ax.plot(0.0, w, "o", mfc="none", color="C2", ms=9, mew=1.5, zorder=3)
        ax.annotate(
            f"observed μ = {m:.4g}, ω = {w:.4g} rad/s",
            (0.0, w),
            xytext=(6, -12),
            textcoords="offset points",
            fontsize=8,
            color="C2",
        )
    if xlim is not None:
        ax.set_xlim(*xlim)
    ax.set_xlabel("Re s (1/s)")
    ax.set_ylabel("Im s (rad/s)")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    return save_png(fig, out)


def write_traces_csv(path: str | os.PathLike[str], columns: Mapping[str, Sequence[float]]) -> Path:
    """Write named columns of equal length as CSV: a header row, then one row per sample.

    Parameters
    ----------
    path : str or os.PathLike
        Output file (its parent folder is created).
    columns : mapping of str to sequence of float
        Column name (with its unit, e.g. ``"t_s"``, ``"x5_m"``, ``"u_N"``) → values.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If there is no column, a name is empty or repeated, or the columns are not 1-D of one
        length.
    """
    out = Path(path)
    names = [str(k) for k in columns]
    if not names or any(not n for n in names) or len(set(names)) != len(names):
        raise ValueError(f"need at least one column, with distinct non-empty names: {names}")
    data = [np.asarray(v, dtype=float) for v in columns.values()]
    if any(d.ndim != 1 for d in data) or len({d.size for d in data}) != 1:
        shapes = [d.shape for d in data]
        raise ValueError(f"columns must be 1-D of one length, got shapes {shapes}")
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for row in zip(*(d.tolist() for d in data), strict=True):
            writer.writerow([repr(v) for v in row])
    return out


def read_traces_csv(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a file of :func:`write_traces_csv`: column name → float array.

    Raises
    ------
    ValueError
        If the file has no header, or a row has another number of cells or a non-number.
    """
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty file, no header row")
    names, body = rows[0], rows[1:]
    for n, row in enumerate(body, start=2):
        if len(row) != len(names):
            raise ValueError(f"{path}: line {n} has {len(row)} cells, the header {len(names)}")
    try:
        values = np.array([[float(c) for c in row] for row in body], dtype=float)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    values = values.reshape(len(body), len(names))
    return {name: values[:, i].copy() for i, name in enumerate(names)}


def _runs(runs: Sequence[Mapping], keys: set[str]) -> Sequence[Mapping]:
    """``runs`` if non-empty and every run has ``keys`` (ValueError otherwise)."""
    if len(runs) == 0:
        raise ValueError("runs is empty")
    for n, run in enumerate(runs):
        missing = keys - set(run)
        if missing:
            raise ValueError(f"run {n} lacks {sorted(missing)}")
    return runs


def _pair(what: str, t: Sequence[float], y: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Two non-empty 1-D float arrays of one length (ValueError otherwise)."""
    ta = np.asarray(t, dtype=float)
    ya = np.asarray(y, dtype=float)
    if ta.ndim != 1 or ya.ndim != 1 or ta.size == 0 or ta.size != ya.size:
        raise ValueError(
            f"{what}: t and values must be non-empty 1-D arrays of one length, "
            f"got shapes {ta.shape}, {ya.shape}"
        )
    return ta, ya


def _vector(name: str, values: Sequence[float]) -> np.ndarray:
    """A non-empty, 1-D, finite float array (ValueError otherwise)."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a non-empty 1-D finite sequence, got shape {arr.shape}")
    return arr


def _roots(roots: np.ndarray, *, gaps: bool = False) -> np.ndarray:
    """A finite complex (m, r) array with r ≥ 1 (ValueError otherwise); NaN allowed if ``gaps``."""
    z = np.asarray(roots, dtype=complex)
    ok = np.isfinite(z) | (np.isnan(z.real) & gaps)
    if z.ndim != 2 or z.size == 0 or not np.all(ok):
        raise ValueError(f"roots must be a finite 2-D (gains × roots) array, got {z.shape}")
    return z
