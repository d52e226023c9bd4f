"""The ``ncs-testbed`` command line: one subcommand module each, dispatched by :func:`main`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ncs_testbed import __version__
from ncs_testbed.cli import (
    approximations,
    inspect_cmd,
    margin,
    onset_cmd,
    replay_cmd,
    run,
    sweep_cmd,
    table,
)
from ncs_testbed.cli.values import OneLineParser

__all__ = ["main"]

_SUBCOMMANDS = (
    margin,
    table,
    approximations,
    run,
    onset_cmd,
    sweep_cmd,
    replay_cmd,
    inspect_cmd,
)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per subcommand module."""
    parser = OneLineParser(
        prog="ncs-testbed",
        description="Networked-control testbed: delay margins, and the delayed DC-motor loop.",
    )
    parser.add_argument("--version", action="version", version=f"ncs-testbed {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser
    )
    for module in _SUBCOMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ncs-testbed``; returns the process exit code (0 ok, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except ValueError as exc:  # MarginError, SpecError and the cores' config errors
        # Bad input is reported in one line, never as a traceback.
        print(f"ncs-testbed {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output folder that cannot be made, a file that cannot be read
        print(f"ncs-testbed {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
