"""``lockstep_clock`` node: the time owner of a lockstep run.

It sends the **grant** G on ``_lockstep/grant`` (rosgraph_msgs/Clock, relative to its namespace)
and the simulated time on ``/clock``. Before the start it sends grant 0 every 0.05 s and collects
every participant's hello (:mod:`ncs_lockstep.protocol`); it starts the run, with a first
grant, only when every expected participant is ready and every lockstep endpoint is matched (so
that no message of the run can be lost to discovery). It then moves G forward by ``window``
whenever the smallest promise of all participants (the global virtual time, GVT) passes the
middle of the current window, and ends the run when every participant has passed
``duration``: it writes ``report_file`` and exits with 0.

What ``/clock`` carries
-----------------------
``/clock`` is the time outsiders may rely on: C = min(GVT, every participant's safe time),
capped at ``duration``. No participant will send a message earlier than the GVT (its promise),
and every participant has received every lockstep message on its inputs earlier than its safe
time (protocol field ``data[1]``). So when C is published, every lockstep message sent before C
has already been *received* by every participant that reads its topic, and every later one is
sent at C or after. The recorder reads all four loop topics, so with a recording this covers
every loop message; without one, each topic still has its participant reader.

That makes the order hold by construction for a reader outside the protocol too (a monitor, a
plotting tool): DDS does not order messages across topics, but a message m sent before C was
written to every matched reader, the outsider included, in the one ``publish`` call that sent
it, and C is published only after a participant *received* m, announced its safe time, and the
owner read that announcement: a causal chain of three more deliveries that starts after m left
its writer. For the outsider to see C before m, its copy of m would have to be lost and repaired
by the reliable protocol after that whole chain, which a reliable loopback reader does not do
unless its own queue overflows. Publishing the GVT alone would not do: a relay's promise runs a
whole delay ahead of what it has received, so the GVT can pass a message still in flight.

Rate: a ``/clock`` message costs a callback in every node's time source, so C is published when
it advances, at most once per ``clock_period`` wall seconds (default 0.01 s, 100 Hz: at the
loop's 3–4× real time that is a 30–40 ms sim resolution, finer than any ROS-clock timer of the
nodes, whose diagnostics run at 0.5 s), and always at the start (0) and at the end
(``duration``). Promises advance 75–300 times a wall second, so unthrottled /clock would about
double the protocol's message count for no reader's benefit.

Robustness: when the GVT has not advanced for ``timeout`` wall seconds, it re-sends the grant
every 0.2 s, which every live participant answers; it then aborts (exit code 1) with an error
naming the participants that did not answer, or, if all answered, the ones holding the time
back. If a participant never becomes ready it aborts after ``start_timeout`` the same way, and
at once when a participant that said hello has been silent for ``timeout`` (it says hello every
0.02 s while it waits). Liveness runs the other way too: the owner sends a grant at least every
:data:`HEARTBEAT_S`, and a participant that hears nothing from it for
:data:`ncs_lockstep.participant.OWNER_SILENCE_S` exits with a lockstep error, so a frozen owner
ends the run as well. A lockstep run therefore never hangs.
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Int64MultiArray

from ncs_lockstep.participant import LOCKSTEP_QOS
from ncs_lockstep.protocol import (
    CLOCK_TOPIC,
    GRANT_TOPIC,
    PROGRESS_TOPIC,
    Hello,
    Progress,
    announce_topic,
    decode,
)
from ncs_nodekit.main import Failure, run_node
from ncs_nodekit.params import declare_table
from ncs_nodekit.table import Param

__all__ = [
    "DEFAULT_PARTICIPANTS",
    "PARAMETERS",
    "LockstepAbortError",
    "LockstepClockNode",
    "main",
    "resolve_node_name",
]


_TICK_S = 0.05
_PING_S = 0.2
_HELLO_SILENCE_S = 2.0
_FINAL_ACK_S = 2.0
HEARTBEAT_S = 0.5
"""The owner sends a grant at least this often (wall s), so that participants can tell a frozen
owner from a slow run (:data:`ncs_lockstep.participant.OWNER_SILENCE_S`)."""
DEFAULT_PARTICIPANTS = ("dc_motor_sim", "pi_controller", "feedback", "feedforward")
"""The loop's nodes, relative to the owner's namespace."""
# Reliable, so that a reliable reader of /clock misses no value, but a short history, so that a
# slow reader never makes the owner keep every value (rclpy's own time source is best effort).
_CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)


def resolve_node_name(name: str, namespace: str) -> str:
    """A node name relative to ``namespace`` (or absolute) as a fully qualified name."""
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


class LockstepAbortError(RuntimeError):
    """The run cannot go on; the message names the node(s) responsible."""


PARAMETERS = (
    Param(
        "participants",
        tuple(DEFAULT_PARTICIPANTS),
        "names of the nodes in lockstep (relative ones are in this node's namespace)",
        read_only=True,
    ),
    Param("duration", 10.0, "simulated length of the run, s", (0.0, 1e6)),
    Param("window", 1.0, "how far the grant runs ahead, s", (1e-6, 60.0)),
    Param("timeout", 10.0, "abort after this long without progress, wall s", (0.1, 3600.0)),
    Param("start_timeout", 60.0, "abort if not started after this long, wall s", (0.1, 3600.0)),
    Param("clock_period", 0.01, "least time between two /clock messages, wall s", (0.0, 10.0)),
    Param("report_file", "", "JSON report written at the end"),
)
"""The time owner's parameter table (:mod:`ncs_nodekit.table`)."""


class LockstepClockNode(Node):
    """The time owner.

    Parameters
    ----------
    node_name : str
        ROS node name.
    **kwargs
        Passed to :class:`rclpy.node.Node`.
    """

    def __init__(self, node_name: str = "lockstep_clock", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        declare_table(self, PARAMETERS)
        g = self.get_parameter
        ns = self.get_namespace()
        self._roster = [resolve_node_name(str(n), ns) for n in g("participants").value]
        self._clock_period_s = float(g("clock_period").value)
        self._end_ns = round(float(g("duration").value) * 1e9) + 1  # events at `duration` run
        self._window_ns = max(1, round(float(g("window").value) * 1e9))
        self._timeout_s = float(g("timeout").value)
        self._start_timeout_s = float(g("start_timeout").value)
        self._report = str(g("report_file").value)
        self._hellos: dict[str, Hello] = {}
        self._promise = dict.fromkeys(self._roster, 0)
        self._safe = dict.fromkeys(self._roster, 0)
        self._heard: dict[str, float | None] = dict.fromkeys(self._roster)  # monotonic s
        self.grant_ns = 0
        self.gvt_ns = 0
        self.clock_ns = 0  # the last /clock published
        self._clock_due = 0  # the /clock to publish once the throttle allows
        self._last_clock_wall = 0.0
        self._clocks = 0
        self.started = False
        self.finished = False
        self.error: str | None = None
        self._created = time.monotonic()
        self._start_wall = 0.0
        self._last_advance = time.monotonic()
        self._last_ping = 0.0
        self._last_grant_wall = 0.0
        self._last_wait_log = time.monotonic()
        self._grants = 0
        self._progress_messages = 0
        self._progress_by_node = dict.fromkeys(self._roster, 0)
        self._announce_subs: dict[str, object] = {}
        self._grant_pub = self.create_publisher(ClockMsg, GRANT_TOPIC, LOCKSTEP_QOS)
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, _CLOCK_QOS)
        self.create_subscription(Int64MultiArray, PROGRESS_TOPIC, self._on_progress, LOCKSTEP_QOS)
        self.create_timer(_TICK_S, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # -- messages -----------------------------------------------------------------------------

    @staticmethod
    def _clock_msg(t_ns: int) -> ClockMsg:
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        return msg

    def _publish_grant(self, t_ns: int) -> None:
        self._last_grant_wall = time.monotonic()
        self._grant_pub.publish(self._clock_msg(t_ns))

    def _publish_clock(self, t_ns: int) -> None:
        """Publish ``/clock`` = ``t_ns`` now (ns)."""
        self.clock_ns = self._clock_due = t_ns
        self._last_clock_wall = time.monotonic()
        self._clocks += 1
        self._clock_pub.publish(self._clock_msg(t_ns))

    def _update_clock(self, *, force: bool = False) -> None:
        """Publish the new simulated time if it advanced and the throttle allows (or forced)."""
        due = min(self.gvt_ns, min(self._safe.values()), self._end_ns - 1)
        self._clock_due = max(self._clock_due, due)
        if self._clock_due <= self.clock_ns:
            return
        if force or time.monotonic() - self._last_clock_wall >= self._clock_period_s:
            self._publish_clock(self._clock_due)

    def _on_progress(self, msg: Int64MultiArray) -> None:
        p = decode(msg)
        if p is None or p.node not in self._promise:
            return
        self._heard[p.node] = time.monotonic()
        if isinstance(p, Hello):
            self._hellos[p.node] = p
            for topic in p.outputs:
                if topic not in self._announce_subs:
                    self._announce_subs[topic] = self.create_subscription(
                        Int64MultiArray, announce_topic(topic), self._on_progress, LOCKSTEP_QOS
                    )
            if p.ready:
                self._start_on_hello()
            return
        assert isinstance(p, Progress)
        self._progress_messages += 1
        self._progress_by_node[p.node] += 1
        moved = False
        if p.safe_ns > self._safe[p.node]:
            self._safe[p.node] = p.safe_ns
            moved = True
        if p.promise_ns > self._promise[p.node]:
            self._promise[p.node] = p.promise_ns
            moved = True
        if moved:
            self._advance()

    def _advance(self) -> None:
        if not self.started or self.finished:
            return
        gvt = min(self._promise.values())
        if gvt > self.gvt_ns:
            self.gvt_ns = gvt
            self._last_advance = time.monotonic()
        if gvt >= self._end_ns:
            self._end_of_run()
            return
        # Extend the grant once half of it is used, so the nodes never wait for the owner.
        if gvt >= self.grant_ns - self._window_ns // 2 and self.grant_ns < self._end_ns:
            self.grant_ns = min(gvt + self._window_ns, self._end_ns)
            self._grants += 1
            self._publish_grant(self.grant_ns)
        self._update_clock()

    def _end_of_run(self) -> None:
        """Every node has passed ``duration``: finish once each has received all before it.

        A node reports its safe time with its progress, which it sends when its promise moves;
        at the end a promise can stand still while the safe time still climbs (a relay holding
        a message due after the end), so the owner asks (a repeated grant, which every node
        answers with its current safe time) until the last /clock, ``duration``, may go out.
        """
        if min(self._safe.values()) >= self._end_ns - 1:
            self._finish()
        else:
            self._publish_grant(self.grant_ns)

    # -- start, watchdog, end -----------------------------------------------------------------

    def start_problems(self) -> list[str]:
        """What still keeps the run from starting (empty when it can start)."""
        problems = []
        now = time.monotonic()
        for name in self._roster:
            h = self._hellos.get(name)
            heard = self._heard[name]
            if h is None:
                problems.append(f"{name}: not heard from")
            elif heard is not None and now - heard > _HELLO_SILENCE_S:
                # A waiting participant says hello every 0.02 s: this one has stopped.
                problems.append(f"{name}: not responding (last heard {now - heard:.1f} s ago)")
            elif not h.ready:
                problems.append(f"{name}: not ready (endpoints or grant not up yet)")
        if problems:
            return problems
        writers: dict[str, list[str]] = {}
        readers: dict[str, int] = {}
        for h in self._hellos.values():
            for t in h.outputs:
                writers.setdefault(t, []).append(h.node)
            for t in h.inputs:
                readers[t] = readers.get(t, 0) + 1
        for t in readers:
            w = writers.get(t, [])
            if len(w) != 1:
                who = ", ".join(w) if w else "no participant"
                raise LockstepAbortError(f"lockstep topic {t} needs exactly one writer, has: {who}")
        n = len(self._roster)
        for h in self._hellos.values():
            for t, (data, announce) in h.outputs.items():
                want = readers.get(t, 0)
                if data < want:
                    problems.append(f"{h.node}: {t} matched {data}/{want} readers")
                if announce < want + 1:  # its readers and this owner
                    problems.append(f"{h.node}: {t} announcements matched {announce}/{want + 1}")
        if self._grant_pub.get_subscription_count() < n:
            problems.append(f"grant matched {self._grant_pub.get_subscription_count()}/{n}")
        return problems

    def _start(self, now: float) -> None:
        self.started = True
        self._start_wall = self._last_advance = now
        self._publish_clock(0)
        self.grant_ns = min(self._window_ns, self._end_ns)
        self._grants = 1
        self._publish_grant(self.grant_ns)
        self.get_logger().info(f"lockstep started: {len(self._roster)} participants")

    def _start_on_hello(self) -> None:
        """Start as soon as the last participant is ready, not at the next tick."""
        if self.started or self.finished or self.error:
            return
        try:
            if not self.start_problems():
                self._start(time.monotonic())
        except LockstepAbortError as exc:
            self.error = str(exc)
            self.get_logger().error(self.error)

    def _tick(self) -> None:
        now = time.monotonic()
        if self.finished or self.error:
            return
        try:
            if not self.started:
                self._publish_grant(0)
                problems = self.start_problems()
                if not problems:
                    self._start(now)
                elif now - self._last_wait_log >= 1.0:
                    self._last_wait_log = now
                    self.get_logger().info("waiting to start: " + "; ".join(problems))
                frozen = [
                    f"{n} (last heard {now - h:.1f} s ago)"
                    for n, h in self._heard.items()
                    if h is not None and now - h > self._timeout_s
                ]
                if problems and frozen:
                    raise LockstepAbortError(
                        "lockstep could not start: not responding: " + ", ".join(frozen)
                    )
                if problems and now - self._created > self._start_timeout_s:
                    raise LockstepAbortError(
                        f"lockstep could not start within {self._start_timeout_s:g} s: "
                        + "; ".join(problems)
                    )
                return
            if self.gvt_ns >= self._end_ns:
                self._end_of_run()  # still waiting for a safe time; a silent node aborts below
                if self.finished:
                    return
            else:
                self._update_clock()  # what the throttle held back, if nothing came since
            stalled = now - self._last_advance
            if stalled > self._timeout_s / 2 and now - self._last_ping > _PING_S:
                self._last_ping = now
                self._publish_grant(self.grant_ns)  # every live participant answers this
            elif now - self._last_grant_wall > HEARTBEAT_S:
                self._publish_grant(self.grant_ns)  # the participants' sign that this node lives
            if stalled > self._timeout_s:
                raise LockstepAbortError(self._silence_report(stalled))
        except LockstepAbortError as exc:
            self.error = str(exc)
            self.get_logger().error(self.error)

    def _silence_report(self, stalled: float) -> str:
        now = time.monotonic()

        # A live participant has answered the pings of the last half timeout.
        def ago(name: str) -> float:
            heard = self._heard[name]
            return math.inf if heard is None else now - heard

        silent = [n for n in self._roster if ago(n) > self._timeout_s / 2]
        head = f"lockstep: no progress for {stalled:.1f} s (wall) at t = {self.gvt_ns * 1e-9:.6f} s"
        if silent:
            detail = ", ".join(
                f"{n} (never heard from)" if self._heard[n] is None
                else f"{n} (last heard {ago(n):.1f} s ago)"
                for n in silent
            )  # fmt: skip
            return f"{head}; silent node(s): {detail}; not responding"
        low = min(self._promise.values())
        holding = [n for n, p in self._promise.items() if p == low]
        return f"{head}; every node answers, but {', '.join(holding)} hold(s) the time back"

    def _finish(self) -> None:
        self.finished = True
        self._update_clock(force=True)  # the end: duration, once every node has passed it
        wall = time.monotonic() - self._start_wall
        # The owner exits next, and the launcher then stops every node: make sure the reliable
        # readers of /clock (the recorder) have the last value first.
        self._clock_pub.wait_for_all_acked(Duration(seconds=_FINAL_ACK_S))
        sim = (self._end_ns - 1) * 1e-9
        report = {
            "sim_time_s": sim,
            "wall_time_s": wall,
            "real_time_factor": sim / wall if wall > 0 else None,
            "grants": self._grants,
            "clock_messages": self._clocks,
            "final_clock_s": self.clock_ns * 1e-9,
            "progress_messages": self._progress_messages,
            "progress_by_node": self._progress_by_node,
            "participants": self._roster,
        }
        if self._report:
            Path(self._report).write_text(json.dumps(report, indent=2))
        self.get_logger().info(
            f"lockstep finished: {sim:g} s simulated in {wall:.2f} s wall "
            f"(real-time factor {report['real_time_factor']:.2f})"
        )


def _spin_until_done(
    node: LockstepClockNode, executor: EventsExecutor, stop: threading.Event
) -> int:
    """Spin until the run ends (0) or aborts (raises), or a signal stops it first (130)."""
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
        if node.finished:
            return 0
        if node.error:
            raise LockstepAbortError(node.error)
    return 130


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ncs_testbed lockstep_clock``: 0 when the run ends, 1 on abort."""
    return run_node(
        "lockstep_clock",
        LockstepClockNode,
        args,
        failures=(Failure((LockstepAbortError,), 1),),
        spin=_spin_until_done,
    )
