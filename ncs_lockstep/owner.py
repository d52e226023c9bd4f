"""``lockstep_clock`` node: the time owner of a lockstep run.

It publishes ``/clock`` (rosgraph_msgs/Clock). Before the start it sends time 0 every 0.1 s and
collects every participant's hello (:mod:`ncs_lockstep.protocol`); it starts the run, with a
first grant, only when every expected participant is ready and every lockstep endpoint is
matched (so that no message of the run can be lost to discovery). It then moves the grant G
forward by ``window`` whenever the smallest promise of all participants (the global virtual
time) passes the middle of the current window, and ends the run when every participant has
passed ``duration``: it writes ``report_file`` and exits with 0.

Robustness: when the global time has not advanced for ``timeout`` wall seconds, it re-sends
``/clock`` every 0.2 s, which every live participant answers; it then aborts (exit code 1) with
an error naming the participants that did not answer, or, if all answered, the ones holding the
time back. If a participant never becomes ready it aborts after ``start_timeout`` the same way.
A lockstep run therefore never hangs.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Int64MultiArray

from ncs_lockstep.participant import LOCKSTEP_QOS
from ncs_lockstep.protocol import (
    CLOCK_TOPIC,
    PROGRESS_TOPIC,
    Hello,
    Progress,
    announce_topic,
    decode,
)
from ncs_nodekit.main import Failure, run_node

__all__ = ["LockstepAbortError", "LockstepClockNode", "main"]


_TICK_S = 0.05
_PING_S = 0.2


class LockstepAbortError(RuntimeError):
    """The run cannot go on; the message names the node(s) responsible."""


def _range(lo: float, hi: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]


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
        d = ParameterDescriptor
        self.declare_parameter(
            "participants",
            ["/dc_motor_sim", "/pi_controller", "/feedback", "/feedforward"],
            d(description="fully qualified names of the nodes in lockstep", read_only=True),
        )
        self.declare_parameter(
            "duration",
            10.0,
            d(description="simulated length of the run, s", floating_point_range=_range(0, 1e6)),
        )
        self.declare_parameter(
            "window",
            1.0,
            d(description="how far the grant runs ahead, s", floating_point_range=_range(1e-6, 60)),
        )
        self.declare_parameter(
            "timeout",
            10.0,
            d(description="abort after this long without progress, wall s",
              floating_point_range=_range(0.1, 3600)),
        )  # fmt: skip
        self.declare_parameter(
            "start_timeout",
            60.0,
            d(description="abort if not started after this long, wall s",
              floating_point_range=_range(0.1, 3600)),
        )  # fmt: skip
        self.declare_parameter("report_file", "", d(description="JSON report written at the end"))
        g = self.get_parameter
        self._roster = [str(n) for n in g("participants").value]
        self._end_ns = round(float(g("duration").value) * 1e9) + 1  # events at `duration` run
        self._window_ns = max(1, round(float(g("window").value) * 1e9))
        self._timeout_s = float(g("timeout").value)
        self._start_timeout_s = float(g("start_timeout").value)
        self._report = str(g("report_file").value)
        self._hellos: dict[str, Hello] = {}
        self._promise = dict.fromkeys(self._roster, 0)
        self._heard = dict.fromkeys(self._roster, 0.0)
        self.grant_ns = 0
        self.gvt_ns = 0
        self.started = False
        self.finished = False
        self.error: str | None = None
        self._created = time.monotonic()
        self._start_wall = 0.0
        self._last_advance = time.monotonic()
        self._last_ping = 0.0
        self._last_wait_log = time.monotonic()
        self._grants = 0
        self._progress_messages = 0
        self._progress_by_node = dict.fromkeys(self._roster, 0)
        self._announce_subs: dict[str, object] = {}
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, LOCKSTEP_QOS)
        self.create_subscription(Int64MultiArray, PROGRESS_TOPIC, self._on_progress, LOCKSTEP_QOS)
        self.create_timer(_TICK_S, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # -- messages -----------------------------------------------------------------------------

    def _publish_clock(self, t_ns: int) -> None:
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self._clock_pub.publish(msg)

    def _on_progress(self, msg: Int64MultiArray) -> None:
        p = decode(msg)
        if p is None or p.node not in self._promise:
            return
        if isinstance(p, Hello):
            self._hellos[p.node] = p
            for topic in p.outputs:
                if topic not in self._announce_subs:
                    self._announce_subs[topic] = self.create_subscription(
                        Int64MultiArray, announce_topic(topic), self._on_progress, LOCKSTEP_QOS
                    )
            return
        assert isinstance(p, Progress)
        self._progress_messages += 1
        self._progress_by_node[p.node] += 1
        self._heard[p.node] = time.monotonic()
        if p.promise_ns > self._promise[p.node]:
            self._promise[p.node] = p.promise_ns
            self._advance()

    def _advance(self) -> None:
        if not self.started or self.finished:
            return
        gvt = min(self._promise.values())
        if gvt > self.gvt_ns:
            self.gvt_ns = gvt
            self._last_advance = time.monotonic()
        if gvt >= self._end_ns:
            self._finish()
            return
        # Extend the grant once half of it is used, so the nodes never wait for the owner.
        if gvt >= self.grant_ns - self._window_ns // 2 and self.grant_ns < self._end_ns:
            self.grant_ns = min(gvt + self._window_ns, self._end_ns)
            self._grants += 1
            self._publish_clock(self.grant_ns)

    # -- start, watchdog, end -----------------------------------------------------------------

    def start_problems(self) -> list[str]:
        """What still keeps the run from starting (empty when it can start)."""
        problems = []
        for name in self._roster:
            h = self._hellos.get(name)
            if h is None:
                problems.append(f"{name}: not heard from")
            elif not h.ready:
                problems.append(f"{name}: not ready (endpoints or /clock not up yet)")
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
        if self._clock_pub.get_subscription_count() < n:
            problems.append(f"/clock matched {self._clock_pub.get_subscription_count()}/{n}")
        return problems

    def _tick(self) -> None:
        now = time.monotonic()
        if self.finished or self.error:
            return
        try:
            if not self.started:
                self._publish_clock(0)
                problems = self.start_problems()
                if not problems:
                    self.started = True
                    self._start_wall = self._last_advance = now
                    self.grant_ns = min(self._window_ns, self._end_ns)
                    self._grants = 1
                    self._publish_clock(self.grant_ns)
                    self.get_logger().info(f"lockstep started: {len(self._roster)} participants")
                elif now - self._last_wait_log >= 1.0:
                    self._last_wait_log = now
                    self.get_logger().info("waiting to start: " + "; ".join(problems))
                if problems and now - self._created > self._start_timeout_s:
                    raise LockstepAbortError(
                        f"lockstep could not start within {self._start_timeout_s:g} s: "
                        + "; ".join(problems)
                    )
                return
            stalled = now - self._last_advance
            if stalled > self._timeout_s / 2 and now - self._last_ping > _PING_S:
                self._last_ping = now
                self._publish_clock(self.grant_ns)  # every live participant answers this
            if stalled > self._timeout_s:
                raise LockstepAbortError(self._silence_report(stalled))
        except LockstepAbortError as exc:
            self.error = str(exc)
            self.get_logger().error(self.error)

    def _silence_report(self, stalled: float) -> str:
        now = time.monotonic()
        # A live participant has answered the pings of the last half timeout.
        silent = [n for n in self._roster if now - self._heard[n] > self._timeout_s / 2]
        head = f"lockstep: no progress for {stalled:.1f} s (wall) at t = {self.gvt_ns * 1e-9:.6f} s"
        if silent:
            detail = ", ".join(f"{n} (last heard {now - self._heard[n]:.1f} s ago)" for n in silent)
            return f"{head}; silent node(s): {detail}"
        low = min(self._promise.values())
        holding = [n for n, p in self._promise.items() if p == low]
        return f"{head}; every node answers, but {', '.join(holding)} hold(s) the time back"

    def _finish(self) -> None:
        self.finished = True
        wall = time.monotonic() - self._start_wall
        sim = (self._end_ns - 1) * 1e-9
        report = {
            "sim_time_s": sim,
            "wall_time_s": wall,
            "real_time_factor": sim / wall if wall > 0 else None,
            "grants": self._grants,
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
