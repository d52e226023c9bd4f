"""Decode a serialized sensor_msgs/JointState in one pass, the loop's hot path.

Every loop message is a JointState, and each node decodes every one it receives. rclpy's
``deserialize_message`` converts the bytes to a C struct and then builds the Python message
through its generated ``__init__`` and setters: about 15 µs a message on a quiet host, three
times what this module takes. Measured on the whole loop (``benchmarks/bench_lockstep.py``,
1 kHz, three alternating pairs of three runs each): 3.25, 2.99, 3.17× real time with it
against 2.06, 2.54, 2.68× without.

It reads the common case directly: the XCDR1 little-endian encapsulation that every ROS 2
publisher here writes, with strings that end in their NUL, contain no other NUL and are valid
UTF-8. It builds the same message class with the same field types (``array('d')`` for the
numbers), so that a message decoded here equals, field for field and bit for bit, what
``deserialize_message`` gives (``tests/test_fast_joint_state.py``). Anything else (another
encapsulation, a count beyond the end, an odd string) returns None, and the caller takes the
exact path, which also names what is wrong.

The wire layout (offsets from the end of the 4-byte header; a primitive aligned to its size):
``header.stamp`` int32 sec, uint32 nanosec; ``header.frame_id`` string; ``name`` a uint32 count
and that many strings; ``position``, ``velocity``, ``effort`` each a uint32 count and that many
float64, aligned to 8 when the count is not zero. A string is a uint32 byte count (the NUL
included) and its bytes.
"""

from __future__ import annotations

import struct
from array import array

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

__all__ = ["decode_joint_state"]

_XCDR1_LE = b"\x00\x01"
_U32 = struct.Struct("<I").unpack_from
_STAMP = struct.Struct("<iI").unpack_from
_BASE = 4  # the encapsulation header's size: alignment counts from its end
# The generated classes keep their fields in these slots (rosidl_generator_py); a message built
# through them skips the generated __init__ and setters, whose checks the decoder makes itself.
_FIELDS_OK = (
    {"_header", "_name", "_position", "_velocity", "_effort", "_check_fields"}
    <= set(JointState.__slots__)
    and {"_stamp", "_frame_id", "_check_fields"} <= set(Header.__slots__)
    and {"_sec", "_nanosec", "_check_fields"} <= set(Time.__slots__)
)


def _align(pos: int, size: int) -> int:
    return _BASE + ((pos - _BASE + size - 1) & -size)


def _string(data: bytes, pos: int, end: int) -> tuple[str, int] | None:
    pos = _align(pos, 4)
    if pos + 4 > end:
        return None
    n = _U32(data, pos)[0]
    pos += 4
    if n == 0 or pos + n > end or data[pos + n - 1] != 0:
        return None
    raw = data[pos : pos + n - 1]
    if b"\x00" in raw:
        return None
    try:
        return raw.decode("utf-8"), pos + n
    except UnicodeDecodeError:
        return None


def _doubles(data: bytes, pos: int, end: int) -> tuple[array, int] | None:
    pos = _align(pos, 4)
    if pos + 4 > end:
        return None
    n = _U32(data, pos)[0]
    pos += 4
    values = array("d")
    if n:
        pos = _align(pos, 8)
        if pos + 8 * n > end:
            return None
        values.frombytes(data[pos : pos + 8 * n])
        pos += 8 * n
    return values, pos


def decode_joint_state(data: bytes) -> JointState | None:
    """The JointState in ``data``, or None where only the exact path can tell (see above).

    Parameters
    ----------
    data : bytes
        A serialized message (CDR with its 4-byte encapsulation header).
    """
    end = len(data)
    if not _FIELDS_OK or end < _BASE + 8 or data[:2] != _XCDR1_LE:
        return None
    sec, nanosec = _STAMP(data, _BASE)
    got = _string(data, _BASE + 8, end)
    if got is None:
        return None
    frame_id, pos = got
    pos = _align(pos, 4)
    if pos + 4 > end:
        return None
    count = _U32(data, pos)[0]
    pos += 4
    if count > end - pos:
        return None
    names = []
    for _ in range(count):
        got = _string(data, pos, end)
        if got is None:
            return None
        name, pos = got
        names.append(name)
    numbers = []
    for _ in range(3):
        got = _doubles(data, pos, end)
        if got is None:
            return None
        values, pos = got
        numbers.append(values)
    stamp = Time.__new__(Time)
    stamp._sec, stamp._nanosec, stamp._check_fields = sec, nanosec, False
    header = Header.__new__(Header)
    header._stamp, header._frame_id, header._check_fields = stamp, frame_id, False
    msg = JointState.__new__(JointState)
    msg._header, msg._name, msg._check_fields = header, names, False
    msg._position, msg._velocity, msg._effort = numbers
    return msg
