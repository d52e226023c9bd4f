"""The onset search over the gain or the delay scale, on a synthetic σ(p) and on the sampled loop.

The sampled loop is the exact test-only simulator of test_structure_fit.py; its own margins
(μ*_h, α*_h, where the spectral radius of its recursion reaches 1) are the truth the observed
onsets are held to. The brief's bound is 0.1 %; the searches stop at rtol = 1e-6 and are
asserted to 1e-5 (observed: 4e-7 or better, mostly 1e-13, of the loop's margin), so a search
that stops early or follows the wrong mode fails.
"""

import json
import math
import threading

import numpy as np
import pytest
import scipy.optimize
from test_structure_fit import H, crossing_root, ex61, ex62, margin_and_sim, simulate

from ncs_testbed.experiments.structure_fit import fit_crossing_mode
from ncs_testbed.experiments.structure_search import (
    OnsetSearchError,
    StructureOnset,
    find_onset,
)
from ncs_testbed.margins.structure.spectral import rightmost_roots

RTOL = 1e-6  # find_onset's default: successive estimates agree to it (and the secant is
# superlinear, so the error at the stop is smaller still)
ONSET_TOL = 1e-5  # relative: observed ≤ 4e-7 at rtol = 1e-6 (module docstring)


class Fit:
    """A fit stand-in: σ, ω and the verdict."""

    def __init__(self, sigma, omega, accepted=True, reason=""):
        self.sigma, self.omega, self.accepted, self.reason = sigma, omega, accepted, reason


def curved(root, slope=0.2, curve=0.01, omega0=87.0, domega=0.4):
    """σ(p) = slope·(p − root) + curve·(p − root)², ω(p) linear; and the list of p run."""
    made = []

    def run(p):
        made.append(p)
        d = p - root
        return Fit(slope * d + curve * d * d, omega0 + domega * d)

    return run, made


def test_a_rising_sigma_is_found_from_its_two_ends():
    run, made = curved(42.95)
    onset = find_onset(run, 0.99 * 42.95, 1.01 * 42.95, references={"mu_star": 42.95})
    assert onset.p_obs == pytest.approx(42.95, rel=RTOL)
    assert onset.converged
    assert onset.rising
    assert made[:2] == [0.99 * 42.95, 1.01 * 42.95]  # lo and hi first, each run once
    assert len(made) == len(set(made)) == len(onset.runs) <= 6
    assert onset.omega_obs == pytest.approx(87.0, abs=1e-6)  # ω linear: interpolation exact
    lo, hi = onset.bracket
    assert lo < onset.p_obs < hi
    assert abs(onset.rel_diff["mu_star"]) < RTOL
    assert [p for p, _, _ in onset.runs] == made


def test_a_falling_sigma_is_recognised():
    # Ex. 6.2's lower delay bound: unstable below, stable above (σ falls through 0).
    run, _ = curved(0.55, slope=-3.0, curve=2.0, omega0=51.6)
    onset = find_onset(run, 0.5, 0.6, over="delay")
    assert not onset.rising
    assert onset.p_obs == pytest.approx(0.55, rel=RTOL)
    assert onset.over == "delay"
    sigma = dict((p, s) for p, s, _ in onset.runs)
    lo, hi = onset.bracket
    assert sigma[lo] > 0 > sigma[hi]


def test_the_direction_can_be_given():
    run, _ = curved(0.55, slope=-3.0)
    with pytest.raises(OnsetSearchError, match="did not change sign"):
        find_onset(run, 0.6, 0.7, rising=True, max_runs=5)  # σ < 0: looks above, in vain
    run, _ = curved(0.55, slope=-3.0)
    assert find_onset(run, 0.6, 0.7, rising=False).p_obs == pytest.approx(0.55, rel=RTOL)


def test_a_bracket_beside_the_root_is_widened():
    # The sampled loop's margin lies ~9.5 % below the continuous μ* (Ex. 6.1 at 1 ms): a search
    # started at μ*·(1 ± 1 %) must walk down to it.
    run, made = curved(38.887)
    onset = find_onset(run, 0.99 * 42.95, 1.01 * 42.95)
    assert onset.p_obs == pytest.approx(38.887, rel=RTOL)
    assert min(made) < 38.887
    assert len(made) <= 12


def test_no_sign_change_is_an_error_naming_the_runs():
    run, _ = curved(100.0, curve=0.0)
    with pytest.raises(OnsetSearchError, match=r"gain μ: σ\(10\) = -18") as info:
        find_onset(run, 10.0, 11.0, max_runs=4, bounds=(0.0, 30.0))
    assert "σ(11) = " in str(info.value)


def test_a_rejected_fit_stops_the_search_with_its_reason():
    def run(p):
        return Fit(math.nan, math.nan, False, "window too short: 0.5 periods")

    with pytest.raises(OnsetSearchError, match=r"α = 1 was rejected: window too short"):
        find_onset(run, 1.0, 1.1, over="delay")


def test_bad_arguments_are_refused():
    run, _ = curved(1.0)
    with pytest.raises(ValueError, match="over"):
        find_onset(run, 0.9, 1.1, over="tau")
    with pytest.raises(ValueError, match="lo < hi"):
        find_onset(run, 1.1, 0.9)
    with pytest.raises(ValueError, match="lo < hi"):
        find_onset(run, 0.0, 1.0)
    with pytest.raises(ValueError, match="max_runs"):
        find_onset(run, 0.9, 1.1, max_runs=1)
    with pytest.raises(ValueError, match="references"):
        find_onset(run, 0.9, 1.1, references={"zero": 0.0})


def test_two_workers_run_side_by_side_and_agree():
    threads = set()
    run, made = curved(42.95)
    # lo and hi must be running at the same time to pass this barrier (a deadline, not a pace)
    both = threading.Barrier(2, timeout=30.0)

    def traced(p):
        threads.add(threading.get_ident())
        if len(made) < 2:
            both.wait()
        return run(p)

    onset = find_onset(traced, 42.0, 44.0, workers=2)
    assert onset.p_obs == pytest.approx(42.95, rel=RTOL)
    assert len(threads) == 2


def test_as_dict_is_json():
    run, _ = curved(42.95)
    onset = find_onset(run, 42.0, 44.0, references={"a": 40.0}, omega_references={"eta": 87.0})
    d = json.loads(json.dumps(onset.as_dict()))
    assert d["p_obs"] == pytest.approx(42.95)
    assert d["rel_diff"]["a"] == pytest.approx(2.95 / 40.0)
    assert d["omega_rel_diff"]["eta"] == pytest.approx(0.0, abs=1e-8)
    assert d["fits"] == [None] * len(d["runs"])  # stand-ins without as_dict
    assert isinstance(onset, StructureOnset)


# ---------------------------------------------------------------- the sampled loop


def loop_run(layout, eta, *, mu=None, h=H):
    """Map p to the fit of the simulated loop at gain p, or (mu given) at delays p·T_k."""

    def run(p):
        lay, gain = (layout, p) if mu is None else (scaled(layout, p), mu)
        t, x, v = simulate(lay, gain, h, 8.0)
        return fit_crossing_mode(t, x, v, lay.frame, eta, t_start=2.0)

    return run


def scaled(layout, alpha):
    return layout.with_delays(tuple(alpha * s.delay for s in layout.sensors))


@pytest.mark.parametrize(("layout", "h"), [(ex61, 1e-3), (ex62, 1e-3), (ex62, 1.5e-3)])
def test_the_observed_gain_onset_is_the_loops_margin(layout, h):
    lay = layout()
    gm, mu_h = margin_and_sim(lay, h)
    refs = {"mu_star_sampled": mu_h, "mu_star": gm.mu_star}
    # Started about the continuous prediction, as an experiment would be.
    onset = find_onset(
        loop_run(lay, gm.eta, h=h),
        0.99 * gm.mu_star,
        1.01 * gm.mu_star,
        references=refs,
        omega_references={"eta": gm.eta},
    )
    assert onset.converged
    assert abs(onset.rel_diff["mu_star_sampled"]) <= ONSET_TOL
    assert len(onset.runs) <= 12
    true, _ = crossing_root(lay, mu_h, h, gm.eta)
    assert onset.omega_obs == pytest.approx(true.imag, rel=1e-5)
    # The sampled loop's margin lies below μ* by ~9.5 % (Ex. 6.1) and ~1.7 % (Ex. 6.2) per ms.
    assert -0.2 < onset.rel_diff["mu_star"] < 0


@pytest.mark.parametrize(
    ("layout", "mu", "interval", "rising"),
    [
        (ex61, 20.0, (1.1, 1.3), True),  # Ex. 6.1 at Fig. 4's gain: unstable above α ≈ 1.2
        (ex62, 10.0, (0.45, 0.65), False),  # Ex. 6.2 at Fig. 10's gain: stable above α ≈ 0.55
    ],
)
def test_the_observed_delay_onset_is_the_loops_margin(layout, mu, interval, rising):
    lay = layout()

    def continuous(alpha):
        return rightmost_roots(scaled(lay, alpha), mu, count=2)[0]

    alpha_c = scipy.optimize.brentq(lambda a: continuous(a).real, *interval, xtol=1e-12)
    eta = abs(continuous(alpha_c).imag)

    def sampled(alpha):
        return crossing_root(scaled(lay, alpha), mu, H, eta)[0].real

    alpha_h = scipy.optimize.brentq(sampled, *interval, xtol=1e-13)
    onset = find_onset(
        loop_run(lay, eta, mu=mu),
        0.99 * alpha_c,
        1.01 * alpha_c,
        over="delay",
        rising=rising,  # the loop's α*_h lies outside this first bracket: say which way
        references={"alpha_sampled": alpha_h, "alpha_star": alpha_c},
    )
    assert onset.rising is rising
    assert abs(onset.rel_diff["alpha_sampled"]) <= ONSET_TOL
    # A ZOH and sampling at h add about h/2 of delay: α*_h·T ≈ α*·T − h/2 (2.3 % here).
    total = lay.sensors[0].delay * alpha_c
    assert onset.rel_diff["alpha_star"] == pytest.approx(-H / 2 / total, rel=0.1)
    assert np.all(np.isfinite([s for _, s, _ in onset.runs]))
