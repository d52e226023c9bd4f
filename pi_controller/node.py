"""``pi_controller`` node: the PI speed law of :mod:`pi_controller.law` on ROS 2 topics.

Topics (relative, so remappable):

- subscribes ``controller/measurement`` (sensor_msgs/JointState: velocity[0] is the measured
  speed in rad/s, header.stamp the sampling instant);
- subscribes ``controller/setpoint`` (std_msgs/Float64, rad/s): step changes of the reference;
- publishes ``controller/command`` (sensor_msgs/JointState: effort[0] is the armature voltage in
  V, header.stamp is the stamp of the measurement it was computed from, so the motor can measure
  the loop's age);
- publishes ``diagnostics`` (diagnostic_msgs/DiagnosticArray) every ``diagnostics_period``.

In ``event`` mode (the default) the law runs once per measurement, with h the interval between
measurement stamps. In ``period`` mode it runs on its own timer with the latest measurement and
h = ``period``. A measurement that is NaN, empty or older than the previous one is counted and
dropped; no command is ever published from it.

With ``time_mode`` lockstep (and ``use_sim_time``) the same law runs, in event mode only, on
each measurement at its exact simulated arrival time, driven by the lockstep protocol
(:mod:`ncs_lockstep.participant`); the command is sent at that same instant.
"""

from __future__ import annotations

import math
import signal
import sys
import threading

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_lockstep.streams import LockstepError
from pi_controller.law import INTEGRATORS, ControllerConfigError, PILaw, is_valid_sample

# What a bad start-up parameter raises: our own validation, or rclpy's range and type checks.
_STARTUP_ERRORS = (
    ControllerConfigError,
    InvalidParameterValueException,
    InvalidParameterTypeException,
)

__all__ = ["PIControllerNode", "main"]

_MODES = ("event", "period")
TIME_MODES = ("wall", "lockstep")
_GAIN_RANGE = FloatingPointRange(from_value=0.0, to_value=1000.0, step=0.0)


def _describe(text: str, *, ranges: FloatingPointRange | None = None, **kw) -> ParameterDescriptor:
    """A ParameterDescriptor with a description and, optionally, a range that rclpy enforces."""
    d = ParameterDescriptor(description=text, **kw)
    if ranges is not None:
        d.floating_point_range = [ranges]
    return d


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
        self.declare_parameter(
            "kp", 0.3, _describe("proportional gain, V per rad/s", ranges=_GAIN_RANGE)
        )
        self.declare_parameter(
            "ki",
            1.0,
            _describe("integral gain, V per rad (1/s times Kp units)", ranges=_GAIN_RANGE),
        )
        self.declare_parameter(
            "integrator",
            "backward",
            _describe(f"discrete PI form: one of {', '.join(INTEGRATORS)}"),
        )
        self.declare_parameter("setpoint", 0.0, _describe("speed reference, rad/s"))
        self.declare_parameter("u_min", -math.inf, _describe("lower output limit, V"))
        self.declare_parameter("u_max", math.inf, _describe("upper output limit, V"))
        self.declare_parameter("mode", "event", _describe("event (per measurement) or period"))
        self.declare_parameter(
            "period",
            0.001,
            _describe(
                "controller period in period mode, s",
                ranges=FloatingPointRange(from_value=1e-5, to_value=10.0, step=0.0),
            ),
        )
        self.declare_parameter(
            "diagnostics_period",
            1.0,
            _describe(
                "diagnostics publication period, s",
                ranges=FloatingPointRange(from_value=0.01, to_value=3600.0, step=0.0),
            ),
        )
        self.declare_parameter(
            "time_mode",
            "wall",
            _describe(f"one of {', '.join(TIME_MODES)}", read_only=True),
        )
        self._lockstep = self.get_parameter("time_mode").value == "lockstep"
        startup = self._validate_parameters([])
        if not startup.successful:
            raise ControllerConfigError(startup.reason)
        p = self._params()
        self._law = PILaw(
            p["kp"], p["ki"], integrator=p["integrator"], u_min=p["u_min"], u_max=p["u_max"]
        )
        self._setpoint = p["setpoint"]
        self._last_stamp_ns: int | None = None
        self._latest: tuple[int, float] | None = None  # (stamp ns, speed) for period mode
        self._computed = 0
        self._invalid = 0
        self._invalid_setpoints = 0
        self._stale = 0
        self._last_command = math.nan

        # History of 100 samples (0.1 s at 1 kHz): a reliable reader that falls behind briefly
        # (the recorder, under load) is caught up from it instead of losing samples.
        qos_out, qos_in = (LOCKSTEP_QOS, LOCKSTEP_QOS) if self._lockstep else (100, 10)
        self._pub = self.create_publisher(JointState, "controller/command", qos_out)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.create_subscription(JointState, "controller/measurement", self._on_measurement, qos_in)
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
        self.create_subscription(Float64, "controller/setpoint", self._on_setpoint, 10)
        self._timer = None
        self._diag_timer = self.create_timer(p["diagnostics_period"], self._publish_diagnostics)
        self._apply_mode(p["mode"], p["period"])
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    # -- parameters ---------------------------------------------------------------------------

    def _params(self) -> dict[str, object]:
        """Current parameter values by name."""
        names = ("kp", "ki", "integrator", "setpoint", "u_min", "u_max", "mode", "period")
        out = {n: self.get_parameter(n).value for n in names}
        out["diagnostics_period"] = self.get_parameter("diagnostics_period").value
        return out

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse values rclpy's ranges cannot express; never changes state (validation only)."""
        values = {n: v for n, v in self._params().items()}
        for param in params:
            values[param.name] = param.value
        try:
            if values["integrator"] not in INTEGRATORS:
                choices = ", ".join(INTEGRATORS)
                raise ControllerConfigError(
                    f"integrator must be one of {choices}, got {values['integrator']!r}"
                )
            if values["mode"] not in _MODES:
                raise ControllerConfigError(
                    f"mode must be 'event' or 'period', got {values['mode']!r}"
                )
            time_mode = self.get_parameter("time_mode").value
            if time_mode not in TIME_MODES:
                raise ControllerConfigError(
                    f"time_mode must be one of {', '.join(TIME_MODES)}, got {time_mode!r}"
                )
            if time_mode == "lockstep" and values["mode"] != "event":
                raise ControllerConfigError(
                    "time_mode lockstep runs the law in event mode only (the sampled-data "
                    "model of ncs_testbed.margins.sampled), not mode=" + repr(values["mode"])
                )
            if time_mode == "lockstep" and not self.get_parameter("use_sim_time").value:
                raise ControllerConfigError("time_mode lockstep needs use_sim_time:=true")
            for name in ("setpoint", "u_min", "u_max"):
                v = values[name]
                if not isinstance(v, float) or math.isnan(v):
                    raise ControllerConfigError(f"{name} must be a number, got {v!r}")
            if not math.isfinite(values["setpoint"]):
                raise ControllerConfigError(f"setpoint must be finite, got {values['setpoint']}")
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
        if names & {"mode", "period"}:
            self._apply_mode(p["mode"], p["period"])
        if "diagnostics_period" in names:
            self._diag_timer.cancel()
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(p["diagnostics_period"], self._publish_diagnostics)
        self.get_logger().info(
            "parameters changed: " + ", ".join(f"{q.name}={q.value!r}" for q in params)
        )

    def _apply_mode(self, mode: object, period: object) -> None:
        """(Re)create the period timer, or remove it in event mode."""
        if self._timer is not None:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = None
        if mode == "period":
            self._timer = self.create_timer(float(period), self._on_period)

    # -- callbacks ----------------------------------------------------------------------------

    def _on_setpoint(self, msg: Float64) -> None:
        """Step the reference; a non-finite value is counted and ignored."""
        if not math.isfinite(msg.data):
            self._invalid_setpoints += 1
            return
        self._setpoint = float(msg.data)

    def _on_measurement(self, msg: JointState) -> None:
        """A measurement arrived: handle it now (wall), or at its exact time (lockstep)."""
        if self._lockstep_party is not None:
            self._lockstep_party.receive(self._lockstep_party.input_topics[0], msg)
        else:
            self._handle_measurement(msg)

    def _handle_measurement(self, msg: JointState) -> None:
        """Validate, then run the law (event mode) or store for the timer (period mode)."""
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if not msg.velocity or not math.isfinite(msg.velocity[0]):
            self._invalid += 1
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
        """Period mode: one step with the latest measurement and h = period."""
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
        cmd = JointState()
        cmd.header.stamp = stamp
        cmd.name = ["motor"]
        cmd.effort = [u]
        self._pub.publish(cmd)
        if self._lockstep_party is not None:
            self._lockstep_party.sent(self._command_topic, self._lockstep_party.now_ns)
        self._computed += 1
        self._last_command = u

    def _publish_diagnostics(self) -> None:
        """Counters and state as one DiagnosticStatus."""
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=self.get_fully_qualified_name())
        status.message = "saturated" if self._law.saturated else "running"
        values = {
            "commands": self._computed,
            "invalid_measurements": self._invalid,
            "invalid_setpoints": self._invalid_setpoints,
            "stale_measurements": self._stale,
            "kp": self._law.kp,
            "ki": self._law.ki,
            "integrator": self._law.integrator,
            "integral": self._law.integral,
            "setpoint": self._setpoint,
            "last_command": self._last_command,
        }
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [status]
        self._diag_pub.publish(arr)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ncs_testbed pi_controller``; returns the exit code."""
    # SIGINT/SIGTERM only set a flag: rclpy's own handler would invalidate the context while a
    # callback may still be publishing, and the node would exit with an error instead of 0.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = None
    try:
        node = PIControllerNode()
        # EventsExecutor: several times the message rate of the default executor here; its
        # spin() does not return on shutdown, so it is driven by spin_once.
        executor = EventsExecutor()
        executor.add_node(node)
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except _STARTUP_ERRORS as exc:
        # A bad start-up parameter: one clear line and exit code 2, never a traceback.
        print(f"pi_controller: error: {exc}", file=sys.stderr)
        return 2
    except LockstepError as exc:
        print(f"pi_controller: lockstep error: {exc}", file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
