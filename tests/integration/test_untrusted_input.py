"""Untrusted input over real DDS: a bad stamp never stops the loop; a lost step is an error.

A measurement stamped in 2038 used to silence the controller for good (every later one counted
as stale) and a command stamped 0 made the command age absurd. Both are now counted as invalid
stamps in the receiver's diagnostics and dropped (ncs_nodekit.stamps), and the loop goes on.
On the same loop: values beyond the motor preset's physical ranges (dc_motor_sim.limits), as
runtime parameters (refused with a reason, the old value kept) and as messages (counted as
invalid and dropped).
"""

from __future__ import annotations

import time

import pytest
from sensor_msgs.msg import JointState

from dc_motor_sim.limits import preset_limits
from ncs_nodekit.status_names import CONTROLLER, MOTOR
from ncs_testbed.ros.monitor import SetpointError
from ncs_testbed.spec import LoopSpec

from .helpers import get_parameters, set_parameters, wait_for_loop

pytestmark = pytest.mark.integration

Y2038_S = 2_147_483_647


def _message(stamp_s: int, *, velocity: float | None = None, effort: float | None = None):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_s, 0
    msg.name = ["motor"]
    if velocity is not None:
        msg.velocity = [velocity]
    if effort is not None:
        msg.effort = [effort]
    return msg


def _refused(mon, node: str, values: dict, reason: str) -> None:
    (result,) = set_parameters(mon, node, values)
    assert not result.successful, values
    assert reason in result.reason, result.reason


def _out_of_range_values_are_refused(mon, loop, measurement, command) -> None:
    """Runtime parameters and messages beyond the ayasun preset's ranges; the loop goes on."""
    limits = preset_limits("ayasun")
    # Runtime parameters: refused with the reason, the old value kept. (An unset load_torque
    # cannot be read back, so a valid one, "no load", is set first.)
    assert set_parameters(mon, "/dc_motor_sim", {"load_torque": [0.0, 0.0]})[0].successful
    _refused(mon, "/pi_controller", {"setpoint": 1e308}, "setpoint must be within ±1614.72")
    _refused(mon, "/dc_motor_sim", {"load_torque": [0.0, 1e300]}, "load_torque[1] (torque, N·m)")
    _refused(mon, "/dc_motor_sim", {"v_max": 0.0}, "v_max must be in (0, 48] V")
    _refused(mon, "/dc_motor_sim", {"v_max": 1e300}, "range")  # rclpy's descriptor range
    assert get_parameters(mon, "/pi_controller", ["setpoint"]) == [0.0]  # the node's start
    v_max, load = get_parameters(mon, "/dc_motor_sim", ["v_max", "load_torque"])
    assert v_max == limits.rated_voltage
    assert list(load) == [0.0, 0.0]
    # Messages beyond the ranges: counted as invalid and dropped.
    base_c = mon.fresh_diagnostics(CONTROLLER, time.time_ns(), 5.0)
    base_m = mon.fresh_diagnostics(MOTOR, time.time_ns(), 5.0)
    now_s = time.time_ns() // 1_000_000_000
    mon.publish_setpoint(1e308)
    measurement.publish(_message(now_s, velocity=1e308))
    command.publish(_message(now_s, effort=1e308))
    sent = time.time_ns()
    mon.spin_for(1.0)
    controller = mon.fresh_diagnostics(CONTROLLER, sent, 5.0)
    motor = mon.fresh_diagnostics(MOTOR, sent, 5.0)
    assert controller["invalid_setpoints"] - base_c["invalid_setpoints"] == 1
    assert controller["invalid_measurements"] - base_c["invalid_measurements"] == 1
    assert motor["invalid_commands"] - base_m["invalid_commands"] == 1
    assert controller["setpoint"] == 10.0
    assert abs(motor["voltage"]) <= limits.rated_voltage
    assert abs(mon.traces["speed"].values[-1] - 10.0) < 1.0  # still regulating
    assert loop.group.failed() is None


@pytest.mark.robustness
def test_a_bad_stamp_is_counted_and_the_loop_goes_on(loop_factory):
    # 250 Hz: a slow 2-core host keeps up with it (the test is about stamps, not rate).
    loop = loop_factory(LoopSpec(setpoint=10.0, rate_hz=250.0))
    mon = loop.monitor
    wait_for_loop(mon, loop.group)
    mon.step_setpoint(10.0)
    measurement = mon.node.create_publisher(JointState, "controller/measurement", 10)
    command = mon.node.create_publisher(JointState, "motor/command", 10)
    assert mon.spin_until(
        lambda: measurement.get_subscription_count() > 0 and command.get_subscription_count() > 0,
        10.0,
    )
    mon.spin_for(1.0)
    measurement.publish(_message(Y2038_S, velocity=0.0))
    command.publish(_message(0, effort=0.0))
    sent = time.time_ns()
    before = len(mon.traces["command"].values)
    mon.spin_for(2.0)
    # The controller kept commanding: about 500 commands in 2 s at 250 Hz; 200 allows for a
    # loaded host, and a silenced controller gives none.
    assert len(mon.traces["command"].values) - before > 200
    controller = mon.fresh_diagnostics(CONTROLLER, sent, 5.0)
    motor = mon.fresh_diagnostics(MOTOR, sent, 5.0)
    assert controller["invalid_stamps"] == 1
    assert motor["invalid_stamps"] == 1
    # The command age stays the loop's own (well under a second), not 1.8e9 s.
    assert motor["command_age_p99_s"] < 1.0
    assert abs(mon.traces["speed"].values[-1] - 10.0) < 1.0  # still regulating
    _out_of_range_values_are_refused(mon, loop, measurement, command)


def test_a_set_point_the_controller_did_not_take_is_an_error(loop_factory):
    # The launcher waits for the controller's own report of the new set-point; here it is sent
    # 5 rad/s and asked to confirm 7, which the controller never reports.
    loop = loop_factory(LoopSpec(setpoint=10.0, rate_hz=250.0))
    mon = loop.monitor
    wait_for_loop(mon, loop.group)
    sent = mon.publish_setpoint(5.0)
    with pytest.raises(SetpointError, match="did not take the set-point 7 rad/s"):
        mon.confirm_setpoint(7.0, sent, 3.0)
    mon.confirm_setpoint(5.0, sent, 5.0)  # the one it was sent, it reports
