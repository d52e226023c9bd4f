"""``ncs-testbed criteria``: Hurwitz, Mikhailov, Nyquist and Bode on one loop, with its delay.

Each criterion gives its verdict and numbers (and, with ``--out``, its figure); a last line says
whether all that apply agree with the exact direct method, and names those that do not apply
(Hurwitz and Mikhailov with T > 0, Bode where its simple form is not proven).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ncs_testbed.cli._common import emit_json
from ncs_testbed.cli.loop_options import add_plant_options, loop_from_args
from ncs_testbed.margins.criteria.agreement import CriteriaReport, assess

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``criteria`` subparser."""
    p = sub.add_parser(
        "criteria",
        help="Hurwitz, Mikhailov, Nyquist and Bode criteria with the delay, against τ*",
        description="The classical stability criteria of document 003 on the loop "
        "L(s)e^{-sT}, each checked against the exact direct method of document 000; Bode "
        "margins also under Padé 1-6 and cascaded lags 1-10 (document 002).",
    )
    add_plant_options(p)
    p.add_argument("--out", default=None, metavar="DIR", help="write each criterion's figure here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Assess, print, draw; returns the exit code (0 also when the loop is unstable)."""
    report = assess(loop_from_args(args))
    figures = _figures(report, Path(args.out)) if args.out else {}
    if args.json:
        emit_json({**report.to_dict(), "figures": {k: str(v) for k, v in figures.items()}})
    else:
        print(as_text(report, figures))
    return 0


def as_text(report: CriteriaReport, figures: dict[str, Path] | None = None) -> str:
    """The report: the reference, one block per criterion, the approximations, agreement."""
    d, loop = report.direct, report.loop
    ref = (
        f"τ* = {d.tau_star:.9g} s at ω_c = {d.omega_c:.6g} rad/s"
        if math.isfinite(d.tau_star)
        else f"{d.classification}, no finite τ*"
    )
    lines = [
        f"Stability criteria of {loop.label or loop.open_loop.describe()}, T = {loop.delay:g} s",
        f"  direct method (reference): {ref}; {'stable' if report.stable else 'unstable'} at T",
    ]
    for v in report.verdicts:
        state = "n/a" if not v.applicable else ("stable" if v.stable else "unstable")
        mark = "" if not v.applicable else ("  [agrees]" if v.agrees else "  [DISAGREES]")
        lines.append(f"  {v.name + ':':<11}{state:<9}{v.note}{mark}")
    if not report.approximations:
        lines.append(f"  Bode margins with e^{{-sT}} replaced: {report.approximations_note}")
        lines.append(report.agreement_line())
        return "\n".join(lines)
    lines.append("  Bode margins with e^{-sT} replaced (error of the delay margin vs exact):")
    lines.append(
        f"    {'model':<16}{'GM (dB)':>10}{'ω_pc':>10}{'PM (°)':>10}{'ω_gc':>10}"
        f"{'delay margin (s)':>18}{'error (s)':>11}"
    )
    for r in report.approximations:
        name = (
            "exact" if r.kind == "exact" else f"{'Padé' if r.kind == 'pade' else 'lag'} {r.order}"
        )
        error = "" if r.kind == "exact" else f"{r.delay_margin_error:>11.2e}"
        lines.append(
            f"    {name:<16}{r.gain_margin_db:>10.4g}{r.phase_crossover:>10.5g}"
            f"{r.phase_margin:>10.5g}{r.gain_crossover:>10.5g}{r.delay_margin:>18.9g}{error}"
        )
    lines.append(report.agreement_line())
    if figures:
        lines.append("Figures: " + ", ".join(str(p) for p in figures.values()))
    return "\n".join(lines)


def _figures(report: CriteriaReport, out: Path) -> dict[str, Path]:
    """Each applicable criterion's PNG in ``out``."""
    from ncs_testbed.experiments.bode_figures import bode_figure
    from ncs_testbed.experiments.criteria_figures import (
        hurwitz_figure,
        mikhailov_figure,
        nyquist_figure,
    )

    out.mkdir(parents=True, exist_ok=True)
    drawn: dict[str, Path] = {}
    if report.hurwitz.applicable:
        drawn["hurwitz"] = hurwitz_figure(report.hurwitz, out / "hurwitz.png")
    if report.mikhailov.applicable:
        drawn["mikhailov"] = mikhailov_figure(report.mikhailov, out / "mikhailov.png")
    if report.nyquist is not None:
        drawn["nyquist"] = nyquist_figure(report.loop, report.nyquist, out / "nyquist.png")
    drawn["bode"] = bode_figure(report.loop, report.bode, out / "bode.png")
    return drawn
