"""PNG figures of a run's report: speed, armature current and load torque against time.

Drawn as :mod:`ncs_testbed.experiments.figures` draws (``Figure`` on the Agg canvas, no pyplot,
100 dpi): times in s from the set-point step, speeds in rad/s, currents in A, torques in N·m.
Every figure marks the load's switching instants with dotted vertical lines, so that the three
figures of one run line up. Each function checks its inputs (ValueError on empty, non-finite or
mismatched data, or a path not ending in ``.png``) and returns the path it wrote.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from dc_motor_sim.load import LoadSchedule
from ncs_testbed.experiments.figures import png_path, save_png

__all__ = ["plot_current", "plot_load", "plot_speed"]

_SIZE = (7.0, 3.2)  # inches: a wide strip, so that the three figures stack in the report


def plot_speed(
    path: str | os.PathLike[str],
    t: np.ndarray,
    speed: np.ndarray,
    *,
    setpoint: float,
    events: Sequence[float] = (),
    band: float = 0.02,
    title: str = "",
) -> Path:
    """Speed against time, with the set-point and its ±``band`` settling band.

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    t : numpy.ndarray
        Sample times, s from the set-point step.
    speed : numpy.ndarray
        Measured speed ω, rad/s, same length as ``t``.
    setpoint : float
        The reference after the step, rad/s.
    events : sequence of float, optional
        Load switching instants, s.
    band : float, optional
        Half-width of the shaded band as a fraction of ``|setpoint|`` (0.02: ±2 %).
    title : str, optional
        Figure title.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    out = png_path(path)
    t_arr, y = _pair(t, speed, "speed")
    fig, ax = _axes(title)
    width = band * abs(setpoint)
    ax.axhspan(setpoint - width, setpoint + width, color="C2", alpha=0.15, lw=0,
               label=f"set-point ±{band * 100:g} %")  # fmt: skip
    ax.axhline(setpoint, color="C2", lw=0.8)
    ax.plot(t_arr, y, color="C0", lw=1.0, label="ω (motor/state)")
    _events(ax, events)
    ax.set_ylabel("speed ω, rad/s")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, out)


def plot_current(
    path: str | os.PathLike[str],
    t: np.ndarray,
    current: np.ndarray,
    *,
    predicted: Sequence[tuple[float, float, float]] = (),
    events: Sequence[float] = (),
    title: str = "",
) -> Path:
    """Armature current against time, with the static prediction of each load phase.

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    t : numpy.ndarray
        Sample times, s from the set-point step.
    current : numpy.ndarray
        Armature current i_a (motor/state effort), A, same length as ``t``.
    predicted : sequence of (float, float, float), optional
        ``(start s, end s, current A)``: the steady current of each phase, drawn dashed.
    events : sequence of float, optional
        Load switching instants, s.
    title : str, optional
        Figure title.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    out = png_path(path)
    t_arr, i = _pair(t, current, "current")
    fig, ax = _axes(title)
    ax.plot(t_arr, i, color="C1", lw=1.0, label="i_a (motor/state effort)")
    for k, (start, end, value) in enumerate(predicted):
        ax.plot([start, end], [value, value], "k--", lw=0.8,
                label="static prediction" if k == 0 else None)  # fmt: skip
    _events(ax, events)
    ax.set_ylabel("armature current, A")
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, out)


def plot_load(
    path: str | os.PathLike[str],
    schedule: LoadSchedule,
    t_end: float,
    *,
    title: str = "",
) -> Path:
    """The applied load torque against time, a staircase from 0 to ``t_end``.

    Parameters
    ----------
    path : str or os.PathLike
        Output file, ``.png``.
    schedule : LoadSchedule
        The load-torque steps, times in s from the set-point step, N·m.
    t_end : float
        End of the run, s, > 0.
    title : str, optional
        Figure title.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    out = png_path(path)
    if not (np.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be a positive number of s, got {t_end}")
    times = [0.0, *(s for s in schedule.times if 0.0 < s < t_end), t_end]
    torques = [schedule.torque_at(s) for s in times]
    fig, ax = _axes(title)
    ax.step(times, torques, where="post", color="C3", lw=1.2, label="load torque M_R")
    _events(ax, [s for s in schedule.times if 0.0 < s < t_end])
    ax.set_ylabel("load torque, N·m")
    top = max(max(torques), 0.0)
    ax.set_ylim(-0.05 * top - 1e-12, 1.15 * top + 1e-12)
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, out)


def _pair(t: np.ndarray, y: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Both as finite 1-D float arrays of one non-zero length; ValueError otherwise."""
    t_arr = np.asarray(t, dtype=float)
    y_arr = np.asarray(y, dtype=float)
    if t_arr.ndim != 1 or t_arr.size == 0 or t_arr.shape != y_arr.shape:
        raise ValueError(
            f"t and {name} must be non-empty 1-D arrays of one length, got shapes "
            f"{t_arr.shape} and {y_arr.shape}"
        )
    if not (np.all(np.isfinite(t_arr)) and np.all(np.isfinite(y_arr))):
        raise ValueError(f"t and {name} must be finite")
    return t_arr, y_arr


def _axes(title: str) -> tuple[Figure, Axes]:
    fig = Figure(figsize=_SIZE)
    ax = fig.add_subplot()
    ax.grid(True, lw=0.3)
    ax.set_xlabel("time from the set-point step, s")
    if title:
        ax.set_title(title, fontsize=9)
    return fig, ax


def _events(ax: Axes, events: Sequence[float]) -> None:
    for k, s in enumerate(events):
        ax.axvline(s, color="0.4", ls=":", lw=1.0, label="load switched" if k == 0 else None)


def _save(fig: Figure, out: Path) -> Path:
    """These figures are laid out tightly (not constrained) before they are written."""
    fig.tight_layout()
    return save_png(fig, out)
