"""PNG figures of the lab motor study (document 003): its static characteristics and its start.

Drawn like :mod:`ncs_testbed.experiments.figures`: matplotlib's object-oriented API on the Agg
canvas (no pyplot, no global backend switch), 100 dpi, one small PNG per call, the parent
folder created if needed, the path returned. Voltages in V, speeds in rad/s, currents in A,
times in s. Bad data (empty, mismatched or non-finite arrays, a path not ending in ``.png``)
raises ValueError before anything is drawn.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from dc_motor_sim.static import StaticFamily
from ncs_testbed.experiments.figures import DPI, png_path, save_png
from ncs_testbed.experiments.lab_specs import SETTLING_BANDS, CurrentPeak, StepSpecs

__all__ = ["plot_start", "plot_static_family"]


def _series(name: str, values: np.ndarray, size: int | None = None) -> np.ndarray:
    """A finite, non-empty 1-D float array (of ``size`` elements, if given)."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    if size is not None and arr.size != size:
        raise ValueError(f"{name} has {arr.size} values, expected {size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def plot_static_family(
    path: str | os.PathLike[str], family: StaticFamily, *, title: str = ""
) -> Path:
    """Speed against armature voltage, one line per load current (document 003 §3.6 item 3).

    The rated point (U_rated, ω_load) and the no-load speed at rated voltage are marked.

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    family : StaticFamily
        The family, from :func:`dc_motor_sim.static.static_family`.
    title : str, optional
        Figure title.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If the path does not end in ``.png`` or the family's arrays do not fit together.
    """
    out = png_path(path)
    volts = _series("family.voltages", family.voltages)
    currents = _series("family.load_currents", family.load_currents)
    speeds = np.asarray(family.speeds, dtype=float)
    if speeds.shape != (currents.size, volts.size) or not np.all(np.isfinite(speeds)):
        raise ValueError(
            f"family.speeds must be finite of shape {(currents.size, volts.size)}, "
            f"got {speeds.shape}"
        )
    motor = family.motor
    fig = Figure(figsize=(7.0, 4.5), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    colours = colormaps["viridis"](np.linspace(0.0, 0.85, currents.size))
    for k, colour in enumerate(colours):
        label = f"I_S = {family.load_fractions[k]:g}·I_load ({currents[k]:.3g} A)"
        ax.plot(volts, speeds[k], "-", color=colour, lw=1.5, label=label)
    ax.plot(
        [motor.rated_voltage],
        [motor.omega_load],
        "ko",
        ms=5,
        label=f"rated point: {motor.rated_voltage:g} V, ω_load = {motor.omega_load:.2f} rad/s",
    )
    ax.plot(
        [motor.rated_voltage],
        [motor.omega_no_load],
        "k^",
        ms=6,
        mfc="none",
        label=f"no load: ω_no-load = {motor.omega_no_load:.2f} rad/s",
    )
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("armature voltage U_A (V)")
    ax.set_ylabel("steady-state speed ω (rad/s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    if title:
        ax.set_title(title, fontsize=10)
    return save_png(fig, out)


def plot_start(
    path: str | os.PathLike[str],
    t: np.ndarray,
    speed: np.ndarray,
    current: np.ndarray,
    specs: StepSpecs,
    peak: CurrentPeak,
    *,
    title: str = "",
) -> Path:
    """Speed and armature current after switching the motor on, with the specifications marked.

    Top: the speed with its final value, the ±5 % and ±2 % bands, the 10 % and 90 % instants,
    the settling times and (if any) the first peak. Bottom: the armature current with its peak
    (the starting current).

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    t : numpy.ndarray
        Times after the step, s.
    speed : numpy.ndarray
        Speed, rad/s, one value per time.
    current : numpy.ndarray
        Armature current, A, one value per time.
    specs : StepSpecs
        The speed's specifications (:func:`~ncs_testbed.experiments.lab_specs.motor_step_specs`).
    peak : CurrentPeak
        The current's peak (:func:`~ncs_testbed.experiments.lab_specs.starting_current`).
    title : str, optional
        Figure title.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ValueError
        If the path does not end in ``.png`` or the arrays are empty, not finite or of
        different lengths.
    """
    out = png_path(path)
    times = _series("t", t)
    w = _series("speed", speed, times.size)
    i = _series("current", current, times.size)
    fig = Figure(figsize=(7.5, 6.0), dpi=DPI, layout="constrained")
    ax_w, ax_i = fig.subplots(2, 1, sharex=True)
    final = specs.final_value
    ax_w.plot(times, w, "-", color="C0", lw=1.5, label="speed ω(t)")
    ax_w.axhline(final, color="k", lw=0.8, ls="--", label=f"final value {final:.2f} rad/s")
    for band, shade in zip(SETTLING_BANDS, (0.10, 0.22), strict=True):
        ax_w.axhspan(
            final * (1 - band),
            final * (1 + band),
            color="C2",
            alpha=shade,
            lw=0,
            label=f"±{100 * band:g} % band",
        )
    marks = (
        (specs.rise_start, ":", "C1", f"10 % at {specs.rise_start:.4f} s"),
        (specs.rise_end, ":", "C3", f"90 % at {specs.rise_end:.4f} s"),
        (specs.settling_time_5, "--", "C2", f"t_s (5 %) = {specs.settling_time_5:.4f} s"),
        (specs.settling_time_2, "-.", "C2", f"t_s (2 %) = {specs.settling_time_2:.4f} s"),
    )
    for instant, style, colour, label in marks:
        ax_w.axvline(instant, ls=style, color=colour, lw=1.1, label=label)
    if math.isfinite(specs.peak_time):
        ax_w.plot(
            [specs.peak_time],
            [specs.peak_value],
            "kv",
            label=f"peak {specs.overshoot:.3g} % at {specs.peak_time:.4f} s",
        )
    ax_w.set_ylabel("speed ω (rad/s)")
    ax_w.set_title(
        (f"{title}\n" if title else "")
        + f"ξ = {specs.xi:.4f} ({specs.regime}), rise time {specs.rise_time:.4f} s, "
        f"overshoot {specs.overshoot:.3g} %",
        fontsize=9,
    )
    ax_w.legend(fontsize=7, loc="lower right")
    ax_w.grid(True, alpha=0.3)

    ax_i.plot(times, i, "-", color="C3", lw=1.5, label="armature current i_a(t)")
    if math.isfinite(peak.time):
        ax_i.plot(
            [peak.time],
            [peak.peak],
            "kv",
            label=f"starting current {peak.peak:.1f} A at {peak.time:.4f} s",
        )
    ax_i.axhline(peak.final, color="k", lw=0.8, ls="--", label=f"final {peak.final:.3g} A")
    ax_i.set_xlabel("time after switching on (s)")
    ax_i.set_ylabel("current i_a (A)")
    ax_i.legend(fontsize=7, loc="upper right")
    ax_i.grid(True, alpha=0.3)
    return save_png(fig, out)
