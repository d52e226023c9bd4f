"""``structure_controller`` node: the law of :mod:`structure_controller.law` on ROS 2 topics.

Topics (relative, so remappable):

- subscribes ``controller/channel_<k>`` for k = 1..N, N = len(``sensor_storeys``)
  (sensor_msgs/JointState as the plant publishes it on ``structure/state``, delayed by channel
  k's relay: name ``storey_1``…``storey_n``, position in m, velocity in m/s, header.stamp the
  sampling instant); channel k reads the entry named ``storey_<s_k>``, s_k =
  ``sensor_storeys[k-1]``;
- publishes ``controller/command`` (sensor_msgs/JointState: name ``['storey_<j>']``, j =
  ``actuator_storey``; effort[0] the force in N; header.stamp the oldest measurement stamp the
  force used), once per accepted sample;
- publishes ``/diagnostics`` every ``diagnostics_period`` (:mod:`ncs_nodekit.diagnostics`):
  counts per channel, the drops, and WARN while the force is saturated.

A message is counted and dropped, and no command is published from it, when its bytes are not
a well-formed JointState (:class:`ncs_nodekit.inputs.CheckedInput`), when it has no entry
``storey_<s_k>`` with a position and a velocity, when these are NaN or beyond ±``position_limit``
/ ±``velocity_limit``, when its stamp is in the future (:class:`ncs_nodekit.stamps.StampCheck`),
or when its stamp is not after the channel's previous one.

The layout (``sensor_storeys``, ``sensor_weights``, ``n_storeys``, ``actuator_storey``) is
read-only; ``mu``, ``k0``, ``k1``, ``k2``, ``integrator`` and ``force_limit`` may change at
runtime, and a bad value is refused with its reason (the old one is kept).

With ``time_mode`` lockstep (and ``use_sim_time``) the same law runs on each channel's message
at its exact simulated arrival time, driven by the lockstep protocol
(:mod:`ncs_lockstep.participant`: inputs every channel topic, output ``controller/command``);
messages of several channels at one instant are taken in channel order, and each command is
sent at its input's instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_nodekit.diagnostics import OK, WARN, Diagnostics, Report
from ncs_nodekit.encoders import JointStateEncoder
from ncs_nodekit.inputs import CheckedInput
from ncs_nodekit.main import LOCKSTEP_FAILURE, run_node, startup_failure
from ncs_nodekit.params import declare_table, declare_time_mode
from ncs_nodekit.stamps import StampCheck
from ncs_nodekit.status_names import TASKS
from pi_controller.law import within
from structure_controller.law import (
    Command,
    InvalidSampleError,
    StampOrderError,
    StructureConfigError,
    StructureLaw,
)
from structure_controller.parameters import (
    COMMAND_TOPIC,
    PARAMETERS,
    SENSOR_STOREYS,
    SENSOR_STOREYS_DEFAULT,
    SENSOR_STOREYS_DESCRIPTION,
    channel_topic,
    check_layout,
    check_values,
    storey_name,
)

__all__ = ["StructureControllerNode", "main"]

_NAMES = (*(p.name for p in PARAMETERS), SENSOR_STOREYS)


@dataclass
class _Counts:
    """What became of one channel's messages (the malformed ones are counted by its input)."""

    samples: int = 0  # accepted: the law ran and a command went out
    missing: int = 0  # no storey_<s_k> entry with a position and a velocity
    invalid: int = 0  # NaN, or beyond the position or velocity limit
    stale: int = 0  # stamp not after the channel's previous one
    invalid_stamps: int = 0  # in the future (ncs_nodekit.stamps)

    def dropped(self) -> int:
        """Messages dropped after decoding."""
        return self.missing + self.invalid + self.stale + self.invalid_stamps


class StructureControllerNode(Node):
    """Multi-channel PID regulator of a shear frame (document 001 eqs. 7, 24).

    Parameters
    ----------
    node_name : str
        ROS node name.
    **kwargs
        Passed to :class:`rclpy.node.Node` (for example ``context`` or
        ``parameter_overrides`` in tests).
    """

    def __init__(self, node_name: str = "structure_controller", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        declare_table(self, PARAMETERS)
        # An integer array has no row type in ncs_nodekit.table: declared here.
        self.declare_parameter(
            SENSOR_STOREYS,
            list(SENSOR_STOREYS_DEFAULT),
            ParameterDescriptor(
                description=SENSOR_STOREYS_DESCRIPTION,
                read_only=True,
                type=ParameterType.PARAMETER_INTEGER_ARRAY,
            ),
        )
        self._lockstep = declare_time_mode(self, StructureConfigError)
        startup = self._validate_parameters([])
        if not startup.successful:
            raise StructureConfigError(startup.reason)
        p = self._params()
        channels = check_layout(
            list(p[SENSOR_STOREYS]),
            list(p["sensor_weights"]),
            p["n_storeys"],
            p["actuator_storey"],
        )
        self._law = StructureLaw(
            channels,
            mu=p["mu"],
            k0=p["k0"],
            k1=p["k1"],
            k2=p["k2"],
            integrator=p["integrator"],
            force_limit=p["force_limit"],
        )
        self._storey_names = [storey_name(c.storey) for c in channels]
        self._actuator_name = storey_name(p["actuator_storey"])
        self._command_encoder = JointStateEncoder("", [self._actuator_name])
        self._position_limit, self._velocity_limit = p["position_limit"], p["velocity_limit"]
        self._counts = [_Counts() for _ in channels]
        self._commands = 0
        self._saturated_commands = 0
        self._last_command = math.nan
        # The input may be a recording (a replay), stamped in its own time: only the future is
        # refused here; each channel's order is checked by the law.
        self._stamps = StampCheck(None)

        # History of 100 samples each way, as the PI controller: a reader that falls behind
        # briefly is caught up instead of losing samples (each lost one changes an increment).
        qos = LOCKSTEP_QOS if self._lockstep else 100
        self._pub = self.create_publisher(JointState, COMMAND_TOPIC, qos)
        self._inputs = [
            CheckedInput(
                self,
                JointState,
                channel_topic(k),
                lambda msg, k=k: self._on_channel(k, msg),
                qos,
            )
            for k in range(1, len(channels) + 1)
        ]
        self._lockstep_party = None
        if self._lockstep:
            topics = [channel_topic(k) for k in range(1, len(channels) + 1)]
            self._command_topic = self.resolve_topic_name(COMMAND_TOPIC)
            self._lockstep_party = LockstepParticipant(
                self,
                inputs=topics,
                outputs=[COMMAND_TOPIC],
                deliver=lambda topic, msg, _t: self._handle(self._channel_of[topic], msg),
                advance=lambda safe_ns, _grant_ns: safe_ns,  # it answers at once: no lookahead
                publishers=lambda: {self._command_topic: self._pub},
            )
            resolved = self._lockstep_party.input_topics
            self._channel_of = {t: k for k, t in enumerate(resolved, start=1)}
        self._diagnostics = Diagnostics(
            self, TASKS["structure_controller"], self._report, p["diagnostics_period"]
        )
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        layout = ", ".join(f"{c.storey}:{c.weight:g}" for c in channels)
        self.get_logger().info(
            f"{len(channels)} channel(s) storey:weight {layout}; actuator {self._actuator_name}"
        )

    # -- parameters ---------------------------------------------------------------------------

    def _params(self) -> dict[str, object]:
        """Current parameter values by name."""
        return {n: self.get_parameter(n).value for n in _NAMES}

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse values rclpy's ranges cannot express; never changes state (validation only)."""
        values = self._params()
        for param in params:
            values[param.name] = param.value
        try:
            check_values(values)
        except StructureConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Apply accepted changes: μ and the limit from the next command, gains per channel."""
        names = {p.name for p in params}
        p = self._params()
        if "mu" in names:
            self._law.set_mu(p["mu"])
        if names & {"k0", "k1", "k2"}:
            self._law.set_gains(k0=p["k0"], k1=p["k1"], k2=p["k2"])
        if "integrator" in names:
            self._law.set_integrator(p["integrator"])
        if "force_limit" in names:
            self._law.set_force_limit(p["force_limit"])
        if "diagnostics_period" in names:
            self._diagnostics.set_period(p["diagnostics_period"])
        self.get_logger().info(
            "parameters changed: " + ", ".join(f"{q.name}={q.value!r}" for q in params)
        )

    # -- callbacks ----------------------------------------------------------------------------

    def _on_channel(self, k: int, msg: JointState) -> None:
        """Channel k's message arrived: handle it now (wall), or at its exact time (lockstep)."""
        if self._lockstep_party is not None:
            self._lockstep_party.receive(self._lockstep_party.input_topics[k - 1], msg)
        else:
            self._handle(k, msg)

    def _now_ns(self) -> int:
        """The receiver's clock, ns: the exact simulated time in lockstep."""
        if self._lockstep_party is not None:
            return self._lockstep_party.now_ns
        return self.get_clock().now().nanoseconds

    def _handle(self, k: int, msg: JointState) -> None:
        """Read channel k's storey, validate, run the law and publish the command."""
        counts = self._counts[k - 1]
        try:
            i = msg.name.index(self._storey_names[k - 1])
        except ValueError:
            counts.missing += 1
            return
        if i >= len(msg.position) or i >= len(msg.velocity):
            counts.missing += 1
            return
        position, velocity = msg.position[i], msg.velocity[i]
        if not (within(position, self._position_limit) and within(velocity, self._velocity_limit)):
            counts.invalid += 1
            return
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self._stamps.problem(stamp_ns, self._now_ns()) is not None:
            counts.invalid_stamps += 1
            return
        try:
            command = self._law.on_sample(k, stamp_ns, float(position), float(velocity))
        except StampOrderError:
            counts.stale += 1
            return
        except InvalidSampleError:  # defensive: the limits above already refuse NaN and inf
            counts.invalid += 1
            return
        counts.samples += 1
        self._publish(command)

    def _publish(self, command: Command) -> None:
        # Serialized here, in one struct call: publish() hands bytes on as they are.
        sec, nanosec = divmod(command.stamp_ns, 1_000_000_000)
        self._pub.publish(self._command_encoder.encode(sec, nanosec, (), (), (command.force,)))
        if self._lockstep_party is not None:
            self._lockstep_party.sent(self._command_topic, self._lockstep_party.now_ns)
        self._commands += 1
        self._saturated_commands += self._law.saturated
        self._last_command = command.force

    def _report(self) -> Report:
        """Counters per channel and in total, the settings; WARN while saturated."""
        saturated = self._law.saturated
        malformed = sum(i.malformed for i in self._inputs)
        values: dict[str, object] = {
            "commands": self._commands,
            "saturated_commands": self._saturated_commands,
            "dropped": sum(c.dropped() for c in self._counts) + malformed,
            "invalid_stamps": sum(c.invalid_stamps for c in self._counts),
            "mu": self._law.mu,
            "k0": self._law.k0,
            "k1": self._law.k1,
            "k2": self._law.k2,
            "integrator": self._law.integrator,
            "force_limit": self._law.force_limit,
            "last_command": self._last_command,
            "saturated": saturated,
        }
        for k, (counts, checked) in enumerate(zip(self._counts, self._inputs, strict=True), 1):
            prefix = f"channel_{k}_"
            for f in fields(counts):
                values[prefix + f.name] = getattr(counts, f.name)
            values[prefix + "malformed"] = checked.malformed
            values[prefix + "dds_lost"] = checked.lost()
            values[prefix + "integral"] = self._law.integral(k)
            values[prefix + "contribution"] = self._law.contribution(k)
        return Report(WARN if saturated else OK, "saturated" if saturated else "running", values)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ncs_testbed structure_controller``; returns the exit code."""
    failures = (startup_failure(StructureConfigError), LOCKSTEP_FAILURE)
    return run_node("structure_controller", StructureControllerNode, args, failures=failures)
