"""Options and output helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any

from dc_motor_sim.presets import MOTOR_PRESETS, get_motor
from ncs_testbed.cli.loop_options import MOTOR_DEFAULT_GAINS, loop_from_args
from ncs_testbed.cli.values import finite
from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.characteristic import loop_equation, paper_equation
from ncs_testbed.margins.quasipoly import QuasiPolynomial

__all__ = [
    "add_deprecated_alias",
    "add_loop_options",
    "emit_json",
    "emit_result",
    "equation_from_args",
]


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


def add_loop_options(
    parser: argparse.ArgumentParser, *, coefficients: bool = True, transfer_function: bool = False
) -> None:
    """--kp/--ki/--kd, --motor (with --alpha/--voltage for lab presets), --coefficients.

    With ``transfer_function``, also --num/--den (any rational plant, descending coefficients)
    and --gain (a constant-gain controller); the gains are then resolved by
    :func:`equation_from_args`: document 000's Kp = 0.3, Ki = 1.0 on a motor preset, unity
    feedback on a transfer function unless gains are given.
    """
    tf = transfer_function
    parser.add_argument(
        "--kp", type=finite, default=None if tf else 0.3, help="proportional gain (default 0.3)"
    )
    parser.add_argument(
        "--ki",
        type=finite,
        default=None if tf else 1.0,
        help="integral gain, 1/s (default 1.0; 0 = P control)",
    )
    parser.add_argument(
        "--kd", type=finite, default=None if tf else 0.0, help="derivative gain, s (default 0)"
    )
    parser.add_argument(
        "--motor",
        default=None if tf else "ayasun",
        choices=MOTOR_PRESETS,
        metavar="NAME",
        help="motor preset: ayasun (document 000, the default) or lab-1 ... lab-12 (document 003)",
    )
    if tf:
        parser.add_argument(
            "--num",
            type=finite,
            nargs="+",
            metavar="B",
            help="a plant given by its transfer function instead: numerator, descending "
            "powers of s (with --den), e.g. --num 1 --den 1 2 1; gains default to --gain 1",
        )
        parser.add_argument("--den", type=finite, nargs="+", metavar="A", help="its denominator")
        parser.add_argument("--gain", type=finite, help="constant-gain controller K")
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
    """The characteristic equation that the loop options describe.

    On a transfer-function plant (``--num/--den``) ``args.loop_label`` is set to describe it,
    and the gains stay as given; on a motor preset the unset gains get their defaults.
    """
    if getattr(args, "num", None) is not None or getattr(args, "den", None) is not None:
        if getattr(args, "coefficients", "physical") == "paper":
            raise ValueError("--coefficients paper applies to the ayasun motor, not --num/--den")
        loop = loop_from_args(args)
        args.loop_label = loop.label
        return loop.equation()
    if hasattr(args, "gain"):
        if args.gain is not None:
            raise ValueError("--gain is the controller of a --num/--den plant")
        args.motor = args.motor or "ayasun"
        for name, value in MOTOR_DEFAULT_GAINS.items():
            if getattr(args, name) is None:
                setattr(args, name, value)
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


def emit_result(
    d: dict[str, Any], files: dict[str, Any], as_json: bool, text: Callable[[], str]
) -> None:
    """Print a result: ``d`` with the ``files`` written, as JSON or as ``text()``."""
    d["files"] = {k: str(v) for k, v in files.items()}
    if as_json:
        emit_json(d)
    else:
        print(text())
