"""Serialize the loop's messages in one ``struct`` call each, the loop's other hot path.

Every loop message is a JointState (the structure's ground motion an AccelStamped).
``Publisher.publish(msg)`` converts the Python message to a C struct through its generated
``convert_from_py`` and then serializes it: about 6.5 µs of the 8.7 µs that publishing one
motor sample costs on a quiet host, against 2.0 µs for bytes that are already serialized
(``publish`` hands ``bytes`` on unchanged). A node's frame id and joint names do not change
between its messages, so they are encoded once, and each message is one ``struct.pack`` of
the stamp and the numbers. Measured on the motor loop (``benchmarks/bench_lockstep.py --rates
1000 --repeats 3``, two alternating pairs): 3.91, 4.17, 4.37 and 4.07, 3.53, 3.41× real time
with it, against 3.35, 3.48, 3.40 and 2.99, 3.28, 3.11× without.

The bytes are those a ROS 2 publisher puts on the wire for the same message (XCDR1, little
endian), except that padding is zero here, where rmw's serializer may leave any byte
(``tests/integration/test_encoders.py`` compares them with what a subscription receives).
The JointState layout is the one :mod:`ncs_nodekit.fast_joint_state` reads: a 4-byte
encapsulation header, then ``header.stamp`` (int32 sec, uint32 nanosec), ``header.frame_id``
(a string), ``name`` (a uint32 count and that many strings), and ``position``, ``velocity``,
``effort`` (each a uint32 count and that many float64, aligned to 8 when the count is not
zero). A string is a uint32 byte count (its NUL included) and its bytes; every primitive is
aligned to its size, counted from the end of the encapsulation header.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

__all__ = ["AccelStampedEncoder", "JointStateEncoder"]

_HEADER = b"\x00\x01\x00\x00"  # XCDR1, little endian, no options
_BASE = len(_HEADER)


def _pad(pos: int, size: int) -> int:
    """Bytes of padding that align ``pos`` (from the buffer's start) to ``size``."""
    return -(pos - _BASE) % size


def _string(text: str, pos: int) -> tuple[bytes, int]:
    """A CDR string written at ``pos``: its padding and bytes, and the position after it."""
    raw = text.encode("utf-8")
    if b"\x00" in raw:
        raise ValueError(f"a CDR string cannot contain NUL: {text!r}")
    out = bytes(_pad(pos, 4)) + struct.pack("<I", len(raw) + 1) + raw + b"\x00"
    return out, pos + len(out)


class JointStateEncoder:
    """Serialized JointState messages with a fixed frame id and fixed joint names.

    Parameters
    ----------
    frame_id : str
        ``header.frame_id`` of every message.
    names : sequence of str
        ``name`` of every message.

    Raises
    ------
    ValueError
        If a name or the frame id contains a NUL character (CDR strings cannot).
    """

    def __init__(self, frame_id: str, names: Sequence[str]) -> None:
        pos = _BASE + 8  # after the stamp
        frame, pos = _string(frame_id, pos)
        parts = [frame, bytes(_pad(pos, 4)) + struct.pack("<I", len(names))]
        pos += len(parts[-1])
        for name in names:
            raw, pos = _string(name, pos)
            parts.append(raw)
        self._fixed = b"".join(parts)
        self._after_fixed = pos
        self._layouts: dict[tuple[int, int, int], struct.Struct] = {}

    def _layout(self, counts: tuple[int, int, int]) -> struct.Struct:
        fmt = [f"<4siI{len(self._fixed)}s"]
        pos = self._after_fixed
        for n in counts:
            pad = _pad(pos, 4)
            fmt.append(f"{pad}xI")
            pos += pad + 4
            if n:
                pad = _pad(pos, 8)
                fmt.append(f"{pad}x{n}d")
                pos += pad + 8 * n
        layout = struct.Struct("".join(fmt))
        self._layouts[counts] = layout
        return layout

    def encode(
        self,
        sec: int,
        nanosec: int,
        position: Sequence[float],
        velocity: Sequence[float],
        effort: Sequence[float],
    ) -> bytes:
        """The serialized message.

        Parameters
        ----------
        sec, nanosec : int
            ``header.stamp`` (int32 s and uint32 ns).
        position, velocity, effort : sequence of float
            The three arrays (rad or m, rad/s or m/s, and the effort's unit), any lengths.

        Raises
        ------
        struct.error
            If ``sec`` or ``nanosec`` is outside its integer type.
        """
        counts = (len(position), len(velocity), len(effort))
        layout = self._layouts.get(counts) or self._layout(counts)
        return layout.pack(
            _HEADER, sec, nanosec, self._fixed,
            counts[0], *position, counts[1], *velocity, counts[2], *effort,
        )  # fmt: skip


class AccelStampedEncoder:
    """Serialized geometry_msgs/AccelStamped messages with a fixed frame id.

    The layout: ``header`` (as in a JointState), then ``accel.linear`` and ``accel.angular``,
    three float64 each, aligned to 8.

    Parameters
    ----------
    frame_id : str
        ``header.frame_id`` of every message.

    Raises
    ------
    ValueError
        If the frame id contains a NUL character.
    """

    def __init__(self, frame_id: str) -> None:
        frame, pos = _string(frame_id, _BASE + 8)
        self._layout = struct.Struct(f"<4siI{len(frame)}s{_pad(pos, 8)}x6d")
        self._frame = frame

    def encode(
        self, sec: int, nanosec: int, linear: Sequence[float], angular: Sequence[float]
    ) -> bytes:
        """The serialized message.

        Parameters
        ----------
        sec, nanosec : int
            ``header.stamp`` (int32 s and uint32 ns).
        linear, angular : sequence of 3 float
            ``accel.linear`` (m/s²) and ``accel.angular`` (rad/s²), x, y, z.

        Raises
        ------
        struct.error
            If a stamp field is outside its integer type, or a vector has not 3 components.
        """
        return self._layout.pack(_HEADER, sec, nanosec, self._frame, *linear, *angular)
