"""The columns of many JointState messages at once, straight from their CDR bytes.

Every loop topic is a ``sensor_msgs/msg/JointState``, and a run's analysis loads tens of
thousands of them. Decoding each through ``mcap_ros2``'s generic decoder and flattening it costs
about 50 µs a message in Python (two thirds of loading a run's recording). The messages of one
topic of a run share one layout: the same names, the same frame id, the same array lengths, so
the same bytes everywhere but in the stamp and the numbers. :func:`joint_state_columns` reads
the layout from the first message, checks that every message has exactly that layout (the same
length, and byte for byte the same counts, lengths and strings), and then takes the stamps and
the numbers of all messages as numpy views.

The result is what :func:`ncs_testbed.recording.arrays.flatten` gives message by message, bit
for bit (``tests/test_joint_columns.py``). Anything else (another encapsulation, messages whose
names or lengths differ, a first message that does not parse) returns None, and the caller
takes the generic path, which also tells what does not decode.

The wire layout (XCDR1, little endian; offsets after the 4-byte encapsulation header, each
primitive aligned to its size): ``header.stamp`` int32 sec, uint32 nanosec; ``header.frame_id``
a string (uint32 byte count with the NUL, then the bytes); ``name`` a uint32 count and that many
strings; ``position``, ``velocity``, ``effort`` each a uint32 count and that many float64.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np

__all__ = ["JOINT_STATE_TYPES", "joint_state_columns"]

JOINT_STATE_TYPES = frozenset(("sensor_msgs/msg/JointState", "sensor_msgs/JointState"))
_XCDR1_LE = b"\x00\x01"
_BASE = 4  # the encapsulation header: alignment counts from its end
_U32 = struct.Struct("<I").unpack_from
_ARRAYS = ("position", "velocity", "effort")


def _align(pos: int, size: int) -> int:
    return _BASE + ((pos - _BASE + size - 1) & -size)


def _layout(data: bytes) -> tuple[list[tuple[int, int]], list[tuple[int, int]]] | None:
    """The layout of ``data``, or None if it does not parse.

    Returns the (offset, count) of the three float64 arrays and the (start, end) byte ranges
    that carry the layout: the encapsulation kind, every count and length, every string's
    bytes. What is left is the stamp, the numbers and the alignment padding, whose bytes a
    serializer may leave as they were.
    """
    end = len(data)
    if end < _BASE + 12 or data[:2] != _XCDR1_LE:
        return None
    fixed = [(0, 2)]

    def skip_string(pos: int) -> int | None:
        pos = _align(pos, 4)
        if pos + 4 > end:
            return None
        n = _U32(data, pos)[0]
        if n == 0 or pos + 4 + n > end or data[pos + 4 + n - 1] != 0:
            return None
        try:
            data[pos + 4 : pos + 4 + n - 1].decode("utf-8")
        except UnicodeDecodeError:
            return None
        fixed.append((pos, pos + 4 + n))
        return pos + 4 + n

    def count_at(pos: int) -> tuple[int, int] | None:
        pos = _align(pos, 4)
        if pos + 4 > end:
            return None
        fixed.append((pos, pos + 4))
        return _U32(data, pos)[0], pos + 4

    pos = skip_string(_BASE + 8)  # header.frame_id, after the stamp
    got = count_at(pos) if pos is not None else None
    if got is None:
        return None
    names, pos = got
    if names > end - pos:
        return None
    for _ in range(names):
        pos = skip_string(pos)
        if pos is None:
            return None
    arrays = []
    for _ in _ARRAYS:
        got = count_at(pos)
        if got is None:
            return None
        count, pos = got
        if count:
            pos = _align(pos, 8)
        if pos + 8 * count > end:
            return None
        arrays.append((pos, count))
        pos += 8 * count
    return arrays, fixed


def joint_state_columns(
    payloads: Sequence[bytes],
) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
    """``header.stamp`` (ns) and the numeric fields of JointState messages of one layout.

    Parameters
    ----------
    payloads : sequence of bytes
        The serialized messages (CDR, with their encapsulation header), at least one.

    Returns
    -------
    (numpy.ndarray, dict) or None
        The stamps (int64 ns) and the fields as ``flatten`` names them (``position``: the
        first element, NaN where the array is empty; ``position[i]`` too where it has more
        than one), one element per message; None where the messages do not share one layout.
    """
    if not payloads:
        return None
    first = payloads[0]
    layout = _layout(first)
    size = len(first)
    if layout is None or any(len(p) != size for p in payloads):
        return None
    arrays, ranges = layout
    rows = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), size)
    fixed = np.zeros(size, dtype=bool)
    for start, stop in ranges:
        fixed[start:stop] = True
    if not (rows[:, fixed] == rows[0, fixed]).all():
        return None
    sec = rows[:, _BASE : _BASE + 4].copy().view("<i4")[:, 0].astype(np.int64)
    nanosec = rows[:, _BASE + 4 : _BASE + 8].copy().view("<u4")[:, 0].astype(np.int64)
    fields: dict[str, np.ndarray] = {}
    for name, (offset, count) in zip(_ARRAYS, arrays, strict=True):
        if count == 0:
            fields[name] = np.full(len(payloads), math.nan)
            continue
        values = rows[:, offset : offset + 8 * count].copy().view("<f8").astype(np.float64)
        fields[name] = values[:, 0].copy()
        if count > 1:
            for i in range(count):
                fields[f"{name}[{i}]"] = values[:, i].copy()
    return sec * 1_000_000_000 + nanosec, fields
