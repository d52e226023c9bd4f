"""The replay node offers each topic the QoS its recording offered, as the ROS graph shows it.

A bag is written with three channels: one offered transient-local and best-effort with a
deadline, a lifespan and a liveliness lease (each the opposite of rclpy's default, so that
no default can pass for it), one with no ``offered_qos_profiles``, and one whose publishers
offered different QoS. The installed ``replay`` executable (``ros2 run`` layout) replays it in
an isolated domain, and a second node reads the replay's publishers from the graph.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, LivelinessPolicy, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from ncs_testbed.recording.writer import BagWriter
from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.processes import ProcessGroup
from ncs_testbed.ros.session import ros_session

pytestmark = pytest.mark.integration

# Discovery and process start-up take 1–3 s here; 30 s turns a hang into a failure.
TIMEOUT_S = 30.0
MS = 1_000_000

LATCHED = {
    "history": "keep_last",
    "depth": 1,
    "reliability": "best_effort",
    "durability": "transient_local",
    "deadline_ns": 500 * MS,
    "lifespan_ns": 2000 * MS,
    "liveliness": "automatic",
    "liveliness_lease_duration_ns": 3000 * MS,
}
RELIABLE_VOLATILE = {**LATCHED, "reliability": "reliable", "durability": "volatile"}


def _write_bag(path: Path) -> None:
    with BagWriter(path) as bag:
        channels = [
            bag.add_channel("/qos/latched", "std_msgs/msg/Float64", offered_qos_profiles=[LATCHED]),
            bag.add_channel("/qos/plain", "std_msgs/msg/Float64"),
            bag.add_channel(
                "/qos/mixed",
                "std_msgs/msg/Float64",
                offered_qos_profiles=[LATCHED, RELIABLE_VOLATILE],
            ),
        ]
        for i in range(50):
            for cid in channels:
                bag.write(cid, serialize_message(Float64(data=float(i))), 1_000 * MS + i * 20 * MS)


def test_replay_publishers_have_the_recorded_qos(tmp_path):
    bag = tmp_path / "qos.mcap"
    _write_bag(bag)
    topics = ("/qos/latched", "/qos/plain", "/qos/mixed")
    with claim_domain() as domain, ProcessGroup(tmp_path / "logs") as group:
        env = ros_environment(domain, tmp_path / "ros_log")
        replay = group.start("replay", "replay", ["-p", f"file:={bag}", "-p", "loop:=true"], env)
        with ros_session(env, "qos_observer") as session:
            node, deadline = session.node, time.monotonic() + TIMEOUT_S
            infos: dict[str, list] = {}
            while time.monotonic() < deadline and replay.returncode() is None:
                infos = {t: node.get_publishers_info_by_topic(t) for t in topics}
                if all(len(i) == 1 for i in infos.values()):
                    break
                session.spin_for(0.1)
            assert all(len(i) == 1 for i in infos.values()), (infos, replay.log_tail())
        codes = group.shutdown()
    assert codes == {"replay": 0}, replay.log_tail()

    latched = infos["/qos/latched"][0].qos_profile
    assert latched.reliability == ReliabilityPolicy.BEST_EFFORT
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert latched.deadline == Duration(nanoseconds=500 * MS)
    assert latched.lifespan == Duration(nanoseconds=2000 * MS)
    assert latched.liveliness == LivelinessPolicy.AUTOMATIC
    assert latched.liveliness_lease_duration == Duration(nanoseconds=3000 * MS)
    # No metadata, and offers that differ: the fallback, reliable and volatile.
    for topic in ("/qos/plain", "/qos/mixed"):
        qos = infos[topic][0].qos_profile
        assert qos.reliability == ReliabilityPolicy.RELIABLE, topic
        assert qos.durability == DurabilityPolicy.VOLATILE, topic
    assert "offered different QoS" in replay.log_path.read_text()
