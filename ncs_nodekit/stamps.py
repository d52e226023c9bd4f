"""Stamps a receiver can trust: not in the future, not from before the run (pure).

A stamp far in the future would otherwise poison a receiver for good: the controller drops
every measurement older than the last one it used, so one measurement stamped in 2038 would
make every later one "stale". A stamp long before the receiver started (0, say) makes the
command age absurd. Both are counted as invalid and the message is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FUTURE_TOLERANCE_NS", "MAX_AGE_NS", "StampCheck"]

FUTURE_TOLERANCE_NS = 500_000_000
"""How far ahead of the receiver's clock a stamp may be, ns. Sender and receiver read the same
host clock (or clocks kept within milliseconds of each other by NTP), and a stamp is the
instant a measurement was taken, so a genuine one is never ahead; 0.5 s leaves room for skew."""

MAX_AGE_NS = 3_600_000_000_000
"""How long before the receiver started a stamp may be, ns: no relay holds a message longer
than its largest delay, 3600 s (the relays' parameter range)."""


@dataclass(frozen=True)
class StampCheck:
    """The stamp rule of one receiver.

    Parameters
    ----------
    start_ns : int or None
        When the receiver started, in its own clock, ns (0 in lockstep); None for a receiver
        that may be fed a recording, whose stamps are from the recording's own time (the
        controller, under ``replay --check-controller`` or ``ros2 bag play``): it then checks
        only that stamps are not in the future.
    """

    start_ns: int | None

    def problem(self, stamp_ns: int, now_ns: int) -> str | None:
        """Why a stamp (ns) received at ``now_ns`` (ns) is not trusted, or None if it is."""
        if stamp_ns > now_ns + FUTURE_TOLERANCE_NS:
            return "in the future"
        if self.start_ns is not None and stamp_ns < self.start_ns - MAX_AGE_NS:
            return "before the run began"
        return None
