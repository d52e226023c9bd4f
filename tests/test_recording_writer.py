"""BagWriter and the rosbag2 QoS YAML: real CDR bytes, read back with mcap's own reader."""

import math

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ncs_testbed.recording.arrays import load
from ncs_testbed.recording.qos import (
    normalize_profile,
    offered_qos_profiles_yaml,
    parse_offered_qos_profiles,
    profile_from_fields,
)
from ncs_testbed.recording.reader import read_report
from ncs_testbed.recording.schema import RecordingError, message_definition, type_hash
from ncs_testbed.recording.writer import BagWriter, _Dumper, bag_metadata_yaml

INF = 2**63 - 1
INF_SPLIT = {"sec": 9223372036, "nsec": 854775807}


def rclpy_fields(q: QoSProfile) -> dict:
    """The conversion the recorder node makes (documented in ncs_testbed.recording.qos)."""
    return {
        "history": int(q.history),
        "depth": q.depth,
        "reliability": int(q.reliability),
        "durability": int(q.durability),
        "deadline_ns": q.deadline.nanoseconds,
        "lifespan_ns": q.lifespan.nanoseconds,
        "liveliness": int(q.liveliness),
        "liveliness_lease_duration_ns": q.liveliness_lease_duration.nanoseconds,
        "avoid_ros_namespace_conventions": q.avoid_ros_namespace_conventions,
    }


# -- QoS --------------------------------------------------------------------------------------


def test_qos_yaml_exact_text_and_structure():
    text = offered_qos_profiles_yaml(
        [
            {
                "history": 1,
                "depth": 10,
                "reliability": 1,
                "durability": 2,
                "deadline_ns": INF,
                "lifespan_ns": INF,
                "liveliness": 1,
                "liveliness_lease_duration_ns": INF,
            }
        ]
    )
    assert text == (
        "- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n"
        "  deadline:\n    sec: 9223372036\n    nsec: 854775807\n"
        "  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n"
        "  liveliness: automatic\n"
        "  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n"
        "  avoid_ros_namespace_conventions: false"
    )
    assert yaml.safe_load(text) == [
        {
            "history": "keep_last",
            "depth": 10,
            "reliability": "reliable",
            "durability": "volatile",
            "deadline": INF_SPLIT,
            "lifespan": INF_SPLIT,
            "liveliness": "automatic",
            "liveliness_lease_duration": INF_SPLIT,
            "avoid_ros_namespace_conventions": False,
        }
    ]


def test_qos_from_rclpy_profiles_and_round_trip():
    a = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    b = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    b.lifespan = type(b.lifespan)(seconds=2, nanoseconds=500)
    text = offered_qos_profiles_yaml([rclpy_fields(a), rclpy_fields(b)])
    parsed = parse_offered_qos_profiles(text)
    assert [p["reliability"] for p in parsed] == ["best_effort", "reliable"]
    assert [p["durability"] for p in parsed] == ["volatile", "transient_local"]
    assert [p["depth"] for p in parsed] == [5, 1]
    assert parsed[1]["lifespan"] == {"sec": 2, "nsec": 500}
    assert parsed[0]["deadline"] == {"sec": 0, "nsec": 0}
    # What was parsed writes back to the same text.
    assert offered_qos_profiles_yaml(parsed) == text
    assert offered_qos_profiles_yaml([]) == "[]"
    assert parse_offered_qos_profiles("") == []
    assert parse_offered_qos_profiles("[]") == []


def test_qos_names_defaults_and_errors():
    p = profile_from_fields("KEEP_ALL", 0, "best_available", 4, 1, 2_000_000_001, 3, 0)
    assert p["history"] == "keep_all"
    assert p["reliability"] == p["durability"] == "best_available"
    assert p["liveliness"] == "manual_by_topic"
    assert p["lifespan"] == {"sec": 2, "nsec": 1}
    assert normalize_profile({})["history"] == "system_default"
    for bad in (
        {"reliability": 9},
        {"reliability": "sometimes"},
        {"history": True},
        {"depth": -1},
        {"deadline_ns": -5},
        {"deadline_ns": 1.5},
        {"colour": "blue"},
        {"deadline": {"sec": 1}},
        {"avoid_ros_namespace_conventions": "no"},
    ):
        with pytest.raises(RecordingError, match="QoS"):
            normalize_profile(bad)
    with pytest.raises(RecordingError):
        offered_qos_profiles_yaml({"history": 1})
    with pytest.raises(RecordingError, match="not YAML"):
        parse_offered_qos_profiles("- [unclosed")


# -- writer round trip ------------------------------------------------------------------------


def joint_state(i: int) -> JointState:
    m = JointState()
    m.header.stamp.sec = 100 + i // 1000
    m.header.stamp.nanosec = (i % 1000) * 1_000_000
    m.header.frame_id = "motor"
    m.name = ["shaft"]
    m.position = [0.5 * i]
    m.velocity = [-1.25 * i]
    m.effort = [] if i % 2 else [3.0 + i]
    return m


def diagnostics(i: int) -> DiagnosticArray:
    arr = DiagnosticArray()
    arr.header.stamp.sec = 100 + i
    status = DiagnosticStatus(level=DiagnosticStatus.OK, name="/feedback", message="ok")
    status.values = [
        KeyValue(key="received", value=str(10 * i)),
        KeyValue(key="lost", value=str(i)),
        KeyValue(key="channel", value="constant 5 ms"),
    ]
    arr.status = [status]
    return arr


def clock(i: int) -> Clock:
    c = Clock()
    c.clock.sec = 100 + i
    c.clock.nanosec = 250_000_000
    return c


TYPES = {
    "/motor/state": ("sensor_msgs/msg/JointState", joint_state),
    "/controller/setpoint": ("std_msgs/msg/Float64", lambda i: Float64(data=0.1 * i)),
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", diagnostics),
    "/clock": ("rosgraph_msgs/msg/Clock", clock),
}
QOS_YAML = offered_qos_profiles_yaml([rclpy_fields(QoSProfile(depth=10))])


def write_sample(path, n=50, **kwargs):
    """Write n messages per topic; returns {topic: [(log_ns, pub_ns, ros message)]}."""
    written = {t: [] for t in TYPES}
    with BagWriter(path, **kwargs) as bag:
        channels = {
            t: bag.add_channel(t, type_name, offered_qos_profiles=QOS_YAML)
            for t, (type_name, _) in TYPES.items()
        }
        for i in range(n):
            for k, (topic, (_, make)) in enumerate(TYPES.items()):
                msg = make(i)
                log_ns = 5_000_000_000 + i * 1_000_000 + k
                pub_ns = log_ns - 400 if k % 2 else None
                bag.write(channels[topic], serialize_message(msg), log_ns, pub_ns)
                written[topic].append((log_ns, log_ns if pub_ns is None else pub_ns, msg))
        assert bag.message_count == 4 * n
        assert bag.topic_counts == {t: n for t in TYPES}
    return written


def same_message(decoded, original) -> None:
    """Compare an mcap_ros2 object with the rclpy message, field by field."""
    for name in original.get_fields_and_field_types():
        a, b = getattr(decoded, name), getattr(original, name)
        if hasattr(b, "get_fields_and_field_types"):
            same_message(a, b)
        elif isinstance(b, list) and b and hasattr(b[0], "get_fields_and_field_types"):
            assert len(a) == len(b)
            for x, y in zip(a, b, strict=True):
                same_message(x, y)
        elif isinstance(b, (int, float, str)):
            assert a == b, name
        elif isinstance(b, bytes) and isinstance(a, int):
            assert bytes([a]) == b, name  # a ROS byte: rclpy bytes, mcap_ros2 int
        else:
            assert list(a) == list(b), name


def test_round_trip_with_mcap_reader(tmp_path):
    path = tmp_path / "run.mcap"
    written = write_sample(path)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 200
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {type_name for type_name, _ in TYPES.values()}
        for name, schema in schemas.items():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == message_definition(name)
        assert "sensor_msgs/msg/JointState" in schemas
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert channel.metadata["offered_qos_profiles"] == QOS_YAML
            assert channel.metadata["topic_type_hash"] == type_hash(TYPES[channel.topic][0])
        got = {t: [] for t in TYPES}
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            got[channel.topic].append((message.log_time, message.publish_time, decoded))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    for topic, rows in written.items():
        assert len(got[topic]) == len(rows)
        for (log, pub, original), (log2, pub2, decoded) in zip(rows, got[topic], strict=True):
            assert (log, pub) == (log2, pub2)
            same_message(decoded, original)
    bag = yaml.safe_load(metadata["rosbag2"]["serialized_metadata"])
    assert bag["version"] == 9
    assert bag["storage_identifier"] == "mcap"
    assert bag["ros_distro"] == "jazzy"
    assert bag["message_count"] == 200
    assert bag["starting_time"] == {"nanoseconds_since_epoch": 5_000_000_000}
    assert bag["duration"] == {"nanoseconds": 49 * 1_000_000 + 3}
    assert bag["relative_file_paths"] == ["run.mcap"]
    assert bag["files"] == [
        {
            "path": "run.mcap",
            "starting_time": {"nanoseconds_since_epoch": 5_000_000_000},
            "duration": {"nanoseconds": 49 * 1_000_000 + 3},
            "message_count": 200,
        }
    ]
    topics = {t["topic_metadata"]["name"]: t for t in bag["topics_with_message_count"]}
    assert set(topics) == set(TYPES)
    for topic, info in topics.items():
        assert info["message_count"] == 50
        meta = info["topic_metadata"]
        assert meta["type"] == TYPES[topic][0]
        assert meta["serialization_format"] == "cdr"
        assert meta["offered_qos_profiles"] == parse_offered_qos_profiles(QOS_YAML)
        assert meta["type_description_hash"].startswith("RIHS01_")


def test_round_trip_with_load(tmp_path):
    path = tmp_path / "run.mcap"
    written = write_sample(path, compression="lz4")
    rec = load(path)
    assert rec.report.complete
    assert set(rec) == set(TYPES)
    js = rec["/motor/state"]
    rows = written["/motor/state"]
    assert js.type_name == "sensor_msgs/msg/JointState"
    assert js.log_time_ns.tolist() == [r[0] for r in rows]
    assert js.publish_time_ns.tolist() == [r[1] for r in rows]
    assert js.stamp_ns.tolist() == [
        r[2].header.stamp.sec * 10**9 + r[2].header.stamp.nanosec for r in rows
    ]
    assert set(js.fields) == {"position", "velocity", "effort"}
    assert js.fields["position"].tolist() == [r[2].position[0] for r in rows]
    assert js.fields["velocity"].tolist() == [r[2].velocity[0] for r in rows]
    effort = js.fields["effort"].tolist()
    assert effort[0] == 3.0
    assert math.isnan(effort[1])
    setpoint = rec["/controller/setpoint"]
    assert setpoint.stamp_ns is None
    assert setpoint.fields["data"].tolist() == [r[2].data for r in written["/controller/setpoint"]]
    clk = rec["/clock"].fields["clock"]
    assert clk.dtype.kind == "i"
    assert clk.tolist() == [(100 + i) * 10**9 + 250_000_000 for i in range(50)]
    diag = rec["/diagnostics"]
    assert set(diag.fields) == {"/feedback/received", "/feedback/lost"}
    assert diag.fields["/feedback/lost"].tolist() == list(range(50))
    assert diag.stamp_ns.tolist() == [(100 + i) * 10**9 for i in range(50)]
    assert "rosbag2" in rec.metadata
    assert rec.channels["/clock"]["metadata"]["offered_qos_profiles"] == QOS_YAML


def test_metadata_record_and_channel_reuse(tmp_path):
    path = tmp_path / "m.mcap"
    with BagWriter(path) as bag:
        bag.add_metadata("ncs_testbed.run", {"controller": '{"kp": 0.3}', "note": "text"})
        a = bag.add_channel("/a", "std_msgs/msg/Float64")
        assert bag.add_channel("/a", "std_msgs/Float64") == a
        with pytest.raises(RecordingError, match="recorded as std_msgs/msg/Float64"):
            bag.add_channel("/a", "sensor_msgs/msg/JointState")
        bag.add_channel("/b", "std_msgs/msg/Float64", offered_qos_profiles=[{"history": 1}])
        bag.write(a, serialize_message(Float64(data=1.0)), 7)
    rec = load(path)
    assert rec.metadata["ncs_testbed.run"] == {"controller": '{"kp": 0.3}', "note": "text"}
    assert len(rec["/b"]) == 0
    assert rec["/a"].log_time_ns.tolist() == [7]
    assert rec["/a"].publish_time_ns.tolist() == [7]
    assert "keep_last" in rec.channels["/b"]["metadata"]["offered_qos_profiles"]
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    # One schema for the two Float64 channels.
    assert len(summary.schemas) == 1
    assert len(summary.channels) == 2


def test_validation(tmp_path):
    bag = BagWriter(tmp_path / "v.mcap")
    ch = bag.add_channel("/x", "std_msgs/msg/Float64")
    data = serialize_message(Float64(data=2.0))
    for topic in ("", "  ", None):
        with pytest.raises(RecordingError, match="topic"):
            bag.add_channel(topic, "std_msgs/msg/Float64")
    for type_name in ("Float64", "std_msgs/msg/Float 64", ""):
        with pytest.raises(RecordingError, match="type name"):
            bag.add_channel("/y", type_name)
    with pytest.raises(RecordingError, match="unknown message type"):
        bag.add_channel("/y", "nosuch_msgs/msg/Thing")
    for bad_channel in (ch + 10, float(ch), True, None):
        with pytest.raises(RecordingError, match="unknown channel"):
            bag.write(bad_channel, data, 1)
    for bad in (1.0, -1, "5", True, None):
        with pytest.raises(RecordingError, match="log_time_ns"):
            bag.write(ch, data, bad)
    with pytest.raises(RecordingError, match="publish_time_ns"):
        bag.write(ch, data, 1, -3)
    with pytest.raises(RecordingError, match="bytes"):
        bag.write(ch, "text", 1)
    with pytest.raises(RecordingError, match="strings"):
        bag.add_metadata("m", {"k": 3})
    with pytest.raises(RecordingError, match="compression"):
        BagWriter(tmp_path / "c.mcap", compression="gzip")
    with pytest.raises(RecordingError, match="cannot create"):
        BagWriter(tmp_path / "missing" / "dir" / "x.mcap")
    bag.write(ch, data, 2)
    bag.finish()
    bag.finish()  # idempotent
    assert bag.finished
    with pytest.raises(RecordingError, match="finished"):
        bag.write(ch, data, 3)
    assert load(tmp_path / "v.mcap")["/x"].log_time_ns.tolist() == [2]


def test_chunks_reach_the_file_while_open(tmp_path):
    """Crash safety: complete chunks are on disk (flushed) before finish()."""
    path = tmp_path / "open.mcap"
    bag = BagWriter(path, chunk_size=512, max_chunk_interval_ns=None, max_chunk_age_s=None)
    ch = bag.add_channel("/x", "std_msgs/msg/Float64")
    for i in range(200):
        bag.write(ch, serialize_message(Float64(data=float(i))), i)
    report = read_report(path)
    assert not report.complete
    assert report.chunks > 5
    assert report.messages > 150
    assert report.bytes_used == path.stat().st_size == bag.bytes_written
    rec = load(path)
    assert rec["/x"].fields["data"].tolist() == [float(i) for i in range(report.messages)]
    bag.finish()


def test_time_bound_closes_chunks(tmp_path):
    """At 1 kHz, a 1 s bound on log time writes a chunk every 1001 messages."""
    path = tmp_path / "timed.mcap"
    bag = BagWriter(path, chunk_size=1 << 30, max_chunk_interval_ns=10**9, max_chunk_age_s=None)
    ch = bag.add_channel("/x", "std_msgs/msg/Float64")
    data = serialize_message(Float64(data=1.0))
    for i in range(2500):
        bag.write(ch, data, i * 1_000_000)
    report = read_report(path)
    assert (report.chunks, report.messages) == (2, 2002)
    bag.flush()
    assert read_report(path).messages == 2500
    bag.finish()
    assert read_report(path).complete


def test_message_appender_writes_the_bytes_mcap_writes(tmp_path, monkeypatch):
    """The writer's own message path and mcap's ``Writer.add_message`` give the same file.

    Several channels, out-of-order log times, a bytearray payload, chunks closed by size and
    by a flush: every byte (records, indexes, statistics, CRCs) must agree.
    """
    import ncs_testbed.recording.writer as writer_module

    def record(path, *, fast):
        if not fast:
            monkeypatch.setattr(writer_module._MessageAppender, "bind", lambda *_: None)
        bag = BagWriter(path, chunk_size=700, max_chunk_interval_ns=None, max_chunk_age_s=None)
        assert (bag._append is not None) is fast
        chs = [bag.add_channel(f"/t{k}", "std_msgs/msg/Float64") for k in range(3)]
        for i in range(300):
            data = serialize_message(Float64(data=i * 0.5))
            log = 1_000_000 * i + (5_000 if i % 7 == 3 else 0) - (9_000 if i % 11 == 5 else 0)
            bag.write(chs[i % 3], bytearray(data) if i % 5 == 0 else data, log, 2 * log + i)
            if i == 150:
                bag.flush()
        bag.finish()
        monkeypatch.undo()
        return path.read_bytes()

    (tmp_path / "fast").mkdir()
    (tmp_path / "slow").mkdir()
    # One file name: the rosbag2 metadata record names the file.
    fast = record(tmp_path / "fast" / "run.mcap", fast=True)
    slow = record(tmp_path / "slow" / "run.mcap", fast=False)
    assert len(fast) > 5000
    assert fast == slow


def test_parsed_qos_profiles_are_the_callers_own():
    # The texts and their parses are kept between calls: what a caller gets must be a copy.
    profile = {"history": 1, "depth": 10, "reliability": 1, "durability": 2}
    text = offered_qos_profiles_yaml([profile])
    assert offered_qos_profiles_yaml([dict(profile)]) == text
    first = parse_offered_qos_profiles(text)
    first[0]["depth"] = 99
    first[0]["deadline"]["sec"] = -1
    again = parse_offered_qos_profiles(text)
    assert again[0]["depth"] == 10
    assert again[0]["deadline"]["sec"] == 0
    assert offered_qos_profiles_yaml([{**profile, "depth": 11}]) != text


_SCALARS = (
    st.integers(0, 2**64 - 1)
    | st.booleans()
    | st.text(max_size=12)
    | st.sampled_from(["7000000000000000000001", "- history: keep_last\n  depth: 10", ""])
)
_TREES = st.recursive(
    _SCALARS,
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(st.text(min_size=1, max_size=6), inner, max_size=3)
    ),
    max_leaves=12,
)


@settings(max_examples=150, deadline=None)
@given(
    st.dictionaries(st.text(min_size=1, max_size=8), _TREES, max_size=5), st.integers(0, 2**64 - 1)
)
def test_bag_metadata_text_is_pyyamls_for_any_metadata(metadata, count):
    # The text comes from a template kept per shape; it must be PyYAML's own text, for the
    # first metadata of a shape and for the next one with other numbers in it.
    def direct(md):
        return yaml.dump(
            md, Dumper=_Dumper, sort_keys=False, default_flow_style=False, width=1 << 16
        )

    assert bag_metadata_yaml(metadata) == direct(metadata)
    other = {**metadata, "message_count": count}
    assert bag_metadata_yaml(other) == direct(other)
