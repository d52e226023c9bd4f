"""``recorder`` node: record the loop's topics, raw, to an MCAP file that ros2 bag opens.

Every configured topic is discovered from the graph (type and offered QoS of its publishers),
subscribed raw (the serialized CDR bytes are written as they arrived, never re-encoded), and
written by :class:`ncs_testbed.recording.writer.BagWriter`: log_time is the receive time in the
node's clock (sim time under ``use_sim_time``), publish_time the message's header stamp where
its type starts with a ``std_msgs/Header``.

In lockstep (``time_mode`` lockstep, with ``use_sim_time``) the recorder is a participant of the
lockstep protocol (:mod:`ncs_lockstep.participant`): each message of the ``lockstep_topics`` is
written with log_time = its exact simulated time, in time order, and the time owner never lets
the loop run more than a window ahead of what has been written. Other topics (diagnostics,
rosout, ``/clock`` itself) are logged at the recorder's ROS clock, which follows ``/clock``: the
simulated time every node has reached (:mod:`ncs_lockstep.owner`), so such a message is never
logged ahead of the loop messages around it, only up to one ``/clock`` step behind.

SIGINT and SIGTERM finish the file (summary and the ``rosbag2`` metadata record). A SIGKILL
leaves it readable up to its last complete chunk (see :mod:`ncs_testbed.recording.reader`).

A full disk (or any other error writing the file) ends the recording, not the file's
readability: the writer cuts the file back to its last complete chunk and closes it with a
footer (:mod:`ncs_testbed.recording.writer`). The recorder then reports ERROR on
``/diagnostics`` with the reason and the ``dropped`` count, and exits with code 1 and one line
``recorder: error: cannot write <file>: <reason>; ...`` naming what the file keeps, so that the
run it records ends with that message instead of going on unrecorded.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_nodekit.diagnostics import ERROR, OK, Diagnostics, Report
from ncs_nodekit.main import Failure, run_node, startup_failure
from ncs_nodekit.msgtypes import MessageTypeError, message_class
from ncs_nodekit.params import declare_table, declare_time_mode
from ncs_nodekit.table import Param
from ncs_testbed.recording.qos import offered_qos_profiles_yaml
from ncs_testbed.recording.schema import (
    RecordingError,
    first_field_is_header,
    header_stamp_ns,
    type_hash,
)
from ncs_testbed.recording.writer import BagWriter

__all__ = [
    "DEFAULT_TOPICS",
    "LOCKSTEP_TOPICS",
    "RecorderNode",
    "RecorderWriteError",
    "main",
    "qos_fields",
]

# Relative names resolve in the recorder's namespace, as the loop's own names do; /diagnostics
# (where every node reports, as diagnostic_updater does), /clock and the rcl topics
# (/parameter_events, /rosout) are absolute for every node.
DEFAULT_TOPICS = (
    "motor/state",
    "motor/command",
    "controller/measurement",
    "controller/command",
    "controller/setpoint",
    "/diagnostics",
    "/clock",
    "/parameter_events",
    "/rosout",
)
LOCKSTEP_TOPICS = (
    "motor/state",
    "controller/measurement",
    "controller/command",
    "motor/command",
)
# How often topics without a subscription yet are looked up in the graph, wall s. A lockstep
# run starts only when the recorder has subscribed to every loop topic, and the other nodes'
# publishers appear over a few hundred ms: at 0.2 s the last one waited up to 0.2 s more.
_DISCOVERY_PERIOD_S = 0.05
# After a write error: how long the node stays up to deliver its ERROR status, wall s.
_FAILURE_GRACE_S = 0.5
_DEPTH = 10000  # samples the reader may queue: 0.5 s at 20k msg/s, 10 s at 1 kHz


class RecorderWriteError(RuntimeError):
    """The recording ended early: its file could not be written (a full disk)."""


def qos_fields(qos) -> dict[str, object]:
    """An rclpy QoSProfile as the plain mapping :func:`offered_qos_profiles_yaml` takes."""
    return {
        "history": int(qos.history),
        "depth": int(qos.depth),
        "reliability": int(qos.reliability),
        "durability": int(qos.durability),
        "deadline_ns": int(qos.deadline.nanoseconds),
        "lifespan_ns": int(qos.lifespan.nanoseconds),
        "liveliness": int(qos.liveliness),
        "liveliness_lease_duration_ns": int(qos.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


PARAMETERS = (
    Param("output", "run.mcap", "MCAP file to write", read_only=True),
    Param("topics", DEFAULT_TOPICS, "topics to record", read_only=True),
    Param(
        "metadata_file",
        "",
        "JSON object written as the ncs_testbed.run metadata record",
        read_only=True,
    ),
    Param("chunk_size", 262144, "MCAP chunk size, bytes", read_only=True),
    Param("statistics_period", 1.0, "diagnostics period, s", (0.01, 3600.0)),
    Param(
        "lockstep_topics",
        LOCKSTEP_TOPICS,
        "in lockstep: the topics written at their exact times",
        read_only=True,
    ),
)
"""The recorder's parameter table (it declares ``time_mode`` besides)."""


class RecorderNode(Node):
    """Record topics raw into one MCAP file (the ROS parameters: :data:`PARAMETERS`).

    Parameters
    ----------
    node_name : str
        ROS node name. Its own topics (diagnostics, rosout) are recorded too, if listed.
    **kwargs
        Handed on to :class:`rclpy.node.Node`.
    """

    def __init__(self, node_name: str = "recorder", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        declare_table(self, PARAMETERS)
        lockstep = declare_time_mode(self, RecordingError)
        out = Path(str(self.get_parameter("output").value))
        out.parent.mkdir(parents=True, exist_ok=True)
        self._writer = BagWriter(out, chunk_size=int(self.get_parameter("chunk_size").value))
        self._metadata_file = str(self.get_parameter("metadata_file").value)
        # In lockstep the launcher may write the file while the nodes start: the recorder then
        # waits for it (it is not ready, so the run does not start, before the record is in).
        self._metadata_pending = bool(self._metadata_file)
        self._embed_metadata(wait=lockstep)
        self._pending = [self.resolve_topic_name(t) for t in self.get_parameter("topics").value]
        self._subs: dict[str, object] = {}
        self._party = None
        self._channels: dict[str, tuple[int, bool]] = {}
        self._write_error = ""
        if lockstep:
            wanted = [
                self.resolve_topic_name(t) for t in self.get_parameter("lockstep_topics").value
            ]
            inputs = [t for t in wanted if t in self._pending]
            self._party = LockstepParticipant(
                self,
                inputs=inputs,
                outputs=[],
                deliver=self._write_lockstep,
                advance=lambda safe_ns, _grant_ns: safe_ns,  # written everything before safe_ns
                ready=lambda: (
                    self._embed_metadata(wait=True) and all(t in self._subs for t in inputs)
                ),
            )
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # sim time stands still before the start
        self._discovery = self.create_timer(_DISCOVERY_PERIOD_S, self._discover, clock=steady)
        self._diagnostics = Diagnostics(
            self,
            "recording",
            self._report,
            float(self.get_parameter("statistics_period").value),
            hardware_id=str(out),
        )
        # Close the open chunk every second even when nothing arrives, so that at most about
        # one second of data is at risk if the process is killed.
        self.create_timer(1.0, self._flush, clock=steady)
        self._discover()

    def _embed_metadata(self, *, wait: bool) -> bool:
        """Write the ``metadata_file`` record once; whether it is written (or there is none).

        Raises
        ------
        FileNotFoundError
            If the file does not exist and ``wait`` is false.
        """
        if not self._metadata_pending:
            return True
        path = Path(self._metadata_file)
        if wait and not path.exists():
            return False
        meta = json.loads(path.read_text())
        self._writer.add_metadata(
            "ncs_testbed.run",
            {k: v if isinstance(v, str) else json.dumps(v) for k, v in meta.items()},
        )
        self._metadata_pending = False
        return True

    def _discover(self) -> None:
        """Subscribe to every pending topic that now has a publisher."""
        if self._write_error:
            return  # nothing more is written
        for topic in list(self._pending):
            infos = [
                i
                for i in self.get_publishers_info_by_topic(topic)
                if (i.node_name, i.node_namespace) != (self.get_name(), self.get_namespace())
            ]
            if not infos:
                continue
            type_name = infos[0].topic_type
            try:
                msg_class = message_class(type_name)
                channel = self._writer.add_channel(
                    topic,
                    type_name,
                    offered_qos_profiles=offered_qos_profiles_yaml(
                        [qos_fields(i.qos_profile) for i in infos]
                    ),
                    type_hash=type_hash(type_name),
                )
            except (RecordingError, MessageTypeError) as exc:
                self.get_logger().error(f"cannot record {topic} ({type_name}): {exc}")
                self._pending.remove(topic)
                continue
            except OSError as exc:  # registering can write out a full chunk
                self._cannot_write(exc)
                return
            # Match the most demanding publisher: reliable if any offers it, and transient
            # local if they all do (what a late joiner can still receive).
            reliable = any(int(i.qos_profile.reliability) == 1 for i in infos)
            transient = all(int(i.qos_profile.durability) == 1 for i in infos)
            qos = QoSProfile(depth=_DEPTH)
            qos.reliability = 1 if reliable else 2
            qos.durability = 1 if transient else 2
            stamped = first_field_is_header(type_name)
            if self._party is not None and topic in self._party.input_topics:
                self._channels[topic] = (channel, stamped)
                callback = self._lockstep_callback(topic)
                qos = LOCKSTEP_QOS
            else:
                callback = self._writer_callback(channel, stamped)
            self._subs[topic] = self.create_subscription(msg_class, topic, callback, qos, raw=True)
            self._pending.remove(topic)
            self.get_logger().info(f"recording {topic} ({type_name})")

    def _writer_callback(self, channel: int, stamped: bool):
        # The receive time in the node's clock. Without sim time that is the system clock, read
        # directly: rclpy's Clock.now() costs several µs per message at 20k msg/s.
        clock = self.get_clock()
        use_sim = bool(self.get_parameter("use_sim_time").value)
        now_ns = (lambda: clock.now().nanoseconds) if use_sim else time.time_ns
        write = self._writer.write

        # No lock: the EventsExecutor runs every callback (and the flush timer) in one thread.
        def record(data: bytes) -> None:
            now = now_ns()
            stamp = header_stamp_ns(data) if stamped else None
            if stamp is None or stamp < 0:  # no header, or a pre-epoch stamp the format refuses
                stamp = now
            try:
                write(channel, data, now, stamp)  # counted as dropped after a write error
            except OSError as exc:
                self._cannot_write(exc)

        return record

    def _lockstep_callback(self, topic: str):
        receive = self._party.receive

        def take(data: bytes) -> None:
            receive(topic, data)

        return take

    def _write_lockstep(self, topic: str, data: bytes, t_ns: int) -> None:
        """Lockstep: write one message at its exact time (called in time order)."""
        channel, stamped = self._channels[topic]
        stamp = header_stamp_ns(data) if stamped else None
        if stamp is None or stamp < 0:
            stamp = t_ns
        try:
            self._writer.write(channel, data, t_ns, stamp)
        except OSError as exc:
            self._cannot_write(exc)

    @property
    def subscribed(self) -> list[str]:
        """Topics being recorded."""
        return sorted(self._subs)

    def _report(self) -> Report:
        """Counts and topics; ERROR once the file cannot be written."""
        values = {
            "messages": self._writer.message_count,  # in the file (after an error: kept)
            "dropped": self._writer.dropped,
            "topics": ",".join(self.subscribed),
            "pending": ",".join(self._pending),
            "bytes": self._writer.bytes_written,
        }
        if self._write_error:
            return Report(ERROR, self.failure_text(), values)
        return Report(OK, "recording", values)

    def _flush(self) -> None:
        try:
            self._writer.flush()
        except OSError as exc:
            self._cannot_write(exc)

    def _cannot_write(self, exc: OSError) -> None:
        """A full or vanished disk: the recording has ended (the writer closed the file)."""
        if not self._write_error:
            self._write_error = exc.strerror or str(exc)
            self.get_logger().error(self.failure_text())
            self.publish_status()

    def publish_status(self) -> None:
        """Publish the diagnostics status now (besides the periodic ones)."""
        self._diagnostics.publish()

    @property
    def failed(self) -> bool:
        """Whether a write error has ended the recording."""
        return bool(self._write_error)

    def failure_text(self) -> str:
        """What the write error did, in one line (empty while recording)."""
        if not self._write_error:
            return ""
        w = self._writer
        return (
            f"cannot write {w.path}: {self._write_error}; the file ends at its last complete "
            f"chunk ({w.message_count} messages, {w.bytes_written} bytes); "
            f"{w.dropped} messages dropped"
        )

    def finish(self) -> None:
        """Write the summary and the rosbag2 metadata; idempotent (a no-op after an error)."""
        try:
            self._writer.finish()
        except OSError as exc:
            self._cannot_write(exc)


def spin_recorder(node: RecorderNode, executor: Executor, stop: threading.Event) -> None:
    """Record until a signal, then finish the file; raise RecorderWriteError if writing failed.

    After a write error the node stays up for a short grace, so that its ERROR status (with
    the final ``dropped`` count) reaches the subscribers of ``/diagnostics``.
    """
    while not stop.is_set() and not node.failed:
        executor.spin_once(timeout_sec=0.1)
    node.finish()  # here, not after spinning: an error of the summary is reported too
    if node.failed:
        end = time.monotonic() + _FAILURE_GRACE_S
        while (left := end - time.monotonic()) > 0 and not stop.is_set():
            executor.spin_once(timeout_sec=min(left, 0.1))
        node.publish_status()
        raise RecorderWriteError(node.failure_text())


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run ncs_testbed recorder``; returns the exit code."""
    failures = (
        startup_failure(RecordingError, OSError, json.JSONDecodeError),
        Failure((RecorderWriteError,), 1),
    )
    return run_node(
        "recorder",
        RecorderNode,
        args,
        failures=failures,
        spin=spin_recorder,
        finish=RecorderNode.finish,
    )
