"""``ncs-testbed approximations``: Padé and cascaded-lag stability limits against the exact τ*."""

from __future__ import annotations

import argparse

from ncs_testbed.cli._common import add_loop_options, emit_json, equation_from_args
from ncs_testbed.margins.approximations import ApproximationLimit, approximation_table
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``approximations`` subparser."""
    p = sub.add_parser(
        "approximations",
        help="stability limit predicted by Padé (1-6) and cascaded-lag (1-10) delay models",
        description="Rational approximations of e^{-sτ} (document 002, ch. I) against exact τ*.",
    )
    add_loop_options(p, transfer_function=True)
    p.add_argument("--json", action="store_true", help="a JSON list of rows")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compute and print; returns the exit code."""
    equation = equation_from_args(args)
    exact = delay_margin(equation)
    if exact.classification != "delay-dependent":
        raise MarginError(
            f"the loop is {exact.classification}: there is no finite delay margin to approximate"
        )
    rows = approximation_table(equation, exact.tau_star)
    if args.json:
        emit_json([r.to_dict() for r in rows])
    else:
        print(_as_text(rows, exact.tau_star))
    return 0


def _as_text(rows: list[ApproximationLimit], tau_star: float) -> str:
    """One line per approximant: limit, crossing frequency, error."""
    lines = [
        f"Exact τ* = {tau_star:.9f} s (direct method)",
        f"{'model':<16}{'τ limit (s)':>14}{'ω (rad/s)':>12}{'error (s)':>13}{'rel. error':>12}",
    ]
    for r in rows:
        name = f"{'Padé' if r.kind == 'pade' else 'cascaded lag'} {r.order}"
        lines.append(
            f"{name:<16}{r.tau_limit:>14.9f}{r.omega:>12.3f}{r.error:>13.2e}"
            f"{r.relative_error:>12.2e}"
        )
    return "\n".join(lines)
