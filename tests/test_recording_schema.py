"""Message definitions in rosbag2's layout, type hashes and header stamps (no DDS needed)."""

import json
import struct
import sys
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from ncs_testbed.recording.schema import (
    SEPARATOR,
    RecordingError,
    first_field_is_header,
    header_stamp_ns,
    message_definition,
    normalize_type_name,
    type_hash,
)

SHARE = Path(sys.prefix) / "share"


def msg_text(pkg: str, name: str) -> str:
    return (SHARE / pkg / "msg" / f"{name}.msg").read_bytes().decode()


def block(dep: str) -> str:
    pkg, name = dep.split("/")
    return "\n" + "=" * 80 + "\n" + f"MSG: {dep}\n" + msg_text(pkg, name)


def test_joint_state_definition_has_rosbag2_layout():
    expected = (
        msg_text("sensor_msgs", "JointState")
        + block("std_msgs/Header")
        + block("builtin_interfaces/Time")
    )
    text = message_definition("sensor_msgs/msg/JointState")
    assert text == expected
    lines = text.split("\n")
    seps = [i for i, line in enumerate(lines) if set(line) == {"="}]
    assert len(seps) == 2
    assert all(lines[i] == "=" * 80 == SEPARATOR for i in seps)
    assert lines[seps[0] + 1] == "MSG: std_msgs/Header"
    assert lines[seps[1] + 1] == "MSG: builtin_interfaces/Time"
    # The short form gives the same text.
    assert message_definition("sensor_msgs/JointState") == text


def test_dependencies_sorted_depth_first_each_once():
    text = message_definition("diagnostic_msgs/msg/DiagnosticArray")
    headers = [line for line in text.split("\n") if line.startswith("MSG: ")]
    # std::set order at each level, recursing before the next sibling.
    assert headers == [
        "MSG: diagnostic_msgs/DiagnosticStatus",
        "MSG: diagnostic_msgs/KeyValue",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    assert message_definition("std_msgs/msg/Float64") == msg_text("std_msgs", "Float64")


def test_custom_package_rules(tmp_path):
    pkg = tmp_path / "demo_msgs" / "msg"
    pkg.mkdir(parents=True)
    (pkg / "Outer.msg").write_text(
        "# comment naming Fake/Type here\n"
        "int32 LIMIT=3\n"
        "Header header\n"
        "Inner[] items\n"
        "demo_msgs/Inner[<=4] bounded\n"
        "builtin_interfaces/Duration[2] spans\n"
        "string<=8 label\n"
    )
    (pkg / "Inner.msg").write_text("float64 x\nbuiltin_interfaces/Time t\n")
    dirs = [tmp_path, SHARE]
    text = message_definition("demo_msgs/msg/Outer", share_dirs=dirs)
    headers = [line for line in text.split("\n") if line.startswith("MSG: ")]
    assert headers == [
        "MSG: builtin_interfaces/Duration",
        "MSG: demo_msgs/Inner",
        "MSG: builtin_interfaces/Time",
        "MSG: std_msgs/Header",
    ]
    assert text.startswith((pkg / "Outer.msg").read_text())
    assert first_field_is_header("demo_msgs/msg/Outer", share_dirs=dirs)
    (pkg / "Broken.msg").write_text("demo_msgs/Missing m\n")
    with pytest.raises(RecordingError, match="demo_msgs/Missing"):
        message_definition("demo_msgs/msg/Broken", share_dirs=dirs)


def test_unknown_and_bad_type_names():
    with pytest.raises(RecordingError, match="nosuch_msgs/msg/Thing"):
        message_definition("nosuch_msgs/msg/Thing")
    for bad in ("", "JointState", "sensor_msgs/msg/Joint State", "a/b/c/d", 3):
        with pytest.raises(RecordingError, match="bad ROS message type name"):
            message_definition(bad)
    assert normalize_type_name("std_msgs/Float64") == ("std_msgs", "msg", "Float64")


def test_type_hash_from_json():
    data = json.loads((SHARE / "sensor_msgs" / "msg" / "JointState.json").read_text())
    wanted = next(
        h["hash_string"]
        for h in data["type_hashes"]
        if h["type_name"] == "sensor_msgs/msg/JointState"
    )
    assert type_hash("sensor_msgs/msg/JointState") == wanted
    assert wanted.startswith("RIHS01_")
    assert type_hash("std_msgs/Header") is not None


def test_type_hash_missing_json(tmp_path):
    pkg = tmp_path / "demo_msgs" / "msg"
    pkg.mkdir(parents=True)
    (pkg / "Plain.msg").write_text("float64 x\n")
    assert type_hash("demo_msgs/msg/Plain", share_dirs=[tmp_path]) is None


def test_first_field_is_header():
    assert first_field_is_header("sensor_msgs/msg/JointState")
    assert first_field_is_header("diagnostic_msgs/msg/DiagnosticArray")
    assert not first_field_is_header("std_msgs/msg/Float64")
    assert not first_field_is_header("rosgraph_msgs/msg/Clock")
    # Constants come first in DiagnosticStatus; its first field is a byte.
    assert not first_field_is_header("diagnostic_msgs/msg/DiagnosticStatus")
    with pytest.raises(RecordingError):
        first_field_is_header("nosuch_msgs/msg/Thing")


def test_header_stamp_of_real_cdr():
    msg = JointState()
    msg.header.stamp.sec = 1_700_000_123
    msg.header.stamp.nanosec = 987_654_321
    msg.name = ["joint"]
    msg.position = [1.0]
    data = serialize_message(msg)
    assert data[:2] == b"\x00\x01"
    assert header_stamp_ns(data) == 1_700_000_123 * 10**9 + 987_654_321


def test_header_stamp_byte_orders_and_short_data():
    body = struct.pack(">iI", -2, 300_000_000)
    assert header_stamp_ns(b"\x00\x00\x00\x00" + body) == -2 * 10**9 + 300_000_000
    assert (
        header_stamp_ns(bytearray(b"\x00\x01\x00\x00" + struct.pack("<iI", 5, 7))) == 5 * 10**9 + 7
    )
    assert header_stamp_ns(b"\x00\x01\x00\x00\x01\x00\x00\x00\x02\x00\x00") is None
    assert header_stamp_ns(b"") is None
    # Parameter-list or XCDR2 encapsulations have no plain layout.
    assert header_stamp_ns(b"\x00\x03\x00\x00" + body) is None
