"""A loop whose processes serve many lockstep runs: the same runs as fresh processes, and faults.

- The k-th run of a reused loop equals, bit for bit, the same run in freshly started processes
  (decoded recordings: values, stamps and log times of every loop topic), with jitter, loss,
  reordering and measurement noise on, for the motor loop and for the structure loop; the run
  before it had other parameters and other seeds, so a node that carried anything over from
  one run to the next would show here.
- A node killed with SIGKILL during a run is detected, the loop's processes are started again
  and the run is repeated, and the event is kept; a node that died between runs is replaced
  before the next run. Neither hangs, and the killed nodes map no Fast DDS shared memory.
- Each process keeps its DDS participant across its runs (a fresh node each run, in the same
  participant), so that no participant is deleted and discovered again between runs.
- A node that is stuck after its run ended (frozen with SIGSTOP) is replaced: after the run
  when the run is complete, and with the run repeated when the stuck one is the recorder;
  where it was stuck is written to its log.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from ncs_testbed.margins.structure.layout import Sensor
from ncs_testbed.recording.arrays import load
from ncs_testbed.ros import lockstep_loop
from ncs_testbed.ros.lockstep_loop import LockstepLoop, reusing_loops
from ncs_testbed.ros.lockstep_run import run_lockstep
from ncs_testbed.ros.session import dds_environ
from ncs_testbed.spec import RelaySpec
from ncs_testbed.structure_spec import StructureSpec

from .helpers import fast_dds_shm_mapped
from .test_lockstep import LOOP, jittery_spec
from .test_lockstep_clock import _child_env

pytestmark = pytest.mark.integration

STRUCTURE_LOOP = (
    "/structure/state",
    "/controller/channel_1",
    "/controller/channel_2",
    "/controller/command",
    "/structure/command",
)


def assert_same_recording(a, b, topics) -> None:
    for topic in topics:
        x, y = a.topics[topic], b.topics[topic]
        assert len(x) > 100, topic
        assert len(x) == len(y), topic
        np.testing.assert_array_equal(x.log_time_ns, y.log_time_ns, err_msg=topic)
        np.testing.assert_array_equal(x.stamp_ns, y.stamp_ns, err_msg=topic)
        assert set(x.fields) == set(y.fields), topic
        for name in x.fields:
            np.testing.assert_array_equal(x.fields[name], y.fields[name], err_msg=topic)


def other_motor_run(record: str):
    """Other gains, delays and seeds than :func:`jittery_spec`: a run to carry nothing over."""
    spec = jittery_spec(record)
    return replace(
        spec,
        kp=0.5,
        seed=11,
        feedback=replace(spec.feedback, delay_low=0.002, seed=5),
        feedforward=replace(spec.feedforward, delay=0.012, seed=6),
    )


# What the loop says of a node it replaced because it hung in rclpy after its run.
STUCK = "did not end run"


def reused(tmp_path, attempt):
    """``attempt(folder)`` → (result, loop events); made once more if a node got stuck.

    A node that hangs after its run is replaced by the loop, by design, and the runs after it
    are then not runs of a reused loop: such an attempt says nothing about reuse, so it is made
    again, once. (The one hang seen, in the deletion of a DDS participant, no longer happens
    between runs: test_each_process_keeps_its_participant_across_runs.) Any other event (a
    node that died) fails at once, and so does a stuck node in the second attempt.
    """
    result, events = attempt(tmp_path / "attempt1")
    if events and all(STUCK in e for e in events):
        print(f"first attempt had a stuck node, made again: {events}")
        result, events = attempt(tmp_path / "attempt2")
    assert events == []
    return result


def test_the_kth_run_of_a_reused_motor_loop_equals_a_fresh_run(tmp_path):
    def attempt(folder):
        loop = LockstepLoop(folder / "loop")
        try:
            first = loop.run(other_motor_run(str(folder / "r1" / "run.mcap")), folder / "r1")
            pids = [c.popen.pid for c in loop._group.children]
            second = loop.run(jittery_spec(str(folder / "r2" / "run.mcap")), folder / "r2")
            third = loop.run(jittery_spec(str(folder / "r3" / "run.mcap")), folder / "r3")
            if not loop.events:
                assert [c.popen.pid for c in loop._group.children] == pids
                assert (loop.starts, loop.runs) == (1, 3)
            return (first, second, third), list(loop.events)
        finally:
            loop.close()

    first, second, third = reused(tmp_path, attempt)
    fresh = run_lockstep(jittery_spec(str(tmp_path / "f" / "run.mcap")), tmp_path / "f")
    for r in (first, second, third, fresh):
        assert r.report["sim_time_s"] == pytest.approx(2.0)
        assert set(r.exit_codes.values()) == {0}
    want = load(fresh.mcap, LOOP)
    assert_same_recording(load(second.mcap, LOOP), want, LOOP)
    assert_same_recording(load(third.mcap, LOOP), want, LOOP)
    # The first run differs (other gains and seeds), so the comparison can fail.
    other = load(first.mcap, LOOP).topics["/motor/state"]
    assert len(other) != len(want.topics["/motor/state"]) or not np.array_equal(
        other.fields["velocity"], want.topics["/motor/state"].fields["velocity"]
    )


def structure_spec(record: str, *, mu: float = 20.0, seed: int = 3) -> StructureSpec:
    """Two channels with jitter, reordering and loss; the command path with loss."""
    return StructureSpec(
        actuator=4,
        sensors=(Sensor(4, 1.0, 0.018), Sensor(2, 0.5, 0.007)),
        mu=mu,
        k1=1.0,
        initial_velocity=(0.0, 0.0, 0.0, 0.0, 0.1),
        time_mode="lockstep",
        duration=1.0,
        record=record,
        channel=RelaySpec(
            delay_model="uniform",
            delay_low=0.0,
            delay_high=0.004,
            order="reorder",
            loss_model="bernoulli",
            loss_p=0.1,
        ),
        feedforward=RelaySpec(loss_model="bernoulli", loss_p=0.05, seed=seed + 1),
        seed=seed,
    )


def test_the_kth_run_of_a_reused_structure_loop_equals_a_fresh_run(tmp_path):
    def attempt(folder):
        with reusing_loops(folder / "loops") as pool:
            run_lockstep(structure_spec(str(folder / "r1.mcap"), mu=10.0, seed=8), folder / "r1")
            second = run_lockstep(structure_spec(str(folder / "r2.mcap")), folder / "r2")
            if not pool.events:
                assert pool.starts == 1
            return second, list(pool.events)

    second = reused(tmp_path, attempt)
    fresh = run_lockstep(structure_spec(str(tmp_path / "f.mcap")), tmp_path / "f")
    assert_same_recording(
        load(second.mcap, STRUCTURE_LOOP), load(fresh.mcap, STRUCTURE_LOOP), STRUCTURE_LOOP
    )


def test_a_node_killed_during_a_run_restarts_the_loop_and_the_run_is_repeated(tmp_path):
    loop = LockstepLoop(tmp_path / "loop")
    mapped: set[str] = set()
    killed = threading.Event()

    def kill_during_second_run() -> None:
        log = tmp_path / "loop" / "start1" / "logs" / "lockstep_clock.log"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if log.is_file() and log.read_text().count("lockstep started") >= 2:
                break
            time.sleep(0.05)
        time.sleep(0.3)
        mapped.update(fast_dds_shm_mapped(c.popen.pid for c in loop._group.children))
        loop._group.kill("feedback")
        killed.set()

    spec = jittery_spec
    try:
        loop.run(spec(str(tmp_path / "r1" / "run.mcap")), tmp_path / "r1")
        threading.Thread(target=kill_during_second_run, daemon=True).start()
        t0 = time.monotonic()
        second = loop.run(
            replace(spec(str(tmp_path / "r2" / "run.mcap")), duration=20.0), tmp_path / "r2"
        )
        assert killed.is_set()
        assert time.monotonic() - t0 < 240  # the kill is noticed and the run repeated, no hang
        assert second.report["sim_time_s"] == pytest.approx(20.0)
        assert loop.starts == 2
        assert len(loop.events) == 1
        assert "node feedback died during run 2 (exit code -9)" in loop.events[0]
        assert "repeated" in loop.events[0]
        # A node that dies between runs is replaced before the next one.
        loop._group.kill("pi_controller")
        third = loop.run(spec(str(tmp_path / "r3" / "run.mcap")), tmp_path / "r3")
        assert third.report["sim_time_s"] == pytest.approx(2.0)
        assert loop.starts == 3
        assert "node pi_controller had exited (code -9) before the run" in loop.events[1]
    finally:
        loop.close()
    assert not mapped, f"the loop's nodes map Fast DDS shared memory: {sorted(mapped)}"


def test_each_process_keeps_its_participant_across_runs(tmp_path):
    # A publisher's GID is its participant's GUID prefix (12 bytes) and its own entity id: the
    # motor's /motor/state publisher is a new one each run, in the same participant.
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    loop = LockstepLoop(tmp_path / "loop")
    seen: dict[int, set[bytes]] = {}
    run_number = [0]
    done = threading.Event()
    context = Context()
    try:
        loop.run(jittery_spec(str(tmp_path / "r1.mcap")), tmp_path / "r1")
        assert loop.events == []
        with dds_environ(_child_env(loop._group.children[0].popen.pid)):
            rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
            observer = Node("gid_observer", context=context, enable_rosout=False)

        def watch() -> None:
            while not done.is_set():
                for info in observer.get_publishers_info_by_topic("/motor/state"):
                    if info.node_name == "dc_motor_sim":
                        seen.setdefault(run_number[0], set()).add(bytes(info.endpoint_gid))
                time.sleep(0.01)

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        for k in (2, 3):
            run_number[0] = k
            loop.run(jittery_spec(str(tmp_path / f"r{k}.mcap")), tmp_path / f"r{k}")
            time.sleep(0.2)  # the graph update of the run's end reaches the observer
        done.set()
        watcher.join(5)
        assert loop.events == []
        assert loop.starts == 1
    finally:
        done.set()
        loop.close()
        rclpy.try_shutdown(context=context)
    # The gid seen in a run may linger briefly into the next one's number: the runs' sets
    # together hold exactly two publishers, one participant.
    gids = seen.get(2, set()) | seen.get(3, set())
    assert seen.get(2), seen
    assert seen.get(3), seen
    assert len(gids) == 2, f"one /motor/state publisher per run expected: {sorted(gids)}"
    assert len({g[:12] for g in gids}) == 1, "the motor's participant changed between runs"


@pytest.mark.parametrize("node", ["pi_controller", "recorder"])
def test_a_node_stuck_after_its_run_is_replaced(tmp_path, monkeypatch, node):
    # The launcher looks at the run every 0.3 s here, so that the node is frozen (SIGSTOP)
    # after the time owner has ended the run and before the node is told to end it; it is
    # given 3 s to end, instead of 8. A stuck loop node leaves a complete run behind (kept;
    # the processes are replaced after it); a stuck recorder may not have closed its file
    # (the run is repeated in new processes).
    monkeypatch.setattr(lockstep_loop, "_POLL_S", 0.3)
    monkeypatch.setattr(lockstep_loop, "_END_GRACE_S", 3.0)
    loop = LockstepLoop(tmp_path / "loop")
    frozen = threading.Event()

    def freeze_when_the_run_ends() -> None:
        owner_done = tmp_path / "r1" / "serve" / "lockstep_clock.json"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not owner_done.is_file():
            time.sleep(0.001)
        child = next(c for c in loop._group.children if c.name == node)
        os.kill(child.popen.pid, signal.SIGSTOP)
        frozen.set()

    try:
        threading.Thread(target=freeze_when_the_run_ends, daemon=True).start()
        run = loop.run(jittery_spec(str(tmp_path / "r1" / "run.mcap")), tmp_path / "r1")
        assert frozen.is_set()
        assert run.report["sim_time_s"] == pytest.approx(2.0)
        assert len(load(run.mcap, LOOP).topics["/motor/state"]) == 2001
        assert len(loop.events) == 1
        assert f"node {node} did not end run 1 within 3 s" in loop.events[0]
        if node == "recorder":
            assert "repeated" in loop.events[0]
            assert set(run.exit_codes.values()) == {0}
            assert loop.starts == 2
        else:
            assert "the run was complete" in loop.events[0]
            assert run.exit_codes.get(node) is None
            assert loop.starts == 1
            assert loop._group is None  # replaced before the next run
            again = loop.run(jittery_spec(str(tmp_path / "r2" / "run.mcap")), tmp_path / "r2")
            assert again.report["sim_time_s"] == pytest.approx(2.0)
            assert loop.starts == 2
        # Where it was stuck is in its log (faulthandler's dump of every thread).
        log = tmp_path / "loop" / "start1" / "logs" / f"{node}.log"
        assert "most recent call first" in log.read_text()
    finally:
        loop.close()


def test_a_loop_outlives_the_thread_that_started_it(tmp_path):
    # A sweep's points run on threads that end with their search; the loop they started
    # must go on serving the next point's runs (a thread-bound death signal would stop it).
    def attempt(folder):
        loop = LockstepLoop(folder / "loop")
        try:
            first = threading.Thread(
                target=loop.run, args=(jittery_spec(str(folder / "r1.mcap")), folder / "r1")
            )
            first.start()
            first.join()
            time.sleep(1.0)
            assert loop._group.failed() is None
            second = loop.run(jittery_spec(str(folder / "r2.mcap")), folder / "r2")
            assert second.report["sim_time_s"] == pytest.approx(2.0)
            if not loop.events:
                assert (loop.starts, loop.runs) == (1, 2)
            return None, list(loop.events)
        finally:
            loop.close()

    reused(tmp_path, attempt)
