"""Files an onset experiment leaves behind: ``onset.json``, the figures and ``report.md``."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ncs_testbed.experiments.figures import plot_quality, plot_sigma, plot_three_delays
from ncs_testbed.experiments.onset import OnsetResult
from ncs_testbed.jsonable import finite_or_none

__all__ = ["pct", "write_onset_report"]


def _ms(v: float | None, digits: int = 4) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v * 1e3:.{digits}f} ms"


def pct(v: float | None) -> str:
    """A relative difference in %, in e-notation when it is below 0.001 %."""
    if v is None or not math.isfinite(v):
        return "n/a"
    return f"{v * 100:+.1e} %" if abs(v) < 1e-5 else f"{v * 100:+.4f} %"


def write_onset_report(result: OnsetResult, out_dir: Path) -> dict[str, Path]:
    """Write ``onset.json``, ``three_delays.png``, ``sigma.png``, ``quality.png``, ``report.md``.

    Returns
    -------
    dict
        Name → path of every file written.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    d = result.as_dict()
    files = {"json": out_dir / "onset.json"}
    files["json"].write_text(json.dumps(finite_or_none(d), indent=2))
    search = sorted(result.runs, key=lambda r: r.delay)
    files["sigma"] = plot_sigma(
        out_dir / "sigma.png",
        [r.delay for r in search],
        [r.fit.sigma for r in search],
        tau_observed=result.tau_observed,
        tau_star=d["tau_star"],
        tau_star_sampled=d["tau_star_sampled"],
    )
    if result.extra_runs:
        below, above = result.extra_runs[0], result.extra_runs[1]
        near = min(search, key=lambda r: abs(r.delay - result.tau_observed))
        files["three_delays"] = plot_three_delays(
            out_dir / "three_delays.png",
            [
                {"label": f"stable, below τ_obs (σ = {below.fit.sigma:+.3f} 1/s)",
                 "delay": below.delay, "t": below.t, "speed": below.speed},
                {"label": f"at the onset τ_obs (σ = {near.fit.sigma:+.5f} 1/s)",
                 "delay": near.delay, "t": near.t, "speed": near.speed},
                {"label": f"unstable, above τ* (σ = {above.fit.sigma:+.3f} 1/s)",
                 "delay": above.delay, "t": above.t, "speed": above.speed},
            ],
        )  # fmt: skip
        quality_runs = sorted(
            (r for r in [*result.extra_runs, *search] if r.quality is not None),
            key=lambda r: r.delay,
        )
        files["quality"] = plot_quality(
            out_dir / "quality.png",
            [r.delay for r in quality_runs],
            [r.quality for r in quality_runs],
            tau_star=d["tau_star"],
        )
    files["report"] = out_dir / "report.md"
    files["report"].write_text(_markdown(result, d, files))
    return files


def _markdown(result: OnsetResult, d: dict, files: dict[str, Path]) -> str:
    s = result.settings
    lines = [
        f"# Observed instability onset: Kp = {s.kp:g}, Ki = {s.ki:g} ({s.motor} motor)",
        "",
        f"Time mode **{s.time_mode}**, sampling h = {1e3 / s.rate_hz:g} ms, PI form "
        f"**{s.integrator}**, {len(result.runs)} search runs of {s.duration:g} s "
        f"({'simulated' if s.time_mode == 'lockstep' else 'wall'}), each recorded to MCAP under "
        f"`runs/`; wall time {d['wall_time_s']:.1f} s"
        + (
            f"; the loop's processes were started {d['process_starts']}×"
            if d.get("process_starts") is not None
            else ""
        )
        + ".",
        *[f"Loop event: {e}." for e in d.get("loop_events", [])],
        "",
        "| quantity | value | observed − it |",
        "|---|---|---|",
        f"| observed onset τ_obs | {_ms(d['tau_observed'], 6)} | |",
        f"| continuous margin τ* (document 000, direct method) | {_ms(d['tau_star'], 6)} | "
        f"{pct(d['rel_diff_tau_star'])} |",
        f"| sampled-data margin τ*_h (this loop as run) | {_ms(d['tau_star_sampled'], 6)} | "
        f"{pct(d['rel_diff_tau_star_sampled'])} |",
        f"| observed frequency ω_obs | {d['omega_observed']:.4f} rad/s | |",
        f"| crossing frequency ω_c (continuous) | {d['omega_c']:.4f} rad/s | "
        f"{pct(d['rel_diff_omega_c'])} |",
        f"| crossing frequency ω_h (sampled) | {d['omega_sampled']:.4f} rad/s | |",
    ]
    if s.time_mode == "wall":
        lines += [
            f"| middleware latency (median command age − configured delay) | "
            f"{_ms(d.get('latency_extra_s'), 3)} | |",
            f"| τ_obs + latency vs τ*_h | {_ms(d.get('tau_observed_plus_latency'), 6)} | "
            f"{pct(d.get('rel_diff_tau_plus_latency_sampled'))} |",
        ]
    lines += [
        "",
        "Document 000 (§4.2) found the onset of its Simulink model at 0.04726 s against "
        "τ* = 0.04713 s (0.28 %). Here the loop is sampled and the controller discrete, so the "
        "exact prediction to compare with is τ*_h; τ* is its limit as h → 0.",
        "",
        "## Search runs",
        "",
        "| τ (ms) | σ (1/s) | ω (rad/s) | fit quality | recording |",
        "|---|---|---|---|---|",
    ]
    for r in sorted(result.runs, key=lambda r: r.delay):
        lines.append(
            f"| {r.delay * 1e3:.6f} | {r.fit.sigma:+.6f} | {r.fit.omega:.4f} | "
            f"{r.fit.quality:.6f} | `{Path(r.mcap).parent.name}/run.mcap` |"
        )
    if result.extra_runs:
        lines += [
            "",
            "## Figure runs",
            "",
            "The quality runs end one judging tail after the loop's exact model is steady to "
            "0.1 % of the step (`ncs_testbed/experiments/quality_runs.py`), at most the search's "
            "length; one whose recording has not settled is made again at the full length.",
            "",
            "| τ (ms) | length (s) | settled | overshoot (%) | recording |",
            "|---|---|---|---|---|",
        ]
        for r in result.extra_runs:
            q = r.quality
            length = "" if r.duration is None else f"{r.duration:.3f}"
            settled = "" if q is None else ("yes" if q.settled else "no")
            over = "" if q is None else f"{q.overshoot:.3f}"
            lines.append(
                f"| {r.delay * 1e3:.6f} | {length} | {settled} | {over} | "
                f"`{Path(r.mcap).parent.name}/run.mcap` |"
            )
    lines += ["", "## Figures", ""]
    captions = {
        "three_delays": "Recorded speed below, near and above the onset (document 000 Figs. 4–6).",
        "sigma": "Growth rate σ of the dominant mode against the delay, with its zero crossing.",
        "quality": "Quality of response against the delay: overshoot, peak time, settling time "
        "(2 % band) and steady-state error (documents 002 and 003).",
    }
    for key, caption in captions.items():
        if key in files:
            lines += [f"![{key}]({files[key].name})", "", caption, ""]
    return "\n".join(lines)


def write_sweep_report(
    rows: list[dict], out_dir: Path, *, pair: OnsetResult | None = None, title: str = ""
) -> dict[str, Path]:
    """``margin_table.png`` and ``report.md`` for a sweep (and the figures of one gain pair).

    Parameters
    ----------
    rows : list of dict
        The sweep's table rows (:data:`ncs_testbed.experiments.sweep.COLUMNS`).
    out_dir : pathlib.Path
        Where to write.
    pair : OnsetResult, optional
        A full onset (with its extra runs) whose figures the report shows.
    """
    import numpy as np

    from ncs_testbed.experiments.figures import plot_margin_table
    from ncs_testbed.experiments.grid import PARAMETERS

    # The run parameters besides the gains (a YAML grid's motor, delay model, ...): those that
    # vary are columns of the report's table, those that do not are said once.
    present = [k for k in PARAMETERS if k not in ("kp", "ki") and any(k in r for r in rows)]
    params = [k for k in present if len({json.dumps(r.get(k)) for r in rows}) > 1]
    same = [k for k in present if k not in params]

    def text(v: object) -> str:
        return f"{v:g}" if isinstance(v, float) else str(v)

    def label(r: dict) -> str:
        return ", ".join(
            [f"Kp = {r['kp']:g}", f"Ki = {r['ki']:g}"] + [f"{k} = {text(r.get(k))}" for k in params]
        )

    kps = sorted({r["kp"] for r in rows})
    kis = sorted({r["ki"] for r in rows})
    files = {}
    # The Table as curves, where the gains alone name the points.
    if len({(r["kp"], r["ki"]) for r in rows}) == len(rows):
        grids = {k: np.full((len(kps), len(kis)), np.nan) for k in ("tau_star", "tau_star_sampled",
                                                                     "tau_observed")}  # fmt: skip
        for r in rows:
            i, j = kps.index(r["kp"]), kis.index(r["ki"])
            for k, g in grids.items():
                v = r.get(k)
                g[i, j] = v if isinstance(v, (int, float)) else np.nan
        files["margin_table"] = plot_margin_table(
            out_dir / "margin_table.png",
            kps,
            kis,
            grids["tau_star"],
            grids["tau_star_sampled"],
            grids["tau_observed"],
            title=title or "Observed onset (markers) against τ* and τ*_h (lines)",
        )
    pair_files = write_onset_report(pair, out_dir / "pair") if pair is not None else {}
    ok = [r for r in rows if isinstance(r.get("tau_observed"), (int, float))]
    failed = [r for r in rows if r.get("error")]
    worst = max(ok, key=lambda r: abs(r["rel_diff_tau_star_sampled"]), default=None)
    worst_w = max(ok, key=lambda r: abs(r["rel_diff_omega_c"]), default=None)
    worst_h = max(ok, key=lambda r: abs(r.get("rel_diff_omega_sampled") or 0), default=None)
    lines = [
        "# Observed onset over the gain grid",
        "",
        f"{len(rows)} grid points, {len(ok)} with an observed onset, {len(failed)} failed. "
        "Each point is the zero of σ(τ), the growth rate of the dominant mode of the recorded "
        "speed, found by bracketing and secant steps over runs of the real ROS 2 nodes "
        "(lockstep unless stated), each recorded to MCAP.",
        "",
    ]
    if same and rows:
        lines += ["Every point: " + ", ".join(f"{k} = {text(rows[0].get(k))}" for k in same), ""]
    if worst is not None:
        gap = abs(worst["rel_diff_tau_star_sampled"]) * 100
        gap_w = abs(worst_w["rel_diff_omega_c"]) * 100
        gap_h = abs(worst_h.get("rel_diff_omega_sampled") or 0) * 100
        minutes = sum(r.get("wall_time_s") or 0 for r in rows) / 60
        lines += [
            f"- Largest |τ_obs − τ*_h| / τ*_h: **{gap:.2e} %** "
            f"({label(worst)}); the tolerance is 0.05 %.",
            f"- Largest |ω_obs − ω_c| / ω_c: **{gap_w:.3f} %** "
            f"({label(worst_w)}); the tolerance is 0.5 %.",
            f"- Largest |ω_obs − ω_h| / ω_h (the sampled loop's own crossing frequency): "
            f"**{gap_h:.2e} %** ({label(worst_h)}).",
            f"- Wall time of the points: {minutes:.1f} min in total (summed over points that "
            "ran side by side).",
        ]
    if "margin_table" in files:
        lines += [
            "",
            "![margin table](margin_table.png)",
            "",
            "τ against Ki for each Kp: the continuous margin τ* of document 000 (its Table, "
            "lines), the sampled-data margin τ*_h of the loop as run (dashed), and the observed "
            "onsets (markers). The table itself is `sweep.csv`.",
            "",
        ]
    if params:
        head = ["Kp", "Ki", *params, "τ*", "τ*_h", "τ_obs", "τ_obs vs τ*_h", "ω_obs", "runs"]
        lines += [
            "",
            "## Every point",
            "",
            "The table itself is `sweep.csv` (every grid parameter is a column).",
            "",
            "| " + " | ".join(head) + " |",
            "|" + "---|" * len(head),
        ]
        for r in rows:
            omega = r.get("omega_observed")
            cells = [
                f"{r['kp']:g}",
                f"{r['ki']:g}",
                *(text(r.get(k, "")) for k in params),
                _ms(r.get("tau_star")),
                _ms(r.get("tau_star_sampled")),
                _ms(r.get("tau_observed")) if not r.get("error") else "no onset",
                pct(r.get("rel_diff_tau_star_sampled")),
                f"{omega:.3f} rad/s" if isinstance(omega, (int, float)) else "n/a",
                str(r.get("runs") if r.get("runs") is not None else ""),
            ]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    if failed:
        lines += ["## Points without an onset", ""]
        lines += [f"- {label(r)}: {r['error']}" for r in failed]
        lines.append("")
    if pair_files:
        s = pair.settings
        lines += [
            f"## One gain pair in detail: Kp = {s.kp:g}, Ki = {s.ki:g}",
            "",
            "See [pair/report.md](pair/report.md) for its runs.",
            "",
        ]
        for key in ("three_delays", "sigma", "quality"):
            if key in pair_files:
                lines += [f"![{key}](pair/{pair_files[key].name})", ""]
    files["report"] = out_dir / "report.md"
    files["report"].write_text("\n".join(lines))
    return {**files, **{f"pair_{k}": v for k, v in pair_files.items()}}
