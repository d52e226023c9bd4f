"""Bode diagram of a delayed loop with its margins, and the Padé-2 and lag-2 phases beside it.

Magnitude (dB) and phase (degrees) of L(jω)·e^{-jωT} against ω (rad/s, logarithmic), with the
phase of the second-order Padé approximand and of the second-order cascaded lag dashed
(document 002, eqs. 1.7 and 1.11; by eq. 1.12 the lag has the Padé-1 phase, and it also
attenuates the gain, so its magnitude is dashed too). Drawn like
:mod:`ncs_testbed.experiments.figures`: matplotlib's object-oriented API on the Agg canvas, no
pyplot, one small PNG.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ncs_testbed.experiments.figures import DPI, png_path, save_png
from ncs_testbed.margins.criteria.bode import BodeMargins, loop_response
from ncs_testbed.margins.rational import DelayedLoop

__all__ = ["bode_figure"]

_MS = 1e3  # s -> ms
# The plotted range runs this factor below the lowest and above the highest characteristic
# frequency (root moduli of L, the crossovers), which shows both asymptotes.
_DECADES_BELOW = 100.0
_DECADES_ABOVE = 10.0
_POINTS = 1200


def bode_figure(loop: DelayedLoop, margins: BodeMargins, path: str | os.PathLike[str]) -> Path:
    """Draw the Bode diagram of `loop` with the crossovers and margins of `margins`.

    Parameters
    ----------
    loop : DelayedLoop
        The loop L(s)·e^{-sT}.
    margins : BodeMargins
        Its margins, e.g. from :func:`~ncs_testbed.margins.criteria.bode.bode_margins`; the
        headline gain crossover, phase crossover, PM and GM are marked.
    path : str or os.PathLike
        Output file, ``.png``.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If `path` does not end in ``.png`` or `margins` is not a BodeMargins
        (:class:`~ncs_testbed.margins.quasipoly.MarginError`, a ValueError, if the loop is not
        strictly proper).
    """
    out = png_path(path)
    if not isinstance(margins, BodeMargins):
        raise ValueError(f"margins must be a BodeMargins, got {type(margins).__name__}")

    omega = _frequencies(loop, margins)
    magnitude, phase = loop_response(loop, omega)
    _, pade_phase = loop_response(loop, omega, "pade", 2)
    lag_mag, lag_phase = loop_response(loop, omega, "lag", 2)

    fig = Figure(figsize=(7.0, 6.0), dpi=DPI, layout="constrained")
    ax_mag, ax_phase = fig.subplots(2, 1, sharex=True)
    ax_mag.semilogx(omega, _db(magnitude), color="C0", lw=1.2, label="|L| (delay, Padé 2)")
    ax_mag.semilogx(omega, _db(lag_mag), "--", color="C2", lw=1.0, label="|L·lag 2|")
    ax_mag.axhline(0.0, color="0.4", lw=0.8)
    ax_mag.set_ylabel("magnitude (dB)")

    ax_phase.semilogx(omega, phase, color="C0", lw=1.2, label=f"delay T = {loop.delay * _MS:g} ms")
    ax_phase.semilogx(omega, pade_phase, "--", color="C1", lw=1.0, label="Padé 2")
    ax_phase.semilogx(omega, lag_phase, "--", color="C2", lw=1.0, label="lag 2")
    _phase_lines(ax_phase, np.concatenate([phase, pade_phase, lag_phase]))
    ax_phase.set_ylabel("phase (deg)")
    ax_phase.set_xlabel("ω (rad/s)")

    _mark(ax_mag, ax_phase, loop, margins)
    for ax in (ax_mag, ax_phase):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")
    head = f"{loop.label}: " if loop.label else ""
    fig.suptitle(
        f"{head}GM = {margins.gain_margin_db:.2f} dB, PM = {margins.phase_margin:.2f}°, "
        f"delay margin = {margins.delay_margin * _MS:.3f} ms",
        fontsize=10,
    )
    return save_png(fig, out)


def _frequencies(loop: DelayedLoop, margins: BodeMargins) -> np.ndarray:
    """Log-spaced ω (rad/s) around the root moduli of L and the marked crossovers."""
    lo = loop.open_loop
    roots = np.concatenate([lo.poles(), lo.zeros()])
    marks = [margins.gain_crossover, margins.phase_crossover]
    scales = [*np.abs(roots).tolist(), *marks]
    finite = [w for w in scales if math.isfinite(w) and w > 0.0]
    if not finite:
        finite = [1.0]
    return np.geomspace(min(finite) / _DECADES_BELOW, max(finite) * _DECADES_ABOVE, _POINTS)


def _db(ratio: np.ndarray) -> np.ndarray:
    """20·log10 of a magnitude ratio."""
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(ratio)


def _phase_lines(ax: Axes, phases: np.ndarray) -> None:
    """Horizontal lines at −180° + k·360° across the plotted phase range."""
    finite = phases[np.isfinite(phases)]
    low, high = float(finite.min()), float(finite.max())
    for k in range(math.floor((low + 180.0) / 360.0), math.ceil((high + 180.0) / 360.0) + 1):
        level = -180.0 + 360.0 * k
        if low - 30.0 <= level <= high + 30.0:
            ax.axhline(level, color="0.4", lw=0.8)


def _mark(ax_mag: Axes, ax_phase: Axes, loop: DelayedLoop, m: BodeMargins) -> None:
    """The headline gain crossover with its PM, and phase crossover with its GM."""
    if math.isfinite(m.gain_crossover):
        w = m.gain_crossover
        _, (phase,) = loop_response(loop, np.array([w]))
        floor = phase - m.phase_margin  # the −180° + k·360° level the margin is measured from
        for ax in (ax_mag, ax_phase):
            ax.axvline(w, color="C3", ls=":", lw=1.0)
        ax_phase.annotate(
            "",
            xy=(w, phase),
            xytext=(w, floor),
            arrowprops={"arrowstyle": "->", "color": "C3"},
        )
        ax_phase.text(w * 1.1, 0.5 * (phase + floor), f"PM = {m.phase_margin:.1f}°", color="C3")
    if math.isfinite(m.phase_crossover):
        w = m.phase_crossover
        level = -m.gain_margin_db
        for ax in (ax_mag, ax_phase):
            ax.axvline(w, color="C4", ls=":", lw=1.0)
        ax_mag.annotate(
            "", xy=(w, 0.0), xytext=(w, level), arrowprops={"arrowstyle": "->", "color": "C4"}
        )
        ax_mag.text(w * 1.1, 0.5 * level, f"GM = {m.gain_margin_db:.1f} dB", color="C4")
