"""Argparse value types that refuse what no subcommand can use; a parser that errs in one line.

Every numeric option of ``ncs-testbed`` takes one of these types, never bare ``float`` (which
accepts ``nan`` and ``inf``) or bare ``int``; ``tests/test_cli_values.py`` holds the CLI to that.
Each type's name appears in the error, so the user sees what was expected.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import NoReturn

__all__ = [
    "OneLineParser",
    "bounded",
    "count",
    "finite",
    "nonnegative",
    "positive",
    "positive_count",
]


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def finite(text: str) -> float:
    """A finite float (NaN and infinities refused)."""
    return _number(text)


def positive(text: str) -> float:
    """A finite float > 0."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def nonnegative(text: str) -> float:
    """A finite float >= 0."""
    value = _number(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def bounded(low: float, high: float, *, low_open: bool = False) -> Callable[[str], float]:
    """A finite float in [low, high] (or (low, high] with ``low_open``)."""

    def check(text: str) -> float:
        value = _number(text)
        inside = (value > low if low_open else value >= low) and value <= high
        if not inside:
            left = "(" if low_open else "["
            raise argparse.ArgumentTypeError(f"must be in {left}{low:g}, {high:g}], got {text!r}")
        return value

    check.__name__ = f"bounded({low:g}, {high:g})"
    return check


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def count(text: str) -> int:
    """An integer >= 0."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def positive_count(text: str) -> int:
    """An integer >= 1."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text!r}")
    return value


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (and exit code 2).

    The default prints the whole usage block first, which buries the one line that matters in
    a log; ``--help`` still shows the usage.
    """

    def error(self, message: str) -> NoReturn:
        """Print ``prog: error: message`` and exit with code 2."""
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)
