"""PNG figures of the classical criteria: Hurwitz determinants, Mikhailov hodograph, Nyquist plot.

Same house style as :mod:`ncs_testbed.experiments.figures`: matplotlib's object-oriented API on
the Agg canvas (no pyplot), 100 dpi, the parent folder created if needed, the path returned.
Each function draws a result computed by :mod:`ncs_testbed.margins.criteria`; nothing shown
(a count, a crossing, a verdict) is read off the drawing.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ncs_testbed.experiments.figures import DPI, png_path, save_png
from ncs_testbed.margins.criteria.hurwitz import HurwitzResult
from ncs_testbed.margins.criteria.mikhailov import MikhailovResult
from ncs_testbed.margins.criteria.nyquist import NyquistResult, nyquist_curve
from ncs_testbed.margins.rational import DelayedLoop

__all__ = ["DPI", "hurwitz_figure", "mikhailov_figure", "nyquist_figure"]

# Points along the hodograph in each Mikhailov panel.
_HODOGRAPH_POINTS = 4000


def hurwitz_figure(result: HurwitzResult, path: str | os.PathLike[str]) -> Path:
    """Bar chart of the Hurwitz determinants Δ1 … Δn with their values and the verdict.

    Parameters
    ----------
    result : HurwitzResult
        From :func:`~ncs_testbed.margins.criteria.hurwitz.hurwitz`, applicable.
    path : str or os.PathLike
        Output file, ``.png``.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If ``result`` is not an applicable HurwitzResult or the path does not end in ``.png``.
    """
    out = png_path(path)
    if not isinstance(result, HurwitzResult):
        raise ValueError(f"expected a HurwitzResult, got {type(result).__name__}")
    if not result.applicable:
        raise ValueError(f"nothing to draw: {result.reason}")
    dets = np.asarray(result.determinants, dtype=float)
    k = np.arange(1, dets.size + 1)
    zero = np.abs(dets) <= result.rtol * np.asarray(result.scales)
    colours = ["0.5" if z else ("C2" if d > 0 else "C3") for d, z in zip(dets, zero, strict=True)]

    fig = Figure(figsize=(6.0, 3.8), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    ax.bar(k, dets, color=colours)
    ax.axhline(0.0, color="k", lw=0.8)
    for x, d in zip(k, dets, strict=True):
        ax.annotate(f"{d:.4g}", (x, d), ha="center", va="bottom" if d >= 0 else "top", fontsize=8)
    if np.any(dets != 0.0):
        span = float(np.max(np.abs(dets[dets != 0.0])))
        if span / max(float(np.min(np.abs(dets[dets != 0.0]))), 1e-300) > 1e3:
            ax.set_yscale("symlog", linthresh=span * 1e-3)
    ax.set_xticks(k, [f"Δ{i}" for i in k])
    ax.set_ylabel("Hurwitz determinant (coefficient units)")
    poly = " ".join(f"{c:+.4g}" for c in result.coefficients)
    ax.set_title(f"Hurwitz, coefficients a0…an: {poly}\n{_short(result.verdict)}", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    return save_png(fig, out)


def mikhailov_figure(
    result: MikhailovResult, path: str | os.PathLike[str], *, omega_max: float | None = None
) -> Path:
    """The Mikhailov hodograph D(jω): the full path and a zoom near the origin (Figs. 3.9–3.11).

    Parameters
    ----------
    result : MikhailovResult
        From :func:`~ncs_testbed.margins.criteria.mikhailov.mikhailov`, applicable.
    path : str or os.PathLike
        Output file, ``.png``.
    omega_max : float, optional
        End of the frequency range of the full panel, rad/s (document 003 uses 1000). By
        default ten times the largest axis-meeting frequency.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If ``result`` is not an applicable MikhailovResult, ``omega_max`` is not a positive
        finite number, or the path does not end in ``.png``.
    """
    out = png_path(path)
    if not isinstance(result, MikhailovResult):
        raise ValueError(f"expected a MikhailovResult, got {type(result).__name__}")
    if not result.applicable:
        raise ValueError(f"nothing to draw: {result.reason}")
    last = max((c.omega for c in result.crossings), default=0.0)
    last = max(last, *result.through_origin) if result.through_origin else last
    if last == 0.0:
        last = _root_scale(result.coefficients)
    if omega_max is None:
        omega_max = 10.0 * last
    if not (isinstance(omega_max, (int, float)) and np.isfinite(omega_max) and omega_max > 0):
        raise ValueError(f"omega_max must be a positive frequency in rad/s, got {omega_max!r}")
    full_w = np.linspace(0.0, float(omega_max), _HODOGRAPH_POINTS)
    zoom_w = np.linspace(0.0, min(1.5 * last, float(omega_max)), _HODOGRAPH_POINTS)
    full = result.evaluate(full_w)
    zoom = result.evaluate(zoom_w)

    fig = Figure(figsize=(10.0, 4.6), dpi=DPI, layout="constrained")
    ax_full, ax_zoom = fig.subplots(1, 2)
    ax_full.plot(full.real, full.imag, color="C0", lw=1.2)
    ax_full.set_title(f"D(jω), ω from 0 to {omega_max:g} rad/s", fontsize=9)
    ax_full.ticklabel_format(axis="both", style="sci", scilimits=(-3, 4))
    ax_zoom.plot(zoom.real, zoom.imag, color="C0", lw=1.2)
    re0, re1, im0, im1 = result.zoom_window()
    ax_zoom.set_xlim(re0, re1)
    ax_zoom.set_ylim(im0, im1)
    ax_zoom.set_title("near the origin", fontsize=9)
    for ax in (ax_full, ax_zoom):
        ax.axhline(0.0, color="k", lw=0.7)
        ax.axvline(0.0, color="k", lw=0.7)
        ax.plot([result.start], [0.0], "o", color="C2", ms=5)
        ax.set_xlabel("Re D(jω)")
        ax.set_ylabel("Im D(jω)")
        ax.grid(True, alpha=0.3)
    for c in result.crossings:
        ax_zoom.plot([c.point.real], [c.point.imag], "s", color="C3", ms=5)
        ax_zoom.annotate(
            f"ω={c.omega:.3g}\n{_complex_text(c.point)}",
            (c.point.real, c.point.imag),
            textcoords="offset points",
            xytext=(4, 4),
            fontsize=7,
        )
    ax_zoom.annotate(
        f"start {result.start:.4g}",
        (result.start, 0.0),
        textcoords="offset points",
        xytext=(4, -12),
        fontsize=7,
    )
    quads = "–".join(map(str, result.quadrants)) or "none"
    fig.suptitle(
        f"Mikhailov, n = {result.order}, quadrants {quads}: {_short(result.verdict)}", fontsize=10
    )
    return save_png(fig, out)


def nyquist_figure(
    loop: DelayedLoop, result: NyquistResult, path: str | os.PathLike[str], *, points: int = 2000
) -> Path:
    """Nyquist plot of L(jω)e^{−jωT} for ω > 0 and its mirror ω < 0, with −1 marked.

    Parameters
    ----------
    loop : DelayedLoop
        The loop drawn.
    result : NyquistResult
        :func:`~ncs_testbed.margins.criteria.nyquist.nyquist` of that same loop; its Z, P₊ and
        N go in the title.
    path : str or os.PathLike
        Output file, ``.png``.
    points : int, optional
        Points of the logarithmic frequency grid (see
        :func:`~ncs_testbed.margins.criteria.nyquist.nyquist_curve`).

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If ``loop`` or ``result`` has the wrong type, the result is of another loop (other
        L(s) or delay), or the path does not end in ``.png``.
    """
    out = png_path(path)
    if not isinstance(loop, DelayedLoop):
        raise ValueError(f"expected a DelayedLoop, got {type(loop).__name__}")
    if not isinstance(result, NyquistResult):
        raise ValueError(f"expected a NyquistResult, got {type(result).__name__}")
    if not _same_loop(loop, result.loop):
        raise ValueError(
            f"the result is of another loop ({result.loop.describe()}), not {loop.describe()}"
        )
    _, values = nyquist_curve(loop, points)
    radius = float(np.clip(1.1 * np.nanmax(np.abs(values)), 2.0, 6.0))

    fig = Figure(figsize=(6.4, 6.0), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    ax.plot(values.real, values.imag, color="C0", lw=1.1, label="ω > 0")
    ax.plot(values.real, -values.imag, color="C0", lw=0.9, ls="--", label="ω < 0 (mirror)")
    theta = np.linspace(0.0, 2.0 * np.pi, 361)
    ax.plot(np.cos(theta), np.sin(theta), color="0.6", lw=0.7, ls=":", label="|L| = 1")
    ax.plot([-1.0], [0.0], "x", color="C3", ms=9, mew=2, label="−1")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_xlim(-radius, radius)
    ax.set_ylim(-radius, radius)
    ax.set_aspect("equal")
    ax.set_xlabel("Re L(jω)e^(−jωT)")
    ax.set_ylabel("Im L(jω)e^(−jωT)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    label = f"{loop.label}: " if loop.label else ""
    ax.set_title(
        f"{label}Nyquist with T = {loop.delay * 1e3:.4g} ms: Z = {result.unstable_roots}, "
        f"P₊ = {result.rhp_poles}, N = {result.encirclements} "
        f"({'stable' if result.stable else 'unstable'})",
        fontsize=9,
    )
    return save_png(fig, out)


def _same_loop(a: DelayedLoop, b: DelayedLoop) -> bool:
    """Same L(s) coefficients and the same delay."""
    la, lb = a.open_loop, b.open_loop
    return (
        a.delay == b.delay
        and la.num.shape == lb.num.shape
        and la.den.shape == lb.den.shape
        and bool(np.array_equal(la.num, lb.num) and np.array_equal(la.den, lb.den))
    )


def _root_scale(coefficients: tuple[float, ...]) -> float:
    """max_k |a_k/a0|^(1/k), the size of the roots (1 when all are at 0), rad/s."""
    a = np.asarray(coefficients, dtype=float)
    scale = max(abs(a[k] / a[0]) ** (1.0 / k) for k in range(1, a.size))
    return float(scale) if scale > 0.0 else 1.0


def _complex_text(z: complex) -> str:
    """``[re; j im]`` as document 003 writes points of the plane."""
    return f"[{z.real:.3g}; j{z.imag:.3g}]"


def _short(text: str, limit: int = 90) -> str:
    """A verdict cut to fit a title line."""
    return text if len(text) <= limit else text[: limit - 1] + "…"
