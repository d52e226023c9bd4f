"""``inspect``: hop delays from stamps, relay counters, metadata, and the CLI (--json, --csv)."""

import argparse
import csv
import json

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from ncs_testbed.cli import inspect_cmd
from ncs_testbed.recording.inspect import inspect_recording
from ncs_testbed.recording.schema import RecordingError
from ncs_testbed.recording.writer import BagWriter

T0 = 1_700_000_000_000_000_000  # ns
PERIOD = 1_000_000  # 1 kHz
N = 400
FEEDBACK_NS = 3_250_000  # motor → controller, 3.25 ms
COMMAND_NS = 7_500_000  # controller → motor total age, 7.5 ms


def joint_state(stamp_ns: int, value: float) -> bytes:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    m.name = ["shaft"]
    m.position = [value]
    m.velocity = [2 * value]
    m.effort = [3 * value]
    return serialize_message(m)


def diag(stamp_ns: int, statuses: dict[str, dict[str, object]]) -> bytes:
    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    for name, values in statuses.items():
        s = DiagnosticStatus(level=DiagnosticStatus.OK, name=name)
        s.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status.append(s)
    return serialize_message(arr)


def relay_values(i: int, lost: int) -> dict[str, object]:
    return {
        "received": 100 * i,
        "lost": lost,
        "queued": 1,
        "released": 100 * i - lost,
        "dropped_overflow": 0,
        "dropped_stale": i,
        "delay_p50_s": None,
        "channel": "constant(0.003)",
    }


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("inspect") / "loop.mcap"
    js = "sensor_msgs/msg/JointState"
    with BagWriter(path) as bag:
        bag.add_metadata(
            "ncs_testbed.run",
            {"controller": json.dumps({"kp": 0.3, "ki": 1.0}), "host": "bench", "seed": "7"},
        )
        state = bag.add_channel("/motor/state", js)
        meas = bag.add_channel("/controller/measurement", js)
        cmd = bag.add_channel("/motor/command", js)
        dia = bag.add_channel("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
        for i in range(N):
            stamp = T0 + i * PERIOD
            bag.write(state, joint_state(stamp, i), stamp + 50_000, stamp)
            bag.write(meas, joint_state(stamp, i), stamp + FEEDBACK_NS, stamp)
            bag.write(cmd, joint_state(stamp, -i), stamp + COMMAND_NS, stamp)
            if i % 100 == 99:
                k = i // 100 + 1
                t = stamp + COMMAND_NS + 1
                bag.write(dia, diag(t, {"feedback: relay": relay_values(k, k)}), t)
                bag.write(dia, diag(t, {"feedforward: relay": relay_values(k, 2 * k)}), t + 1)
                bag.write(
                    dia, diag(t, {"dc_motor_sim: motor": {"omega": 1.5, "state": "ok"}}), t + 2
                )
    return path


def test_hop_delays_exact(recording):
    info = inspect_recording(recording)
    hops = info["hops"]
    m2c, c2m = hops["motor_to_controller"], hops["controller_to_motor"]
    assert m2c["topic"] == "/controller/measurement"
    assert m2c["count"] == N
    assert c2m["topic"] == "/motor/command"
    assert c2m["count"] == N
    for key in ("median_ms", "p99_ms", "mean_ms", "min_ms", "max_ms"):
        assert m2c[key] == pytest.approx(3.25, abs=1e-3)  # 1 µs
        assert c2m[key] == pytest.approx(7.5, abs=1e-3)
        assert c2m[key.replace("_ms", "_s")] == pytest.approx(7.5e-3, abs=1e-6)


def test_relay_counters_and_topics(recording):
    info = inspect_recording(recording)
    fb, ff = info["relays"]["feedback"], info["relays"]["feedforward"]
    # The last diagnostics (k = 4) count.
    assert fb == {
        "status": "feedback: relay",
        "received": 400,
        "lost": 4,
        "dropped_overflow": 0,
        "dropped_stale": 4,
        "released": 396,
    }
    assert ff["lost"] == 8
    assert ff["released"] == 392
    assert ff["status"] == "feedforward: relay"
    topics = info["topics"]
    assert topics["/motor/state"]["count"] == N
    assert topics["/motor/state"]["type"] == "sensor_msgs/msg/JointState"
    assert topics["/motor/state"]["rate_hz"] == pytest.approx(1000.0, rel=1e-12)
    assert topics["/motor/state"]["first_log_time_ns"] == T0 + 50_000
    assert topics["/diagnostics"]["count"] == 12
    assert info["message_count"] == 3 * N + 12
    assert info["start_ns"] == T0 + 50_000
    assert info["duration_s"] == pytest.approx(((N - 1) * PERIOD + COMMAND_NS + 3 - 50_000) * 1e-9)
    assert info["report"]["complete"]
    run = info["metadata"]["ncs_testbed.run"]
    assert run == {"controller": {"kp": 0.3, "ki": 1.0}, "host": "bench", "seed": 7}
    assert info["metadata"]["rosbag2"]["serialized_metadata"].startswith("version: 9")


def test_missing_topics_tolerated(tmp_path):
    path = tmp_path / "bare.mcap"
    with BagWriter(path) as bag:
        ch = bag.add_channel("/motor/state", "sensor_msgs/msg/JointState")
        bag.write(ch, joint_state(T0, 1.0), T0 + 10)
    info = inspect_recording(path)
    assert info["hops"] == {"motor_to_controller": None, "controller_to_motor": None}
    assert info["relays"] == {"feedback": None, "feedforward": None}
    assert info["topics"]["/motor/state"]["rate_hz"] is None


def run_cli(argv):
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command", required=True)
    inspect_cmd.register(sub)
    args = parser.parse_args(argv)
    return args.run(args)


def test_cli_json(recording, capsys):
    assert run_cli(["inspect", str(recording), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["hops"]["motor_to_controller"]["median_ms"] == pytest.approx(3.25, abs=1e-3)
    assert out["relays"]["feedforward"]["lost"] == 8


def test_cli_text(recording, capsys):
    assert run_cli(["inspect", str(recording)]) == 0
    text = capsys.readouterr().out
    assert "/controller/measurement" in text
    assert "median 3.250" in text
    assert "median 7.500" in text
    assert "feedback (feedback: relay): received 400, lost 4" in text
    assert "file complete" in text


def test_cli_csv(recording, tmp_path, capsys):
    out_dir = tmp_path / "csv"
    assert run_cli(["inspect", str(recording), "--csv", str(out_dir)]) == 0
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == [
        "_controller_measurement.csv",
        "_diagnostics.csv",
        "_motor_command.csv",
        "_motor_state.csv",
    ]
    with open(out_dir / "_motor_command.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == N
    assert list(rows[0]) == [
        "log_time_ns",
        "publish_time_ns",
        "stamp_ns",
        "position",
        "velocity",
        "effort",
    ]
    assert int(rows[5]["log_time_ns"]) - int(rows[5]["stamp_ns"]) == COMMAND_NS
    assert float(rows[5]["position"]) == -5.0
    with open(out_dir / "_diagnostics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert "feedback: relay/lost" in rows[0]
    assert "dc_motor_sim: motor/omega" in rows[0]
    assert rows[0]["feedback: relay/lost"] == "1.0"
    assert rows[0]["dc_motor_sim: motor/omega"] == ""
    assert "/motor/state" not in rows[0]


def test_cli_errors(tmp_path):
    with pytest.raises(RecordingError, match="no such file"):
        run_cli(["inspect", str(tmp_path / "none.mcap")])
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        run_cli(["inspect", str(junk)])
