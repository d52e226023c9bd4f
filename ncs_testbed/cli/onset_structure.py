"""``ncs-testbed onset --system structure``: μ_obs (``--over mu``) or α_obs (``--over delay``).

The real nodes run in lockstep at each gain (or delay scale) the search asks for; every run is
recorded, and its crossing mode is fitted (:mod:`ncs_testbed.experiments.structure_onset`). The
result is printed beside μ*_h, μ* and the paper's closed form (or α*_h and α*).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from dataclasses import replace
from datetime import datetime
from pathlib import Path
from typing import Any

from ncs_testbed.cli._common import emit_result
from ncs_testbed.cli.margin_structure import structure_layout_from_args
from ncs_testbed.cli.structure_options import preset_name
from ncs_testbed.cli.values import bounded
from ncs_testbed.experiments.capacity import default_workers
from ncs_testbed.experiments.structure_onset import StructureOnsetError, find_structure_onset
from ncs_testbed.experiments.structure_runner import StructureRunSettings
from ncs_testbed.ros.lockstep_loop import reusing_loops
from ncs_testbed.ros.lockstep_run import LockstepRunError
from ncs_testbed.spec import SpecError

__all__ = ["add_onset_options", "run_structure_onset"]

DEFAULT_DURATION_S = 4.0  # simulated s per run: 25 periods of Ex. 6.2's 39 rad/s crossing


def add_onset_options(p: argparse.ArgumentParser) -> None:
    """The structure onset's own options on the ``onset`` parser."""
    g = p.add_argument_group("structure onset (--system structure)")
    g.add_argument(
        "--over", choices=("mu", "delay"), default="mu",
        help="mu: the gain at the given delays; delay: the delay scale α at the gain --mu",
    )  # fmt: skip
    g.add_argument(
        "--figure-mu", type=bounded(0.0, 1e6), nargs="+", default=None, metavar="MU",
        help="gains of the response figures (default 0, μ_obs/2, 1.2·μ_obs)",
    )  # fmt: skip


def settings_from_args(args: argparse.Namespace) -> StructureRunSettings:
    """The run settings the options describe (raises SpecError for a bad layout)."""
    if args.time_mode != "lockstep":
        raise SpecError("the structure onset runs in lockstep (--time-mode lockstep)")
    if args.over == "delay" and args.mu is None:
        raise SpecError("--over delay needs the fixed gain --mu")
    layout = structure_layout_from_args(args)
    settings = StructureRunSettings(
        preset=preset_name(args),
        actuator=layout.actuator,
        sensors=layout.sensors,
        pid=layout.pid,
        integrator=args.integrator,
        rate_hz=1.0 / args.sample_period,
    )
    if args.duration is not None:
        if not args.duration > settings.fit_start + 1:
            raise SpecError(f"--duration must be > {settings.fit_start + 1:g} s")
        settings = replace(settings, duration=args.duration)
    else:
        settings = replace(settings, duration=DEFAULT_DURATION_S)
    return settings


def run_structure_onset(args: argparse.Namespace) -> int:
    """Find the structure onset, write its report, print the comparison."""
    settings = settings_from_args(args)
    from ncs_testbed.experiments.structure_report import write_structure_report  # matplotlib

    out = Path(args.out or f"results/structure-onset-{datetime.now():%Y%m%d-%H%M%S}")
    workers = args.workers or default_workers()
    rtol = args.rtol if args.rtol is not None else 1e-6
    try:
        # The search's runs and the figures' share the loops' processes.
        with contextlib.ExitStack() as stack:
            loops = (
                None if args.fresh_processes else stack.enter_context(reusing_loops(out / "loops"))
            )
            result = find_structure_onset(
                settings, out, over=args.over, mu=args.mu, workers=workers, rtol=rtol,
                max_runs=args.max_runs,
            )  # fmt: skip
            files = write_structure_report(
                result, out, figure_gains=args.figure_mu, figures=not args.no_figures,
                workers=workers,
            )  # fmt: skip
    except (StructureOnsetError, LockstepRunError, RuntimeError) as exc:
        print(f"ncs-testbed onset: error: {exc}", file=sys.stderr)
        return 1
    d = result.as_dict()
    if loops is not None:
        d["process_starts"] = loops.starts
        d["loop_events"] = loops.events
    emit_result(d, files, args.json, lambda: summary_text(d, out))
    return 0


def _pct(v: Any) -> str:
    if not isinstance(v, (int, float)):
        return "n/a"
    return f"{v * 100:+.1e} %" if abs(v) < 1e-5 else f"{v * 100:+.4f} %"


def _num(v: Any, fmt: str = ".6f") -> str:
    return format(v, fmt) if isinstance(v, (int, float)) else "n/a"


def summary_text(d: dict[str, Any], out: Path) -> str:
    """The printed comparison of an onset with its predictions."""
    s, p, rel, orel = d["settings"], d["predictions"], d["rel_diff"], d["omega_rel_diff"]
    sensors = " ".join(f"{st}:{a:g}:{t:g}" for st, a, t in s["sensors"])
    sym, key = ("μ", "mu_star") if d["over"] == "mu" else ("α", "alpha_star")
    head = (
        f"Onset of the structure {s['preset']}, force on storey {s['actuator']}, sensors "
        f"{sensors}, K = {tuple(s['pid'])}, lockstep, h = {1e3 / s['rate_hz']:g} ms"
        + (f", μ = {d['mu']:g}" if d["mu"] is not None else "")
        + ":"
    )
    lines = [
        head,
        f"  {sym}_obs  = {_num(d['value'])}   η_obs = {_num(d['omega'], '.4f')} rad/s",
        f"  {sym}*_h   = {_num(p.get(key + '_sampled'))}   η_h   = "
        f"{_num(p.get('eta_sampled'), '.4f')} rad/s   {sym}_obs − {sym}*_h = "
        f"{_pct(rel.get(key + '_sampled'))}   η_obs − η_h = {_pct(orel.get('eta_sampled'))}",
        f"  {sym}*     = {_num(p.get(key))}   η     = {_num(p.get('eta'), '.4f')} rad/s   "
        f"{sym}_obs − {sym}*   = {_pct(rel.get(key))}",
    ]
    if d["over"] == "mu":
        label = p.get("paper_bound_label")
        lines.append(
            f"  paper    = {_num(p.get('paper_bound'))}   ({label or 'no closed form applies'})"
            + (f"   μ_obs − paper = {_pct(rel.get('paper_bound'))}" if label else "")
        )
    starts = d.get("process_starts")
    started = "" if starts is None else f", the loop's processes started {starts}×"
    lines.append(
        f"  {len(d['runs'])} search runs in {d['wall_time_s']:.1f} s{started}; "
        f"report: {out / 'report.md'}"
    )
    lines += [f"  loop event: {e}" for e in d.get("loop_events", [])]
    return "\n".join(lines)
