"""``shear_frame_sim`` node: the exact frame simulator of :mod:`shear_frame_sim.simulator` on ROS 2.

Topics (relative, so remappable):

- publishes ``structure/state`` (sensor_msgs/JointState) at ``rate_hz``: name ``storey_1`` …
  ``storey_n``, position = storey displacements relative to the ground (m), velocity (m/s),
  effort = the actuator force applied from the stamp on (N) at the actuator's storey and 0 at
  the others; header.stamp = the sampling instant;
- publishes ``structure/ground`` (geometry_msgs/AccelStamped) with each sample, same stamp:
  accel.linear.x = the ground acceleration a_g applied from the stamp on (m/s²; 0 without a
  record). The record is held on its own grid, so when that grid is finer than the sampling
  interval or not aligned with it a_g may change inside the interval; the value is the one at
  the stamp;
- subscribes ``structure/command`` (sensor_msgs/JointState): effort[0] is the force (N) at
  storey ``actuator`` (name ``['storey_<j>']``, or no name), header.stamp the oldest
  measurement it used. The command takes effect at its arrival instant (the model is
  integrated exactly up to it) and is held until the next; its age (arrival − stamp) is
  recorded. A command without a finite effort, naming another storey, or with an untrusted
  stamp is counted and dropped; bytes that are not a well-formed JointState are counted and
  dropped (:class:`ncs_nodekit.inputs.CheckedInput`);
- publishes ``/diagnostics`` every ``diagnostics_period``: command ages, counters, watchdog,
  trip and ground state.

Time modes (parameter ``time_mode``, read-only): ``wall`` samples on a timer at the system clock;
``lockstep`` (with ``use_sim_time``) samples at exactly t_i = i·h in simulated time, h =
round(1e9 / rate_hz) ns, and applies each command at its exact arrival time, driven by the
lockstep protocol (:mod:`ncs_lockstep.participant`: input ``structure/command``, outputs
``structure/state`` and ``structure/ground``); the callbacks are the same.

Safety: when no valid command has arrived for ``command_timeout`` s the force goes to 0 (the
watchdog; each loss counts once and is logged), and when a storey's |x| exceeds
``displacement_trip`` the frame trips: force 0, held, until ``reset_trip`` is set true.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from geometry_msgs.msg import AccelStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from dc_motor_sim.watchdog import CommandWatchdog
from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_lockstep.protocol import FOREVER_NS
from ncs_nodekit.diagnostics import ERROR, OK, WARN, Diagnostics, Report
from ncs_nodekit.encoders import AccelStampedEncoder, JointStateEncoder
from ncs_nodekit.inputs import CheckedInput
from ncs_nodekit.main import LOCKSTEP_FAILURE, run_node, startup_failure
from ncs_nodekit.params import declare_table, declare_time_mode
from ncs_nodekit.stamps import StampCheck
from ncs_nodekit.status_names import TASKS
from ncs_nodekit.timers import replace_timer
from shear_frame_sim.ground import GroundMotionError, load_ground
from shear_frame_sim.model import ShearFrameError, get_frame
from shear_frame_sim.parameters import (
    PRESET,
    check_force_limit,
    check_initial,
    parameter_table,
    trip_threshold,
)
from shear_frame_sim.simulator import ShearFrameSimulator

__all__ = ["ShearFrameNode", "main"]

# Command ages kept for the statistics: a bounded window (about 4 s at 1 kHz).
_AGE_WINDOW = 4096
STATE_TOPIC = "structure/state"
GROUND_TOPIC = "structure/ground"
COMMAND_TOPIC = "structure/command"


class ShearFrameNode(Node):
    """Simulated shear-frame node.

    Its ROS parameters are :data:`shear_frame_sim.parameters.PARAMETERS`.

    Parameters
    ----------
    node_name : str
        ROS node name, also the first part of its diagnostic status name.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides`` in tests).

    Raises
    ------
    ShearFrameError, GroundMotionError
        A start-up parameter that cannot be used (unknown preset, bad initial vector, a ground
        record that cannot be read); ``main`` exits 2 with the reason.
    """

    def __init__(self, node_name: str = "shear_frame_sim", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        declare_table(self, (PRESET,))
        frame = get_frame(str(self.get_parameter(PRESET.name).value))
        declare_table(self, parameter_table(frame)[1:])
        self._lockstep = declare_time_mode(self, ShearFrameError)
        now = 0 if self._lockstep else self._now_ns()
        n = frame.n
        ground = load_ground(
            str(self.get_parameter("ground").value),
            seed=int(self.get_parameter("ground_seed").value),
        )
        ground_start = round(float(self.get_parameter("ground_start").value) * 1e9)
        self._actuator = int(self.get_parameter("actuator").value)
        self._sim = ShearFrameSimulator(
            frame,
            self._actuator,
            force_limit=check_force_limit(self.get_parameter("force_limit").value),
            x_trip=trip_threshold(float(self.get_parameter("displacement_trip").value)),
            ground=ground,
            ground_start_ns=now + ground_start,
            ground_scale=float(self.get_parameter("ground_scale").value),
            start_ns=now,
            x0=check_initial(self._array("initial_displacement"), n, "initial_displacement"),
            v0=check_initial(self._array("initial_velocity"), n, "initial_velocity"),
        )
        self._names = [f"storey_{i + 1}" for i in range(n)]
        self._state_encoder = JointStateEncoder("", self._names)
        self._ground_encoder = AccelStampedEncoder("")
        self._no_effort = [0.0] * n
        self._actuator_name = self._names[self._actuator - 1]
        self._watchdog = CommandWatchdog(
            float(self.get_parameter("command_timeout").value), start_ns=now
        )
        self._ages: deque[float] = deque(maxlen=_AGE_WINDOW)
        self._commands = 0
        self._invalid = 0
        self._wrong_storey = 0
        self._invalid_stamps = 0
        self._stamps = StampCheck(now)
        self._last_command_ns: int | None = None
        self._watchdog_at_ns: int | None = None
        self._trip_reported = False
        self._peak_displacement = 0.0

        # History of 100 samples (0.1 s at 1 kHz): a reliable reader that falls behind briefly
        # (the recorder, under load) is caught up from it instead of losing samples.
        qos = LOCKSTEP_QOS if self._lockstep else 100
        self._state_pub = self.create_publisher(JointState, STATE_TOPIC, qos)
        self._ground_pub = self.create_publisher(AccelStamped, GROUND_TOPIC, qos)
        self._command_input = CheckedInput(
            self,
            JointState,
            COMMAND_TOPIC,
            self._on_command,
            LOCKSTEP_QOS if self._lockstep else 10,
        )
        self._timer = None
        self._lockstep_party = None
        self._period_ns = self._rate_period_ns()
        self._next_sample_ns = 0
        self._last_sample_ns: int | None = None
        self._state_topic = self.resolve_topic_name(STATE_TOPIC)
        self._ground_topic = self.resolve_topic_name(GROUND_TOPIC)
        if self._lockstep:
            self._lockstep_party = LockstepParticipant(
                self,
                inputs=[COMMAND_TOPIC],
                outputs=[STATE_TOPIC, GROUND_TOPIC],
                deliver=self._lockstep_command,
                advance=self._lockstep_advance,
                publishers=lambda: {
                    self._state_topic: self._state_pub,
                    self._ground_topic: self._ground_pub,
                },
            )
        else:
            self._timer = self.create_timer(1.0 / self._rate(), self._on_sample)
        self._diagnostics = Diagnostics(
            self,
            TASKS["shear_frame_sim"],
            self._report,
            float(self.get_parameter("diagnostics_period").value),
        )
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f"{frame.name}: {n} storeys, actuator at storey {self._actuator}, ground "
            f"{ground.name if ground is not None else 'none'}"
        )

    # -- parameter helpers --------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _rate(self) -> float:
        return float(self.get_parameter("rate_hz").value)

    def _rate_period_ns(self) -> int:
        """The sample period in lockstep, integer ns (exactly 1 000 000 at 1 kHz)."""
        return round(1e9 / self._rate())

    def _array(self, name: str) -> list[float]:
        # Declared with a type and no value (an empty list has no type): unset = empty.
        return list(self.get_parameter_or(name, Parameter(name, value=[])).value or [])

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse what the descriptors cannot express; validation only, no side effects."""
        for p in params:
            if p.name == "force_limit":
                try:
                    check_force_limit(p.value)
                except ShearFrameError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Apply accepted changes from now on (wall) or from the last sample (lockstep)."""
        names = {p.name for p in params}
        if not self._lockstep:
            # Settings take effect at the current time: integrate up to it first.
            self._sim.advance(max(self._now_ns(), self._sim.time_ns))
        if "force_limit" in names:
            self._sim.set_force_limit(float(self.get_parameter("force_limit").value))
        if "displacement_trip" in names:
            self._sim.set_x_trip(
                trip_threshold(float(self.get_parameter("displacement_trip").value))
            )
        if "ground_scale" in names:
            self._sim.set_ground_scale(float(self.get_parameter("ground_scale").value))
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
        """Apply a force at its arrival instant ``now`` (ns); count and drop unusable ones."""
        if not msg.effort or not np.isfinite(msg.effort[0]):
            self._invalid += 1
            return
        if msg.name and msg.name[0] != self._actuator_name:
            self._wrong_storey += 1
            if self._wrong_storey == 1:
                self.get_logger().warning(
                    f"dropped a command for {msg.name[0]!r}: the actuator is "
                    f"{self._actuator_name!r} (later ones are only counted)"
                )
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self._stamps.problem(stamp, now) is not None:
            self._invalid_stamps += 1
            return
        now = max(now, self._sim.time_ns)  # a wall clock read is never before the last event
        self._sim.set_force(now, float(msg.effort[0]))
        self._watchdog.feed(now)
        self._commands += 1
        self._last_command_ns = now
        self._ages.append((now - stamp) * 1e-9)

    def _on_sample(self) -> None:
        """Wall mode: one sample now."""
        self._take_sample(max(self._now_ns(), self._sim.time_ns))

    def _lockstep_command(self, topic: str, msg: JointState, t_ns: int) -> None:
        """Lockstep: the samples up to the command's arrival first, then the command.

        A sample at the arrival instant itself is taken first; x and x' are continuous, so the
        order does not change it (the timing contract: the command acts from its arrival on).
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
        """Watchdog and trip checks, then one sample on each output topic, at ``now`` (ns)."""
        if self._watchdog.check(now):
            self._sim.safe_state(now)
            self._watchdog_at_ns = now
            self.get_logger().warning(
                f"no command for {self._watchdog.timeout_s:g} s: force set to 0 "
                f"(expiry #{self._watchdog.expiry_count})"
            )
        sample = self._sim.sample(now)
        if self._sim.tripped and not self._trip_reported:
            self._trip_reported = True
            self.get_logger().error(
                f"a storey's |x| exceeded displacement_trip = {self._sim.x_trip:g} m: tripped, "
                "force held at 0 until reset_trip is set"
            )
        position = sample.position.tolist()
        self._peak_displacement = max(self._peak_displacement, max(map(abs, position)))
        sec, nanosec = divmod(now, 1_000_000_000)
        # Serialized here, one struct call each: publish() hands bytes on as they are.
        effort = self._no_effort.copy()
        effort[self._actuator - 1] = sample.force
        state = self._state_encoder.encode(sec, nanosec, position, sample.velocity.tolist(), effort)
        ground = self._ground_encoder.encode(
            sec, nanosec, (sample.ground_accel, 0.0, 0.0), (0.0, 0.0, 0.0)
        )
        self._state_pub.publish(state)
        self._ground_pub.publish(ground)
        if self._lockstep_party is not None:
            self._lockstep_party.sent(self._state_topic, now)
            self._lockstep_party.sent(self._ground_topic, now)

    def _report(self) -> Report:
        """Command-age statistics, counters, watchdog, trip and ground state.

        WARN while the watchdog holds the force at 0; ERROR while tripped by displacement_trip.
        """
        ages = np.fromiter(self._ages, dtype=float)
        level, message = OK, "running"
        if self._watchdog.expired:
            level, message = WARN, "watchdog: no commands, force 0"
        if self._sim.tripped:
            level, message = ERROR, "tripped: a storey exceeded displacement_trip"
        ground = self._sim.ground
        values = {
            "commands": self._commands,
            "invalid_commands": self._invalid,
            "wrong_storey_commands": self._wrong_storey,
            "invalid_stamps": self._invalid_stamps,
            "malformed_commands": self._command_input.malformed,
            "dds_lost_commands": self._command_input.lost(),
            "command_age_median_s": float(np.median(ages)) if ages.size else None,
            "command_age_p99_s": float(np.percentile(ages, 99)) if ages.size else None,
            "command_age_window": int(ages.size),
            "actuator": self._actuator,
            "force": self._sim.force,
            "requested_force": self._sim.requested_force,
            "force_limit": self._sim.force_limit,
            "peak_displacement": self._peak_displacement,
            "ground": ground.name if ground is not None else "",
            "ground_accel": self._sim.ground_accel,
            "watchdog_expired": self._watchdog.expired,
            "watchdog_expiries": self._watchdog.expiry_count,
            "watchdog_at_ns": self._watchdog_at_ns,
            "last_command_ns": self._last_command_ns,
            "tripped": self._sim.tripped,
            "trip_time_ns": self._sim.trip_time_ns,
            "trip_count": self._sim.trip_count,
        }
        return Report(level, message, values)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ncs_testbed shear_frame_sim``; returns the exit code."""
    failures = (startup_failure(ShearFrameError, GroundMotionError), LOCKSTEP_FAILURE)
    return run_node("shear_frame_sim", ShearFrameNode, args, failures=failures)
