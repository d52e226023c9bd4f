"""Serve mode: one node process that runs the same node again and again, a fresh node each run.

A lockstep experiment (an onset search, a sweep) runs the same loop many times with other
parameters. Starting its processes again for every run costs more than many runs do (imports,
a DDS participant, discovery), so a launcher may keep the processes up and hand each one its
next run instead (:mod:`ncs_testbed.ros.lockstep_loop`).

Why a fresh node per run and not a managed (lifecycle) node reset between runs: each node builds
all of its state from its parameters when it is constructed, so a node constructed again from
the next run's arguments is, bit for bit, the node a fresh process would construct; a
``cleanup`` transition would have to reset every field of every node by hand, and one field
forgotten would make a run depend on the one before it. What is kept across runs is what costs
the time: the process with its imports, its rclpy context, and its DDS participant, already
discovered by the others.

The participant lives as long as a node of the context does (rmw_fastrtps creates it with the
first node and deletes it with the last), so the process keeps a hidden node of its own, with
no endpoints but the graph's, for as long as it serves. Without it, every run would delete the
participant and make a new one: the other processes would discover it again at every start, and
deleting it can spin for good in Fast DDS 2.14 (``DomainParticipant::set_listener`` with its
default timeout, waiting for a discovery callback it keeps from finishing: eProsima/Fast-DDS
issue 6513), which the other processes' entities ending at the same moment make likely.

The protocol, one JSON object per line on the process's standard input (only when the
environment variable :data:`SERVE_ENV` is ``1``; ``ros2 run`` never sets it):

``{"run": K, "args": [...], "done": PATH}``
    Construct the node with ``args`` (``--ros-args ...``, the node's whole command line; the
    process's own arguments do not apply) and spin it. When it ends, write
    ``{"run": K, "code": C}`` to ``PATH`` (atomically: written, then renamed), after the node
    has been destroyed, so that none of its endpoints outlives the answer.
``{"end": K}``
    End run K as a signal would (a node that ends by itself, the time owner, needs none).

End of input (the launcher has gone) or SIGINT/SIGTERM ends the current run and the process.
SIGUSR1 writes every thread's stack to standard error (the node's log), so that a launcher can
show where a node that does not end its run is stuck before it replaces the process.
"""

from __future__ import annotations

import faulthandler
import json
import os
import queue
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ncs_nodekit.stop import Stop, on_first_signal

__all__ = ["SERVE_ENV", "serve_node", "serving"]

SERVE_ENV = "NCS_NODE_SERVE"
"""Environment variable that puts a node executable in serve mode (value ``1``)."""


def serving() -> bool:
    """Whether this process was started in serve mode."""
    return os.environ.get(SERVE_ENV) == "1"


def _write_done(path: Path, run: int, code: int) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"run": run, "code": code}))
    os.replace(tmp, path)


class _Commands:
    """The commands read from standard input by a thread of their own."""

    def __init__(self) -> None:
        self.runs: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self.current: tuple[int, Stop] | None = None
        self.closed = threading.Event()
        self._lock = threading.Lock()
        threading.Thread(target=self._read, name="serve-stdin", daemon=True).start()

    def _read(self) -> None:
        for line in sys.stdin:
            try:
                cmd = json.loads(line)
            except json.JSONDecodeError:
                print(
                    f"serve: ignored a line that is not JSON: {line.strip()[:80]}", file=sys.stderr
                )
                continue
            if "end" in cmd:
                self.end(int(cmd["end"]))
            elif "run" in cmd:
                self.runs.put(cmd)
        self.close()

    def begin(self, run: int) -> Stop:
        stop = Stop()
        with self._lock:
            self.current = (run, stop)
            if self.closed.is_set():
                stop.set()
        return stop

    def end(self, run: int) -> None:
        with self._lock:
            if self.current is not None and self.current[0] == run:
                self.current[1].set()

    def close(self) -> None:
        with self._lock:
            self.closed.set()
            if self.current is not None:
                self.current[1].set()
        self.runs.put(None)


def serve_node(
    name: str,
    one_run: Callable[[list[str], Stop], int],
    init_args: Sequence[str] = (),
) -> int:
    """Serve runs until the end of input or a signal; returns the process's exit code (0).

    Parameters
    ----------
    name : str
        The executable's name (for messages).
    one_run : callable (args, stop) -> int
        Constructs the node from ``args``, spins it until it ends or ``stop`` is set, destroys
        it, and returns the run's exit code (what the process would have exited with).
    init_args : sequence of str
        Arguments for ``rclpy.init`` (none of them ROS arguments: each run has its own).
    """
    import rclpy  # here: the launcher imports this module for SERVE_ENV, and it has no rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=[name, *init_args], signal_handler_options=SignalHandlerOptions.NO)
    participant = _keep_participant()
    commands = _Commands()
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    handler = on_first_signal(commands.close)
    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        while not commands.closed.is_set():
            cmd = commands.runs.get()
            if cmd is None:
                break
            run = int(cmd["run"])
            stop = commands.begin(run)
            code = one_run([str(a) for a in cmd["args"]], stop)
            _write_done(Path(cmd["done"]), run, code)
        return 0
    finally:
        participant.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)


def _keep_participant() -> Any:
    """A hidden node (its name starts with ``_``) that holds the process's DDS participant."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    return Node(
        f"_serve_{os.getpid()}",
        use_global_arguments=False,
        enable_rosout=False,
        start_parameter_services=False,
        parameter_overrides=[Parameter("start_type_description_service", value=False)],
    )
