"""Command watchdog of the simulated motor: detect that voltage commands stopped.

The node feeds the watchdog with every valid command and checks it at every
event (sample).  When no command has arrived for longer than the timeout it
puts the motor in its safe state (zero voltage,
:meth:`~dc_motor_sim.simulator.MotorSimulator.safe_state`); the next command
restores control.

Semantics (decided here, relied on by the node):

- Time is integer nanoseconds in the node's clock (wall or sim time).
- The watchdog runs from :meth:`CommandWatchdog.start` (the node calls it when
  the motor starts), not from the first command: a controller that never
  appears also drives the motor to the safe state, one timeout after the start.
  A :meth:`~CommandWatchdog.feed` before any ``start`` starts it too.
- It expires when ``t − t_last > timeout`` (strictly: a command exactly one
  timeout after the previous one is on time), where ``t_last`` is the last feed
  or the start.
- :meth:`~CommandWatchdog.check` is edge-triggered: it returns True once per
  loss of commands, and :attr:`~CommandWatchdog.expiry_count` counts those
  losses.  :attr:`~CommandWatchdog.expired` is the level.  A feed clears the
  level and re-arms.
- A timeout of 0 or ``inf`` disables the watchdog: it never expires, and
  disabling it clears the level.  Re-enabling measures from the last feed or
  start, so a controller that stayed silent meanwhile expires at the next check.
"""

from __future__ import annotations

import math
import operator
from numbers import Real

from .model import MotorParameterError

__all__ = ["CommandWatchdog"]


def _timeout_to_ns(timeout_s: object) -> int:
    """Validate a timeout (s) and return it in ns, 0 meaning disabled."""
    label = "timeout_s (command watchdog timeout, s)"
    if isinstance(timeout_s, bool) or not isinstance(timeout_s, Real):
        raise MotorParameterError(
            f"{label} must be a real number, got {timeout_s!r} of type {type(timeout_s).__name__}"
        )
    value = float(timeout_s)
    if math.isnan(value) or value < 0.0:
        raise MotorParameterError(f"{label} must be >= 0 (0 or inf disables), got {value!r}")
    if value == 0.0 or math.isinf(value):
        return 0
    # A positive timeout below 0.5 ns must not round to 0 (which would mean disabled).
    return max(1, round(value * 1e9))


def _as_ns(t_ns: object) -> int:
    """Return ``t_ns`` as an int, refusing floats and bools (times are integer ns)."""
    if type(t_ns) is int:
        return t_ns
    if isinstance(t_ns, bool):
        raise TypeError(f"t_ns must be an integer number of ns, got {t_ns!r}")
    try:
        return operator.index(t_ns)  # numpy integers are fine
    except TypeError:
        raise TypeError(
            f"t_ns must be an integer number of ns, got {t_ns!r} of type {type(t_ns).__name__}"
        ) from None


class CommandWatchdog:
    """Edge-triggered timeout on the arrival of voltage commands.

    Parameters
    ----------
    timeout_s : float
        Longest allowed silence between commands, s; finite > 0, or 0 / ``inf``
        to disable.
    start_ns : int or None, optional
        If given, :meth:`start` the watchdog at this time (ns).

    Raises
    ------
    MotorParameterError
        If ``timeout_s`` is negative, NaN or not a real number (the message
        names ``timeout_s``).
    """

    def __init__(self, timeout_s: float, *, start_ns: int | None = None) -> None:
        self._timeout_ns = _timeout_to_ns(timeout_s)
        self._ref_ns: int | None = None  # last feed or start; None: not running
        self._expired = False
        self._expiry_count = 0
        self._feed_count = 0
        if start_ns is not None:
            self.start(start_ns)

    # ------------------------------------------------------------------ inputs

    def start(self, t_ns: int) -> None:
        """Start (or restart) timing at ``t_ns`` as if a command had arrived then.

        Clears the expired level; the expiry count is kept.
        """
        self._ref_ns = _as_ns(t_ns)
        self._expired = False

    def feed(self, t_ns: int) -> None:
        """Record a command arriving at ``t_ns`` (ns): re-arm and clear the expired level."""
        self._ref_ns = _as_ns(t_ns)
        self._expired = False
        self._feed_count += 1

    def check(self, t_ns: int) -> bool:
        """Update the state at ``t_ns`` (ns); True only at the moment of expiry.

        Returns
        -------
        bool
            True if commands have just been lost (the first check after more
            than one timeout of silence); False otherwise, including while the
            loss persists, when disabled and before the watchdog is started.
        """
        ref = self._ref_ns
        if ref is None or self._expired or not self._timeout_ns:
            return False
        if _as_ns(t_ns) - ref > self._timeout_ns:
            self._expired = True
            self._expiry_count += 1
            return True
        return False

    def set_timeout(self, timeout_s: float) -> None:
        """Change the timeout (s); 0 or ``inf`` disables (and clears the expired level).

        Raises
        ------
        MotorParameterError
            If ``timeout_s`` is negative, NaN or not a real number.
        """
        self._timeout_ns = _timeout_to_ns(timeout_s)
        if not self._timeout_ns:
            self._expired = False

    # ------------------------------------------------------------------ state

    @property
    def timeout_s(self) -> float:
        """Timeout, s (``inf`` when disabled)."""
        return self._timeout_ns * 1e-9 if self._timeout_ns else math.inf

    @property
    def timeout_ns(self) -> int:
        """Timeout, ns (0 when disabled)."""
        return self._timeout_ns

    @property
    def enabled(self) -> bool:
        """Whether a finite positive timeout is set."""
        return self._timeout_ns > 0

    @property
    def running(self) -> bool:
        """Whether the watchdog has been started (or fed)."""
        return self._ref_ns is not None

    @property
    def last_feed_ns(self) -> int | None:
        """Time of the last feed or start, ns (None before either)."""
        return self._ref_ns

    @property
    def deadline_ns(self) -> int | None:
        """Last instant (ns) at which a command is still on time (None: disabled or stopped)."""
        if self._ref_ns is None or not self._timeout_ns:
            return None
        return self._ref_ns + self._timeout_ns

    @property
    def expired(self) -> bool:
        """Level: commands are currently lost (set at expiry, cleared by a feed)."""
        return self._expired

    @property
    def expiry_count(self) -> int:
        """Number of expiries so far (each loss of commands counts once)."""
        return self._expiry_count

    @property
    def feed_count(self) -> int:
        """Number of commands fed so far."""
        return self._feed_count
