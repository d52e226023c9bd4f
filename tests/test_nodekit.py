"""ncs_nodekit in-process: parameter declaration, time_mode, diagnostics, timers, message types.

Each test gets its own rclpy Context; no executor spins and nothing leaves the process (the
nodes are built and their callbacks called directly).
"""

from __future__ import annotations

import math

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from dc_motor_sim.model import MotorParameterError
from dc_motor_sim.node import DCMotorNode
from delay_relay.node import DelayRelayNode
from ncs_nodekit.diagnostics import ERROR, OK, WARN, Diagnostics, Report, key_values
from ncs_nodekit.msgtypes import MessageTypeError, message_class
from ncs_nodekit.params import declare_table, declare_time_mode, descriptor
from ncs_nodekit.status_names import CONTROLLER, FEEDBACK, MOTOR, status_name
from ncs_nodekit.table import Param
from ncs_nodekit.timers import replace_timer
from pi_controller.law import ControllerConfigError
from pi_controller.node import PIControllerNode


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _overrides(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_descriptor_from_a_row():
    d = descriptor(Param("rate", 1.0, "rate, Hz", (1.0, 2.0), read_only=True))
    assert d.read_only
    assert d.description == "rate, Hz"
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (1, 2)
    i = descriptor(Param("n", 3, "count", (1, 10)))
    assert (i.integer_range[0].from_value, i.integer_range[0].to_value) == (1, 10)
    assert not i.floating_point_range


def test_declare_table_enforces_ranges_and_time_mode(context):
    node = Node("kit", context=context, parameter_overrides=_overrides(rate=1.5))
    try:
        declare_table(
            node,
            (
                Param("rate", 1.0, "Hz", (1.0, 2.0)),
                Param("steps", None, "s", type="double_array"),
                Param("fixed", "a", "x", read_only=True),
            ),
        )
        assert node.get_parameter("rate").value == 1.5
        assert not node.set_parameters([Parameter("rate", value=3.0)])[0].successful
        assert not node.set_parameters([Parameter("fixed", value="b")])[0].successful
        assert node.set_parameters([Parameter("steps", value=[0.0, 1.0])])[0].successful
        assert declare_time_mode(node, ValueError) is False
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"time_mode": "fast"}, "time_mode must be one of wall, lockstep, got 'fast'"),
        ({"time_mode": "lockstep"}, "time_mode lockstep needs use_sim_time:=true"),
    ],
)
def test_time_mode_refused_with_the_nodes_error(context, overrides, match):
    node = Node("kit", context=context, parameter_overrides=_overrides(**overrides))
    try:
        with pytest.raises(KeyError, match=match):
            declare_time_mode(node, KeyError)
    finally:
        node.destroy_node()


def test_key_values_leave_out_none_and_nan():
    kvs = key_values({"a": None, "b": math.nan, "c": 1.5, "d": True, "e": math.inf, "f": 0})
    assert {kv.key: kv.value for kv in kvs} == {"c": "1.5", "d": "True", "e": "inf", "f": "0"}


def test_diagnostics_status_name_and_hardware_id(context):
    node = Node("probe", namespace="/ns", context=context)
    try:
        diag = Diagnostics(node, "task", lambda: Report(WARN, "hm", {"x": None, "y": 2}), 1.0)
        status = diag.status()
        assert status.name == "probe: task" == status_name("/ns/probe", "task")
        assert status.hardware_id == "/ns/probe"
        assert status.level == WARN
        assert status.message == "hm"
        assert _values(status) == {"y": "2"}
        diag.set_period(0.5)
        assert diag._timer.timer_period_ns == 500_000_000
    finally:
        node.destroy_node()


def test_replace_timer(context):
    node = Node("timers", context=context)
    try:
        first = replace_timer(node, None, 1.0, lambda: None)
        second = replace_timer(node, first, 0.25, lambda: None)
        assert list(node.timers) == [second]
        assert second.timer_period_ns == 250_000_000
        assert replace_timer(node, second, None, lambda: None) is None
        assert list(node.timers) == []
    finally:
        node.destroy_node()


def test_message_class():
    assert message_class("sensor_msgs/msg/JointState") is JointState
    with pytest.raises(MessageTypeError, match="must look like pkg/msg/Type"):
        message_class("sensor_msgs/JointState")
    with pytest.raises(MessageTypeError, match="is not installed"):
        message_class("no_such_pkg/msg/Nothing")


def test_motor_status_ok_then_error_when_tripped(context):
    node = DCMotorNode(context=context)
    try:
        status = node._diagnostics.status()
        assert status.name == MOTOR
        assert status.hardware_id == "/dc_motor_sim"
        assert status.level == OK
        values = _values(status)
        # Nothing measured yet: the age statistics and times are left out, never "None"/"nan".
        assert "command_age_median_s" not in values
        assert "last_command_ns" not in values
        assert not {"None", "nan"} & set(values.values())
        # 100 V for 1 ms: |ω| passes a trip level of 1e-6 rad/s, so the motor trips.
        node._sim.set_omega_trip(1e-6)
        t0 = node._now_ns()
        command = JointState(name=["motor"], effort=[100.0])
        command.header.stamp.sec, command.header.stamp.nanosec = divmod(t0, 1_000_000_000)
        node._apply_command(command, t0)
        node._take_sample(t0 + 1_000_000)
        status = node._diagnostics.status()
        assert status.level == ERROR
        assert _values(status)["tripped"] == "True"
    finally:
        node.destroy_node()


def test_motor_bad_time_mode_is_a_startup_error(context):
    with pytest.raises(MotorParameterError, match="time_mode"):
        DCMotorNode(context=context, parameter_overrides=_overrides(time_mode="x"))


def _measurement(stamp_ns: int, speed: float) -> JointState:
    msg = JointState(name=["motor"], velocity=[speed])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def test_controller_warns_while_saturated(context):
    node = PIControllerNode(
        context=context, parameter_overrides=_overrides(setpoint=10.0, u_max=0.01)
    )
    try:
        assert node._diagnostics.status().name == CONTROLLER
        assert node._diagnostics.status().level == OK
        # Stamped now: a stamp from before the run (1970) would be dropped as untrusted.
        node._handle_measurement(_measurement(node.get_clock().now().nanoseconds, 0.0))
        status = node._diagnostics.status()
        assert status.level == WARN
        assert status.message == "saturated"
        assert _values(status)["saturated"] == "True"
    finally:
        node.destroy_node()


def test_controller_trigger_and_deprecated_mode(context):
    node = PIControllerNode(context=context, parameter_overrides=_overrides(mode="period"))
    try:
        # The alias moved to trigger at start-up, and reads back empty.
        assert node.get_parameter("trigger").value == "period"
        assert node.get_parameter("mode").value == ""
        assert node._timer is not None
        assert node.set_parameters([Parameter("mode", value="event")])[0].successful
        assert node.get_parameter("trigger").value == "event"
        assert node.get_parameter("mode").value == ""
        assert node._timer is None
        refused = node.set_parameters([Parameter("trigger", value="sometimes")])[0]
        assert not refused.successful
        assert "trigger must be" in refused.reason
        assert not node.set_parameters([Parameter("mode", value="never")])[0].successful
    finally:
        node.destroy_node()


def test_controller_lockstep_needs_trigger_event(context):
    overrides = _overrides(time_mode="lockstep", use_sim_time=True, trigger="period")
    with pytest.raises(ControllerConfigError, match="trigger event only"):
        PIControllerNode(context=context, parameter_overrides=overrides)


def test_relay_status_waiting_then_error_for_an_unknown_type(context):
    node = DelayRelayNode("feedback", context=context, release_timer=False)
    try:
        status = node._diagnostics.status()
        assert status.name == FEEDBACK
        assert status.hardware_id == "/feedback"
        assert (status.level, status.message) == (OK, "waiting for input")
        values = _values(status)
        assert "delay_last_s" not in values  # nothing released yet: left out
        assert not {"None", "nan"} & set(values.values())
        node._type_error = "message type 'x/msg/Y' is not installed"
        assert node._diagnostics.status().level == ERROR
    finally:
        node.destroy_node()


def test_relay_warns_on_overflow(context):
    node = DelayRelayNode(
        context=context,
        release_timer=False,
        parameter_overrides=_overrides(
            message_type="sensor_msgs/msg/JointState", max_in_flight=1, delay=10.0
        ),
    )
    try:
        assert node._diagnostics.status().level == OK
        for _ in range(3):
            node._on_message(b"\x00\x01\x00\x00")
        status = node._diagnostics.status()
        assert status.level == WARN
        assert "2 dropped" in status.message
        # Nothing dropped since that report: OK again.
        assert node._diagnostics.status().level == OK
    finally:
        node.destroy_node()
