"""JointState columns read at once from their bytes equal the one-by-one decode, bit for bit.

:func:`joint_state_columns` replaces, for messages of one layout, the generic path (mcap_ros2's
decoder, then :func:`flatten` per message). The reference here is that generic path, run on
the same bytes, over random names, array lengths (empty, one, several) and values (NaN with
payloads, ±inf, −0.0, subnormals); messages whose layout differs are refused (None), and
:func:`load` then falls back to the generic path with the same result.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from ncs_testbed.recording.arrays import flatten, load
from ncs_testbed.recording.joint_columns import joint_state_columns
from ncs_testbed.recording.reader import MessageScan
from ncs_testbed.recording.schema import message_definition
from ncs_testbed.recording.writer import BagWriter

TYPE = "sensor_msgs/msg/JointState"


def bits(values) -> bytes:
    return np.asarray(values, dtype=np.float64).tobytes()


def generic(payloads):
    """Stamps and columns the generic way: decode, flatten, one message at a time."""
    schema = Schema(id=1, name=TYPE, encoding="ros2msg", data=message_definition(TYPE).encode())
    decode = DecoderFactory().decoder_for("cdr", schema)
    rows = [decode(p) for p in payloads]
    stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in rows]
    flat = [flatten(m) for m in rows]
    return stamps, {k: [f[k] for f in flat] for k in flat[0]}


def message(sec, nanosec, frame, names, position, velocity, effort) -> bytes:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    m.header.frame_id = frame
    m.name = names
    m.position, m.velocity, m.effort = position, velocity, effort
    return serialize_message(m)


NAN_PAYLOAD = struct.unpack("<d", b"\x01\x00\x00\x00\x00\x00\xf8\x7f")[0]
special = st.sampled_from([math.nan, -math.nan, math.inf, -math.inf, -0.0, 5e-324, NAN_PAYLOAD])
number = st.one_of(st.floats(allow_nan=False, allow_infinity=False), special)


@settings(max_examples=80, deadline=None)
@given(
    frame=st.text(max_size=6),
    names=st.lists(st.text(alphabet="abcsé_1", min_size=1, max_size=8), max_size=4),
    lengths=st.tuples(*[st.integers(0, 5)] * 3),
    n=st.integers(1, 12),
    data=st.data(),
)
def test_the_columns_equal_the_generic_decode_bit_for_bit(frame, names, lengths, n, data):
    payloads = []
    for _ in range(n):
        arrays = [data.draw(st.lists(number, min_size=k, max_size=k)) for k in lengths]
        sec = data.draw(st.integers(-(2**31), 2**31 - 1))
        nanosec = data.draw(st.integers(0, 2**32 - 1))
        payloads.append(message(sec, nanosec, frame, names, *arrays))
    got = joint_state_columns(payloads)
    assert got is not None
    stamps, fields = got
    want_stamps, want = generic(payloads)
    assert stamps.dtype == np.int64
    assert stamps.tolist() == want_stamps
    assert list(fields) == list(want)
    for key in want:
        assert fields[key].dtype == np.float64
        assert bits(fields[key]) == bits(want[key]), key


def test_messages_of_another_layout_are_refused():
    a = message(1, 2, "", ["motor"], [1.0], [2.0], [3.0])
    assert joint_state_columns([a, message(1, 2, "", ["rotor"], [1.0], [2.0], [3.0])]) is None
    assert joint_state_columns([a, message(1, 2, "", ["motor"], [], [2.0], [3.0, 4.0])]) is None
    assert joint_state_columns([a, message(1, 2, "x", ["motor"], [1.0], [2.0], [3.0])]) is None
    assert joint_state_columns([a[:-3]]) is None  # cut short
    assert joint_state_columns([b"\x01\x01" + a[2:]]) is None  # big-endian encapsulation
    assert joint_state_columns([]) is None
    assert joint_state_columns([a]) is not None


def scan_generic(path, topic):
    """The topic's columns through the message-by-message path of the reader."""
    out = {"log": [], "stamp": [], "fields": []}
    for m in MessageScan(path, [topic]):
        out["log"].append(m.log_time_ns)
        out["stamp"].append(m.message.header.stamp.sec * 10**9 + m.message.header.stamp.nanosec)
        out["fields"].append(flatten(m.message))
    return out


@pytest.mark.parametrize("mixed", [False, True])
def test_load_equals_the_generic_path_and_falls_back_on_mixed_layouts(tmp_path, mixed):
    path = tmp_path / "js.mcap"
    rng = np.random.default_rng(4)
    with BagWriter(path, chunk_size=2048) as bag:
        ch = bag.add_channel("/motor/state", TYPE)
        for i in range(500):
            names = ["storey_1", "storey_2"] if mixed and i % 7 == 3 else ["motor"]
            k = len(names)
            data = message(i // 1000, (i % 1000) * 10**6, "", names,
                           list(rng.normal(size=k)), list(rng.normal(size=k)), [])  # fmt: skip
            bag.write(ch, data, 1000 + i)
        if mixed:
            bag.write(ch, b"\x00\x01\x00\x00\xff", 5000)  # does not decode: skipped, counted
    rec = load(path)
    got = rec["/motor/state"]
    want = scan_generic(path, "/motor/state")
    assert rec.skipped == ({"/motor/state": 1} if mixed else {})
    assert got.log_time_ns.tolist() == want["log"]
    assert got.stamp_ns.tolist() == want["stamp"]
    keys = list(dict.fromkeys(k for f in want["fields"] for k in f))
    assert sorted(got.fields) == sorted(keys)
    for key in keys:
        column = [f.get(key, math.nan) for f in want["fields"]]
        assert bits(got.fields[key]) == bits(column), key
