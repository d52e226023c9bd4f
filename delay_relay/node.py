"""``delay_relay`` node: a network channel (delay, jitter, loss, order) on any ROS 2 topic.

The relay never decodes a message: it subscribes raw to ``input_topic``, holds the serialized
bytes in a :class:`delay_relay.channel.Channel`, and publishes the same bytes on
``output_topic`` when they are due. The message type and QoS are discovered from the graph (the
first publisher of the input topic), or given by ``message_type``. With ``validate`` (the
default) it first checks that the bytes are a well-formed message of that type
(:mod:`ncs_nodekit.cdr`: a structural check, about 4 µs a JointState against 25 µs to
deserialize one, ``benchmarks/bench_relay_validate.py``); a malformed one is counted and
dropped, never forwarded (:class:`ncs_nodekit.inputs.CheckedInput`).

Timing in wall mode. The delay counts from the message's arrival at the relay, so the
middleware's latency on the hops into and out of the relay adds to it; the motor measures the
total from the stamps and the launcher reports it. (The sender's source timestamp would remove
the first hop, but rclpy's EventsExecutor cannot deliver MessageInfo to a callback, and the
default executor costs several times more CPU per message.) :func:`spin_releasing` runs the
node in one thread, waking at the earliest due time (with the timer slack at 1 ns, so that the
kernel does not defer the wake-up by its default 50 µs); the release error (publish time −
scheduled time) is measured for every message.

Timing in lockstep (``time_mode`` lockstep, with ``use_sim_time``). The same channel holds the
same bytes, but in simulated time: a message offered at its exact arrival time t is released at
exactly its due time (t + the sampled delay, integer ns), driven by the lockstep protocol
(:mod:`ncs_lockstep.participant`) instead of a wake-up; the relay's lookahead is the delay
model's minimum delay. The topics cannot be switched at runtime in lockstep.

Every parameter can be changed at runtime; a value the channel refuses is rejected with its
reason and the old value stays. Statistics go out on ``/diagnostics`` every
``statistics_period`` (:mod:`ncs_nodekit.diagnostics`): WARN when messages were dropped on queue
overflow since the last report; ERROR while the input has a publisher but the relay has no
message type or publisher for it (for example a discovered type that is not installed). The
malformed messages dropped and the samples DDS reports lost on the input are counted there too.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
import time
from collections import deque
from typing import Any

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

from delay_relay.channel import ORDER_POLICIES, Channel
from delay_relay.models import ChannelConfigError
from delay_relay.parameters import (
    DELAY_PARAMETERS,
    LOSS_PARAMETERS,
    PARAMETERS,
    delay_model_from_parameters,
    loss_model_from_parameters,
)
from delay_relay.trace import BackgroundTraceReader
from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_lockstep.protocol import FOREVER_NS
from ncs_nodekit.diagnostics import ERROR, OK, WARN, Diagnostics, Report
from ncs_nodekit.inputs import CheckedInput
from ncs_nodekit.main import LOCKSTEP_FAILURE, run_node, spin_until_stopped, startup_failure
from ncs_nodekit.msgtypes import MessageTypeError, message_class
from ncs_nodekit.params import declare_table, declare_time_mode
from ncs_nodekit.timers import replace_timer

__all__ = ["DelayRelayNode", "main"]

_PR_SET_TIMERSLACK = 29
_DISCOVERY_PERIOD_S = 0.1
_IDLE_WAIT_S = 0.05
# History depth of the relay's endpoints: a burst of this many messages is absorbed without
# the middleware overwriting any before the relay has taken them.
_DEPTH = 1000
_NAMES = tuple(p.name for p in PARAMETERS)


def _set_thread_timer_slack(ns: int) -> None:
    """Linux prctl(PR_SET_TIMERSLACK) for the calling thread; a no-op elsewhere."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_TIMERSLACK, ns, 0, 0, 0)


class DelayRelayNode(Node):
    """Relay with a delay/loss channel between two topics of any type.

    Parameters
    ----------
    node_name : str
        ROS node name (``feedback``, ``feedforward`` in the loop).
    release_timer : bool
        Release due messages from a 1 ms timer, for any executor; :func:`main` turns it off
        and releases from :func:`spin_releasing` instead.
    **kwargs
        Passed to :class:`rclpy.node.Node`.
    """

    def __init__(
        self, node_name: str = "delay_relay", *, release_timer: bool = True, **kwargs
    ) -> None:
        super().__init__(node_name, **kwargs)
        declare_table(self, PARAMETERS)
        self.lockstep = declare_time_mode(self, ChannelConfigError)
        p = self._values()
        self._lock = threading.Lock()
        self._channel = Channel(
            delay_model_from_parameters(p),
            loss_model_from_parameters(p),
            order=p["order"],
            max_in_flight=p["max_in_flight"],
            seed=p["seed"],
        )
        self._sub: CheckedInput | None = None
        # Counts of the input subscriptions replaced so far (a topic or type change).
        self._malformed_before = 0
        self._dds_lost_before = 0
        self._pub = None
        self._pub_key: tuple[str, str] | None = None
        self._type_name = ""
        self._type_error = ""
        self._overflow_reported = 0
        self._discovery_timer = None
        self._party = None
        if self.lockstep:
            self._out_topic = self.resolve_topic_name(p["output_topic"])
            self._party = LockstepParticipant(
                self,
                inputs=[p["input_topic"]],
                outputs=[p["output_topic"]],
                deliver=self._lockstep_offer,
                advance=self._lockstep_release,
                ready=lambda: self._pub is not None and self._sub is not None,
                initial_promise=self._min_delay_ns,
                publishers=lambda: {self._out_topic: self._pub},
            )
        self._connect()
        self._diagnostics = Diagnostics(self, "relay", self._report, p["statistics_period"])
        # At run time a trace file is read off the executor thread (the start-up read above
        # may block: nothing is served yet).
        self._read_trace = BackgroundTraceReader()
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        # Without the precise loop of main() (e.g. a node built in a test and spun by any
        # executor), a 1 ms timer releases what is due; main() turns it off.
        self._release_timer = (
            self.create_timer(0.001, self.release_due)
            if release_timer and not self.lockstep
            else None
        )

    # -- parameters ---------------------------------------------------------------------------

    def _values(self, changes: dict[str, Any] | None = None) -> dict[str, Any]:
        values = {n: self.get_parameter(n).value for n in _NAMES}
        values.update(changes or {})
        return values

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Build the models the new values describe; refuse with the channel's reason."""
        p = self._values({q.name: q.value for q in params})
        try:
            delay_model_from_parameters(p, self._read_trace)
            loss_model_from_parameters(p)
            if p["order"] not in ORDER_POLICIES:
                raise ChannelConfigError(
                    f"order must be one of {', '.join(ORDER_POLICIES)}, got {p['order']!r}"
                )
            if p["message_type"]:
                message_class(p["message_type"])
            for name in ("input_topic", "output_topic"):
                if not p[name]:
                    raise ChannelConfigError(f"{name} must not be empty")
                if self.lockstep and p[name] != self.get_parameter(name).value:
                    raise ChannelConfigError(
                        f"{name} cannot change in lockstep: the other nodes wait for this topic"
                    )
        except (ChannelConfigError, MessageTypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Apply accepted changes: new models apply to messages received from now on."""
        names = {q.name for q in params}
        p = self._values()
        with self._lock:
            if names & DELAY_PARAMETERS:
                try:
                    model = delay_model_from_parameters(p, self._read_trace)
                except ChannelConfigError as exc:
                    # Only a trace file changed since the check can get here.
                    self.get_logger().error(f"delay model unchanged: {exc}")
                else:
                    self._channel.set_delay_model(model)
            if names & LOSS_PARAMETERS:
                self._channel.set_loss_model(loss_model_from_parameters(p))
            if "order" in names:
                self._channel.set_order(p["order"])
            if "max_in_flight" in names:
                self._channel.set_max_in_flight(p["max_in_flight"])
            if "seed" in names:
                self._channel.reseed(p["seed"])
        if names & {"input_topic", "output_topic", "message_type"}:
            self._disconnect()
            self._connect()
        if "statistics_period" in names:
            self._diagnostics.set_period(p["statistics_period"])
        if "validate" in names and self._sub is not None:
            self._sub.check = p["validate"]
        self.get_logger().info(
            "parameters changed: " + ", ".join(f"{q.name}={q.value!r}" for q in params)
        )

    # -- graph --------------------------------------------------------------------------------

    def _connect(self) -> None:
        """Create the raw subscription and the publisher now, or once the type is discovered."""
        type_name = self.get_parameter("message_type").value
        if type_name:
            self._create_endpoints(
                type_name, LOCKSTEP_QOS if self.lockstep else QoSProfile(depth=_DEPTH)
            )
        else:
            # Wall clock: under use_sim_time the ROS clock stands still until the run starts.
            self._discovery_timer = self.create_timer(
                _DISCOVERY_PERIOD_S, self._discover, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )

    def _disconnect(self) -> None:
        """Drop the subscription (and stop discovering); the publisher is kept for reuse."""
        self._discovery_timer = replace_timer(self, self._discovery_timer, None, self._discover)
        self._type_error = ""
        if self._sub is not None:
            self._malformed_before += self._sub.malformed
            self._dds_lost_before += self._sub.lost() or 0
            self._sub.destroy()
            self._sub = None

    def _input_publishers(self) -> list:
        """The input topic's publishers, other than this node."""
        topic = self.resolve_topic_name(self.get_parameter("input_topic").value)
        return [
            i for i in self.get_publishers_info_by_topic(topic) if i.node_name != self.get_name()
        ]

    def _discover(self) -> None:
        """Take the type and QoS of the first publisher of the input topic."""
        infos = self._input_publishers()
        if not infos:
            return
        info = infos[0]
        # Copy what a subscriber must match (reliability, durability); the discovered profile's
        # other fields (history UNKNOWN, depth 0) cannot be used to create an endpoint.
        qos = QoSProfile(
            depth=_DEPTH,
            reliability=info.qos_profile.reliability,
            durability=info.qos_profile.durability,
        )
        if self.lockstep:
            qos = LOCKSTEP_QOS
        self._discovery_timer = replace_timer(self, self._discovery_timer, None, self._discover)
        try:
            self._create_endpoints(info.topic_type, qos)
        except MessageTypeError as exc:
            # Nothing can be relayed until the input or message_type changes: say so in the
            # diagnostics (ERROR) rather than end the process.
            self._type_error = str(exc)
            self.get_logger().error(f"cannot relay {info.topic_type}: {exc}")

    def _create_endpoints(self, type_name: str, qos: QoSProfile) -> None:
        """Subscribe raw to the input; publish on the output, reusing the publisher if it fits.

        Keeping a publisher whose type and topic have not changed means that receivers already
        matched to it keep receiving when only the input is switched (no rediscovery gap).
        """
        msg_class = message_class(type_name)
        p = self._values()
        key = (type_name, self.resolve_topic_name(p["output_topic"]))
        if self._pub is None or self._pub_key != key:
            pub = self.create_publisher(msg_class, p["output_topic"], qos)
            with self._lock:
                old, self._pub, self._pub_key = self._pub, pub, key
            if old is not None:
                self.destroy_publisher(old)
        self._sub = CheckedInput(
            self,
            msg_class,
            p["input_topic"],
            self._on_message,
            qos,
            decode=False,
            check=p["validate"],
        )
        self._type_name = type_name
        self.get_logger().info(
            f"relaying {type_name}: {self.resolve_topic_name(p['input_topic'])} → "
            f"{self.resolve_topic_name(p['output_topic'])}"
        )

    # -- data path ----------------------------------------------------------------------------

    def _on_message(self, data: bytes) -> None:
        """Queue the serialized bytes; the delay counts from now (or its lockstep time)."""
        if self._party is not None:
            self._party.receive(self._party.input_topics[0], data)
            return
        now = time.time_ns()
        with self._lock:
            self._channel.offer(now, data)

    def _lockstep_offer(self, _topic: str, data: bytes, t_ns: int) -> None:
        """Lockstep: offer a message at its exact arrival time."""
        with self._lock:
            self._channel.offer(t_ns, data)

    def _min_delay_ns(self) -> int:
        """The delay model's lower bound, ns: the relay's lookahead."""
        with self._lock:
            return round(self._channel.delay_model.min_delay() * 1e9)

    def _lockstep_release(self, safe_ns: int, grant_ns: int) -> int:
        """Lockstep: release everything due before (every input before ``safe_ns``) + d_min.

        Returns the promise: no later release can be due before the earliest queued due time or
        before safe_ns + d_min. A runtime decrease of the minimum delay cannot break a promise
        already made: such messages leave at the promised time instead (the release error
        records by how much).
        """
        floor = self._party.promise_ns
        d_min = self._min_delay_ns()
        with self._lock:
            horizon = min(safe_ns + d_min, FOREVER_NS)
            releases = self._channel.release(min(horizon, grant_ns) - 1)
            pub = self._pub
        for r in releases:
            t = max(r.release_ns, floor)
            if pub is not None:
                pub.publish(r.payload)
            self._party.sent(self._out_topic, t)
            with self._lock:
                self._channel.record_release_error(t - r.release_ns)
        with self._lock:
            due = self._channel.next_due_ns()
        return horizon if due is None else min(horizon, due)

    def next_due_ns(self) -> int | None:
        """Wall time (ns) at which the next message is due, or None when nothing is queued."""
        with self._lock:
            return self._channel.next_due_ns()

    def release_due(self) -> None:
        """Publish every message that is due now and record each one's release error."""
        with self._lock:
            releases = self._channel.release(time.time_ns())
            pub = self._pub
        for r in releases:
            start = time.time_ns()
            if pub is not None:
                pub.publish(r.payload)
            with self._lock:
                self._channel.record_release_error(start - r.release_ns)

    def _report(self) -> Report:
        """Channel counters and delay statistics.

        WARN when messages were dropped on overflow since the last report; ERROR while the
        input has a publisher but there is no type or publisher to relay it with.
        """
        with self._lock:
            stats = self._channel.stats().to_dict()
            describe = self._channel.describe()
        overflow = stats["dropped_overflow"] - self._overflow_reported
        self._overflow_reported = stats["dropped_overflow"]
        level, message = OK, f"relaying {self._type_name}"
        if self._pub is None or self._sub is None:
            level, message = OK, "waiting for input"
            if self._type_error or self._input_publishers():
                level = ERROR
                message = f"cannot relay: {self._type_error or 'no message type yet'}"
        elif overflow > 0:
            level, message = WARN, f"queue overflow: {overflow} dropped since the last report"
        sub = self._sub
        lost = sub.lost() if sub is not None else 0
        values = {
            **stats,
            "malformed": self._malformed_before + (sub.malformed if sub is not None else 0),
            "dds_lost": None if lost is None else self._dds_lost_before + lost,
            "message_type": self._type_name,
            "channel": describe,
        }
        return Report(level, message, values)


class _WakeLead:
    """How early to ask for a wake-up: the running median of the observed oversleep.

    The kernel wakes a sleeping thread some tens of µs after the requested time (measured on
    a 2-core Linux host: median ≈ 50 µs with the timer slack at 1 ns). Asking that much earlier and
    spinning the few remaining µs puts the median release error near zero at a small CPU cost,
    where a plain sleep would be late by the whole oversleep every time.
    """

    def __init__(self, window: int = 64, cap_ns: int = 300_000) -> None:
        self._samples: deque[int] = deque(maxlen=window)
        self._cap = cap_ns
        self.ns = 50_000

    def record(self, oversleep_ns: int) -> None:
        self._samples.append(min(max(oversleep_ns, 0), self._cap))
        self.ns = sorted(self._samples)[len(self._samples) // 2]


def spin_releasing(
    node: DelayRelayNode, executor: rclpy.executors.Executor, stop: threading.Event
) -> None:
    """Spin until shutdown, waking at each message's due time to release it.

    One thread does everything: a release thread would have to win the GIL from the executor
    (Python's switch interval is 5 ms), which is where release errors of milliseconds come from.
    """
    _set_thread_timer_slack(1)
    lead = _WakeLead()
    while not stop.is_set():
        due = node.next_due_ns()
        now = time.time_ns()
        if due is None:
            executor.spin_once(timeout_sec=_IDLE_WAIT_S)
            continue
        wake = due - lead.ns
        if wake > now:
            executor.spin_once(timeout_sec=min((wake - now) * 1e-9, _IDLE_WAIT_S))
            after = time.time_ns()
            if after >= wake:
                lead.record(after - wake)
            continue  # look again: a message that arrived meanwhile may be due sooner
        while time.time_ns() < due:  # at most lead.ns (≤ 300 µs) of spinning
            pass
        node.release_due()


def _spin(node: DelayRelayNode, executor: rclpy.executors.Executor, stop: threading.Event) -> None:
    if node.lockstep:
        spin_until_stopped(node, executor, stop, _IDLE_WAIT_S)
    else:
        spin_releasing(node, executor, stop)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ncs_testbed delay_relay``; returns the exit code."""
    failures = (startup_failure(ChannelConfigError, MessageTypeError), LOCKSTEP_FAILURE)
    return run_node(
        "delay_relay",
        lambda **kw: DelayRelayNode(release_timer=False, **kw),
        args,
        failures=failures,
        spin=_spin,
    )
