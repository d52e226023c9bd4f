"""``ncs-testbed critical-gain``: the gain at the stability limit at a fixed delay.

The exact K* (with e^{-sT}) and that of each Padé (1–6) and cascaded-lag (1–10) approximation of
the delay, with its error: document 002, chapter IV, compares the two families this way.
"""

from __future__ import annotations

import argparse
import math

from ncs_testbed.cli._common import emit_json
from ncs_testbed.cli.loop_options import add_plant_options, loop_from_args
from ncs_testbed.margins.critical_gain import CriticalGainTable, critical_gain_table

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``critical-gain`` subparser."""
    p = sub.add_parser(
        "critical-gain",
        help="the loop gain at the stability limit for a fixed delay, exact and approximated",
        description="K* such that K*·L(s)e^{-sT} has roots on the imaginary axis, exact and "
        "with Padé 1-6 and cascaded lags 1-10 in place of e^{-sT} (document 002, ch. IV). "
        "K* multiplies the whole loop: with --gain 1 it is the critical gain itself.",
    )
    add_plant_options(p, delay_required=True)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compute and print; returns the exit code."""
    table = critical_gain_table(loop_from_args(args))
    if args.json:
        emit_json(table.to_dict())
    else:
        print(as_text(table))
    return 0


def as_text(table: CriticalGainTable) -> str:
    """The exact K* and one line per approximation."""
    ex = table.exact
    head = f"Critical gain of {table.label}, T = {table.delay:g} s"
    if math.isinf(ex.k):
        lines = [head, "  exact: none (stable for every gain k > 0)"]
    else:
        lines = [head, f"  exact         K* = {ex.k:.9g}   ω = {ex.omega:.6g} rad/s"]
    lines.append(f"  {'model':<16}{'K*':>14}{'ω (rad/s)':>12}{'K* − exact':>13}{'rel. error':>12}")
    for r in table.rows:
        kind, order = r.gain.method.split("-")
        name = f"{'Padé' if kind == 'pade' else 'cascaded lag'} {order}"
        lines.append(
            f"  {name:<16}{r.gain.k:>14.9g}{r.gain.omega:>12.5g}{r.error:>13.2e}"
            f"{r.relative_error:>12.2e}"
        )
    return "\n".join(lines)
