"""Pairing a topic's messages with the send times its writer announces (pure Python).

In lockstep every message on a lockstep topic happens at an exact simulated time, which its
writer announces in its progress messages (:mod:`ncs_lockstep.protocol`), in publication order.
The data and the announcements travel on different topics, so either may arrive first; DDS keeps
each writer's order on each topic, so the i-th message received belongs to the i-th time
announced. :class:`InputStream` pairs them and says up to when the topic is complete.
"""

from __future__ import annotations

import operator
from collections import deque
from collections.abc import Iterable

__all__ = ["InputStream", "LockstepError", "merge_ready"]

_TIME_AND_INDEX = operator.itemgetter(0, 1)


class LockstepError(RuntimeError):
    """The lockstep protocol was broken (two writers on one topic, a count that disagrees)."""


class InputStream:
    """One lockstep input topic: its received messages, its writer's announced times.

    Parameters
    ----------
    topic : str
        Fully qualified topic name.
    """

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.writer: str | None = None
        self.promise_ns = 0  # nothing is known before the writer's first progress
        self._messages: deque[object] = deque()
        self._times: deque[int] = deque()
        self._announced = 0
        self._last_time = -(2**63)
        self.delivered = 0

    def add_message(self, message: object) -> bool:
        """A message as it arrived; returns whether it was already announced (is now paired)."""
        self._messages.append(message)
        return len(self._messages) <= len(self._times)

    def add_progress(self, writer: str, times: list[int], total: int, promise_ns: int) -> None:
        """The writer's announcement: new send times (ns), its running total and its promise.

        Raises
        ------
        LockstepError
            If a second writer announces on the topic, or the running total disagrees with the
            times announced so far (a progress message was lost).
        """
        if self.writer is None:
            self.writer = writer
        elif writer != self.writer:
            raise LockstepError(
                f"{self.topic} has two lockstep writers ({self.writer} and {writer}); "
                "lockstep needs exactly one per topic"
            )
        if total != self._announced + len(times):
            raise LockstepError(
                f"{self.topic}: {writer} announced {total} messages in total, "
                f"but {self._announced + len(times)} send times arrived"
            )
        last = self._times[-1] if self._times else self._last_time
        for t in times:
            if t < last:
                raise LockstepError(
                    f"{self.topic}: {writer} announced a send at {t} ns after one at {last} ns; "
                    "a lockstep writer sends in time order"
                )
            last = t
        if times:
            self._last_time = times[-1]
        self._announced += len(times)
        self._times.extend(times)
        if promise_ns > self.promise_ns:
            self.promise_ns = promise_ns

    @property
    def complete(self) -> bool:
        """Whether every announced message has arrived."""
        return len(self._messages) >= len(self._times)

    def safe_ns(self) -> int:
        """Every message of this topic earlier than this time (ns) is known and paired."""
        if len(self._messages) < len(self._times):
            return self._times[len(self._messages)]  # the first announced one still in transit
        return self.promise_ns

    def pop_before(self, bound_ns: int) -> list[tuple[int, object]]:
        """Take out the paired messages with a send time < ``bound_ns``, in order."""
        out = []
        times, messages = self._times, self._messages
        while times and messages and times[0] < bound_ns:
            out.append((times.popleft(), messages.popleft()))
        self.delivered += len(out)
        return out


def merge_ready(
    streams: Iterable[InputStream], bound_ns: int
) -> list[tuple[int, int, str, object]]:
    """All paired messages before ``bound_ns`` of several streams, in one deterministic order.

    Returns
    -------
    list of (time_ns, stream index, topic, message)
        Ordered by time, then by the stream's position in ``streams`` (ties between topics are
        broken the same way in every run).
    """
    out: list[tuple[int, int, str, object]] = []
    runs = 0
    for index, stream in enumerate(streams):
        ready = stream.pop_before(bound_ns)
        if ready:
            topic = stream.topic
            out += [(t, index, topic, m) for t, m in ready]
            runs += 1
    if runs > 1:
        # A stable sort of the concatenated runs (each already in time order, the runs in
        # stream order) is the merge by (time, stream index), with ties inside one stream in
        # arrival order; timsort merges presorted runs in C.
        out.sort(key=_TIME_AND_INDEX)
    return out
