"""One runner for a node process: signals, spinning, exit codes and shutdown.

``run_node`` does for every node executable what a Jazzy ``main()`` does, with three choices
made once for all of them:

- SIGINT and SIGTERM only set a stop flag (``signal_handler_options=NO``): rclpy's own handler
  would invalidate the context while a callback may still be publishing, and the node would
  exit with an error instead of 0;
- the node is spun by an :class:`rclpy.experimental.EventsExecutor` in a ``spin_once`` loop
  (several times the message rate of the default executor; its ``spin()`` never returns on
  shutdown), or by a spin function of the node's own;
- started with ``NCS_NODE_SERVE=1`` (a launcher that reuses its processes), it serves one run
  after another, each a freshly constructed node (:mod:`ncs_nodekit.serve`);
- an expected failure is one clear line ``<name>: <label>: <reason>`` on stderr and its exit
  code, never a traceback: 2 for a bad start-up parameter (:func:`startup_failure`), 1 for a
  lockstep failure (:data:`LOCKSTEP_FAILURE`).

Exit codes: 0 when stopped by a signal or finished, the spin function's return value where it
gives one (the time owner's 130 when stopped before the run ended), and a failure's code.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ncs_lockstep.streams import LockstepError
from ncs_nodekit.inputs import destroy_inputs
from ncs_nodekit.serve import serve_node, serving
from ncs_nodekit.stop import Stop, on_first_signal

__all__ = [
    "LOCKSTEP_FAILURE",
    "Failure",
    "SpinFunction",
    "run_node",
    "spin_until_stopped",
    "startup_failure",
]

N = TypeVar("N", bound=Node)
SpinFunction = Callable[[N, Executor, threading.Event], "int | None"]
"""``spin(node, executor, stop)``: spin until ``stop`` is set; may return the exit code."""


@dataclass(frozen=True)
class Failure:
    """Exceptions that end a node with one line on stderr and an exit code.

    Parameters
    ----------
    errors : tuple of exception types
        What is caught.
    code : int
        The exit code.
    label : str
        The word after the node's name: ``<name>: <label>: <reason>``.
    """

    errors: tuple[type[BaseException], ...]
    code: int
    label: str = "error"


def startup_failure(*errors: type[BaseException]) -> Failure:
    """A bad start-up parameter: ``<name>: error: <reason>`` and exit code 2.

    ``errors`` are the node's own validation errors; rclpy's range and type checks of the
    declared parameters are always included.
    """
    return Failure((*errors, InvalidParameterValueException, InvalidParameterTypeException), 2)


LOCKSTEP_FAILURE = Failure((LockstepError,), 1, "lockstep error")
"""A lockstep protocol failure while running: ``<name>: lockstep error: <reason>``, code 1."""


def spin_until_stopped(
    node: Node, executor: Executor, stop: threading.Event, timeout_s: float = 0.1
) -> None:
    """Spin ``executor`` in ``spin_once`` steps of at most ``timeout_s`` s until ``stop``."""
    while not stop.is_set():
        executor.spin_once(timeout_sec=timeout_s)


def run_node(
    name: str,
    factory: Callable[..., N],
    args: list[str] | None = None,
    *,
    failures: Sequence[Failure] = (),
    spin: SpinFunction | None = None,
    finish: Callable[[N], None] | None = None,
    restore_signals: bool = False,
) -> int:
    """Run one node until a signal (or its spin function) ends it; returns the exit code.

    Parameters
    ----------
    name : str
        The executable's name, the first word of every error line.
    factory : callable
        Builds the node (after ``rclpy.init``) from keyword arguments of ``rclpy.node.Node``
        (none, or in serve mode the run's own ``cli_args``).
    args : list of str, optional
        Command-line arguments for ``rclpy.init`` (``--ros-args ...``).
    failures : sequence of Failure
        Expected failures, first match wins; anything else propagates with its traceback.
    spin : callable, optional
        ``spin(node, executor, stop)``; default :func:`spin_until_stopped`. Its return value,
        if not None, is the exit code.
    finish : callable, optional
        Called with the node before it is destroyed, also after a failure (the recorder
        finishes its file here).
    restore_signals : bool
        Put the previous SIGINT/SIGTERM handlers back at the end (when the process goes on,
        as the CLI does).
    """
    if serving():
        return serve_node(
            name,
            lambda run_args, stop: _run_once(
                name, factory, failures, spin, finish, stop,
                {"cli_args": run_args, "use_global_arguments": False},
            ),
        )  # fmt: skip
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = Stop()
    handler = on_first_signal(stop.set)
    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _run_once(name, factory, failures, spin, finish, stop, {})
    finally:
        rclpy.try_shutdown()
        if restore_signals:
            for s, handler in previous.items():
                signal.signal(s, handler)


def _nothing() -> None:
    pass


def _run_once(
    name: str,
    factory: Callable[..., N],
    failures: Sequence[Failure],
    spin: SpinFunction | None,
    finish: Callable[[N], None] | None,
    stop: Stop,
    node_kwargs: dict[str, Any],
) -> int:
    """Construct the node, spin it until it ends or ``stop`` is set, destroy it: the exit code."""
    caught = tuple(e for f in failures for e in f.errors)
    node = None
    executor = None
    unwake: Callable[[], None] = _nothing
    try:
        node = factory(**node_kwargs)
        executor = EventsExecutor()
        executor.add_node(node)
        # An idle node would see the stop only at the end of its spin step's timeout. A task
        # posted from another thread ends the executor's wait (its wake() does not).
        unwake = stop.add_waker(lambda: executor.create_task(_nothing))
        code = (spin or spin_until_stopped)(node, executor, stop)
        return 0 if code is None else int(code)
    except caught as exc:
        failure = next(f for f in failures if isinstance(exc, f.errors))
        print(f"{name}: {failure.label}: {exc}", file=sys.stderr)
        return failure.code
    finally:
        unwake()
        # The executor stops before the node's entities are destroyed, as rclpy's own helpers
        # do: destroyed first, they would be finalized inside its shutdown.
        if node is not None and finish is not None:
            finish(node)
        if executor is not None:
            if node is not None:
                executor.remove_node(node)
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            destroy_inputs(node)
            node.destroy_node()
