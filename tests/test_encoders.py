"""The one-call encoders give the message rclpy would serialize, field for field and bit for bit.

For any frame id, names, stamp and numbers (NaN payloads, ±inf, −0.0, subnormals, empty and
longer arrays), the encoded bytes deserialize, with rclpy's own deserializer, to exactly the
message that was meant, and they agree with ``serialize_message``'s bytes everywhere but in
padding, which the encoder writes as zero and rmw's serializer leaves as it finds it. (What a
subscription receives over DDS is compared in ``tests/integration/test_encoders.py``.)
"""

from __future__ import annotations

import math
import struct
from array import array

import pytest
from geometry_msgs.msg import AccelStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from ncs_nodekit.encoders import AccelStampedEncoder, JointStateEncoder
from ncs_nodekit.fast_joint_state import decode_joint_state

NAN_PAYLOAD = struct.unpack("<d", b"\x01\x00\x00\x00\x00\x00\xf8\x7f")[0]
number = st.one_of(
    st.floats(allow_nan=False),
    st.sampled_from([math.nan, -math.nan, -0.0, 5e-324, NAN_PAYLOAD]),
)
# Text rclpy can serialize: no NUL (it ends a string), no lone surrogate (not UTF-8).
TEXT = st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00")
texts = st.text(alphabet=TEXT, max_size=7)
numbers = st.lists(number, max_size=6)
sec = st.integers(-(2**31), 2**31 - 1)
nanosec = st.integers(0, 2**32 - 1)


def bits(values) -> bytes:
    """The float64 values' bytes: NaN payloads and −0.0 compare as what they are."""
    return array("d", values).tobytes()


def agrees_but_in_padding(ours: bytes, reference: bytes) -> bool:
    """``ours`` is ``reference`` (up to its length) except at bytes ``ours`` has as zero.

    ``serialize_message`` returns 8 bytes more than the wire carries (its buffer's end), hence
    "up to its length"; the wire's own length is checked in the DDS test.
    """
    return len(reference) >= len(ours) and all(
        a == b or a == 0 for a, b in zip(ours, reference, strict=False)
    )


@settings(max_examples=300, deadline=None)
@given(texts, st.lists(texts, max_size=6), sec, nanosec, numbers, numbers, numbers)
def test_joint_state_bytes_are_the_message(frame, names, s, ns, pos, vel, eff):
    data = JointStateEncoder(frame, names).encode(s, ns, pos, vel, eff)
    msg = JointState(name=names, position=pos, velocity=vel, effort=eff)
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = s, ns
    assert agrees_but_in_padding(data, serialize_message(msg))
    for decoded in (deserialize_message(data, JointState), decode_joint_state(data)):
        assert decoded.header.frame_id == frame
        assert decoded.name == names
        assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (s, ns)
        assert bits(decoded.position) == bits(pos)
        assert bits(decoded.velocity) == bits(vel)
        assert bits(decoded.effort) == bits(eff)


@settings(max_examples=200, deadline=None)
@given(texts, sec, nanosec, st.tuples(number, number, number), st.tuples(number, number, number))
def test_accel_stamped_bytes_are_the_message(frame, s, ns, linear, angular):
    data = AccelStampedEncoder(frame).encode(s, ns, linear, angular)
    msg = AccelStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = s, ns
    msg.accel.linear.x, msg.accel.linear.y, msg.accel.linear.z = linear
    msg.accel.angular.x, msg.accel.angular.y, msg.accel.angular.z = angular
    assert agrees_but_in_padding(data, serialize_message(msg))
    decoded = deserialize_message(data, AccelStamped)
    assert decoded.header.frame_id == frame
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (s, ns)
    a = decoded.accel
    assert bits([a.linear.x, a.linear.y, a.linear.z]) == bits(linear)
    assert bits([a.angular.x, a.angular.y, a.angular.z]) == bits(angular)


def test_one_encoder_serves_any_array_lengths():
    enc = JointStateEncoder("", ["motor"])
    for lengths in [(1, 1, 1), (0, 0, 1), (5, 0, 2), (1, 1, 1)]:
        arrays = [[float(i + 1)] * n for i, n in enumerate(lengths)]
        decoded = deserialize_message(enc.encode(3, 4, *arrays), JointState)
        assert [list(decoded.position), list(decoded.velocity), list(decoded.effort)] == arrays


def test_what_cdr_cannot_carry_is_refused():
    with pytest.raises(ValueError, match="NUL"):
        JointStateEncoder("", ["a\x00b"])
    with pytest.raises(ValueError, match="NUL"):
        AccelStampedEncoder("f\x00")
    enc = JointStateEncoder("", [])
    with pytest.raises(struct.error):
        enc.encode(2**31, 0, (), (), ())  # beyond int32 sec
    with pytest.raises(struct.error):
        enc.encode(0, -1, (), (), ())
