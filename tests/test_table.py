"""The 150-entry Table of document 000 recomputed (tolerance: one unit of the fifth decimal)."""

import itertools

import pytest

from ncs_testbed.margins.paper import PAPER_KI, PAPER_KP, PAPER_TABLE
from ncs_testbed.margins.table import KNOWN_DISCREPANCIES, TOLERANCE, delay_margin_table


@pytest.fixture(scope="module")
def printed():
    return delay_margin_table("paper")


def test_transcription_shape():
    assert len(PAPER_TABLE) == 150
    assert len(PAPER_KP) == 5
    assert len(PAPER_KI) == 30
    # Spot checks against the printed Table (first row, the worked example, last row).
    assert PAPER_TABLE[(0.1, 0.1)] == 0.20612
    assert PAPER_TABLE[(0.3, 1.0)] == 0.04713
    assert PAPER_TABLE[(0.9, 3.0)] == 0.01456


def test_printed_equation_reproduces_149_of_150(printed):
    disagree = {(e.kp, e.ki) for e in printed if not e.agrees}
    assert len(printed) == 150
    # Every disagreement is listed, with its reason, and there is exactly one.
    assert disagree == set(KNOWN_DISCREPANCIES)
    assert len(disagree) == 1


def test_the_disagreement_is_a_misprint(printed):
    # Kp = 0.9 column: the printed 0.01671 at Ki = 0.2 breaks the smooth decrease; the computed
    # value sits between its neighbours 0.01675 and 0.01659, within one unit of the mean of the
    # neighbours' spacing pattern.
    entry = next(e for e in printed if (e.kp, e.ki) == (0.9, 0.2))
    assert entry.tau_star == pytest.approx(0.01667, abs=TOLERANCE)
    assert PAPER_TABLE[(0.9, 0.3)] < entry.tau_star < PAPER_TABLE[(0.9, 0.1)]
    assert abs(entry.difference) > 3e-5


def test_all_others_within_one_unit(printed):
    worst = max(abs(e.difference) for e in printed if (e.kp, e.ki) not in KNOWN_DISCREPANCIES)
    assert worst <= TOLERANCE


def test_physical_coefficients_differ_by_p1(printed):
    # The listed constants give p1 = 60.340, not the printed 60.404 (see dc_motor_sim.model).
    # That shifts τ* by up to 7.2e-5 s (measured: 120 of 150 entries still within 1e-5); the
    # bound 1e-4 s states the claim in the README with margin.
    physical = delay_margin_table("physical")
    assert max(abs(e.difference) for e in physical) < 1e-4
    assert sum(not e.agrees for e in physical) > 1  # really a different equation


def test_trend_observations_of_the_paper(printed):
    # §4.1: "the delay margin decreases when the integral controller gain is increased for
    # fixed K_P values".
    for kp in PAPER_KP:
        column = [e.tau_star for e in printed if e.kp == kp]
        assert all(a > b for a, b in itertools.pairwise(column))


def test_bad_coefficients_name():
    with pytest.raises(ValueError, match="coefficients"):
        delay_margin_table("printed")
