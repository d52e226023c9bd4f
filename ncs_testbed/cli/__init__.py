"""The ``ncs-testbed`` command line: one subcommand module each, dispatched by :func:`main`.

A subcommand module is imported only when its subcommand runs: the theory of ``margin`` pulls in
scipy, and ``run`` the ROS launcher, and neither belongs in the start-up of the other (nor in
``ncs-testbed --help``). Every other subcommand gets a placeholder parser with the same name and
help line, so the top-level help, the list of choices and the errors are those of the full parser
(:func:`build_parser` with no argument, which the tests walk).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Collection, Sequence

from ncs_testbed import __version__
from ncs_testbed.cli.values import OneLineParser

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

# name → (module under ncs_testbed.cli, the one-line help its register() gives), in the order
# of the top-level help. A test checks each help line against the module's own.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "margin": ("margin", "exact delay margin, crossings and stability intervals of the PI loop"),
    "table": ("table", "recompute the published delay-margin Table and compare"),
    "approximations": (
        "approximations",
        "stability limit predicted by Padé (1-6) and cascaded-lag (1-10) delay models",
    ),
    "criteria": (
        "criteria_cmd",
        "Hurwitz, Mikhailov, Nyquist and Bode criteria with the delay, against τ*",
    ),
    "critical-gain": (
        "critical_gain_cmd",
        "the loop gain at the stability limit for a fixed delay, exact and approximated",
    ),
    "run": ("run", "run the delayed loop as separate ROS 2 processes over DDS"),
    "onset": (
        "onset_cmd",
        "find the delay at which the ROS loop goes unstable, against τ* and τ*_h",
    ),
    "sweep": (
        "sweep_cmd",
        "the observed onset over a gain grid (document 000's Table), in parallel",
    ),
    "replay": (
        "replay_cmd",
        "republish an MCAP recording paced by its log_time (like ros2 bag play)",
    ),
    "inspect": (
        "inspect_cmd",
        "summarise an MCAP recording: topics, rates, hop delays, relay drops",
    ),
}


def build_parser(full: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The top-level parser with one subparser per subcommand.

    Parameters
    ----------
    full : collection of str, optional
        The subcommands to register in full (importing their modules); the others get a
        placeholder with their help line. Default: every subcommand in full.
    """
    parser = OneLineParser(
        prog="ncs-testbed",
        description="Networked-control testbed: delay margins, and the delayed DC-motor loop.",
    )
    parser.add_argument("--version", action="version", version=f"ncs-testbed {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser
    )
    for name, (module, help_line) in SUBCOMMANDS.items():
        if full is None or name in full:
            importlib.import_module(f"{__name__}.{module}").register(sub)
        else:
            sub.add_parser(name, help=help_line)
    return parser


def _command(argv: Sequence[str]) -> str | None:
    """The subcommand ``argv`` names: its first word that is not an option (None if none)."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            # The top-level parser has no option that takes a value, so this is the command.
            return word if word in SUBCOMMANDS else None
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ncs-testbed``; returns the process exit code (0 ok, 2 bad input)."""
    words = sys.argv[1:] if argv is None else list(argv)
    command = _command(words)
    # No known subcommand (``--help``, a typo, nothing): the placeholders say all there is.
    parser = build_parser(() if command is None else (command,))
    args = parser.parse_args(words)
    try:
        return int(args.run(args) or 0)
    except ValueError as exc:  # MarginError, SpecError and the cores' config errors
        # Bad input is reported in one line, never as a traceback.
        print(f"ncs-testbed {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (``| head``): not an error of the command
        return 0
    except OSError as exc:  # an output folder that cannot be made, a file that cannot be read
        print(f"ncs-testbed {args.command}: error: {exc}", file=sys.stderr)
        return 2
