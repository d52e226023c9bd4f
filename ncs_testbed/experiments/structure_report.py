"""Files a structure onset leaves behind: ``onset.json``, the figures, their CSVs, ``report.md``.

The figures are document 001's: the top storey's displacement under ground motion for μ = 0,
a stable μ and an unstable μ (Figs. 4, 6, 10, 12), the control force of the stable run with the
incoming force (Figs. 5, 11), and the exact root locus against μ with the observed onset marked
(Figs. 2, 3, 7, 8, 9, 13). The response runs are lockstep runs of the real nodes under the
seeded synthetic ground motion (:mod:`shear_frame_sim.ground`; not the El Centro record).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ncs_testbed.experiments.report import pct
from ncs_testbed.experiments.structure_figures import (
    plot_control_force,
    plot_root_locus,
    plot_storey_response,
    write_traces_csv,
)
from ncs_testbed.experiments.structure_onset import StructureOnsetResult
from ncs_testbed.experiments.structure_runner import StructureOutcome, run_structure_at
from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.structure.root_locus import root_locus

__all__ = ["default_figure_gains", "write_structure_report"]

FIGURE_DURATION_S = 10.0  # simulated s of each ground-motion run (the record's strong phase)
CSV_EVERY = 10  # the figures' CSVs keep every 10th sample (100 Hz at 1 kHz); the MCAP has all
LOCUS_MU_MAX = 100.0  # document 001's loci run from μ = 0 to 100


def default_figure_gains(mu_obs: float) -> tuple[float, float, float]:
    """μ = 0, a stable μ (half the onset) and an unstable one (20 % above it), rounded."""
    return (0.0, float(round(0.5 * mu_obs)), float(round(1.2 * mu_obs)))


def _num(v: Any, fmt: str = ".9g") -> str:
    return format(v, fmt) if isinstance(v, (int, float)) and math.isfinite(v) else "n/a"


def _response_runs(
    result: StructureOnsetResult, out_dir: Path, gains: Sequence[float], workers: int
) -> list[StructureOutcome]:
    settings = replace(result.settings, ground="synthetic", duration=FIGURE_DURATION_S, kick=0.0)

    def one(i_mu: tuple[int, float]) -> StructureOutcome:
        i, mu = i_mu
        folder = out_dir / "runs" / f"ground_{i}_mu_{mu:g}"
        return run_structure_at(settings, mu, 1.0, folder, fit=False)

    with ThreadPoolExecutor(max(1, workers)) as pool:
        return list(pool.map(one, enumerate(gains)))


def write_structure_report(
    result: StructureOnsetResult,
    out_dir: Path,
    *,
    figure_gains: Sequence[float] | None = None,
    figures: bool = True,
    workers: int = 2,
) -> dict[str, Path]:
    """Write the onset's files under ``out_dir``; returns name → path of each.

    Parameters
    ----------
    result : StructureOnsetResult
        The onset found.
    out_dir : pathlib.Path
        Where to write (the response runs are recorded under ``out_dir/runs/``).
    figure_gains : sequence of float, optional
        The gains of the response figures (default :func:`default_figure_gains`); only for an
        onset over the gain.
    figures : bool
        Run and draw the figures (False: ``onset.json``, ``runs.csv`` and ``report.md`` only).
    workers : int
        Response runs side by side.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {"json": out_dir / "onset.json"}
    files["json"].write_text(json.dumps(result.as_dict(), indent=2))
    files["runs"] = write_traces_csv(
        out_dir / "runs.csv",
        {
            result.over: [o.mu if result.over == "mu" else o.alpha for o in result.runs],
            "sigma": [o.fit.sigma for o in result.runs],
            "omega": [o.fit.omega for o in result.runs],
        },
    )
    responses: list[StructureOutcome] = []
    if figures:
        layout = result.settings.layout(1.0)
        locus = root_locus(layout, mu_max=max(LOCUS_MU_MAX, 1.3 * result.value))
        observed = [(result.value, result.omega)] if result.over == "mu" else []
        files["root_locus"] = plot_root_locus(
            out_dir / "root_locus.png", locus.mu, locus.roots, observed=observed,
            title=f"closed-loop roots, μ from 0 to {locus.mu[-1]:g} (exact)", tracked=True,
        )  # fmt: skip
        if result.over == "mu":
            gains = tuple(figure_gains or default_figure_gains(result.value))
            responses = _response_runs(result, out_dir, gains, workers)
            files.update(_response_figures(result, out_dir, responses))
    files["report"] = out_dir / "report.md"
    files["report"].write_text(_markdown(result, files, responses))
    return files


def _response_figures(
    result: StructureOnsetResult, out_dir: Path, runs: list[StructureOutcome]
) -> dict[str, Path]:
    n = runs[0].trace.n
    top = n - 1
    panels = []
    for r in runs:
        kind = "no control" if r.mu == 0 else ("stable" if r.mu < result.value else "unstable")
        panels.append({"label": kind, "mu": r.mu, "t": r.trace.t, "x": r.trace.x[:, top]})
    files = {"storey": plot_storey_response(out_dir / "storey_response.png", panels, storey=n)}
    k = CSV_EVERY
    columns: dict[str, Any] = {"t": runs[0].trace.t[::k]}
    for r in runs:
        columns[f"x{n}_mu_{r.mu:g}"] = r.trace.x[: len(runs[0].trace.t), top][::k]
    files["storey_csv"] = write_traces_csv(out_dir / "storey_response.csv", columns)
    controlled = [r for r in runs if 0 < r.mu < result.value]
    if controlled:
        r = controlled[0]
        t = r.trace.t
        force = r.trace.force_at_samples()
        mass = float(result.settings.layout().frame.masses[0])
        ground = np.interp(t, r.trace.ground_t, r.trace.ground) if r.trace.ground.size else 0 * t
        files["force"] = plot_control_force(
            out_dir / "control_force.png", t, force, incoming=-mass * ground,
            label=f"control force on storey {result.settings.actuator}, μ = {r.mu:g}",
        )  # fmt: skip
        files["force_csv"] = write_traces_csv(
            out_dir / "control_force.csv",
            {"t": t[::k], "force": force[::k], "incoming": (-mass * ground)[::k]},
        )
    return files


def _markdown(
    result: StructureOnsetResult, files: dict[str, Path], responses: list[StructureOutcome]
) -> str:
    s = result.settings
    p = finite_or_none(result.predictions)
    sensors = ", ".join(f"{x.storey}:{x.weight:g}:{x.delay:g}" for x in s.sensors)
    what = "μ" if result.over == "mu" else "α"
    key = "mu_star" if result.over == "mu" else "alpha_star"
    rel = result.search.rel_diff
    orel = result.search.omega_rel_diff
    lines = [
        f"# Structure onset over {'the gain μ' if result.over == 'mu' else 'the delay scale α'}",
        "",
        f"Frame `{s.preset}`, force on storey {s.actuator}, sensors (storey:a:T) {sensors}, "
        f"K0 = {s.pid.K0:g}, K1 = {s.pid.K1:g}, K2 = {s.pid.K2:g}; lockstep, h = "
        f"{1e3 / s.rate_hz:g} ms, {s.integrator} integral"
        + (f"; fixed μ = {result.mu:g}" if result.mu is not None else "")
        + ".",
        "",
        "| | value | observed − value |",
        "|---|---|---|",
        f"| {what}_obs (observed, {len(result.runs)} runs) | {_num(result.value)} | |",
        f"| {what}\\*_h (sampled, exact) | {_num(p.get(key + '_sampled'))} | "
        f"{pct(rel.get(key + '_sampled'))} |",
        f"| {what}\\* (continuous, exact) | {_num(p.get(key))} | {pct(rel.get(key))} |",
    ]
    if result.over == "mu":
        label = p.get("paper_bound_label") or "none applies"
        lines.append(
            f"| paper's closed form ({label}) | {_num(p.get('paper_bound'))} | "
            f"{pct(rel.get('paper_bound'))} |"
        )
    lines += [
        f"| η_obs, rad/s | {_num(result.omega)} | |",
        f"| η_h (sampled) | {_num(p.get('eta_sampled'))} | {pct(orel.get('eta_sampled'))} |",
        f"| η (continuous) | {_num(p.get('eta'))} | {pct(orel.get('eta'))} |",
        "",
        f"Search: {len(result.runs)} lockstep runs in {result.wall_time_s:.1f} s of wall time; "
        "σ of the crossing mode by run in `runs.csv`, everything in `onset.json`.",
        "",
    ]
    if "root_locus" in files:
        lines += ["![root locus](root_locus.png)", ""]
    if responses:
        gains = ", ".join(f"{r.mu:g}" for r in responses)
        lines += [
            f"Top storey under the synthetic ground motion, μ = {gains} (`storey_response.csv`):",
            "",
            "![storey response](storey_response.png)",
            "",
        ]
    if "force" in files:
        lines += ["![control force](control_force.png)", ""]
    return "\n".join(lines)
