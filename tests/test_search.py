"""The bracketing + secant search of ncs_testbed.experiments.search, on synthetic σ(τ)."""

from __future__ import annotations

import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ncs_testbed.experiments.search import SearchError, find_zero_crossing

ROOT = 0.046556  # s, about τ*_h of the reference loop


def sigma_like(root: float = ROOT, slope: float = 130.0, curvature: float = 2000.0):
    """A smooth σ(τ) with a simple root, curved like the real one (slope in 1/s²)."""

    def sigma(t: float) -> float:
        return slope * (t - root) + curvature * (t - root) ** 2

    return sigma


def batch(f, log=None):
    def evaluate(taus):
        if log is not None:
            log.append(list(taus))
        return [f(t) for t in taus]

    return evaluate


@pytest.mark.parametrize("workers", [1, 2])
def test_finds_the_root_to_the_tolerance(workers):
    log = []
    z = find_zero_crossing(batch(sigma_like(), log), 0.04713, workers=workers, rtol=1e-6)
    assert z.converged
    # Stopping when successive estimates agree to rtol bounds the error by about rtol.
    assert z.root == pytest.approx(ROOT, rel=1e-6)
    assert z.bracket[0] <= ROOT <= z.bracket[1]
    assert len(z.evaluations) == sum(len(b) for b in log)
    # The first batch is the bracket around the guess, evaluated side by side.
    assert log[0] == pytest.approx([0.04713 * 0.99, 0.04713 * 1.01])
    # The guess (τ*) lies 1.2 % above the root, outside the ±1 % bracket: one expansion step,
    # then secant steps, one run each with one worker, two astride the estimate with two.
    assert [len(b) for b in log[1:]] == [1] + [workers] * (len(log) - 2)


def test_guess_far_off_is_bracketed_by_expanding():
    # From a wide bracket the last secant step is not tiny: the error is about rtol, not below.
    z = find_zero_crossing(batch(sigma_like(root=0.08)), 0.05, rtol=1e-6, max_evaluations=30)
    assert z.root == pytest.approx(0.08, rel=1e-6)
    # And from above:
    z = find_zero_crossing(batch(sigma_like(root=0.02)), 0.05, rtol=1e-6, max_evaluations=30)
    assert z.root == pytest.approx(0.02, rel=1e-6)


def test_no_sign_change_is_an_error_naming_what_was_seen():
    with pytest.raises(SearchError, match="did not change sign"):
        find_zero_crossing(batch(lambda t: -1.0), 0.05, max_evaluations=6)
    with pytest.raises(SearchError, match="σ"):
        find_zero_crossing(batch(lambda t: 1.0), 0.05, bounds=(0.04, 1.0))


def test_budget_is_respected_and_reported_as_not_converged():
    z = find_zero_crossing(batch(sigma_like()), 0.04713, rtol=1e-15, max_evaluations=4)
    assert len(z.evaluations) <= 4
    assert not z.converged
    assert z.root == pytest.approx(ROOT, rel=1e-4)  # still the best estimate


def test_bad_guess_is_refused():
    with pytest.raises(ValueError, match="guess"):
        find_zero_crossing(batch(sigma_like()), -1.0)
    with pytest.raises(ValueError, match="guess"):
        find_zero_crossing(batch(sigma_like()), math.nan)


@settings(max_examples=60, deadline=None)
@given(
    root=st.floats(0.005, 0.3),
    offset=st.floats(-0.3, 0.3),
    slope=st.floats(5.0, 500.0),
    workers=st.integers(1, 2),
)
# A saturating σ whose guard pair landed outside the bracket: the estimate then did not move,
# which is no evidence of convergence (it stopped 1.1e-6 off).
@example(root=0.28125, offset=0.23828125, slope=324.0, workers=2)
# A run exactly on the root (σ = 0 is on neither side of a bracket).
@example(root=0.0625, offset=0.0, slope=5.0, workers=1)
def test_any_smooth_monotone_crossing_is_found(root, offset, slope, workers):
    """From a guess up to 30 % off, with slopes over two decades: found within 1e-6."""
    f = sigma_like(root=root, slope=slope, curvature=0.0)
    z = find_zero_crossing(
        batch(lambda t: math.tanh(f(t))), root * (1 + offset), rtol=1e-7, workers=workers,
        max_evaluations=30,
    )  # fmt: skip
    assert z.converged
    assert z.root == pytest.approx(root, rel=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    root=st.floats(0.005, 0.3),
    offset=st.floats(-0.3, 0.3) | st.floats(-3e-8, 3e-8),
    slope=st.floats(5.0, 500.0),
    workers=st.integers(1, 2),
)
def test_confirm_finds_the_same_crossing_from_any_guess(root, offset, slope, workers):
    """With the confirming pair first: a guess within 0.4·rtol settles it, any other costs 2."""
    f = sigma_like(root=root, slope=slope, curvature=0.0)
    z = find_zero_crossing(
        batch(f), root * (1 + offset), rtol=1e-7, workers=workers, max_evaluations=32,
        confirm=True, resolution=None,
    )  # fmt: skip
    assert z.converged
    assert z.root == pytest.approx(root, rel=1e-6)
    if abs(offset) < 4e-8:
        assert len(z.evaluations) == 2


@pytest.mark.parametrize("offset", [0.0, 3.5e-6, -3.5e-6])
def test_an_exact_prediction_is_confirmed_by_two_runs(offset):
    # A guess within 0.4·rtol of the root: the two ends of the ±0.4·rtol bracket differ in
    # sign, and the root is known to rtol from them alone (evaluated on the 1 ns grid).
    log = []
    guess = ROOT * (1 + offset)
    z = find_zero_crossing(batch(sigma_like(), log), guess, rtol=1e-5, confirm=True)
    assert log == [pytest.approx([guess * (1 - 4e-6), guess * (1 + 4e-6)], abs=0.5e-9)]
    assert z.converged
    assert z.bracket[0] <= ROOT <= z.bracket[1]
    assert z.bracket[1] - z.bracket[0] <= 1e-5 * z.root
    assert z.root == pytest.approx(ROOT, rel=1e-5)


def test_a_prediction_that_misses_costs_two_runs_and_the_search_goes_on():
    # The guess is 1.2 % above the root: the narrow pair is unstable at both ends, kept, and
    # the usual bracket and secant steps follow (the same as without it, two runs later).
    log, plain = [], []
    z = find_zero_crossing(batch(sigma_like(), log), 0.04713, rtol=1e-6, confirm=True)
    find_zero_crossing(batch(sigma_like(), plain), 0.04713, rtol=1e-6)
    assert z.converged
    assert z.root == pytest.approx(ROOT, rel=1e-6)
    assert log[0] == pytest.approx([0.04713 * (1 - 4e-7), 0.04713 * (1 + 4e-7)], abs=0.5e-9)
    assert log[1] == plain[0]
    assert sum(map(len, log)) <= sum(map(len, plain)) + 2
