"""``dc_motor_sim`` node: the exact motor simulator of :mod:`dc_motor_sim.simulator` on ROS 2.

Topics (relative, so remappable):

- publishes ``motor/state`` (sensor_msgs/JointState) at ``rate_hz``: name ``['motor']``,
  position [θ rad], velocity [ω rad/s, plus measurement noise], effort [armature current A],
  header.stamp = the sampling instant;
- subscribes ``motor/command`` (sensor_msgs/JointState): effort[0] is the armature voltage (V)
  and header.stamp the stamp of the measurement the command was computed from. The command
  takes effect at its arrival instant (the model is integrated exactly up to it), and its age
  (arrival − stamp) is recorded. Bytes that are not a well-formed command are counted and
  dropped (:class:`ncs_nodekit.inputs.CheckedInput`);
- publishes ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) every ``diagnostics_period``:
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
from collections import deque

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from dc_motor_sim.limits import preset_limits
from dc_motor_sim.load import LoadSchedule
from dc_motor_sim.model import DCMotorParams, MotorParameterError
from dc_motor_sim.parameters import CONSTANTS, PRESET, parameter_table
from dc_motor_sim.presets import get_motor
from dc_motor_sim.simulator import MotorSimulator
from dc_motor_sim.watchdog import CommandWatchdog
from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_lockstep.protocol import FOREVER_NS
from ncs_nodekit.diagnostics import ERROR, OK, WARN, Diagnostics, Report
from ncs_nodekit.encoders import JointStateEncoder
from ncs_nodekit.inputs import CheckedInput
from ncs_nodekit.main import LOCKSTEP_FAILURE, run_node, startup_failure
from ncs_nodekit.params import declare_table, declare_time_mode
from ncs_nodekit.stamps import StampCheck
from ncs_nodekit.timers import replace_timer

__all__ = ["DCMotorNode", "main"]

# Command ages kept for the statistics: a bounded window (about 4 s at 1 kHz).
_AGE_WINDOW = 4096


class DCMotorNode(Node):
    """Simulated DC motor node; its ROS parameters are :data:`dc_motor_sim.parameters.PARAMETERS`.

    Parameters
    ----------
    node_name : str
        ROS node name, also the first part of its diagnostic status name.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides`` in tests).
    """

    def __init__(self, node_name: str = "dc_motor_sim", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        declare_table(self, (PRESET,))
        name = str(self.get_parameter(PRESET.name).value)
        self._limits = preset_limits(name)  # the preset's physical ranges (dc_motor_sim.limits)
        declare_table(self, parameter_table(get_motor(name), self._limits)[1:])
        self._lockstep = declare_time_mode(self, MotorParameterError)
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
        self._invalid_stamps = 0
        self._stamps = StampCheck(now)
        self._last_command_ns: int | None = None
        self._watchdog_at_ns: int | None = None
        self._trip_reported = False

        # History of 100 samples (0.1 s at 1 kHz): a reliable reader that falls behind briefly
        # (the recorder, under load) is caught up from it instead of losing samples.
        qos = LOCKSTEP_QOS if self._lockstep else 100
        self._pub = self.create_publisher(JointState, "motor/state", qos)
        self._state_encoder = JointStateEncoder("", ["motor"])
        self._command_input = CheckedInput(
            self,
            JointState,
            "motor/command",
            self._on_command,
            LOCKSTEP_QOS if self._lockstep else 10,
        )
        self._timer = None
        self._lockstep_party = None
        self._period_ns = self._rate_period_ns()
        self._next_sample_ns = 0
        self._last_sample_ns: int | None = None
        self._state_topic = self.resolve_topic_name("motor/state")
        if self._lockstep:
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
        self._diagnostics = Diagnostics(
            self, "motor", self._report, float(self.get_parameter("diagnostics_period").value)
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
        return self._limits.check_v_max(float(self.get_parameter("v_max").value))

    def _omega_trip(self) -> float:
        v = float(self.get_parameter("omega_trip").value)
        return v if v > 0 else math.inf

    def _load(self, values: object = None) -> LoadSchedule:
        if values is None:
            # Declared with a type and no value (an empty list has no type): unset = no load.
            param = self.get_parameter_or("load_torque", Parameter("load_torque", value=[]))
            values = param.value
        raw = values
        return LoadSchedule.from_flat(list(raw or []), self._limits.load_torque)

    def _motor_params(self, overrides: dict[str, object] | None = None) -> DCMotorParams:
        values = {n: self.get_parameter(n).value for n in CONSTANTS}
        values.update(overrides or {})
        return DCMotorParams(**{k: float(v) for k, v in values.items()})

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse what the descriptors cannot express; validation only, no side effects."""
        changes = {p.name: p.value for p in params}
        try:
            if set(changes) & set(CONSTANTS):
                self._motor_params({k: v for k, v in changes.items() if k in CONSTANTS})
            if "load_torque" in changes:
                self._load(changes["load_torque"])
            if "v_max" in changes:
                self._limits.check_v_max(changes["v_max"])
        except MotorParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Apply accepted changes from now on."""
        names = {p.name for p in params}
        if names & set(CONSTANTS):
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
            self._timer = replace_timer(self, self._timer, 1.0 / self._rate(), self._on_sample)
        if "diagnostics_period" in names:
            self._diagnostics.set_period(float(self.get_parameter("diagnostics_period").value))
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
        if not msg.effort or not self._limits.command_valid(msg.effort[0]):
            self._invalid += 1
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self._stamps.problem(stamp, now) is not None:
            self._invalid_stamps += 1
            return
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
        # Serialized here, in one struct call: publish() hands bytes on as they are.
        sec, nanosec = divmod(now, 1_000_000_000)
        self._pub.publish(
            self._state_encoder.encode(
                sec, nanosec, (sample.position,), (sample.velocity,), (sample.current,)
            )
        )
        if self._lockstep_party is not None:
            self._lockstep_party.sent(self._state_topic, now)

    def _report(self) -> Report:
        """Command-age statistics, counters, watchdog and trip state.

        WARN while the watchdog holds the voltage at 0; ERROR while tripped by omega_trip.
        """
        ages = np.fromiter(self._ages, dtype=float)
        level, message = OK, "running"
        if self._watchdog.expired:
            level, message = WARN, "watchdog: no commands, voltage 0"
        if self._sim.tripped:
            level, message = ERROR, "tripped: |ω| exceeded omega_trip"
        values = {
            "commands": self._commands,
            "invalid_commands": self._invalid,
            "invalid_stamps": self._invalid_stamps,
            "malformed_commands": self._command_input.malformed,
            "dds_lost_commands": self._command_input.lost(),
            "command_age_median_s": float(np.median(ages)) if ages.size else None,
            "command_age_p99_s": float(np.percentile(ages, 99)) if ages.size else None,
            "command_age_window": int(ages.size),
            "voltage": self._sim.voltage,
            "watchdog_expired": self._watchdog.expired,
            "watchdog_expiries": self._watchdog.expiry_count,
            "watchdog_at_ns": self._watchdog_at_ns,
            "last_command_ns": self._last_command_ns,
            "tripped": self._sim.tripped,
            "trip_time_ns": self._sim.trip_time_ns,
        }
        return Report(level, message, values)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ncs_testbed dc_motor_sim``; returns the exit code."""
    failures = (startup_failure(MotorParameterError), LOCKSTEP_FAILURE)
    return run_node("dc_motor_sim", DCMotorNode, args, failures=failures)
