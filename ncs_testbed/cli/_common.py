"""Options and output helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from dc_motor_sim.presets import MOTOR_PRESETS, get_motor
from ncs_testbed.cli.values import finite
from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.characteristic import loop_equation, paper_equation
from ncs_testbed.margins.quasipoly import QuasiPolynomial

__all__ = ["add_deprecated_alias", "add_loop_options", "emit_json", "equation_from_args"]


def add_deprecated_alias(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    old: str,
    new: str,
    *,
    dest: str,
    value_type: Any = str,
    metavar: str | None = None,
) -> None:
    """Keep ``old`` working for one release: it stores into ``dest`` and warns on stderr.

    The option is hidden from ``--help``; the warning is one line naming ``new``.
    """

    class _Deprecated(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            print(f"{parser.prog}: warning: {old} is deprecated, use {new}", file=sys.stderr)
            setattr(namespace, self.dest, values)

    parser.add_argument(
        old, dest=dest, type=value_type, metavar=metavar, action=_Deprecated, help=argparse.SUPPRESS
    )


def add_loop_options(parser: argparse.ArgumentParser, *, coefficients: bool = True) -> None:
    """--kp/--ki/--kd, --motor (with --alpha/--voltage for lab presets), --coefficients."""
    parser.add_argument("--kp", type=finite, default=0.3, help="proportional gain (default 0.3)")
    parser.add_argument(
        "--ki", type=finite, default=1.0, help="integral gain, 1/s (default 1.0; 0 = P control)"
    )
    parser.add_argument("--kd", type=finite, default=0.0, help="derivative gain, s (default 0)")
    parser.add_argument(
        "--motor",
        default="ayasun",
        choices=MOTOR_PRESETS,
        metavar="NAME",
        help="motor preset: ayasun (document 000) or lab-1 ... lab-12 (document 003)",
    )
    parser.add_argument(
        "--alpha", type=finite, default=2.5, help="lab motors: L_A coefficient of eq. 3.22"
    )
    parser.add_argument(
        "--voltage", type=finite, default=220.0, help="lab motors: rated armature voltage, V"
    )
    if coefficients:
        parser.add_argument(
            "--coefficients",
            choices=("physical", "paper"),
            default="physical",
            help="physical: from the motor constants; paper: document 000's printed equation",
        )


def equation_from_args(args: argparse.Namespace) -> QuasiPolynomial:
    """The characteristic equation that the loop options describe."""
    if getattr(args, "coefficients", "physical") == "paper":
        if args.motor != "ayasun" or args.kd != 0.0:
            raise ValueError("--coefficients paper applies to the ayasun motor under PI control")
        return paper_equation(args.kp, args.ki)
    motor = get_motor(args.motor, alpha=args.alpha, rated_voltage=args.voltage)
    return loop_equation(motor, args.kp, args.ki, args.kd)


def emit_json(obj: Any) -> None:
    """Print one JSON document; infinities and NaN become null."""
    json.dump(finite_or_none(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")
