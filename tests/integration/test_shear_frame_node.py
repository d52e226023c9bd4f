"""The shear_frame_sim node as a real process over real DDS on loopback, in wall time.

One node per test, in its own ROS domain, started from the installed executable as
``ros2 run ncs_testbed shear_frame_sim`` would; this process observes it and commands it
through an rclpy node of its own (no mocks). Checked: the state has the frame's storeys and
comes at about ``rate_hz``; a command moves the frame and is clipped to ``force_limit``; bad
commands are counted and dropped; bad parameters are refused with a reason and the node runs on
with the old value; the watchdog zeroes the force once commands stop; and a ground record is
applied and published on ``structure/ground``, its scale changeable at run time.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ncs_nodekit.diagnostics import OK, WARN
from ncs_nodekit.status_names import STRUCTURE, status_name
from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.monitor import LoopMonitor
from ncs_testbed.ros.processes import ProcessGroup
from ncs_testbed.ros.session import dds_environ
from shear_frame_sim.model import get_frame

from .helpers import STARTUP_TIMEOUT_S, get_parameters, set_parameters

pytestmark = pytest.mark.integration

RATE_HZ = 100.0  # light on a loaded 2-core host; the test is about behaviour, not speed
STOREYS = [f"storey_{i}" for i in range(1, 6)]


class _Observer:
    """A monitor (diagnostics, parameter services) plus the frame's own topics."""

    def __init__(self, mon: LoopMonitor) -> None:
        self.mon = mon
        self.states: list[tuple[int, JointState]] = []  # (received wall ns, message)
        self.grounds: list[AccelStamped] = []
        qos = QoSProfile(depth=1000)
        mon.node.create_subscription(JointState, "structure/state", self._on_state, qos)
        mon.node.create_subscription(AccelStamped, "structure/ground", self.grounds.append, qos)
        self.command = mon.node.create_publisher(JointState, "structure/command", 10)

    def _on_state(self, msg: JointState) -> None:
        self.states.append((time.time_ns(), msg))

    def send(self, force: float, name: str = "storey_4") -> None:
        msg = JointState()
        now = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        msg.name = [name]
        msg.effort = [force]
        self.command.publish(msg)

    def spin_until(self, predicate, timeout_s: float) -> bool:
        return self.mon.spin_until(predicate, timeout_s)

    def states_after(self, wall_ns: int) -> list[JointState]:
        return [m for t, m in self.states if t > wall_ns]


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _start(tmp_path, domain: int, args: list[str]):
    env = ros_environment(domain, tmp_path / "ros_log")
    with dds_environ(env):
        mon = LoopMonitor(record=False)
    group = ProcessGroup(tmp_path / "logs")
    group.start("shear_frame_sim", "shear_frame_sim", args, env)
    return mon, group


def _wait_for_state(obs: _Observer, group: ProcessGroup) -> None:
    ok = obs.spin_until(lambda: obs.states or group.failed() is not None, STARTUP_TIMEOUT_S)
    failed = group.failed()
    if failed is not None:
        pytest.fail(f"{failed.name} exited with {failed.returncode()}:\n{failed.log_tail()}")
    if not ok:
        log = group.children[0].log_tail()
        pytest.fail(f"no structure/state within {STARTUP_TIMEOUT_S} s\n{log}")


def test_state_rate_command_bad_input_parameters_and_watchdog(tmp_path):
    args = [
        "-p", f"rate_hz:={RATE_HZ}",
        "-p", "command_timeout:=1.0",
        "-p", "force_limit:=50.0",
        "-p", "diagnostics_period:=0.2",
    ]  # fmt: skip
    with claim_domain() as domain:
        mon, group = _start(tmp_path, domain, args)
        try:
            obs = _Observer(mon)
            _wait_for_state(obs, group)

            # The frame's storeys, at rest: no ground, no command yet.
            first = obs.states[-1][1]
            assert list(first.name) == STOREYS
            assert list(first.position) == [0.0] * 5
            assert list(first.velocity) == [0.0] * 5

            # About rate_hz: stamps every 10 ms, and ~200 messages in 2 s.
            start = time.time_ns()
            mon.spin_for(2.0)
            window = obs.states_after(start)
            stamps = np.array([_stamp_ns(m) for m in window])
            assert 0.8 * 2.0 * RATE_HZ <= len(window) <= 1.2 * 2.0 * RATE_HZ, len(window)
            assert np.median(np.diff(stamps)) == pytest.approx(1e9 / RATE_HZ, rel=0.1)
            # structure/ground comes with each sample, same stamps; a_g = 0 without a record.
            ground_stamps = {_stamp_ns(g) for g in obs.grounds}
            assert set(stamps.tolist()) <= ground_stamps | {int(stamps[-1])}
            assert all(g.accel.linear.x == 0.0 for g in obs.grounds)

            # A command moves the frame; 200 N is clipped to the 50 N limit. Commands go out
            # every 50 ms, well within the 1 s watchdog.
            assert obs.spin_until(lambda: obs.command.get_subscription_count() > 0, 10.0)
            sent = time.time_ns()
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                obs.send(200.0)
                mon.spin_for(0.05)
            moved = obs.states_after(sent + 200_000_000)
            assert moved
            assert max(abs(x) for x in moved[-1].position) > 1e-4
            assert moved[-1].effort[3] == 50.0
            assert moved[-1].effort[0] == 0.0
            status = mon.fresh_diagnostics(STRUCTURE, time.time_ns(), 5.0)
            assert status["force"] == 50.0
            assert status["requested_force"] == 200.0
            assert status["commands"] >= 10
            assert bytes([status["level"]]) == OK
            base = status

            # Bad commands: counted and dropped, the held force unchanged.
            obs.send(math.nan)
            obs.send(10.0, name="storey_2")
            obs.send(75.0)  # the one valid command: still clipped to 50
            dropped = time.time_ns()
            mon.spin_for(0.3)
            status = mon.fresh_diagnostics(STRUCTURE, dropped, 5.0)
            assert status["invalid_commands"] - base["invalid_commands"] == 1
            assert status["wrong_storey_commands"] - base["wrong_storey_commands"] == 1
            assert status["requested_force"] == 75.0
            assert status["force"] == 50.0

            # Bad parameters: refused with a reason, the old value kept, the node running on.
            (result,) = set_parameters(mon, "/shear_frame_sim", {"force_limit": 0.0})
            assert not result.successful
            assert "force_limit must be in (0" in result.reason
            (result,) = set_parameters(mon, "/shear_frame_sim", {"rate_hz": 1e6})
            assert not result.successful
            assert result.reason
            (result,) = set_parameters(mon, "/shear_frame_sim", {"actuator": 2})
            assert not result.successful
            assert "read-only" in result.reason
            assert get_parameters(mon, "/shear_frame_sim", ["force_limit"]) == [50.0]
            assert get_parameters(mon, "/shear_frame_sim", ["actuator"]) == [4]
            assert group.failed() is None

            # The watchdog: no command for more than 1 s, the force goes to 0.
            silent = time.time_ns()
            assert obs.spin_until(
                lambda: (
                    mon.diagnostics_received_ns.get(STRUCTURE, 0) > silent
                    and mon.diagnostics[STRUCTURE]["watchdog_expired"] is True
                ),
                6.0,
            ), mon.diagnostics.get(STRUCTURE)
            status = mon.diagnostics[STRUCTURE]
            assert bytes([status["level"]]) == WARN
            assert status["force"] == 0.0
            assert status["watchdog_expiries"] > base["watchdog_expiries"]
            expired = time.time_ns()
            assert obs.spin_until(lambda: bool(obs.states_after(expired)), 5.0)
            assert obs.states[-1][1].effort[3] == 0.0
        finally:
            codes = group.shutdown()
            mon.close()
    assert codes == {"shear_frame_sim": 0}, group.children[0].log_tail()


def test_ground_record_is_applied_and_published(tmp_path):
    # A CSV record of constant 1.5 m/s² for 20 minutes, scaled by -2: a_g = -3 m/s², that is an
    # incoming force of +3 N on every storey (document 001 §6: −m_i·a_g, m_i = 1 kg).
    record = tmp_path / "constant.csv"
    record.write_text("t_s,a_g_m_s2\n0.0,1.5\n600.0,1.5\n")
    args = [
        "-r", "__node:=frame_under_test",
        "-p", f"rate_hz:={RATE_HZ}",
        "-p", f"ground:={record}",
        "-p", "ground_scale:=-2.0",
        "-p", "command_timeout:=0.0",
        "-p", "diagnostics_period:=0.2",
    ]  # fmt: skip
    name = status_name("frame_under_test", "structure")
    with claim_domain() as domain:
        mon, group = _start(tmp_path, domain, args)
        try:
            obs = _Observer(mon)
            _wait_for_state(obs, group)
            assert obs.spin_until(lambda: len(obs.grounds) >= 20, 5.0)
            assert {g.accel.linear.x for g in obs.grounds} == {-3.0}
            # The frame responds to the incoming force: undamped-like, it swings about the static
            # deflection K⁻¹·(3 N per storey), so over about two periods of the first mode
            # (0.55 s each) the top storey's mean is near it (within half of it, which allows
            # for the part of a period that the window cuts).
            mon.spin_for(1.2)
            tops = np.array([m.position[4] for _, m in obs.states[-100:]])
            frame = get_frame("udwadia5")
            static = np.linalg.solve(frame.stiffness_matrix, 3.0 * np.ones(5))[4]
            assert static == pytest.approx(3.0 * 15 / 1600)  # Σ storey shears / k
            assert 0.5 * static < float(np.mean(tops)) < 1.5 * static
            status = mon.fresh_diagnostics(name, time.time_ns(), 5.0)
            assert status["ground"] == "constant.csv"
            assert status["ground_accel"] == -3.0
            # The scale changes at run time; from then on a_g = 0.
            (result,) = set_parameters(mon, "/frame_under_test", {"ground_scale": 0.0})
            assert result.successful, result.reason
            changed = len(obs.grounds)
            assert obs.spin_until(lambda: len(obs.grounds) >= changed + 20, 5.0)
            assert obs.grounds[-1].accel.linear.x == 0.0
            (result,) = set_parameters(mon, "/frame_under_test", {"ground": ""})
            assert not result.successful
            assert "read-only" in result.reason
        finally:
            codes = group.shutdown()
            mon.close()
    assert codes == {"shear_frame_sim": 0}, group.children[0].log_tail()
