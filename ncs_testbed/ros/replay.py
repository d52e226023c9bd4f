"""``replay`` node: republish a recording paced by its log_time, as ``ros2 bag play`` does.

The serialized bytes of each recorded message are published unchanged on its topic, at
``t0 + (log_time − first log_time)/rate`` in wall time. With ``clock`` the node also publishes
``/clock`` (rosgraph_msgs/Clock) carrying each message's log_time just before the message, like
``ros2 bag play --clock``, so that nodes with ``use_sim_time`` follow the recording's time.
Each topic is offered with the QoS its recorded publishers offered, as ``ros2 bag play`` does.

The pacing loop is the relay's: wake a little early, spin the rest, with the timer slack at
1 ns; the schedule error of every message is measured and reported.
"""

from __future__ import annotations

import contextlib
import ctypes
import statistics
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from ncs_nodekit.main import run_node, startup_failure
from ncs_nodekit.msgtypes import MessageTypeError, message_class
from ncs_testbed.recording.playback import DEFAULT_EXCLUDED, PlaybackPlan, plan_playback
from ncs_testbed.recording.qos import parse_offered_qos_profiles
from ncs_testbed.recording.schema import RecordingError
from ncs_testbed.ros.playback_qos import offer_for

__all__ = ["DEFAULT_EXCLUDED", "ReplayStats", "Replayer", "main", "recording_summary"]

_LEAD_NS = 60_000  # wake this early and spin the rest (the kernel oversleeps ~50 µs here)


@dataclass
class ReplayStats:
    """What a replay did: counts and the schedule error of each publication (ns).

    ``recording`` says what the reading of the file skipped (see :func:`recording_summary`).
    """

    published: int = 0
    loops: int = 0
    errors_ns: list[int] = field(default_factory=list)
    recording: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """Counts, the median/p99/max schedule error in s, and the ``recording`` summary."""
        out: dict[str, Any] = {"published": self.published, "loops": self.loops}
        e = sorted(self.errors_ns)
        if e:
            out["schedule_error_median_s"] = statistics.median(e) * 1e-9
            out["schedule_error_p99_s"] = e[min(len(e) - 1, int(0.99 * len(e)))] * 1e-9
            out["schedule_error_max_s"] = e[-1] * 1e-9
        out["recording"] = dict(self.recording)
        return out


def recording_summary(plan: PlaybackPlan) -> dict[str, Any]:
    """What one pass publishes and what the reading skipped, JSON-ready.

    ``messages`` per pass and ``counts`` per topic; ``complete``, ``damaged_chunks``,
    ``skipped`` (undecodable messages per topic), ``note`` (one phrase, empty for an intact
    file) and ``reason`` from the read report.
    """
    r = plan.report
    return {
        "messages": plan.total,
        "counts": dict(plan.counts),
        "complete": r.complete,
        "damaged_chunks": r.damaged_chunks,
        "skipped": dict(r.skipped),
        "note": r.note(),
        "reason": r.reason,
    }


class Replayer:
    """Publish a recording's messages on ``node`` with their original timing.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the publishers.
    path : pathlib.Path
        MCAP file.
    rate : float
        Speed factor (2 = twice as fast), > 0.
    topics : sequence of str, optional
        Topics to replay (default: all but :data:`DEFAULT_EXCLUDED`).
    clock : bool
        Also publish /clock from the log times.
    qos_overrides : mapping, optional
        QoS per topic that replaces the recorded offer (as ``ros2 bag play
        --qos-profile-overrides-path`` does), for a reader that needs another profile.
    require_topics : bool
        Refuse (RecordingError) a requested topic that the recording does not have, rather
        than replaying the others (what a user who named the topics wants to know).
    plan : PlaybackPlan, optional
        The file's plan for these topics, if already made (it is read once either way).

    The file is read as every reader reads it
    (:func:`~ncs_testbed.recording.playback.plan_playback`): a damaged chunk or an undecodable
    message is skipped and counted, a file cut short plays up to the cut (:attr:`plan` and
    ``stats.recording`` say what was skipped); a file with no readable message to replay is
    refused (RecordingError) unless it is intact.

    Each topic is published with the QoS its recording offered (the channel metadata
    ``offered_qos_profiles``), by rosbag2's rule: see :mod:`ncs_testbed.ros.playback_qos`.
    A channel without that metadata, or whose publishers offered different QoS, gets
    :func:`~ncs_testbed.ros.playback_qos.fallback_qos` (reliable, volatile, keep-last 1000).
    The profile used per topic is in :attr:`qos`.
    """

    def __init__(
        self,
        node: Node,
        path: Path,
        *,
        rate: float = 1.0,
        topics: Sequence[str] | None = None,
        clock: bool = False,
        qos_overrides: Mapping[str, QoSProfile] | None = None,
        require_topics: bool = False,
        plan: PlaybackPlan | None = None,
    ) -> None:
        if not (rate > 0 and rate < float("inf")):
            raise RecordingError(f"rate must be a positive number, got {rate}")
        self.node, self.path, self.rate, self.clock = node, Path(path), float(rate), clock
        self.topics = list(topics) if topics else None
        self._pubs: dict[str, object] = {}
        self._clock_pub = node.create_publisher(Clock, "/clock", 10) if clock else None
        self.stats = ReplayStats()
        self.qos: dict[str, QoSProfile] = {}
        self._overrides = dict(qos_overrides or {})
        self.plan = plan if plan is not None else plan_playback(self.path, self.topics)
        self.plan.check(require_topics=require_topics)
        self.stats.recording = recording_summary(self.plan)
        channels = self.plan.channels
        # Create every publisher first, so that subscribers can match before the first message.
        for topic, channel in channels.items():
            if self.plan.replayed(topic):
                qos, source = offer_for(parse_offered_qos_profiles(channel.offered_qos_profiles))
                if topic in self._overrides:
                    qos, source = self._overrides[topic], "override"
                if source == "mixed":
                    node.get_logger().warning(
                        f"{topic}: the recorded publishers offered different QoS; replaying "
                        "with the fallback (reliable, volatile), as ros2 bag play does"
                    )
                self.qos[topic] = qos
                self._pubs[topic] = node.create_publisher(
                    message_class(channel.type_name), topic, qos
                )

    @property
    def publishers(self) -> dict[str, object]:
        """Topic → publisher."""
        return dict(self._pubs)

    def play(self, executor, stop: threading.Event, *, loop: bool = False) -> ReplayStats:
        """Publish everything once (or until ``stop`` with ``loop``); returns the statistics."""
        _slack()
        while not stop.is_set():
            start_wall = time.monotonic_ns()
            first = None
            for topic, _, log_ns, data in self.plan.messages():
                if topic not in self._pubs:
                    continue
                if stop.is_set():
                    break
                first = log_ns if first is None else first
                due = start_wall + int((log_ns - first) / self.rate)
                while (wait := due - _LEAD_NS - time.monotonic_ns()) > 0:
                    executor.spin_once(timeout_sec=min(wait * 1e-9, 0.05))
                    if stop.is_set():
                        break
                while time.monotonic_ns() < due:
                    pass
                if self._clock_pub is not None:
                    msg = Clock()
                    msg.clock.sec, msg.clock.nanosec = divmod(log_ns, 1_000_000_000)
                    self._clock_pub.publish(msg)
                self.stats.errors_ns.append(time.monotonic_ns() - due)
                self._pubs[topic].publish(data)
                self.stats.published += 1
            self.stats.loops += 1
            if not loop:
                break
        return self.stats


def _slack() -> None:
    """Timer slack 1 ns for this thread (Linux), so that timed waits end on time."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6").prctl(29, 1, 0, 0, 0)


def main(args: list[str] | None = None) -> int:
    """``ros2 run ncs_testbed replay --ros-args -p file:=run.mcap [-p rate:=1.0] ...``."""

    def play(node: Node, executor, stop: threading.Event) -> None:
        file = node.declare_parameter("file", "").value
        rate = node.declare_parameter("rate", 1.0).value
        topics = node.declare_parameter("topics", [""]).value
        do_loop = node.declare_parameter("loop", False).value
        clock = node.declare_parameter("clock", False).value
        if not file:
            raise RecordingError("parameter 'file' (the MCAP to replay) is required")
        replayer = Replayer(node, Path(file), rate=rate, topics=[t for t in topics if t],
                            clock=clock, require_topics=True)  # fmt: skip
        stats = replayer.play(executor, stop, loop=do_loop)
        node.get_logger().info(f"replay finished: {stats.summary()}")

    failures = (startup_failure(RecordingError, MessageTypeError),)
    return run_node(
        "replay", lambda **kw: rclpy.create_node("replay", **kw), args, failures=failures, spin=play
    )
