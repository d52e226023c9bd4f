"""``dc_motor_sim`` node: the exact motor simulator of :mod:`dc_motor_sim.simulator` on ROS 2.

Topics (relative, so remappable):

- publishes ``motor/state`` (sensor_msgs/JointState) at ``rate_hz``: name ``['motor']``,
  position [θ rad], velocity [ω rad/s, plus measurement noise], effort [armature current A],
  header.stamp = the sampling instant;
- subscribes ``motor/command`` (sensor_msgs/JointState): effort[0] is the armature voltage (V)
  and header.stamp the stamp of the measurement the command was computed from. The command
  takes effect at its arrival instant (the model is integrated exactly up to it), and its age
  (arrival − stamp) is recorded;
- publishes ``diagnostics`` (diagnostic_msgs/DiagnosticArray) every ``diagnostics_period``:
  command-age statistics, counters, watchdog and trip state.

Time modes (parameter ``time_mode``, read-only): ``wall`` samples on a timer at the system clock;
``lockstep`` (with ``use_sim_time``) samples at exactly t_k = k·h in simulated time, h =
round(1e9 / rate_hz) ns, and applies each command at its exact arrival time, both driven by the
lockstep protocol (:mod:`ncs_lockstep.participant`); the callbacks are the same.

Safety: when no valid command has arrived for ``command_timeout`` s the voltage goes to 0 (the
watchdog; each loss counts once and is logged), and when |ω| exceeds ``omega_trip`` the motor
trips: voltage 0, held, until ``reset_trip`` is set true.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
from collections import deque

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from dc_motor_sim.load import LoadSchedule
from dc_motor_sim.model import DCMotorParams, MotorParameterError
from dc_motor_sim.presets import MOTOR_PRESETS, get_motor
from dc_motor_sim.simulator import MotorSimulator
from dc_motor_sim.watchdog import CommandWatchdog
from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_lockstep.protocol import FOREVER_NS
from ncs_lockstep.streams import LockstepError

# What a bad start-up parameter raises: our own validation, or rclpy's range and type checks.
_STARTUP_ERRORS = (
    MotorParameterError,
    InvalidParameterValueException,
    InvalidParameterTypeException,
)
TIME_MODES = ("wall", "lockstep")

__all__ = ["TIME_MODES", "DCMotorNode", "main"]

_CONSTANTS = {
    "J": "rotor and load inertia, kg·m²",
    "La": "armature inductance, H",
    "Ra": "armature resistance, Ω",
    "B": "viscous friction, N·m·s/rad",
    "K": "torque constant, N·m/A",
    "Ka": "back-EMF constant, V·s/rad",
}
# Command ages kept for the statistics: a bounded window (about 4 s at 1 kHz).
_AGE_WINDOW = 4096


def _range(lo: float, hi: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]


class DCMotorNode(Node):
    """Simulated DC motor node.

    Parameters
    ----------
    node_name : str
        ROS node name.
    **kwargs
        Passed to :class:`rclpy.node.Node`.
    """

    def __init__(self, node_name: str = "dc_motor_sim", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        d = ParameterDescriptor
        self.declare_parameter(
            "motor",
            "ayasun",
            d(description=f"motor preset: {', '.join(MOTOR_PRESETS)}", read_only=True),
        )
        preset = get_motor(str(self.get_parameter("motor").value))
        for name, text in _CONSTANTS.items():
            lo = 0.0 if name == "B" else 1e-12
            self.declare_parameter(
                name,
                float(getattr(preset, name)),
                d(
                    description=f"{text} (default: the preset's)",
                    floating_point_range=_range(lo, 1e6),
                ),
            )
        self.declare_parameter(
            "rate_hz",
            1000.0,
            d(
                description="sampling rate of motor/state, Hz",
                floating_point_range=_range(1, 20000),
            ),
        )
        self.declare_parameter(
            "v_max",
            0.0,
            d(description="voltage limit, V (0 = none)", floating_point_range=_range(0, 1e6)),
        )
        self.declare_parameter(
            "load_torque",
            Parameter.Type.DOUBLE_ARRAY,
            d(
                description="load torque steps [t0, T0, t1, T1, ...]: s since start, N·m",
                type=ParameterType.PARAMETER_DOUBLE_ARRAY,
            ),
        )
        self.declare_parameter(
            "noise_std",
            0.0,
            d(
                description="speed measurement noise std, rad/s",
                floating_point_range=_range(0, 1e6),
            ),
        )
        self.declare_parameter(
            "seed",
            0,
            d(
                description="noise seed",
                integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)],
            ),
        )
        self.declare_parameter(
            "command_timeout",
            0.5,
            d(
                description="watchdog: zero the voltage after this silence, s (0 = off)",
                floating_point_range=_range(0, 3600),
            ),
        )
        self.declare_parameter(
            "omega_trip",
            0.0,
            d(
                description="divergence guard: trip above |ω|, rad/s (0 = off)",
                floating_point_range=_range(0, 1e9),
            ),
        )
        self.declare_parameter("reset_trip", False, d(description="set true to clear a trip"))
        self.declare_parameter(
            "diagnostics_period",
            1.0,
            d(description="diagnostics period, s", floating_point_range=_range(0.01, 3600)),
        )

        self.declare_parameter(
            "time_mode",
            "wall",
            d(description=f"one of {', '.join(TIME_MODES)}", read_only=True),
        )
        mode = str(self.get_parameter("time_mode").value)
        if mode not in TIME_MODES:
            raise MotorParameterError(
                f"time_mode must be one of {', '.join(TIME_MODES)}, got {mode!r}"
            )
        self._lockstep = mode == "lockstep"
        if self._lockstep and not self.get_parameter("use_sim_time").value:
            raise MotorParameterError("time_mode lockstep needs use_sim_time:=true")
        now = 0 if self._lockstep else self._now_ns()
        self._sim = MotorSimulator(
            self._motor_params(),
            v_max=self._v_max(),
            load=self._load(),
            noise_std=float(self.get_parameter("noise_std").value),
            seed=int(self.get_parameter("seed").value),
            omega_trip=self._omega_trip(),
            start_ns=now,
        )
        self._watchdog = CommandWatchdog(
            float(self.get_parameter("command_timeout").value), start_ns=now
        )
        self._ages: deque[float] = deque(maxlen=_AGE_WINDOW)
        self._commands = 0
        self._invalid = 0
        self._last_command_ns: int | None = None
        self._watchdog_at_ns: int | None = None
        self._trip_reported = False

        # History of 100 samples (0.1 s at 1 kHz): a reliable reader that falls behind briefly
        # (the recorder, under load) is caught up from it instead of losing samples.
        qos = LOCKSTEP_QOS if self._lockstep else 100
        self._pub = self.create_publisher(JointState, "motor/state", qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.create_subscription(
            JointState, "motor/command", self._on_command, LOCKSTEP_QOS if self._lockstep else 10
        )
        self._timer = None
        self._lockstep_party = None
        self._period_ns = self._rate_period_ns()
        self._next_sample_ns = 0
        self._last_sample_ns: int | None = None
        if self._lockstep:
            self._state_topic = self.resolve_topic_name("motor/state")
            self._lockstep_party = LockstepParticipant(
                self,
                inputs=["motor/command"],
                outputs=["motor/state"],
                deliver=self._lockstep_command,
                advance=self._lockstep_advance,
                publishers=lambda: {self._state_topic: self._pub},
            )
        else:
            self._timer = self.create_timer(1.0 / self._rate(), self._on_sample)
        self._diag_timer = self.create_timer(
            float(self.get_parameter("diagnostics_period").value), self._publish_diagnostics
        )
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    # -- parameter helpers --------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _rate(self) -> float:
        return float(self.get_parameter("rate_hz").value)

    def _rate_period_ns(self) -> int:
        """The sample period in lockstep, integer ns (exactly 1 000 000 at 1 kHz)."""
        return round(1e9 / self._rate())

    def _v_max(self) -> float:
        v = float(self.get_parameter("v_max").value)
        return v if v > 0 else math.inf

    def _omega_trip(self) -> float:
        v = float(self.get_parameter("omega_trip").value)
        return v if v > 0 else math.inf

    def _load(self, values: object = None) -> LoadSchedule:
        if values is None:
            # Declared with a type and no value (an empty list has no type): unset = no load.
            param = self.get_parameter_or("load_torque", Parameter("load_torque", value=[]))
            values = param.value
        raw = values
        return LoadSchedule.from_flat(list(raw or []))

    def _motor_params(self, overrides: dict[str, object] | None = None) -> DCMotorParams:
        values = {n: self.get_parameter(n).value for n in _CONSTANTS}
        values.update(overrides or {})
        return DCMotorParams(**{k: float(v) for k, v in values.items()})

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse what the descriptors cannot express; validation only, no side effects."""
        changes = {p.name: p.value for p in params}
        try:
            if set(changes) & set(_CONSTANTS):
                self._motor_params({k: v for k, v in changes.items() if k in _CONSTANTS})
            if "load_torque" in changes:
                self._load(changes["load_torque"])
        except MotorParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Apply accepted changes from now on."""
        names = {p.name for p in params}
        if names & set(_CONSTANTS):
            self._sim.set_params(self._motor_params())
        if "v_max" in names:
            self._sim.set_v_max(self._v_max())
        if "load_torque" in names:
            self._sim.set_load(self._load())
        if names & {"noise_std", "seed"}:
            self._sim.set_noise(
                float(self.get_parameter("noise_std").value),
                seed=int(self.get_parameter("seed").value),
            )
        if "omega_trip" in names:
            self._sim.set_omega_trip(self._omega_trip())
        if "command_timeout" in names:
            self._watchdog.set_timeout(float(self.get_parameter("command_timeout").value))
        if "rate_hz" in names and self._lockstep:
            # Never earlier than the next sample already promised to the other nodes.
            self._period_ns = self._rate_period_ns()
            if self._last_sample_ns is not None:
                self._next_sample_ns = max(
                    self._last_sample_ns + self._period_ns, self._next_sample_ns
                )
        elif "rate_hz" in names:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / self._rate(), self._on_sample)
        if "diagnostics_period" in names:
            self._diag_timer.cancel()
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(
                float(self.get_parameter("diagnostics_period").value), self._publish_diagnostics
            )
        if "reset_trip" in names and self.get_parameter("reset_trip").value:
            self._sim.reset_trip()
            self._trip_reported = False
            self.get_logger().info("trip reset: control restored")
        self.get_logger().info(
            "parameters changed: " + ", ".join(f"{p.name}={p.value!r}" for p in params)
        )

    # -- callbacks ----------------------------------------------------------------------------

    def _on_command(self, msg: JointState) -> None:
        """A command arrived: apply it now (wall), or at its exact time (lockstep)."""
        if self._lockstep_party is not None:
            self._lockstep_party.receive(self._lockstep_party.input_topics[0], msg)
        else:
            self._apply_command(msg, self._now_ns())

    def _apply_command(self, msg: JointState, now: int) -> None:
        """Apply a voltage at its arrival instant ``now`` (ns); count and drop malformed ones."""
        if not msg.effort or not math.isfinite(msg.effort[0]):
            self._invalid += 1
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._sim.set_voltage(now, float(msg.effort[0]))
        self._watchdog.feed(now)
        self._commands += 1
        self._last_command_ns = now
        self._ages.append((now - stamp) * 1e-9)

    def _on_sample(self) -> None:
        """Wall mode: one sample now."""
        self._take_sample(self._now_ns())

    def _lockstep_command(self, topic: str, msg: JointState, t_ns: int) -> None:
        """Lockstep: the samples up to the command's arrival first, then the command.

        A sample at the arrival instant itself is taken first; ω and i_a are continuous, so the
        order does not change it (the timing contract of :mod:`ncs_testbed.margins.sampled`).
        """
        self._samples_through(t_ns, FOREVER_NS)
        self._apply_command(msg, t_ns)

    def _lockstep_advance(self, safe_ns: int, grant_ns: int) -> int:
        """Lockstep: every sample at s <= safe_ns (commands before s are known), s < grant."""
        self._samples_through(safe_ns, grant_ns)
        return self._next_sample_ns

    def _samples_through(self, limit_ns: int, grant_ns: int) -> None:
        while self._next_sample_ns <= limit_ns and self._next_sample_ns < grant_ns:
            t = self._next_sample_ns
            self._take_sample(t)
            self._last_sample_ns = t
            self._next_sample_ns = t + self._period_ns

    def _take_sample(self, now: int) -> None:
        """Watchdog and trip checks, then one sample on motor/state, at ``now`` (ns)."""
        if self._watchdog.check(now):
            self._sim.safe_state(now)
            self._watchdog_at_ns = now
            self.get_logger().warning(
                f"no command for {self._watchdog.timeout_s:g} s: voltage set to 0 "
                f"(expiry #{self._watchdog.expiry_count})"
            )
        sample = self._sim.sample(now)
        if self._sim.tripped and not self._trip_reported:
            self._trip_reported = True
            self.get_logger().error(
                f"|ω| exceeded omega_trip = {self._sim.omega_trip:g} rad/s: tripped, voltage held "
                "at 0 until reset_trip is set"
            )
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        msg.name = ["motor"]
        msg.position = [sample.position]
        msg.velocity = [sample.velocity]
        msg.effort = [sample.current]
        self._pub.publish(msg)
        if self._lockstep_party is not None:
            self._lockstep_party.sent(self._state_topic, now)

    def _publish_diagnostics(self) -> None:
        """Command-age statistics, counters, watchdog and trip state."""
        ages = np.fromiter(self._ages, dtype=float)
        level = DiagnosticStatus.OK
        message = "running"
        if self._watchdog.expired:
            level, message = DiagnosticStatus.WARN, "watchdog: no commands, voltage 0"
        if self._sim.tripped:
            level, message = DiagnosticStatus.ERROR, "tripped: |ω| exceeded omega_trip"
        values = {
            "commands": self._commands,
            "invalid_commands": self._invalid,
            "command_age_median_s": float(np.median(ages)) if ages.size else math.nan,
            "command_age_p99_s": float(np.percentile(ages, 99)) if ages.size else math.nan,
            "command_age_window": int(ages.size),
            "voltage": self._sim.voltage,
            "watchdog_expired": self._watchdog.expired,
            "watchdog_expiries": self._watchdog.expiry_count,
            "watchdog_at_ns": self._watchdog_at_ns,
            "last_command_ns": self._last_command_ns,
            "tripped": self._sim.tripped,
            "trip_time_ns": self._sim.trip_time_ns,
        }
        status = DiagnosticStatus(
            level=level, name=self.get_fully_qualified_name(), message=message
        )
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [status]
        self._diag_pub.publish(arr)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ncs_testbed dc_motor_sim``; returns the exit code."""
    # SIGINT/SIGTERM only set a flag: rclpy's own handler would invalidate the context while a
    # callback may still be publishing, and the node would exit with an error instead of 0.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = None
    try:
        node = DCMotorNode()
        # EventsExecutor: several times the message rate of the default executor here; its
        # spin() does not return on shutdown, so it is driven by spin_once.
        executor = EventsExecutor()
        executor.add_node(node)
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except _STARTUP_ERRORS as exc:
        # A bad start-up parameter: one clear line and exit code 2, never a traceback.
        print(f"dc_motor_sim: error: {exc}", file=sys.stderr)
        return 2
    except LockstepError as exc:
        print(f"dc_motor_sim: lockstep error: {exc}", file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
