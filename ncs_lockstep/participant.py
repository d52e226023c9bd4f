"""A node's side of lockstep: exact simulated times for every message, and no barrier per event.

Design (measured before choosing)
---------------------------------
A *next-event barrier* (the time owner advances ``/clock`` to the next event and waits for every
node's acknowledgement) costs one round trip through all nodes per distinct event time: about
200 µs with four participants on a 2-core host, and the loop has two to
three event times per 1 kHz sample, so it runs at about real time, short of the 3× goal. A
*lookahead window* with one barrier per window needs the messages to carry their due time, and
a window-wide barrier deadlocks when the delay is split over both relays (the chain motor →
relay → controller → relay → motor then crosses the window boundary inside it).

This module uses the conservative scheme of parallel discrete-event simulation (Chandy–Misra–
Bryant): each node announces a **promise** P, "I will never send a message earlier than P",
together with the exact send time of every message it has sent (:mod:`ncs_lockstep.protocol`).
A node may process every input earlier than the smallest promise of its inputs' writers, S.
Every node has lookahead on the loop: the motor only ever sends at its sample instants (its
promise is its next sample, so it can sample at s ≤ S), a relay's outputs come at least its
minimum delay after its inputs (promise S + d_min), and the controller answers at once
(promise S). So the promises climb the loop by the loop's total lookahead on every lap, for
example 47 samples per lap at τ = 47 ms and 1 kHz, with four small progress messages per lap
and no central barrier at all; with zero delay they still climb by one sample per lap.
``benchmarks/bench_lockstep.py`` measures it (1 kHz, τ = 47 ms, recording on). Announcements go
on one topic per output, not on one progress topic shared by all nodes, because every node would
then decode every other's messages (measured: 2.7–3.1× real time against 3.6–3.8×); and once per
lap, because announcing every 12 or 24 messages within a lap measured slower and far more
variable.

The time owner (:mod:`ncs_lockstep.owner`) publishes a **grant** G on ``_lockstep/grant``: no
node processes an event at or after G. It moves G forward as the smallest promise of all nodes
(the recorder included, so it never falls behind by more than a window) advances, which also
ends the run at its duration, and it counts each node's replies to detect a silent one. Each
progress message also carries the node's safe time (every input before it has arrived), from
which the owner derives the simulated time it publishes on ``/clock``; the nodes' ROS clocks
(``use_sim_time``) follow that, while the protocol itself reads only the grant.

Determinism follows from the order of processing alone: each node handles its inputs in order of
their exact times (ties by topic, the same in every run), and each node's outputs are a function
of that sequence. No wall-clock time enters any message of the loop.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Int64MultiArray

from ncs_lockstep.protocol import (
    FOREVER_NS,
    GRANT_TOPIC,
    PROGRESS_TOPIC,
    Hello,
    Progress,
    announce_topic,
    decode,
    encode_hello,
    encode_progress,
)
from ncs_lockstep.streams import InputStream, LockstepError, merge_ready

__all__ = [
    "LOCKSTEP_QOS",
    "OWNER_SILENCE_S",
    "OWNER_START_S",
    "LockstepParticipant",
    "clock_ns",
]

LOCKSTEP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE, depth=1
)
"""QoS of every lockstep endpoint: a burst of a whole lap must never be overwritten."""

# Wall s between two hellos before the start. The run starts at the first hello after the
# last endpoint has matched, so this is the start's latency (about 0.3 s at 0.1 s, measured over
# the nodes of a reused loop); the timer is destroyed at the start.
_HELLO_PERIOD_S = 0.02
_WATCH_PERIOD_S = 0.5
OWNER_SILENCE_S = 10.0
"""A participant aborts when the time owner, once heard, sends nothing for this long (wall s).

The owner sends a grant at least every ``HEARTBEAT_S`` of :mod:`ncs_lockstep.owner` (0.5 s), so
this is 20 missed heartbeats: a frozen or dead owner, never a busy one.
"""
OWNER_START_S = 120.0
"""A participant aborts when no time owner has been heard this long after it started (wall s).

Longer than the owner's own default start timeout (60 s), so that a run that cannot start is
reported by the owner, which names the node that holds it up.
"""


def clock_ns(msg: ClockMsg) -> int:
    """The time in a rosgraph_msgs/Clock, ns."""
    return msg.clock.sec * 1_000_000_000 + msg.clock.nanosec


class LockstepParticipant:
    """Attach the lockstep protocol to a node.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its lockstep data endpoints use :data:`LOCKSTEP_QOS`).
    inputs : sequence of str
        Lockstep topics it reads; the node's subscription callbacks pass each message to
        :meth:`receive`.
    outputs : sequence of str
        Lockstep topics it writes; it calls :meth:`sent` after each publication.
    deliver : callable (topic, message, time_ns) -> None
        Handle one input at its exact time; called in time order.
    advance : callable (safe_ns, grant_ns) -> int
        Process everything the node can now that every input earlier than ``safe_ns`` has been
        delivered, without reaching ``grant_ns``; return the new promise (ns).
    ready : callable () -> bool, optional
        Whether the node's own endpoints exist yet (say, a relay that is still discovering).
    publishers : callable () -> dict, optional
        Topic → publisher of the outputs (for the matched-subscription counts).
    min_step_ns : int, optional
        Without lockstep outputs: the least progress (ns) worth telling the owner about.
    initial_promise : callable () -> int, optional
        The promise before any input has arrived (a relay: its minimum delay), ns.
    """

    def __init__(
        self,
        node: Node,
        *,
        inputs: Sequence[str],
        outputs: Sequence[str],
        deliver: Callable[[str, object, int], None],
        advance: Callable[[int, int], int],
        ready: Callable[[], bool] = lambda: True,
        publishers: Callable[[], dict[str, object]] = dict,
        min_step_ns: int = 20_000_000,
        initial_promise: Callable[[], int] = lambda: 0,
    ) -> None:
        self._node = node
        self.name = node.get_fully_qualified_name()
        self._streams = [InputStream(node.resolve_topic_name(t)) for t in inputs]
        self._by_topic = {s.topic: s for s in self._streams}
        self._outputs = [node.resolve_topic_name(t) for t in outputs]
        self._sends: dict[str, list[int]] = {t: [] for t in self._outputs}
        self._totals = dict.fromkeys(self._outputs, 0)
        self._deliver = deliver
        self._advance = advance
        self._ready = ready
        self._publishers = publishers
        self._initial_promise = initial_promise
        self.grant_ns = 0
        self.now_ns = 0
        self.promise_ns = 0
        self.safe_ns = 0 if self._streams else FOREVER_NS
        self.started = False
        self._grant_count = 0
        self._ack_wanted = False
        self._published_promise = -1
        self._seq = 0
        # Hellos (and, for a node without lockstep outputs, progress) go to the time owner only;
        # announcements go to each output's readers and the owner (ncs_lockstep.protocol).
        self._hello_pub = node.create_publisher(Int64MultiArray, PROGRESS_TOPIC, LOCKSTEP_QOS)
        self._announce_by_topic = {
            t: node.create_publisher(Int64MultiArray, announce_topic(t), LOCKSTEP_QOS)
            for t in self._outputs
        }
        for stream in self._streams:
            node.create_subscription(
                Int64MultiArray, announce_topic(stream.topic), self._on_progress, LOCKSTEP_QOS
            )
        node.create_subscription(ClockMsg, GRANT_TOPIC, self._on_grant, LOCKSTEP_QOS)
        # A node that nobody in the loop waits for (the recorder) only tells the owner every
        # `min_step_ns` of progress, or when it has caught up with the grant.
        self._min_step_ns = 0 if self._outputs else min_step_ns
        # Wall-clock timer: sim time stands still until the start.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._hello_timer = node.create_timer(_HELLO_PERIOD_S, self._say_hello, clock=steady)
        # The owner is watched on the wall clock: sim time stops when the owner does.
        self._owner_heard = time.monotonic()
        node.create_timer(_WATCH_PERIOD_S, self._watch_owner, clock=steady)

    # -- the node's calls ---------------------------------------------------------------------

    def receive(self, topic: str, message: object) -> None:
        """A lockstep input message as it arrived (from the node's subscription callback)."""
        # A message that is not announced yet cannot move the safe time: nothing to do until
        # its writer's progress arrives.
        if self._by_topic[topic].add_message(message):
            self._step()

    def sent(self, topic: str, time_ns: int) -> None:
        """The node has just published on ``topic`` a message whose exact time is ``time_ns``.

        The sends are announced together at the end of the step. (Announcing every k messages,
        so that the next node could start earlier, was measured: with k = 12 or 24 the runs were
        slower and far more variable, because the extra progress messages cost more than the
        overlap gains on two cores.)
        """
        self._sends[topic].append(time_ns)

    @property
    def input_topics(self) -> list[str]:
        """The resolved input topics."""
        return [s.topic for s in self._streams]

    # -- protocol -----------------------------------------------------------------------------

    def _say_hello(self) -> None:
        if self.started:
            self._node.destroy_timer(self._hello_timer)
            return
        pubs = self._publishers()
        outputs = {}
        for topic in self._outputs:
            pub = pubs.get(topic)
            data = pub.get_subscription_count() if pub is not None else 0
            outputs[topic] = (data, self._announce_by_topic[topic].get_subscription_count())
        ready = (
            bool(self._ready())
            and self._grant_count > 0
            and all(pubs.get(t) is not None for t in self._outputs)
        )
        hello = Hello(self.name, ready, outputs, tuple(self.input_topics))
        self._hello_pub.publish(encode_hello(hello))

    def _watch_owner(self) -> None:
        """Abort when the time owner has stopped sending (a frozen owner must not hang a run)."""
        silent = time.monotonic() - self._owner_heard
        if self._grant_count and silent > OWNER_SILENCE_S:
            raise LockstepError(
                f"the time owner is not responding: no grant for {silent:.1f} s "
                f"(bound {OWNER_SILENCE_S:g} s)"
            )
        if not self._grant_count and silent > OWNER_START_S:
            raise LockstepError(
                f"no time owner: no grant in the {OWNER_START_S:g} s since this node started"
            )

    def _on_grant(self, msg: ClockMsg) -> None:
        self._grant_count += 1
        self._owner_heard = time.monotonic()
        t = clock_ns(msg)
        if t > self.grant_ns:
            self.grant_ns = t
            if not self.started:
                self.started = True
                # The promise before any input: lets the nodes downstream compute theirs.
                self.promise_ns = max(self.promise_ns, int(self._initial_promise()))
                self._publish_progress()
        elif not self.started and self._grant_count == 1:
            self._say_hello()  # ready as soon as the owner is heard, not a hello period later
        elif self.started:
            # The same grant again: the owner is checking that every node is alive. Answer.
            self._ack_wanted = True
        self._step()

    def _on_progress(self, msg: Int64MultiArray) -> None:
        p = decode(msg)
        if not isinstance(p, Progress) or p.node == self.name:
            return
        changed = False
        for topic, times in p.sends.items():
            stream = self._by_topic.get(topic)
            if stream is not None:
                stream.add_progress(p.node, times, p.totals[topic], p.promise_ns)
                changed = True
        if changed:
            self._step()

    def _step(self) -> None:
        """Deliver what is safe, let the node advance, and announce the result."""
        # Nothing is processed before every input's writer has been heard from: the loop then
        # starts from the relays' lookahead as one wave of progress, not several.
        if not self.started:
            return
        if any(s.writer is None for s in self._streams):
            if self._ack_wanted:  # alive, though still waiting for an input's first writer
                self._publish_progress()
            return
        safe = min((s.safe_ns() for s in self._streams), default=FOREVER_NS)
        self.safe_ns = max(self.safe_ns, safe)
        for t, _, topic, message in merge_ready(self._streams, safe):
            self.now_ns = t
            self._deliver(topic, message, t)
        promise = self._advance(safe, self.grant_ns)
        if promise > self.promise_ns:
            self.promise_ns = promise
        pending = any(self._sends.values())
        complete = all(s.complete for s in self._streams)
        moved = self.promise_ns - self._published_promise
        worth = moved >= self._min_step_ns or self.promise_ns >= self.grant_ns
        # While announced inputs are still in transit, more is about to be processed: wait for
        # them rather than send a progress message per input (acknowledgements go out at once).
        if self._ack_wanted or (complete and (pending or (moved > 0 and worth))):
            self._publish_progress()

    def _publish_progress(self) -> None:
        sends = {t: v for t, v in self._sends.items() if v}
        for t, v in sends.items():
            self._totals[t] += len(v)
        p = Progress(
            self.name,
            self._seq,
            self.promise_ns,
            self.safe_ns,
            self._grant_count,
            sends,
            dict(self._totals),
        )
        if not self._outputs:
            self._hello_pub.publish(encode_progress(p))
        for topic, pub in self._announce_by_topic.items():
            # Each output's readers get only that output's sends: a reader of two outputs of
            # one writer then counts every send once.
            part = replace(p, sends={topic: sends.get(topic, [])}, totals={topic: p.totals[topic]})
            pub.publish(encode_progress(part))
        self._ack_wanted = False
        self._seq += 1
        self._sends = {t: [] for t in self._outputs}
        self._published_promise = self.promise_ns
