"""The structure_controller process over real DDS, fed by a test-side publisher per channel.

The node runs as ``ros2 run`` would start it; the test publishes JointState samples of a
five-storey frame on ``controller/channel_1`` and ``controller/channel_2`` one at a time, and
compares every command with :class:`structure_controller.law.StructureLaw` fed the same samples
(the law itself is checked against hand-computed sequences in tests/test_structure_law.py).
Each sample's storeys carry different values, so a channel that read the wrong storey would
give another force. Then bad input: runtime parameters refused with their reason (the old value
kept, and used), and malformed, NaN, out-of-range, nameless and stale messages counted per
channel and dropped, with no command published from them. Last, lockstep: the same node
with a real time owner (``lockstep_clock``) and a test-side lockstep writer of both channels.
"""

from __future__ import annotations

import math
import struct
import time

import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_lockstep.protocol import FOREVER_NS
from ncs_nodekit.status_names import STRUCTURE_CONTROLLER
from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.monitor import LoopMonitor
from ncs_testbed.ros.processes import ProcessGroup
from ncs_testbed.ros.session import dds_environ
from structure_controller.law import Channel, StructureLaw
from structure_controller.parameters import channel_topic

from .helpers import STARTUP_TIMEOUT_S, get_parameters, set_parameters

pytestmark = pytest.mark.integration

NODE = "/structure_controller"
STOREYS, WEIGHTS = (4, 2), (1.0, -0.5)
SETTINGS = {"mu": 2.0, "k0": 3.0, "k1": 0.5, "k2": 40.0, "integrator": "tustin"}
FORCE_LIMIT = 100.0  # N: not reached by the samples below, so the law's limit is inert
ARGS = [
    "-p",
    f"sensor_storeys:=[{', '.join(map(str, STOREYS))}]",
    "-p",
    f"sensor_weights:=[{', '.join(map(str, WEIGHTS))}]",
    *(a for k, v in SETTINGS.items() for a in ("-p", f"{k}:={v}")),
    "-p",
    f"force_limit:={FORCE_LIMIT}",
    "-p",
    "diagnostics_period:=0.2",
]
MS = 1_000_000
# One command per sample comes back within milliseconds; 10 s turns a lost one into a failure
# on a loaded 2-core host without waiting for ever.
REPLY_TIMEOUT_S = 10.0


def _state(stamp_ns: int, n: int, *, names=None, position=None, velocity=None) -> JointState:
    """A five-storey sample, storey s at x = 0.01·s + 0.001·n m, ẋ = 0.1·(−1)^s·(n + 1) m/s."""
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = names or [f"storey_{s}" for s in range(1, 6)]
    msg.position = position or [0.01 * s + 0.001 * n for s in range(1, 6)]
    msg.velocity = velocity or [0.1 * (-1) ** s * (n + 1) for s in range(1, 6)]
    return msg


class _Rig:
    """The test's side: a publisher per channel, the command subscription, the reference law."""

    def __init__(self, mon: LoopMonitor) -> None:
        self.mon = mon
        self.pubs = {
            k: mon.node.create_publisher(JointState, f"controller/channel_{k}", 100) for k in (1, 2)
        }
        self.commands: list[JointState] = []
        mon.node.create_subscription(
            JointState, "controller/command", self.commands.append, QoSProfile(depth=100)
        )
        channels = [Channel(s, a) for s, a in zip(STOREYS, WEIGHTS, strict=True)]
        self.law = StructureLaw(channels, force_limit=FORCE_LIMIT, **SETTINGS)
        self.base_ns = time.time_ns() - 10_000_000_000  # in the past: stamps are trusted
        self.n = 0

    def connected(self) -> bool:
        subscribed = all(p.get_subscription_count() > 0 for p in self.pubs.values())
        return subscribed and self.mon.node.count_publishers("controller/command") > 0

    def send(self, k: int, t_ms: int) -> None:
        """Publish channel k's sample at base + t_ms; check the one command that answers it."""
        msg = _state(self.base_ns + t_ms * MS, self.n)
        self.n += 1
        before = len(self.commands)
        self.pubs[k].publish(msg)
        assert self.mon.spin_until(lambda: len(self.commands) > before, REPLY_TIMEOUT_S), (k, t_ms)
        assert len(self.commands) == before + 1
        i = STOREYS[k - 1] - 1
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        expected = self.law.on_sample(k, stamp_ns, msg.position[i], msg.velocity[i])
        got = self.commands[-1]
        assert list(got.name) == ["storey_4"]
        # The same float64 samples through the same law: the same force, bit for bit.
        assert got.effort[0] == expected.force, (k, t_ms)
        assert got.header.stamp.sec * 1_000_000_000 + got.header.stamp.nanosec == (
            expected.stamp_ns
        )


def _refused(mon: LoopMonitor, values: dict, reason: str) -> None:
    (result,) = set_parameters(mon, NODE, values)
    assert not result.successful, values
    assert reason in result.reason, result.reason


def _counted(mon: LoopMonitor, expected: dict[str, int], after_ns: int) -> dict[str, object]:
    """Wait for a status sent after ``after_ns`` whose counters are ``expected``."""

    def done() -> bool:
        fresh = mon.diagnostics_received_ns.get(STRUCTURE_CONTROLLER, 0) > after_ns
        status = mon.diagnostics.get(STRUCTURE_CONTROLLER, {})
        return fresh and all(status.get(k) == v for k, v in expected.items())

    mon.spin_until(done, REPLY_TIMEOUT_S)
    status = mon.diagnostics.get(STRUCTURE_CONTROLLER, {})
    assert {k: status.get(k) for k in expected} == expected
    return status


def test_structure_controller_over_dds(tmp_path):
    with claim_domain() as domain:
        env = ros_environment(domain, tmp_path / "ros_log")
        with dds_environ(env):
            mon = LoopMonitor(record=False)
        try:
            with ProcessGroup(tmp_path / "logs") as group:
                child = group.start("structure_controller", "structure_controller", ARGS, env)
                rig = _Rig(mon)
                up = mon.spin_until(
                    lambda: (
                        (rig.connected() and STRUCTURE_CONTROLLER in mon.diagnostics)
                        or group.failed() is not None
                    ),
                    STARTUP_TIMEOUT_S,
                )
                assert group.failed() is None, child.log_tail()
                assert up, child.log_tail()
                _run(mon, rig)
                assert group.failed() is None, child.log_tail()
                codes = group.shutdown()
            assert codes == {"structure_controller": 0}, child.log_tail()
        finally:
            mon.close()


def _run(mon: LoopMonitor, rig: _Rig) -> None:
    # 1. Two channels with unequal timing: channel 1 every 10 ms, channel 2 every 15 ms from
    # 5 ms; at 20 ms both, channel 1 first.
    for k, t_ms in [(1, 0), (2, 5), (1, 10), (1, 20), (2, 20), (1, 30), (2, 35), (1, 40)]:
        rig.send(k, t_ms)
    status = _counted(mon, {"channel_1_samples": 5, "channel_2_samples": 3}, time.time_ns())
    assert status["commands"] == 8
    assert status["dropped"] == 0
    assert status["channel_2_integral"] == rig.law.integral(2)

    # 2. Runtime parameters: bad values refused with the reason, the old ones kept and used.
    _refused(mon, {"mu": -1.0}, "out of range")  # rclpy's own range check
    _refused(mon, {"mu": math.nan}, "out of range")
    _refused(mon, {"integrator": "euler"}, "integrator must be one of")
    _refused(mon, {"force_limit": 0.0}, "force_limit must be > 0")
    _refused(mon, {"sensor_storeys": [1]}, "read-only")
    _refused(mon, {"sensor_weights": [2.0, 1.0]}, "read-only")
    assert get_parameters(mon, NODE, ["mu", "integrator", "force_limit"]) == [
        2.0,
        "tustin",
        FORCE_LIMIT,
    ]
    rig.send(2, 50)  # still μ = 2: compared with the reference law, unchanged
    assert set_parameters(mon, NODE, {"mu": 3.0})[0].successful
    rig.law.set_mu(3.0)
    rig.send(1, 50)
    assert _counted(mon, {"commands": 10}, time.time_ns())["mu"] == 3.0

    # 3. Bad messages: counted per channel and dropped; none makes a command.
    before = len(rig.commands)
    t = rig.base_ns + 60 * MS
    nan_x = [0.04, 0.02, 0.03, math.nan, 0.05]
    rig.pubs[1].publish(_state(t, 0, position=nan_x))  # storey 4 NaN
    rig.pubs[1].publish(_state(t, 0, names=["storey_1", "storey_2", "storey_3"]))  # no storey_4
    rig.pubs[1].publish(_state(rig.base_ns + 40 * MS, 0))  # stale: channel 1 is at 50 ms
    rig.pubs[1].publish(_state(rig.base_ns + 50 * MS, 0))  # a duplicate stamp
    # Bytes that are no JointState: frame_id's length runs past the end.
    rig.pubs[1].publish(b"\x00\x01\x00\x00" + struct.pack("<iII", 0, 0, 0xFFFF_FF00) + b"abc")
    rig.pubs[2].publish(_state(t, 0, velocity=[0.0, math.inf, 0.0, 0.0, 0.0]))  # storey 2 inf
    rig.pubs[2].publish(_state(t, 0, position=[0.0, 1e6, 0.0, 0.0, 0.0]))  # 1e6 m > 1000 m
    rig.pubs[2].publish(_state(t, 0, velocity=[0.0]))  # storey 2 has no velocity
    sent = time.time_ns()
    expected = {
        "channel_1_invalid": 1,
        "channel_1_missing": 1,
        "channel_1_stale": 2,
        "channel_1_malformed": 1,
        "channel_2_invalid": 2,
        "channel_2_missing": 1,
        "dropped": 8,
        "invalid_stamps": 0,
        "commands": 10,
    }
    _counted(mon, expected, sent)
    assert len(rig.commands) == before
    # The law is as before them: the next good samples give the reference's commands.
    rig.send(1, 60)
    rig.send(2, 65)
    assert len(rig.commands) == before + 2


def test_a_bad_layout_stops_the_node_with_the_reason(tmp_path):
    with claim_domain() as domain:
        env = ros_environment(domain, tmp_path / "ros_log")
        with ProcessGroup(tmp_path / "logs") as group:
            args = ["-p", "sensor_storeys:=[4, 2]", "-p", "sensor_weights:=[1.0]"]
            child = group.start("structure_controller", "structure_controller", args, env)
            code = child.popen.wait(timeout=STARTUP_TIMEOUT_S)
            assert code == 2, child.log_tail()
            assert "structure_controller: error: sensor_weights must have one weight" in (
                child.log_tail()
            )


class _LockstepSource:
    """A test-side lockstep participant: writes both channel topics, reads the commands.

    It sends each scheduled sample at its exact time (its outputs do not depend on the
    commands, so it sends as far ahead as the grant allows) and promises the next one.
    """

    def __init__(self, mon: LoopMonitor, schedule: list[tuple[int, int, JointState]]) -> None:
        self.node = Node("fake_plant", context=mon.context, enable_rosout=False)
        mon.executor.add_node(self.node)
        self.pending = sorted(schedule, key=lambda item: item[0])
        self.received: list[tuple[int, JointState]] = []  # (exact time ns, command)
        self.pubs = {
            k: self.node.create_publisher(JointState, channel_topic(k), LOCKSTEP_QOS)
            for k in (1, 2)
        }
        self.topics = {k: self.node.resolve_topic_name(channel_topic(k)) for k in (1, 2)}
        self.party = LockstepParticipant(
            self.node,
            inputs=["controller/command"],
            outputs=[channel_topic(1), channel_topic(2)],
            deliver=lambda _topic, msg, t: self.received.append((t, msg)),
            advance=self._advance,
            publishers=lambda: {self.topics[k]: self.pubs[k] for k in (1, 2)},
        )
        self.node.create_subscription(
            JointState,
            "controller/command",
            lambda msg: self.party.receive(self.party.input_topics[0], msg),
            LOCKSTEP_QOS,
        )

    def _advance(self, _safe_ns: int, grant_ns: int) -> int:
        while self.pending and self.pending[0][0] < grant_ns:
            t, k, msg = self.pending.pop(0)
            self.pubs[k].publish(msg)
            self.party.sent(self.topics[k], t)
        return self.pending[0][0] if self.pending else FOREVER_NS


def test_structure_controller_in_lockstep(tmp_path):
    # Channel 1 every 10 ms, channel 2 every 15 ms from 5 ms, each sent at its exact time; the
    # stamps are the sending time less a per-channel age (0 and 3 ms), as a relay's delay would
    # make them. At 20 ms both arrive at once: lockstep takes channel 1 first.
    ages = {1: 0, 2: 3 * MS}
    events = sorted(
        [(t * MS, 1) for t in (0, 10, 20, 30, 40, 50)] + [(t * MS, 2) for t in (5, 20, 35, 50)]
    )
    schedule = [(t, k, _state(t - ages[k], n)) for n, (t, k) in enumerate(events)]
    args = [*ARGS, "-p", "time_mode:=lockstep", "-p", "use_sim_time:=true"]
    owner_args = [
        "-p",
        "participants:=[structure_controller, fake_plant]",
        "-p",
        "duration:=0.1",
        "-p",
        "start_timeout:=20.0",
    ]
    with claim_domain() as domain:
        env = ros_environment(domain, tmp_path / "ros_log")
        with dds_environ(env):
            mon = LoopMonitor(record=False)
        try:
            source = _LockstepSource(mon, schedule)
            with ProcessGroup(tmp_path / "logs") as group:
                child = group.start("structure_controller", "structure_controller", args, env)
                owner = group.start("lockstep_clock", "lockstep_clock", owner_args, env)
                mon.spin_until(lambda: owner.returncode() is not None, STARTUP_TIMEOUT_S)
                assert owner.returncode() == 0, owner.log_tail() + child.log_tail()
                assert child.returncode() is None, child.log_tail()
                codes = group.shutdown()
            assert codes["structure_controller"] == 0, child.log_tail()
        finally:
            mon.close()
    # One command per sample, sent at the sample's own instant, in order (ties by channel).
    assert [t for t, _ in source.received] == [t for t, _ in events]
    channels = [Channel(s, a) for s, a in zip(STOREYS, WEIGHTS, strict=True)]
    law = StructureLaw(channels, force_limit=FORCE_LIMIT, **SETTINGS)
    for (t, k, msg), (_, command) in zip(schedule, source.received, strict=True):
        i = STOREYS[k - 1] - 1
        expected = law.on_sample(k, t - ages[k], msg.position[i], msg.velocity[i])
        assert command.effort[0] == expected.force, (t, k)
        stamp = command.header.stamp.sec * 1_000_000_000 + command.header.stamp.nanosec
        assert stamp == expected.stamp_ns, (t, k)
