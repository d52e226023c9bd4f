"""The one-pass JointState decoder gives what the exact path gives, or leaves the message to it.

The exact path of a checked input is the structural check (:mod:`ncs_nodekit.cdr`) and then
rclpy's ``deserialize_message``. For every well-formed message the decoder's result equals it,
field for field and bit for bit (NaN payloads, ±inf, −0.0, any stamp, any names); for damaged
bytes (cut, flipped, extended) it either returns None or exactly what the exact path accepts,
so that what is dropped and counted as malformed does not change.
"""

from __future__ import annotations

import math
import struct

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from ncs_nodekit.cdr import layout
from ncs_nodekit.fast_joint_state import decode_joint_state

NAN_PAYLOAD = struct.unpack("<d", b"\x01\x00\x00\x00\x00\x00\xf8\x7f")[0]
number = st.one_of(
    st.floats(allow_nan=False),
    st.sampled_from([math.nan, -math.nan, -0.0, 5e-324, NAN_PAYLOAD]),
)
# Text rclpy can serialize: no NUL (it ends a string), no lone surrogate (not UTF-8).
TEXT = st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00")
names = st.lists(st.text(alphabet=TEXT, max_size=6), max_size=4)


def exact(data: bytes) -> JointState | None:
    """The checked input's exact path: the structural check, then rclpy's deserialization."""
    if layout(JointState).problem(data) is not None:
        return None
    try:
        return deserialize_message(data, JointState)
    except Exception:
        return None


def same(a: JointState, b: JointState) -> bool:
    """Equal field by field, the numbers bit for bit, and of the same Python types."""

    def raw(v) -> bytes:
        return np.asarray(v, dtype=np.float64).tobytes()

    return (
        (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id, list(a.name))
        == (b.header.stamp.sec, b.header.stamp.nanosec, b.header.frame_id, list(b.name))
        and all(
            type(getattr(a, f)) is type(getattr(b, f)) and raw(getattr(a, f)) == raw(getattr(b, f))
            for f in ("position", "velocity", "effort")
        )
        and type(a.name) is type(b.name)
    )


def message(data) -> bytes:
    m = JointState()
    m.header.stamp.sec = data.draw(st.integers(-(2**31), 2**31 - 1))
    m.header.stamp.nanosec = data.draw(st.integers(0, 2**32 - 1))
    m.header.frame_id = data.draw(st.text(alphabet=TEXT, max_size=5))
    m.name = data.draw(names)
    for field in ("position", "velocity", "effort"):
        setattr(m, field, data.draw(st.lists(number, max_size=5)))
    return serialize_message(m)


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_a_well_formed_message_decodes_as_rclpy_decodes_it(data):
    raw = message(data)
    got = decode_joint_state(raw)
    want = deserialize_message(raw, JointState)
    assert got is not None
    assert got == want or any(math.isnan(v) for f in ("position", "velocity", "effort")
                              for v in getattr(want, f))  # fmt: skip
    assert same(got, want)


@settings(max_examples=300, deadline=None)
@given(data=st.data(), how=st.sampled_from(["cut", "flip", "extend"]))
def test_damaged_bytes_give_none_or_what_the_exact_path_accepts(data, how):
    raw = bytearray(message(data))
    if how == "cut":
        raw = raw[: data.draw(st.integers(0, len(raw) - 1))]
    elif how == "flip":
        for _ in range(data.draw(st.integers(1, 3))):
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] = data.draw(st.integers(0, 255))
    else:
        raw += bytes(data.draw(st.lists(st.integers(0, 255), min_size=1, max_size=9)))
    got = decode_joint_state(bytes(raw))
    if got is not None:
        want = exact(bytes(raw))
        assert want is not None, "decoded what the exact path drops as malformed"
        assert same(got, want)


def test_what_it_leaves_to_the_exact_path():
    good = serialize_message(JointState(name=["motor"], position=[1.0]))
    assert decode_joint_state(good) is not None
    assert decode_joint_state(b"\x01\x01" + good[2:]) is None  # big-endian encapsulation
    assert decode_joint_state(good[:6]) is None
    assert decode_joint_state(b"") is None
