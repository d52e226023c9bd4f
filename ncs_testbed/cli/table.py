"""``ncs-testbed table``: the 150-entry delay-margin grid beside document 000's Table."""

from __future__ import annotations

import argparse
import csv
import sys

from ncs_testbed.cli._common import emit_json
from ncs_testbed.margins.paper import PAPER_KP
from ncs_testbed.margins.table import KNOWN_DISCREPANCIES, TOLERANCE, TableEntry, delay_margin_table

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``table`` subparser."""
    p = sub.add_parser(
        "table",
        help="recompute the published delay-margin Table and compare",
        description="τ* for Kp = 0.1..0.9, Ki = 0.1..3.0 beside document 000's Table.",
    )
    p.add_argument(
        "--coefficients",
        choices=("paper", "physical"),
        default="paper",
        help="paper (default): the printed equation of §4.1; physical: the motor constants",
    )
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="a JSON list of entries")
    fmt.add_argument("--csv", action="store_true", help="CSV with a header row")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compute and print; returns 0 (disagreements are reported, not failures)."""
    entries = delay_margin_table(args.coefficients)
    if args.json:
        emit_json([e.to_dict() for e in entries])
    elif args.csv:
        fields = list(entries[0].to_dict())
        writer = csv.DictWriter(sys.stdout, fieldnames=fields, lineterminator="\n")
        writer.writeheader()
        writer.writerows(e.to_dict() for e in entries)
    else:
        print(_as_text(entries, args.coefficients))
    return 0


def _as_text(entries: list[TableEntry], coefficients: str) -> str:
    """Grid of computed τ* with the paper's value, '*' marking a disagreement."""
    header = "Ki   " + "".join(f"{'Kp = ' + format(kp, 'g'):>22}" for kp in PAPER_KP)
    lines = [
        f"Delay margin τ* (s), {coefficients} coefficients: computed (paper), '*' = differs "
        f"by more than {TOLERANCE:.0e} s",
        header,
    ]
    by_ki: dict[float, list[TableEntry]] = {}
    for e in entries:
        by_ki.setdefault(e.ki, []).append(e)
    for ki, row in by_ki.items():
        cells = "".join(
            f"{e.tau_star:>12.5f} ({e.paper:.5f}){' ' if e.agrees else '*'}" for e in row
        )
        lines.append(f"{ki:<4.1f}{cells}")
    bad = [e for e in entries if not e.agrees]
    lines.append("")
    lines.append(f"{len(entries) - len(bad)} of {len(entries)} entries agree with the paper.")
    for e in bad:
        why = KNOWN_DISCREPANCIES.get((e.kp, e.ki), "")
        note = f": {why}" if why and coefficients == "paper" else ""
        lines.append(
            f"  Kp = {e.kp:g}, Ki = {e.ki:g}: computed {e.tau_star:.5f}, paper {e.paper:.5f}, "
            f"difference {e.difference:+.1e} s{note}"
        )
    return "\n".join(lines)
