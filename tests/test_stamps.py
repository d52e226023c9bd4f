"""The stamp rule every receiver applies (ncs_nodekit.stamps)."""

from __future__ import annotations

import pytest

from ncs_nodekit.stamps import FUTURE_TOLERANCE_NS, MAX_AGE_NS, StampCheck

START = 1_797_000_000 * 10**9  # a wall-clock start, ns
NOW = START + 5 * 10**9


@pytest.mark.parametrize(
    ("stamp", "expected"),
    [
        (NOW, None),
        (NOW - 47_000_000, None),  # a measurement delayed by 47 ms
        (NOW + FUTURE_TOLERANCE_NS, None),  # the edge of the skew allowance
        (NOW + FUTURE_TOLERANCE_NS + 1, "in the future"),
        (2_147_483_647 * 10**9, "in the future"),  # 2038
        (START - MAX_AGE_NS, None),
        (START - MAX_AGE_NS - 1, "before the run began"),
        (0, "before the run began"),
    ],
)
def test_wall_stamps(stamp, expected):
    assert StampCheck(START).problem(stamp, NOW) == expected


def test_lockstep_stamps_are_never_before_the_start():
    # Lockstep starts at 0: every stamp is >= 0, so only the future rule applies.
    check = StampCheck(0)
    assert check.problem(0, 0) is None
    assert check.problem(10**9 + FUTURE_TOLERANCE_NS + 1, 10**9) == "in the future"


def test_a_receiver_fed_recordings_checks_only_the_future():
    check = StampCheck(None)
    assert check.problem(0, NOW) is None  # a replayed lockstep recording starts at t = 0
    assert check.problem(NOW + FUTURE_TOLERANCE_NS + 1, NOW) == "in the future"
