"""The report of a wall-mode onset: σ against τ with the regression, and the loop as it ran.

``report.md`` in the onset's folder, with three figures:

- ``sigma_vs_tau.png``: every run's σ with its standard error against the loop delay it had
  (configured + measured latency), the regression line and its confidence band, the interval
  on τ_loop, the prediction for the loop as it ran (τ*_h at its mean sample interval), τ*_h
  at the nominal interval and τ*;
- ``latency.png``: histograms of the extra delay on each path (sensor → controller and
  controller → actuator) of the run nearest τ_obs;
- ``sample_interval.png``: the histogram of that run's motor sample intervals.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ncs_testbed.experiments.noisy_search import confidence_band
from ncs_testbed.experiments.runner import split_delay_ns
from ncs_testbed.experiments.wall_onset import WallOnsetResult
from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.recording.arrays import load

__all__ = ["hop_samples", "write_wall_report"]

_DPI = 110


def hop_samples(
    mcap: str | Path, delay: float, start_ns: int | None = None, duration_s: float | None = None
) -> dict[str, np.ndarray]:
    """Per-sample extra delays of one wall run and its sample intervals, s.

    Each speed sample carries the motor's stamp to the controller (``controller/measurement``,
    after the feedback relay) and, copied into the command, back to the motor
    (``motor/command``, after the feedforward relay); the recorder logs each on arrival. The
    extra delay of a path is its arrival time minus the stamp minus its configured delay (as
    :mod:`ncs_testbed.experiments.as_run` measures it).

    Parameters
    ----------
    mcap : str or pathlib.Path
        The run's recording.
    delay : float
        The total configured delay τ_B + τ_F, s (split as the runner splits it).
    start_ns, duration_s : int and float, optional
        The window: from the set-point step, for the run's length.

    Returns
    -------
    dict
        ``sensor_to_controller``, ``controller_to_actuator``, ``sample_interval`` arrays (s).
    """
    tau_b, tau_f = (v * 1e-9 for v in split_delay_ns(delay))
    rec = load(mcap, ["/motor/state", "/controller/measurement", "/motor/command"])
    state = rec.topics["/motor/state"]
    meas = rec.topics.get("/controller/measurement")
    cmd = rec.topics["/motor/command"]
    lo = start_ns if start_ns is not None else int(state.stamp_ns.min())
    hi = lo + round(duration_s * 1e9) if duration_s is not None else int(state.stamp_ns.max())
    stamps = np.unique(state.stamp_ns[(state.stamp_ns >= lo) & (state.stamp_ns <= hi)])
    out = {"sample_interval": np.diff(stamps) * 1e-9}
    total = _by_stamp(cmd.stamp_ns, cmd.log_time_ns, lo, hi)
    if meas is not None and meas.stamp_ns is not None:
        sensor = _by_stamp(meas.stamp_ns, meas.log_time_ns, lo, hi)
        common = np.intersect1d(list(sensor), list(total))
        s = np.array([sensor[k] - k for k in common]) * 1e-9 - tau_b
        a = np.array([total[k] - k for k in common]) * 1e-9 - tau_b - tau_f
        out["sensor_to_controller"] = s
        out["controller_to_actuator"] = a - s
    return out


def _by_stamp(stamps: np.ndarray, logs: np.ndarray, lo: int, hi: int) -> dict[int, int]:
    """The first arrival (log time, ns) of each stamp within [lo, hi]."""
    order = np.argsort(logs, kind="stable")
    first: dict[int, int] = {}
    for k in order:
        st = int(stamps[k])
        if lo <= st <= hi and st not in first:
            first[st] = int(logs[k])
    return first


def write_wall_report(
    result: WallOnsetResult, out: Path, *, figures: bool = True
) -> dict[str, Path]:
    """Write ``report.md`` (and, with ``figures``, the three PNGs) into ``out``.

    Returns
    -------
    dict
        Name → path of every file written.
    """
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    d = result.as_dict()
    (out / "onset.json").write_text(json.dumps(finite_or_none(d), indent=2) + "\n")
    files["json"] = out / "onset.json"
    if figures:
        files["sigma_vs_tau"] = _sigma_figure(result, out / "sigma_vs_tau.png")
        nearest = min(result.runs, key=lambda r: abs(r.delay - result.configured[0]))
        hops = hop_samples(nearest.mcap, nearest.delay, _start(nearest), result.settings.duration)
        files["latency"] = _latency_figure(hops, out / "latency.png")
        files["sample_interval"] = _interval_figure(hops, out / "sample_interval.png")
    files["report"] = out / "report.md"
    files["report"].write_text(_markdown(d, files), encoding="utf-8")
    return files


def _start(run: object) -> int | None:
    """The set-point step of a run, ns (its as-run window), if measured."""
    as_run = getattr(run, "as_run", None)
    return None if as_run is None else int(as_run.window_start_ns)


def _sigma_figure(result: WallOnsetResult, path: Path) -> Path:
    """σ of every run against its loop delay: all runs, and a zoom on the window fitted."""
    c = result.crossing
    fig = Figure(figsize=(11.0, 4.6), dpi=_DPI, layout="constrained")
    whole, zoom = fig.subplots(1, 2)
    ev = np.array([e[:2] for e in c.evaluations], dtype=float)
    used = np.array([i in set(c.runs_used) for i in range(len(ev))], dtype=bool)
    for ax in (whole, zoom):
        _sigma_panel(ax, result, ev, used)
    whole.set_title("every run", fontsize=10)
    whole.legend(fontsize=7, loc="upper left")
    fitted = ev[used] if used.any() else ev
    if fitted.size and c.bounded:
        # The window the line was fitted over, and the runs in it.
        lo, hi = fitted[:, 0].min(), fitted[:, 0].max()
        pad = 0.1 * (hi - lo) or 1e-5
        zoom.set_xlim((lo - pad) * 1e3, (hi + pad) * 1e3)
        y = fitted[np.isfinite(fitted[:, 1]), 1]
        if y.size:
            ypad = 0.1 * (y.max() - y.min()) or 0.01
            zoom.set_ylim(y.min() - ypad, y.max() + ypad)
    zoom.set_title("the runs fitted", fontsize=10)
    fig.suptitle("Wall-mode onset: σ of every run against the loop delay it had", fontsize=11)
    fig.savefig(path)
    return path


def _sigma_panel(ax, result: WallOnsetResult, ev: np.ndarray, used: np.ndarray) -> None:
    """One panel: the runs (no error bars: the fit weights them equally), line, band, marks."""
    c = result.crossing
    ms = 1e3
    if ev.size:
        ax.plot(ev[used, 0] * ms, ev[used, 1], "o", ms=4, color="C0", label="runs fitted")
        if (~used).any():
            ax.plot(ev[~used, 0] * ms, ev[~used, 1], "o", ms=4, color="0.6",
                    label="runs outside the window")  # fmt: skip
        finite = ev[np.isfinite(ev[:, 0])]
        span = np.linspace(finite[:, 0].min(), finite[:, 0].max(), 400)
        lo, hi = confidence_band(c, span)
        ax.plot(span * ms, c.intercept + c.slope * (span - c.line_center), color="C1",
                label="regression")  # fmt: skip
        ax.fill_between(span * ms, lo, hi, color="C1", alpha=0.2, label=f"{c.confidence:.0%} band")
        sigma = finite[np.isfinite(finite[:, 1]), 1]  # a failed fit's σ is NaN here
        if sigma.size:
            # Scaled to the runs, not to the band's far ends.
            pad = 0.1 * float(np.ptp(sigma)) or 0.01
            ax.set_ylim(sigma.min() - pad, sigma.max() + pad)
    if c.bounded:
        ax.axvspan(c.ci_low * ms, c.ci_high * ms, color="C2", alpha=0.15,
                   label=f"τ_loop {c.confidence:.0%} interval")  # fmt: skip
    ax.axvline(c.root * ms, color="C2", label=f"τ_loop = {c.root * ms:.3f} ms")
    pred = result.predicted_loop
    ax.axvline(pred * ms, color="C3", ls="--", label=f"prediction, as run = {pred * ms:.3f} ms")
    p = result.prediction
    ax.axvline(p["tau_star_sampled"] * ms, color="k", ls=":", label="τ*_h (nominal h)")
    ax.axvline(p["tau_star"] * ms, color="0.5", ls=":", label="τ*")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("loop delay: configured total + measured extra latency (ms)")
    ax.set_ylabel("growth rate σ (1/s)")
    ax.grid(True, alpha=0.3)


def _latency_figure(hops: dict[str, np.ndarray], path: Path) -> Path:
    fig = Figure(figsize=(7.5, 3.6), dpi=_DPI, layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, name in zip(axes, ("sensor_to_controller", "controller_to_actuator"), strict=True):
        values = hops.get(name)
        if values is None or not values.size:
            ax.text(0.5, 0.5, "not measured", ha="center", transform=ax.transAxes)
            continue
        ax.hist(values * 1e3, bins=60, color="C0")
        ax.axvline(float(np.mean(values)) * 1e3, color="C3", label="mean")
        ax.axvline(float(np.median(values)) * 1e3, color="C2", ls="--", label="median")
        ax.set_xlabel(f"{name.replace('_', ' ')}: extra delay (ms)")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("samples")
    fig.suptitle("Extra delay per path, run nearest τ_obs", fontsize=10)
    fig.savefig(path)
    return path


def _interval_figure(hops: dict[str, np.ndarray], path: Path) -> Path:
    fig = Figure(figsize=(6.0, 3.6), dpi=_DPI, layout="constrained")
    ax = fig.subplots()
    values = hops["sample_interval"] * 1e3
    ax.hist(values, bins=80, color="C0")
    ax.set_yscale("log")
    ax.set_xlabel("motor sample interval (ms)")
    ax.set_ylabel("intervals")
    ax.set_title(
        f"Sample interval: mean {values.mean():.4f} ms, std {values.std():.4f} ms",
        fontsize=10,
    )
    ax.grid(True, alpha=0.3)
    fig.savefig(path)
    return path


def _markdown(d: dict, files: dict[str, Path]) -> str:
    def ms(v: float | None) -> str:
        return "n/a" if v is None or not math.isfinite(v) else f"{v * 1e3:.3f} ms"

    lo, hi = d["tau_observed_ci"]
    llo, lhi = d["tau_loop_observed_ci"]
    level = f"{d['confidence'] * 100:g} %"
    lines = [
        f"# Wall-mode onset: Kp = {d['kp']:g}, Ki = {d['ki']:g} ({d['motor']})",
        "",
        f"- Loop delay at the onset (configured + measured extra latency, per run): "
        f"τ_loop = {ms(d['tau_loop_observed'])}, {level} interval {ms(llo)} – {ms(lhi)} "
        f"(half-width {d['relative_halfwidth'] * 100:.2f} % of τ*_h); {d['runs_used']} of "
        f"{len(d['runs'])} runs in the regression, stopped by {d['stopped_by']}, "
        f"{d['wall_time_s']:.0f} s.",
        f"- Prediction for the loop as it ran: τ*_h at its mean sample interval "
        f"{ms(d['h_effective_s'])} is {ms(d['predicted_mean_timing'])} "
        f"({'inside' if d['mean_timing_inside'] else 'outside'} the interval); the runs' "
        f"recorded timing, replayed through the loop's model, moves it by "
        f"{d['timing_shift_s'] * 1e3:+.4f} ms (standard error "
        f"{d['timing_shift_se_s'] * 1e3:.4f}) to {ms(d['predicted_loop'])}, "
        f"{'inside' if d['prediction_inside'] else 'outside'} the interval.",
        f"- Configured delay at the onset: τ_obs = {ms(d['tau_observed'])}, {level} interval "
        f"{ms(lo)} – {ms(hi)}, at the runs' mean extra latency {ms(d['latency_extra_s'])} "
        f"(standard error {ms(d['latency_extra_se_s'])}, in the interval); predicted "
        f"{ms(d['predicted_as_run'])}.",
        f"- ω_obs = {d['omega_observed']:.4f} rad/s, interval "
        f"{d['omega_observed_ci'][0]:.4f} – {d['omega_observed_ci'][1]:.4f} rad/s.",
        f"- τ*_h (nominal sampling) = {ms(d['tau_star_sampled'])}; τ* = {ms(d['tau_star'])}.",
        "",
        "Included in the prediction: the mean sample interval (in τ*_h), each run's own mean "
        "extra latency (in its loop delay), and the rest of its timing (the latency's "
        "variation, the sampling jitter and the missed ticks), by replaying the recorded "
        "sample instants and command arrivals through the motor's model and the PI law "
        "(`ncs_testbed/experiments/timing_replay.py`). Their first-order estimates, for "
        "comparison: "
        + ", ".join(
            f"{name} {v * 1e3:+.4f} ms" for name, v in d["first_order_timing_estimates"].items()
        )
        + ". Left out, measured as a shift of the onset (standard error):",
        "",
    ]
    lines += [
        f"- {name}: {v * 1e3:+.4f} ms ({d['left_out_se'][name] * 1e3:.4f})"
        for name, v in d["left_out"].items()
    ]
    for key, title in (
        ("sigma_vs_tau", "σ against τ"),
        ("latency", "Extra delay per path"),
        ("sample_interval", "Sample interval"),
    ):
        if key in files:
            lines += ["", f"## {title}", "", f"![{title}]({files[key].name})"]
    lines += ["", "## Runs", "", "| # | configured τ (ms) | σ (1/s) | σ se | ω (rad/s) "
              "| latency (ms) |", "|---|---|---|---|---|---|"]  # fmt: skip
    for i, r in enumerate(d["runs"], 1):
        fit = r["fit"]
        lat = r.get("latency_extra_s")
        lines.append(
            f"| {i} | {r['delay'] * 1e3:.3f} | {_num(r['sigma'])} | {_num(fit.get('sigma_se'))} "
            f"| {_num(r['omega'])} | {'' if lat is None else f'{lat * 1e3:.3f}'} |"
        )
    return "\n".join(lines) + "\n"


def _num(v: float | None) -> str:
    return "" if v is None or not math.isfinite(v) else f"{v:.4g}"
