"""Delay traces on disk: reading and parsing a CSV file of per-message delays (pure).

The file is either a single column of numbers, or has a header row with a column named ``delay``
or ``delay_s`` (other columns are ignored); one delay (s) per row. Blank lines and everything
after a ``#`` are ignored. The file is UTF-8; a byte-order mark is tolerated.
:meth:`delay_relay.models.TraceDelay.from_csv` replays the values as a delay model.
"""

from __future__ import annotations

import csv
import io
import math
import os
import stat

__all__ = ["MAX_TRACE_BYTES", "TraceFileError", "read_trace_csv"]

MAX_TRACE_BYTES = 64_000_000
"""A trace file larger than this is refused: about 4 million delays, over an hour at 1 kHz."""


class TraceFileError(ValueError):
    """A trace file cannot be read or holds no valid trace; the message names the file and line."""


def read_trace_csv(path: str | os.PathLike[str]) -> tuple[float, ...]:
    """Read the delays of a trace CSV file (format in the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.

    Returns
    -------
    tuple of float
        The delays (s) in file order, each finite and >= 0, at least one.

    Raises
    ------
    TraceFileError
        If the file cannot be read, holds no delay, a row is not a finite number >= 0, or the
        header names no ``delay``/``delay_s`` column (or more than one).
    """
    name = os.fspath(path)
    # Only a regular file: open() of a FIFO or a device blocks until a writer appears, which
    # would stall the node (and its parameter service) or the launcher.
    try:
        info = os.stat(name)
    except OSError as exc:
        raise TraceFileError(f"path={name!r} cannot be read: {exc}") from exc
    if not stat.S_ISREG(info.st_mode):
        raise TraceFileError(f"path={name!r} is not a regular file")
    if info.st_size > MAX_TRACE_BYTES:
        raise TraceFileError(f"path={name!r} is larger than {MAX_TRACE_BYTES} bytes")
    try:
        with open(name, encoding="utf-8-sig", newline="") as f:
            text = f.read(MAX_TRACE_BYTES + 1)
    except (OSError, UnicodeDecodeError) as exc:
        raise TraceFileError(f"path={name!r} cannot be read: {exc}") from exc
    if len(text) > MAX_TRACE_BYTES:
        raise TraceFileError(f"path={name!r} is larger than {MAX_TRACE_BYTES} bytes")
    return _parse_trace_csv(text, name)


def _parse_trace_csv(text: str, name: str) -> tuple[float, ...]:
    """Delays (s) of the text of a trace CSV (module docstring); ``name`` is for messages."""
    column: int | None = None  # index of the delay column once a header has been seen
    header_seen = False
    values: list[float] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        content = line.split("#", 1)[0].strip()
        if not content:
            continue
        cells = [c.strip() for c in next(csv.reader(io.StringIO(content)))]
        if not values and not header_seen and not _is_number(cells[0]):
            header_seen = True
            names = [c.lower() for c in cells]
            matches = [i for i, c in enumerate(names) if c in ("delay", "delay_s")]
            if len(matches) != 1:
                rule = "names none" if not matches else "names more than one"
                raise TraceFileError(
                    f"{name}:{lineno}: header {cells!r} {rule} of the columns 'delay', 'delay_s'"
                )
            column = matches[0]
            continue
        if column is None and len(cells) != 1:
            raise TraceFileError(
                f"{name}:{lineno}: {content!r} has {len(cells)} columns; without a "
                "header naming a 'delay' or 'delay_s' column the file must have one column"
            )
        index = 0 if column is None else column
        if index >= len(cells):
            raise TraceFileError(f"{name}:{lineno}: {content!r} has no column {index + 1} (delay)")
        cell = cells[index]
        try:
            value = float(cell)
        except ValueError:
            raise TraceFileError(f"{name}:{lineno}: delay {cell!r} is not a number (s)") from None
        if not math.isfinite(value) or value < 0.0:
            raise TraceFileError(
                f"{name}:{lineno}: delay {cell!r} must be a finite number >= 0 (s)"
            )
        values.append(value)
    if not values:
        raise TraceFileError(f"{name}: the file holds no delay value")
    return tuple(values)


def _is_number(cell: str) -> bool:
    """Whether a CSV cell parses as a float (including nan/inf, rejected later by value)."""
    try:
        float(cell)
    except ValueError:
        return False
    return True
