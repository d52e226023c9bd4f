"""Tests of the command watchdog (dc_motor_sim.watchdog).

Times are integer ns, so every comparison is exact.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dc_motor_sim.model import MotorParameterError
from dc_motor_sim.watchdog import CommandWatchdog

MS = 1_000_000  # ns


def test_not_running_before_start_never_expires() -> None:
    wd = CommandWatchdog(0.1)
    assert not wd.running
    assert wd.check(10**12) is False
    assert wd.expiry_count == 0
    assert wd.deadline_ns is None


def test_runs_from_start_so_a_silent_controller_triggers_the_safe_state() -> None:
    wd = CommandWatchdog(0.1, start_ns=5 * MS)
    assert wd.running
    assert wd.deadline_ns == 105 * MS
    assert wd.check(105 * MS) is False  # exactly one timeout of silence: still on time
    assert wd.check(105 * MS + 1) is True
    assert wd.expired
    assert wd.expiry_count == 1


def test_expiry_is_edge_triggered_and_level_persists() -> None:
    wd = CommandWatchdog(0.01, start_ns=0)
    assert wd.check(11 * MS) is True
    # The loss persists: the level stays set but the edge is reported only once.
    assert [wd.check(t * MS) for t in range(12, 40)] == [False] * 28
    assert wd.expired
    assert wd.expiry_count == 1


def test_feed_rearms_and_each_loss_counts_once() -> None:
    wd = CommandWatchdog(0.01, start_ns=0)
    for t in range(0, 50, 5):  # commands every 5 ms: never expires
        wd.feed(t * MS)
        assert wd.check(t * MS + 4 * MS) is False
    assert wd.feed_count == 10
    assert wd.check(60 * MS) is True  # 15 ms after the last command (45 ms)
    wd.feed(61 * MS)
    assert not wd.expired  # the feed clears the level
    assert wd.check(71 * MS) is False
    assert wd.check(72 * MS) is True  # a second loss
    assert wd.expiry_count == 2


def test_feed_before_start_starts_it() -> None:
    wd = CommandWatchdog(0.01)
    wd.feed(3 * MS)
    assert wd.running
    assert wd.last_feed_ns == 3 * MS
    assert wd.check(14 * MS) is True


def test_restart_clears_level_but_keeps_count() -> None:
    wd = CommandWatchdog(0.01, start_ns=0)
    assert wd.check(20 * MS)
    wd.start(30 * MS)
    assert not wd.expired
    assert wd.expiry_count == 1
    assert wd.check(41 * MS) is True
    assert wd.expiry_count == 2


@pytest.mark.parametrize("disabled", [0.0, 0, math.inf])
def test_zero_or_inf_disables(disabled: float) -> None:
    wd = CommandWatchdog(disabled, start_ns=0)
    assert not wd.enabled
    assert wd.timeout_s == math.inf
    assert wd.timeout_ns == 0
    assert wd.check(10**15) is False
    assert wd.deadline_ns is None


def test_disabling_clears_level_and_reenabling_measures_from_last_feed() -> None:
    wd = CommandWatchdog(0.01, start_ns=0)
    assert wd.check(20 * MS)
    wd.set_timeout(0)
    assert not wd.expired
    assert wd.check(100 * MS) is False
    wd.set_timeout(0.05)  # the controller has been silent since t = 0
    assert wd.timeout_ns == 50 * MS
    assert wd.check(101 * MS) is True
    assert wd.expiry_count == 2


def test_set_timeout_changes_deadline() -> None:
    wd = CommandWatchdog(0.01, start_ns=0)
    wd.set_timeout(0.02)
    assert wd.check(15 * MS) is False
    assert wd.check(21 * MS) is True


def test_tiny_positive_timeout_is_not_disabled() -> None:
    wd = CommandWatchdog(1e-12, start_ns=0)
    assert wd.enabled
    assert wd.timeout_ns == 1
    assert wd.check(2) is True


def test_numpy_integer_times_are_accepted() -> None:
    wd = CommandWatchdog(0.01, start_ns=np.int64(0))
    assert wd.check(np.int64(11 * MS)) is True


@pytest.mark.parametrize("t", [1.5, "3", True, None])
def test_non_integer_times_are_refused(t: object) -> None:
    wd = CommandWatchdog(0.01)
    with pytest.raises(TypeError, match="t_ns"):
        wd.feed(t)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [-0.1, math.nan, -math.inf, "0.1", None, True])
def test_bad_timeout_names_it(bad: object) -> None:
    with pytest.raises(MotorParameterError, match="timeout_s"):
        CommandWatchdog(bad)  # type: ignore[arg-type]
    wd = CommandWatchdog(0.1)
    with pytest.raises(MotorParameterError, match="timeout_s"):
        wd.set_timeout(bad)  # type: ignore[arg-type]
    assert wd.timeout_ns == 100 * MS  # unchanged after a refused value
