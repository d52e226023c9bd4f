"""The encoders' bytes are what a ROS 2 publisher puts on the wire, over real DDS.

A publisher sends a message object (rclpy serializes it) and then the encoder's bytes for the
same message; a raw subscription in another context, on loopback in an isolated domain,
receives both. The encoded bytes arrive unchanged, and they equal the serialized object's bytes
in length and in every byte but padding (zero in ours).
"""

from __future__ import annotations

import math
import time

import pytest
from geometry_msgs.msg import AccelStamped
from sensor_msgs.msg import JointState

from ncs_lockstep.participant import LOCKSTEP_QOS
from ncs_nodekit.encoders import AccelStampedEncoder, JointStateEncoder
from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.session import ros_session

pytestmark = pytest.mark.integration

NAMES = [f"storey_{i}" for i in range(1, 6)]
POSITION = [0.25, -1.5e-3, math.inf, -0.0, 5e-324]
VELOCITY = [1.0, 2.0, 3.0, 4.0, math.nan]
EFFORT = [0.0, 0.0, 12.5, 0.0, 0.0]


def _joint_state() -> tuple[JointState, bytes]:
    msg = JointState(name=NAMES, position=POSITION, velocity=VELOCITY, effort=EFFORT)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_678_901
    data = JointStateEncoder("", NAMES).encode(12, 345_678_901, POSITION, VELOCITY, EFFORT)
    return msg, data


def _accel() -> tuple[AccelStamped, bytes]:
    msg = AccelStamped()
    msg.header.frame_id = "ground"
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 7
    msg.accel.linear.x = -2.75
    data = AccelStampedEncoder("ground").encode(3, 7, (-2.75, 0.0, 0.0), (0.0, 0.0, 0.0))
    return msg, data


@pytest.mark.parametrize("make", [_joint_state, _accel], ids=["JointState", "AccelStamped"])
def test_encoded_bytes_are_the_wire_bytes(make, tmp_path):
    msg, data = make()
    kind = type(msg)
    with claim_domain() as domain:
        env = ros_environment(domain, tmp_path)
        with ros_session(env, "encoder_pub") as pub_s, ros_session(env, "encoder_sub") as sub_s:
            got: list[bytes] = []
            sub_s.node.create_subscription(kind, "wire", got.append, LOCKSTEP_QOS, raw=True)
            pub = pub_s.node.create_publisher(kind, "wire", LOCKSTEP_QOS)
            deadline = time.monotonic() + 20.0
            while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
                sub_s.spin_for(0.05)
            assert pub.get_subscription_count() == 1, "the subscription was never matched"
            pub.publish(msg)
            pub.publish(data)
            while len(got) < 2 and time.monotonic() < deadline:
                sub_s.spin_for(0.05)
    assert len(got) == 2
    wire, ours = got
    assert ours == data  # bytes are published unchanged
    assert len(wire) == len(data)
    # Where the two differ, ours has padding (zero) and rmw's serializer left what it found.
    assert all(a == b or a == 0 for a, b in zip(data, wire, strict=True))
