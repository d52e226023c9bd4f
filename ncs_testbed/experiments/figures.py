"""PNG figures of the experiments: margin table, speed at three delays, σ(τ), step quality.

Drawn with matplotlib's object-oriented API on the Agg canvas (``Figure`` +
``FigureCanvasAgg``): no pyplot, no global backend switch, so the functions are safe to call
from tests, worker threads and headless machines. Delays are drawn in ms, times in s, speeds in
rad/s. Each function checks its inputs (ValueError on empty or mismatched data, or a path not
ending in ``.png``), writes one small PNG (100 dpi, tens of kB), creating the parent folder if
needed, and returns its path.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ncs_testbed.experiments.response import StepQuality

__all__ = [
    "DPI",
    "plot_margin_table",
    "plot_quality",
    "plot_sigma",
    "plot_three_delays",
    "png_path",
    "save_png",
]

DPI = 100
_MS = 1e3  # s -> ms


def plot_margin_table(
    path: str | os.PathLike[str],
    kp_values: Sequence[float],
    ki_values: Sequence[float],
    tau_star: np.ndarray,
    tau_star_sampled: np.ndarray | None,
    tau_observed: np.ndarray | None,
    *,
    title: str = "",
) -> Path:
    """Delay margin versus Ki, one colour per Kp (the Table of document 000 as curves).

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    kp_values, ki_values : sequence of float
        The gain grid: Kp (dimensionless) and Ki (1/s).
    tau_star : numpy.ndarray
        Analytic continuous delay margin τ*, s, shape ``(len(kp_values), len(ki_values))``;
        drawn as solid lines.
    tau_star_sampled : numpy.ndarray or None
        Sampled-loop margin τ*_h, s, same shape, drawn dashed; None to leave out.
    tau_observed : numpy.ndarray or None
        Observed onsets, s, same shape, NaN where not observed; drawn as open markers.
    title : str, optional
        Figure title.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If a gain list is empty or not one-dimensional, or an array's shape is not
        ``(len(kp_values), len(ki_values))``.

    Notes
    -----
    The delay axis is logarithmic when there is positive data (τ* spans about 16–210 ms over
    the Table's grid); non-finite and non-positive values leave gaps.
    """
    out = png_path(path)
    kp = _vector("kp_values", kp_values)
    ki = _vector("ki_values", ki_values)
    shape = (kp.size, ki.size)
    star = _grid("tau_star", tau_star, shape)
    sampled = (
        None if tau_star_sampled is None else _grid("tau_star_sampled", tau_star_sampled, shape)
    )
    observed = None if tau_observed is None else _grid("tau_observed", tau_observed, shape)

    fig = Figure(figsize=(7.5, 4.5), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    colours = colormaps["viridis"](np.linspace(0.0, 0.85, kp.size))
    kp_handles = []
    for i, colour in enumerate(colours):
        (line,) = ax.plot(ki, star[i], "-", color=colour, lw=1.4, label=f"{kp[i]:g}")
        kp_handles.append(line)
        if sampled is not None:
            ax.plot(ki, sampled[i], "--", color=colour, lw=1.2)
        if observed is not None and np.any(np.isfinite(observed[i])):
            ax.plot(ki, observed[i], "o", color=colour, mfc="none", ms=5, ls="none")
    style_handles = [Line2D([], [], color="k", ls="-", label="τ* (continuous)")]
    if sampled is not None:
        style_handles.append(Line2D([], [], color="k", ls="--", label="τ*_h (sampled)"))
    if observed is not None:
        style_handles.append(
            Line2D([], [], color="k", marker="o", mfc="none", ls="none", label="observed onset")
        )
    kp_legend = ax.legend(
        handles=kp_handles, title="Kp", loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8
    )
    ax.add_artist(kp_legend)
    ax.legend(handles=style_handles, loc="lower left", bbox_to_anchor=(1.01, 0.0), fontsize=8)
    if _has_positive(star, sampled, observed):
        ax.set_yscale("log")
    ax.set_xlabel("Ki (1/s)")
    ax.set_ylabel("delay τ (ms)")
    ax.grid(True, which="both", alpha=0.3)
    if title:
        ax.set_title(title)
    return save_png(fig, out)


def plot_three_delays(path: str | os.PathLike[str], runs: Sequence[dict]) -> Path:
    """Motor speed against time, one subplot per run, shared axes (Figs. 4–6 of document 000).

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    runs : sequence of dict
        Each ``{"label": str, "delay": float (s), "t": array (s), "speed": array (rad/s)}``,
        typically one delay below, one near and one above τ*.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If ``runs`` is empty, a run lacks a key, or a run's ``t`` and ``speed`` are empty, not
        one-dimensional or of different lengths.
    """
    out = png_path(path)
    if len(runs) == 0:
        raise ValueError("runs is empty")
    checked = []
    for n, run in enumerate(runs):
        missing = {"label", "delay", "t", "speed"} - set(run)
        if missing:
            raise ValueError(f"run {n} lacks {sorted(missing)}")
        t = np.asarray(run["t"], dtype=float)
        speed = np.asarray(run["speed"], dtype=float)
        if t.ndim != 1 or speed.ndim != 1 or t.size == 0 or t.size != speed.size:
            raise ValueError(
                f"run {n}: t and speed must be non-empty 1-D arrays of one length, "
                f"got shapes {t.shape}, {speed.shape}"
            )
        checked.append((str(run["label"]), float(run["delay"]), t, speed))

    fig = Figure(figsize=(7.0, 1.2 + 2.0 * len(checked)), dpi=DPI, layout="constrained")
    axes = fig.subplots(len(checked), 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    for ax, (label, delay, t, speed) in zip(axes, checked, strict=True):
        ax.plot(t, speed, lw=0.8, color="C0")
        ax.set_title(f"{label}: τ = {delay * _MS:.3f} ms", fontsize=9)
        ax.set_ylabel("speed (rad/s)")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return save_png(fig, out)


def plot_sigma(
    path: str | os.PathLike[str],
    delays: Sequence[float],
    sigmas: Sequence[float],
    *,
    tau_observed: float,
    tau_star: float,
    tau_star_sampled: float | None,
) -> Path:
    """Growth rate σ of the dominant mode against delay, with the onset and the margins.

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    delays : sequence of float
        Delays of the runs, s.
    sigmas : sequence of float
        Growth rate σ (real part of the dominant mode) of each run, 1/s; NaN leaves a gap.
    tau_observed : float
        Observed onset (σ = 0), s; NaN if none was observed (no line).
    tau_star : float
        Analytic continuous margin τ*, s.
    tau_star_sampled : float or None
        Sampled-loop margin τ*_h, s; None or NaN for no line.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If ``delays`` and ``sigmas`` are empty or differ in length, or ``tau_star`` is not
        finite.
    """
    out = png_path(path)
    d = _vector("delays", delays)
    s = np.asarray(sigmas, dtype=float)
    if s.shape != d.shape:
        raise ValueError(f"delays and sigmas differ in shape ({d.shape} != {s.shape})")
    _finite("tau_star", tau_star)

    fig = Figure(figsize=(6.4, 4.0), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    order = np.argsort(d)
    ax.plot(d[order] * _MS, s[order], "o-", color="C0", ms=4, lw=1.0, label="σ(τ) of the run")
    ax.axhline(0.0, color="k", lw=0.8)
    _delay_lines(ax, tau_star, tau_star_sampled, tau_observed)
    ax.set_xlabel("delay τ (ms)")
    ax.set_ylabel("σ (1/s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_png(fig, out)


def plot_quality(
    path: str | os.PathLike[str],
    delays: Sequence[float],
    qualities: Sequence[StepQuality],
    *,
    tau_star: float,
) -> Path:
    """Step-response quality against delay: four panels and a vertical line at τ*.

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    delays : sequence of float
        Delays of the runs, s (drawn in ms).
    qualities : sequence of StepQuality
        The measures of each run (:func:`ncs_testbed.experiments.response.step_quality`).
    tau_star : float
        Analytic continuous margin τ*, s.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If ``delays`` and ``qualities`` are empty or differ in length, or ``tau_star`` is not
        finite.
    TypeError
        If an element of ``qualities`` is not a :class:`StepQuality`.

    Notes
    -----
    Filled markers are settled runs, open markers runs that did not settle in their record.
    Non-finite values (an infinite settling time, a NaN error) are not drawn.
    """
    out = png_path(path)
    d = _vector("delays", delays)
    if len(qualities) != d.size:
        raise ValueError(f"delays and qualities differ in length ({d.size} != {len(qualities)})")
    for n, q in enumerate(qualities):
        if not isinstance(q, StepQuality):
            raise TypeError(f"qualities[{n}] is {type(q).__name__}, not StepQuality")
    _finite("tau_star", tau_star)

    panels = (
        ("overshoot", "overshoot (%)"),
        ("peak_time", "peak time (s)"),
        ("settling_time", "settling time (s)"),
        ("steady_state_error", "steady-state error (rad/s)"),
    )
    order = np.argsort(d)
    x = d[order] * _MS
    settled = np.array([qualities[i].settled for i in order], dtype=bool)
    fig = Figure(figsize=(8.0, 6.0), dpi=DPI, layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for ax, (field, ylabel) in zip(axes.flat, panels, strict=True):
        v = np.array([getattr(qualities[i], field) for i in order], dtype=float)
        v[~np.isfinite(v)] = np.nan
        ax.plot(x, v, "-", color="C0", lw=0.8, alpha=0.6)
        ax.plot(x[settled], v[settled], "o", color="C0", ms=4, ls="none", label="settled")
        open_style = {"color": "C0", "mfc": "none", "ms": 4, "ls": "none"}
        ax.plot(x[~settled], v[~settled], "o", label="not settled", **open_style)
        ax.axvline(tau_star * _MS, color="C3", lw=1.0, label=f"τ* = {tau_star * _MS:.3f} ms")
        if not np.any(np.isfinite(v)):
            ax.text(0.5, 0.5, "no finite values", transform=ax.transAxes, ha="center")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("delay τ (ms)")
    axes[0, 0].legend(fontsize=8)
    return save_png(fig, out)


def _vector(name: str, values: Sequence[float]) -> np.ndarray:
    """A non-empty, one-dimensional, finite float array; ValueError otherwise."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def _grid(name: str, values: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A float array of the given shape in ms, non-finite and non-positive entries as NaN."""
    arr = np.asarray(values, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} has shape {arr.shape}, expected (len(kp), len(ki)) = {shape}")
    out = arr * _MS
    out[~(np.isfinite(out) & (out > 0.0))] = np.nan
    return out


def _has_positive(*arrays: np.ndarray | None) -> bool:
    """True if any given array has a finite entry (entries are already NaN or positive)."""
    return any(a is not None and bool(np.any(np.isfinite(a))) for a in arrays)


def _finite(name: str, value: float) -> None:
    """ValueError unless ``value`` is a finite number."""
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")


def _delay_lines(
    ax: Axes, tau_star: float, tau_star_sampled: float | None, tau_observed: float
) -> None:
    """Vertical lines at τ* (solid), τ*_h (dashed) and the observed onset (dotted), in ms."""
    lines = (
        (tau_star, "-", "C3", "τ*"),
        (tau_star_sampled, "--", "C1", "τ*_h"),
        (tau_observed, ":", "C2", "τ_obs"),
    )
    for value, style, colour, name in lines:
        if value is not None and math.isfinite(value):
            ms = value * _MS
            ax.axvline(ms, ls=style, color=colour, lw=1.2, label=f"{name} = {ms:.3f} ms")


def png_path(path: str | os.PathLike[str]) -> Path:
    """The output path, checked to end in ``.png`` (before any drawing is done)."""
    out = Path(path)
    if out.suffix.lower() != ".png":
        raise ValueError(f"figures are written as PNG: {out} must end in .png")
    return out


def save_png(fig: Figure, out: Path) -> Path:
    """Write ``fig`` as PNG on the Agg canvas, creating the parent folder; return the path."""
    out.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(out, format="png", dpi=DPI)
    return out
