"""A wall run with ``cpu_affinity``: every node process, and every thread of it, is pinned."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ncs_testbed.spec import LoopSpec, usable_cpus

from .helpers import REALTIME, wait_for_loop

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(len(usable_cpus()) < 2, reason="the spread preset needs 2 CPUs"),
]


def _thread_cpus(pid: int) -> dict[str, set[int]]:
    """Thread id → its allowed CPUs, from /proc/PID/task/TID (executor and DDS threads too)."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        out[task.name] = os.sched_getaffinity(int(task.name))
    return out


def test_spread_pins_every_node_and_thread(loop_factory):
    # With SCHED_FIFO as well where permitted: the taskset and chrt prefixes must combine.
    loop = loop_factory(LoopSpec(cpu_affinity="spread", realtime_priority=REALTIME))
    wait_for_loop(loop.monitor, loop.group)
    usable = usable_cpus()
    expected = {n: set(c) for n, c in loop.spec.cpu_affinity_map().items()}
    assert expected["dc_motor_sim"] == {usable[-1]}
    for child in loop.group.children:
        pid = child.popen.pid
        # taskset and chrt exec the node in the same process: the pid is the node's by now.
        assert Path(f"/proc/{pid}/comm").read_text().strip() not in ("taskset", "chrt")
        threads = _thread_cpus(pid)
        assert len(threads) > 1, f"{child.name}: a running node has executor and DDS threads"
        for tid, cpus in threads.items():
            assert cpus == expected[child.name], f"{child.name} thread {tid}: {cpus}"
        if REALTIME:
            assert os.sched_getscheduler(pid) == os.SCHED_FIFO, child.name
    # Pinned, the loop still runs: commands keep reaching the motor.
    before = len(loop.monitor.traces["command"])
    loop.monitor.spin_for(1.0)
    assert len(loop.monitor.traces["command"]) > before
