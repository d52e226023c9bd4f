"""The event that ends a node's spin, and wakes the executor waiting in it when it is set.

A node spins in ``spin_once`` steps with a timeout, and checks its stop event between them. Set
from another thread (a signal handler, the serve protocol's reader), the event alone is seen
only when the step's timeout runs out: up to the whole timeout later, for an idle node. A
:class:`Stop` also calls the wakers registered on it (a task posted to the executor), so
that the executor returns at once. :func:`on_first_signal` makes the signal handler that sets
it (or ends anything else) safe against a second signal.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

__all__ = ["Stop", "on_first_signal"]


class Stop(threading.Event):
    """A :class:`threading.Event` that calls its wakers when it is set."""

    def __init__(self) -> None:
        super().__init__()
        self._lock = threading.Lock()
        self._wakers: list[Callable[[], None]] = []

    def set(self) -> None:
        """Set the event, then call every registered waker (under a lock: see add_waker)."""
        super().set()
        with self._lock:
            for wake in self._wakers:
                wake()

    def add_waker(self, wake: Callable[[], None]) -> Callable[[], None]:
        """Register ``wake``; returns the function that unregisters it.

        Once the returned function has returned, ``wake`` is not running and is never called
        again, so what it wakes may then be destroyed.
        """
        with self._lock:
            self._wakers.append(wake)

        def remove() -> None:
            with self._lock:
                if wake in self._wakers:
                    self._wakers.remove(wake)

        return remove


def on_first_signal(action: Callable[[], None]) -> Callable[..., None]:
    """A signal handler that calls ``action`` on the first signal only.

    Python runs a signal handler in the main thread between two bytecodes, so a second signal
    (a second Ctrl-C, or SIGTERM on the heels of SIGINT) can interrupt the first one's action
    while it holds a lock that is not re-entrant (the lock of :meth:`threading.Event.set`, of a
    :class:`Stop`, of a queue). The second call would then wait for the first, which cannot go
    on: the process hangs. The first signal already stops everything; later ones add nothing.
    """
    fired = False

    def handler(*_: object) -> None:
        nonlocal fired
        if fired:
            return
        fired = True
        action()

    return handler
