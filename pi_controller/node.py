"""``pi_controller`` node: the PI speed law of :mod:`pi_controller.law` on ROS 2 topics.

Topics (relative, so remappable):

- subscribes ``controller/measurement`` (sensor_msgs/JointState: velocity[0] is the measured
  speed in rad/s, header.stamp the sampling instant);
- subscribes ``controller/setpoint`` (std_msgs/Float64, rad/s): step changes of the reference,
  transient-local (:data:`ncs_nodekit.qos.LATCHED_QOS`), so a controller that starts late still
  gets the current set-point;
- publishes ``controller/command`` (sensor_msgs/JointState: effort[0] is the armature voltage in
  V, header.stamp is the stamp of the measurement it was computed from, so the motor can measure
  the loop's age);
- publishes ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, :mod:`ncs_nodekit.diagnostics`)
  every ``diagnostics_period``: WARN while the output is saturated.

With ``trigger`` event (the default) the law runs once per measurement, with h the interval
between measurement stamps. With ``trigger`` period it runs on its own timer with the latest
measurement and h = ``period``. (``mode`` is the deprecated former name of ``trigger``.) A
measurement that is NaN, empty, beyond ±``speed_limit`` or older than the previous one is
counted and dropped; no command is ever published from it. Bytes that are not a well-formed
message, on either input, are counted and dropped before any of that
(:class:`ncs_nodekit.inputs.CheckedInput`).

With ``time_mode`` lockstep (and ``use_sim_time``) the same law runs on
each measurement at its exact simulated arrival time (``trigger`` event only), driven by the
lockstep protocol (:mod:`ncs_lockstep.participant`); the command is sent at that same instant.
"""

from __future__ import annotations

import math

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_nodekit.diagnostics import OK, WARN, Diagnostics, Report
from ncs_nodekit.encoders import JointStateEncoder
from ncs_nodekit.inputs import CheckedInput
from ncs_nodekit.main import LOCKSTEP_FAILURE, run_node, startup_failure
from ncs_nodekit.params import declare_table, declare_time_mode
from ncs_nodekit.qos import LATCHED_QOS
from ncs_nodekit.stamps import StampCheck
from ncs_nodekit.timers import replace_timer
from pi_controller.law import INTEGRATORS, ControllerConfigError, PILaw, is_valid_sample, within
from pi_controller.parameters import PARAMETERS, TRIGGERS, check_ranges

__all__ = ["PIControllerNode", "main"]

_NAMES = tuple(p.name for p in PARAMETERS)


class PIControllerNode(Node):
    """PI speed controller node.

    Parameters
    ----------
    node_name : str
        ROS node name.
    **kwargs
        Passed to :class:`rclpy.node.Node` (for example ``context`` or
        ``parameter_overrides`` in tests).
    """

    def __init__(self, node_name: str = "pi_controller", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        declare_table(self, PARAMETERS)
        self._lockstep = declare_time_mode(self, ControllerConfigError)
        self._take_deprecated_mode()
        startup = self._validate_parameters([])
        if not startup.successful:
            raise ControllerConfigError(startup.reason)
        p = self._params()
        self._law = PILaw(
            p["kp"], p["ki"], integrator=p["integrator"], u_min=p["u_min"], u_max=p["u_max"]
        )
        self._setpoint = p["setpoint"]
        self._setpoint_limit, self._speed_limit = p["setpoint_limit"], p["speed_limit"]
        self._last_stamp_ns: int | None = None
        self._latest: tuple[int, float] | None = None  # (stamp ns, speed) for trigger period
        self._computed = 0
        self._invalid = 0
        self._invalid_setpoints = 0
        self._stale = 0
        self._invalid_stamps = 0
        self._last_command = math.nan
        # Measurements may come from a recording (a replay), stamped in its own time: only the
        # future is refused here; their order is checked as stale.
        self._stamps = StampCheck(None)

        # History of 100 samples (0.1 s at 1 kHz) both ways: a reliable reader that falls behind
        # briefly (the recorder, or this node on a loaded host) is caught up from it instead of
        # losing samples, and every lost measurement would change one integral increment.
        qos_out, qos_in = (LOCKSTEP_QOS, LOCKSTEP_QOS) if self._lockstep else (100, 100)
        self._pub = self.create_publisher(JointState, "controller/command", qos_out)
        self._command_encoder = JointStateEncoder("", ["motor"])
        self._measurement_input = CheckedInput(
            self, JointState, "controller/measurement", self._on_measurement, qos_in
        )
        self._lockstep_party = None
        if self._lockstep:
            self._command_topic = self.resolve_topic_name("controller/command")
            self._lockstep_party = LockstepParticipant(
                self,
                inputs=["controller/measurement"],
                outputs=["controller/command"],
                deliver=lambda _topic, msg, _t: self._handle_measurement(msg),
                advance=lambda safe_ns, _grant_ns: safe_ns,  # it answers at once: no lookahead
                publishers=lambda: {self._command_topic: self._pub},
            )
        self._setpoint_input = CheckedInput(
            self, Float64, "controller/setpoint", self._on_setpoint, LATCHED_QOS
        )
        self._timer = None
        self._diagnostics = Diagnostics(self, "controller", self._report, p["diagnostics_period"])
        self._apply_trigger(p["trigger"], p["period"])
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    # -- parameters ---------------------------------------------------------------------------

    def _params(self) -> dict[str, object]:
        """Current parameter values by name."""
        return {n: self.get_parameter(n).value for n in _NAMES}

    def _take_deprecated_mode(self) -> None:
        """``mode`` (deprecated) was set: warn, move its value to ``trigger``, clear it."""
        mode = self.get_parameter("mode").value
        if not mode:
            return
        self.get_logger().warning(
            f"parameter 'mode' is deprecated, use 'trigger': setting trigger={mode!r}"
        )
        self.set_parameters([Parameter("trigger", value=mode), Parameter("mode", value="")])

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse values rclpy's ranges cannot express; never changes state (validation only)."""
        values = {n: v for n, v in self._params().items()}
        for param in params:
            values[param.name] = param.value
        if values["mode"]:  # the deprecated alias, about to become the trigger
            values["trigger"] = values["mode"]
        try:
            if values["integrator"] not in INTEGRATORS:
                choices = ", ".join(INTEGRATORS)
                raise ControllerConfigError(
                    f"integrator must be one of {choices}, got {values['integrator']!r}"
                )
            if values["trigger"] not in TRIGGERS:
                raise ControllerConfigError(
                    f"trigger must be 'event' or 'period', got {values['trigger']!r}"
                )
            if self._lockstep and values["trigger"] != "event":
                raise ControllerConfigError(
                    "time_mode lockstep runs the law with trigger event only (the sampled-data "
                    "model of ncs_testbed.margins.sampled), not trigger=" + repr(values["trigger"])
                )
            for name in ("setpoint", "u_min", "u_max"):
                v = values[name]
                if not isinstance(v, float) or math.isnan(v):
                    raise ControllerConfigError(f"{name} must be a number, got {v!r}")
            check_ranges(values)
            if not values["u_min"] < values["u_max"]:
                raise ControllerConfigError(
                    f"u_min must be < u_max, got {values['u_min']} and {values['u_max']}"
                )
        except ControllerConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Apply accepted changes; takes effect at the next controller step."""
        names = {p.name for p in params}
        p = self._params()
        if names & {"kp", "ki"}:
            self._law.set_gains(kp=p["kp"], ki=p["ki"])
        if "integrator" in names:
            self._law.set_integrator(p["integrator"])
        if names & {"u_min", "u_max"}:
            self._law.set_limits(p["u_min"], p["u_max"])
        if "setpoint" in names:
            self._setpoint = p["setpoint"]
        if names & {"trigger", "period"}:
            self._apply_trigger(p["trigger"], p["period"])
        if "diagnostics_period" in names:
            self._diagnostics.set_period(p["diagnostics_period"])
        self.get_logger().info(
            "parameters changed: " + ", ".join(f"{q.name}={q.value!r}" for q in params)
        )
        if "mode" in names:
            self._take_deprecated_mode()

    def _apply_trigger(self, trigger: object, period: object) -> None:
        """(Re)create the period timer, or remove it with trigger event."""
        period_s = float(period) if trigger == "period" else None
        self._timer = replace_timer(self, self._timer, period_s, self._on_period)

    # -- callbacks ----------------------------------------------------------------------------

    def _on_setpoint(self, msg: Float64) -> None:
        """Step the reference; one beyond ±setpoint_limit (or NaN) is counted and ignored."""
        if not within(msg.data, self._setpoint_limit):
            self._invalid_setpoints += 1
            return
        self._setpoint = float(msg.data)

    def _on_measurement(self, msg: JointState) -> None:
        """A measurement arrived: handle it now (wall), or at its exact time (lockstep)."""
        if self._lockstep_party is not None:
            self._lockstep_party.receive(self._lockstep_party.input_topics[0], msg)
        else:
            self._handle_measurement(msg)

    def _now_ns(self) -> int:
        """The receiver's clock, ns: the exact simulated time in lockstep."""
        if self._lockstep_party is not None:
            return self._lockstep_party.now_ns
        return self.get_clock().now().nanoseconds

    def _handle_measurement(self, msg: JointState) -> None:
        """Validate, then run the law (trigger event) or store for the timer (trigger period)."""
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if not msg.velocity or not within(msg.velocity[0], self._speed_limit):
            self._invalid += 1
            return
        if self._stamps.problem(stamp_ns, self._now_ns()) is not None:
            self._invalid_stamps += 1
            return
        if self._last_stamp_ns is not None and stamp_ns < self._last_stamp_ns:
            # Older than a measurement already used (reordered by the network): drop it.
            self._stale += 1
            return
        speed = float(msg.velocity[0])
        if self._timer is not None:
            self._latest = (stamp_ns, speed)
            return
        h = 0.0 if self._last_stamp_ns is None else (stamp_ns - self._last_stamp_ns) * 1e-9
        self._last_stamp_ns = stamp_ns
        self._step(stamp_ns, self._setpoint - speed, h, msg.header.stamp)

    def _on_period(self) -> None:
        """Trigger period: one step with the latest measurement and h = period."""
        if self._latest is None:
            return
        stamp_ns, speed = self._latest
        first = self._last_stamp_ns is None
        self._last_stamp_ns = stamp_ns
        h = 0.0 if first else float(self.get_parameter("period").value)
        stamp = JointState().header.stamp
        stamp.sec, stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        self._step(stamp_ns, self._setpoint - speed, h, stamp)

    def _step(self, stamp_ns: int, error: float, h: float, stamp) -> None:
        """One law update and one command, or nothing if the sample is invalid."""
        if not is_valid_sample(error, h):
            self._invalid += 1
            return
        u = self._law.update(error, h)
        if not math.isfinite(u):  # defensive: the law never returns one, the motor must not see it
            self._invalid += 1
            return
        # Serialized here, in one struct call: publish() hands bytes on as they are.
        self._pub.publish(self._command_encoder.encode(stamp.sec, stamp.nanosec, (), (), (u,)))
        if self._lockstep_party is not None:
            self._lockstep_party.sent(self._command_topic, self._lockstep_party.now_ns)
        self._computed += 1
        self._last_command = u

    def _report(self) -> Report:
        """Counters and state; WARN while the output is saturated."""
        saturated = self._law.saturated
        values = {
            "commands": self._computed,
            "invalid_measurements": self._invalid,
            "invalid_setpoints": self._invalid_setpoints,
            "stale_measurements": self._stale,
            "invalid_stamps": self._invalid_stamps,
            "malformed_measurements": self._measurement_input.malformed,
            "malformed_setpoints": self._setpoint_input.malformed,
            "dds_lost_measurements": self._measurement_input.lost(),
            "dds_lost_setpoints": self._setpoint_input.lost(),
            "kp": self._law.kp,
            "ki": self._law.ki,
            "integrator": self._law.integrator,
            "integral": self._law.integral,
            "setpoint": self._setpoint,
            "last_command": self._last_command,
            "saturated": saturated,
        }
        return Report(WARN if saturated else OK, "saturated" if saturated else "running", values)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ncs_testbed pi_controller``; returns the exit code."""
    failures = (startup_failure(ControllerConfigError), LOCKSTEP_FAILURE)
    return run_node("pi_controller", PIControllerNode, args, failures=failures)
