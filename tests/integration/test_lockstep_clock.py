"""Lockstep's ``/clock`` as a ROS user reads it: the simulated time, never ahead of the loop.

An observer node joins a real lockstep run as a protocol reader of the four loop topics (a
``lockstep_observers`` entry, as a plotting tool would), subscribes to ``/clock``, and logs
both in arrival order. Every loop message it receives must have been *sent* at a simulated time
no earlier than the latest ``/clock`` it had received before it: the owner publishes C only once
every participant, the observer included, has received every message sent before C
(:mod:`ncs_lockstep.owner`), so the order holds by construction, whatever the load. The send
times come from the recording (the exact send time of every lockstep message): ``motor/state``
is sent at its header stamp; a relayed message's stamp is its origin, so its send time is the
recorded log time of the message with that stamp.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ncs_lockstep.participant import LOCKSTEP_QOS, LockstepParticipant
from ncs_testbed.recording.arrays import load
from ncs_testbed.ros.lockstep_run import run_lockstep
from ncs_testbed.ros.session import dds_environ
from ncs_testbed.spec import LoopSpec, RelaySpec

pytestmark = pytest.mark.integration

LOOP = ("/motor/state", "/controller/measurement", "/controller/command", "/motor/command")
EXE = str(Path(sys.executable).parent / "ncs-testbed")


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Observer:
    """A protocol reader in its own context: logs /clock and loop messages in arrival order."""

    NAME = "observer"

    def __init__(self, env: dict[str, str]) -> None:
        self.events: list[tuple[str, int]] = []  # ("/clock", t) or (topic, header stamp), ns
        self.context = Context()
        with dds_environ(env):
            rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
            self.node = Node(self.NAME, context=self.context, enable_rosout=False)
        self.party = LockstepParticipant(
            self.node,
            inputs=list(LOOP),
            outputs=[],
            deliver=lambda _topic, _msg, _t: None,
            advance=lambda safe_ns, _grant_ns: safe_ns,  # it only reads
        )
        self.node.create_subscription(
            Clock, "/clock", lambda m: self.events.append(("/clock", _ns(m.clock))), LOCKSTEP_QOS
        )
        for topic in LOOP:
            self.node.create_subscription(
                JointState, topic, lambda m, t=topic: self._on_loop(t, m), LOCKSTEP_QOS
            )
        # EventsExecutor: callbacks run in arrival order (the property is about that order).
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on_loop(self, topic: str, msg: JointState) -> None:
        self.events.append((topic, _ns(msg.header.stamp)))
        self.party.receive(self.party.input_topics[LOOP.index(topic)], msg)

    def _spin(self) -> None:
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(10)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _child_env(pid: int) -> dict[str, str]:
    raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(item.decode().split("=", 1) for item in raw if b"=" in item)


def test_no_loop_message_was_sent_before_the_latest_clock(tmp_path):
    spec = LoopSpec(
        time_mode="lockstep",
        duration=3.0,
        # Not multiples of the 1 ms sample period, so that relayed send times fall between the
        # motor's sample instants; no loss, so that every stamp is relayed once.
        feedback=RelaySpec(delay=0.0101),
        feedforward=RelaySpec(delay=0.0203),
        record=str(tmp_path / "run.mcap"),
        lockstep_observers=(Observer.NAME,),
    )
    observers: list[Observer] = []
    # The observer joins the run's domain once its processes exist (the owner waits for it,
    # which waits for the loop's own discovery).
    run = None
    try:
        run = run_lockstep(
            spec,
            tmp_path,
            on_started=lambda g: observers.append(Observer(_child_env(g.children[0].popen.pid))),
        )
    finally:
        for o in observers:
            o.close()
    (observer,) = observers
    rec = load(run.mcap, LOOP)
    send = {
        topic: {int(s): int(t) for s, t in zip(d.stamp_ns, d.log_time_ns, strict=True)}
        for topic, d in rec.topics.items()
    }
    for topic, d in rec.topics.items():
        assert len(send[topic]) == len(d), f"{topic}: stamps not unique, pairing impossible"
    latest = 0
    checked = dict.fromkeys(LOOP, 0)
    clocks = []
    for topic, value in observer.events:
        if topic == "/clock":
            assert value >= latest, "/clock went backwards"
            latest = value
            clocks.append(value)
            continue
        sent = send[topic][value] if topic != "/motor/state" else value
        assert sent >= latest, f"{topic} sent at {sent} ns received after /clock {latest} ns"
        checked[topic] += 1
    # The property was checked over the whole run: the owner starts only once every reader is
    # matched, so the observer saw every loop message, and /clock moved through the whole run,
    # ending at the duration.
    for topic in LOOP:
        assert checked[topic] == len(rec.topics[topic]), (topic, checked[topic])
    assert clocks[0] == 0
    assert clocks[-1] == 3_000_000_000
    # Throttled (at most 100 /s of the owner's wall time, plus start and end) but advancing.
    assert 10 <= len(clocks) <= 100 * run.report["wall_time_s"] + 3
    assert run.report["clock_messages"] == len(clocks)  # a reliable reader misses none


def test_lockstep_under_a_namespace_end_to_end(tmp_path):
    path = tmp_path / "X.mcap"
    done = subprocess.run(
        [EXE, "run", "--time-mode", "lockstep", "--namespace", "testns", "--duration", "1",
         "--record", str(path), "--out", str(tmp_path / "run"), "--json"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rec = load(path)
    for topic in LOOP:
        # 1 s at 1 kHz, both ends included: 1001 samples, each relayed at zero delay.
        assert len(rec.topics[f"/testns{topic}"]) == 1001, topic
        assert topic not in rec.topics
    assert "/clock" in rec.topics
    # Every node reports on the absolute /diagnostics, whatever its namespace.
    assert "/diagnostics" in rec.topics
    assert "/testns/diagnostics" not in rec.topics
    assert not any(t.startswith("/testns/_lockstep") or "/_lockstep" in t for t in rec.topics)
    # The summary reads each relay's counters from that absolute topic.
    nodes = json.loads(done.stdout)["nodes"]
    assert nodes["feedback"]["lost"] == 0
    assert nodes["feedforward"]["dropped_stale"] == 0


def test_wall_mode_under_a_namespace(tmp_path):
    done = subprocess.run(
        # Normal scheduling: SCHED_FIFO nodes (the default as root) starve the launcher's own
        # monitor on a loaded machine, and this test is about names, not timing.
        [EXE, "run", "--namespace", "testns", "--duration", "1", "--delay-feedforward", "0.01",
         "--realtime-priority", "0", "--out", str(tmp_path / "run"), "--json"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr

    summary = json.loads(done.stdout)
    assert summary["samples"] > 500  # about 1000 at 1 kHz; the monitor saw the namespaced loop
    # The monitor keys diagnostics relative to the namespace, so the summary found the relay's.
    assert summary["nodes"]["feedforward"], summary["nodes"]
