"""The python-control comparison benchmark: its comparison functions and its case classification.

The benchmark is a script under ``benchmarks/``, not a package module, so it is loaded by path.
Timings are not checked here (speed is measured by running the benchmark, never asserted).
"""

from __future__ import annotations

import cmath
import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

import control
import pytest

from ncs_testbed.margins.approximations import stability_limit
from ncs_testbed.margins.characteristic import paper_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import QuasiPolynomial
from ncs_testbed.margins.rational import Rational

BENCH_DIR = Path(__file__).resolve().parents[1] / "benchmarks"

# Both tools find crossovers as roots of the same polynomials in double precision; the observed
# agreement is ~1e-14. 1e-9 leaves room for rounding in a worse-conditioned loop and still
# catches any real fault (another crossover, or a Padé error, is ≥ 1e-4 off on these loops).
AGREE = 1e-9


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(BENCH_DIR))  # the script imports its sibling `_timing`
        spec = importlib.util.spec_from_file_location(
            "bench_python_control", BENCH_DIR / "bench_python_control.py"
        )
        assert spec is not None
        assert spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        # dataclasses look their module up in sys.modules while the classes are built.
        mp.setitem(sys.modules, spec.name, module)
        spec.loader.exec_module(module)
    return module


def _equation(loop: Rational) -> QuasiPolynomial:
    return QuasiPolynomial.from_ascending(loop.den, loop.num)


def _two_crossover_loop() -> QuasiPolynomial:
    """L = 1/(s(s+1)) + 10s/(s² + 0.4s + 100), a loop with three gain crossovers.

    The slow one has the smallest |PM| (PM/ω_gc ≈ 1.17 s); the resonant one at ≈ 16 rad/s
    sets the delay margin, ≈ 0.099 s.
    """
    slow = Rational.from_descending([1.0], [1.0, 1.0, 0.0])
    resonance = Rational.from_descending([10.0, 0.0], [1.0, 0.4, 100.0])
    return _equation(slow + resonance)


# --------------------------------------------------------------------------- classification


def test_right_answer_is_no_case(bench: ModuleType) -> None:
    exact = bench.Answer(0.1, 10.0)
    assert bench.classify(exact, bench.Answer(0.1 * (1 + 1e-9), 10.0, (10.0,))) is None
    assert (
        bench.classify(bench.Answer(math.inf, math.nan), bench.Answer(math.inf, math.nan)) is None
    )


def test_small_error_at_the_critical_crossover_is_inaccurate(bench: ModuleType) -> None:
    exact = bench.Answer(0.1, 10.0)
    answer = bench.Answer(0.1 * (1 + 1e-4), 10.0, (10.0,))
    assert bench.classify(exact, answer) == bench.INACCURATE


def test_margin_from_another_crossover_is_missed(bench: ModuleType) -> None:
    exact = bench.Answer(0.1, 10.0)
    chose_other = bench.Answer(0.5, 2.0, (2.0, 10.0))
    assert bench.classify(exact, chose_other) == bench.MISSED
    never_found = bench.Answer(0.5, 2.0, (2.0,))
    assert bench.classify(exact, never_found) == bench.MISSED
    # Found, but only within 1e-3 of ω*: with the exact-method tolerance that is not the crossing.
    shifted = bench.Answer(0.5, 10.01, (10.01,))
    assert bench.classify(exact, shifted) == bench.MISSED


def test_too_small_margin_is_not_a_missed_crossing(bench: ModuleType) -> None:
    # A missed crossing can only make a minimum larger; a smaller value is an error of another kind.
    exact = bench.Answer(0.1, 10.0)
    assert bench.classify(exact, bench.Answer(0.05, 2.0, (2.0, 10.0))) == bench.INACCURATE


def test_shifted_crossover_of_an_approximation_is_judged_only_on_the_choice(
    bench: ModuleType,
) -> None:
    exact = bench.Answer(2.0, 1.0)
    nearest = bench.Answer(2.2, 1.1, (1.1, 5.0))
    assert bench.classify(exact, nearest, omega_rtol=math.inf) == bench.INACCURATE
    other = bench.Answer(2.2, 5.0, (1.1, 5.0))
    assert bench.classify(exact, other, omega_rtol=math.inf) == bench.MISSED


def test_unbounded_and_non_finite_cases(bench: ModuleType) -> None:
    unbounded = bench.Answer(math.inf, math.nan)
    assert bench.classify(unbounded, bench.Answer(0.3, 1.0, (1.0,))) == bench.FALSE_FINITE
    finite = bench.Answer(0.1, 10.0)
    assert bench.classify(finite, bench.Answer(math.inf, math.nan)) == bench.NONFINITE
    assert bench.classify(finite, bench.Answer(math.nan, math.nan)) == bench.NONFINITE
    assert bench.classify(unbounded, bench.Answer(math.nan, math.nan)) == bench.NONFINITE


def test_relative_error(bench: ModuleType) -> None:
    assert bench.relative_error(1.1, 1.0) == pytest.approx(0.1, rel=1e-12)
    assert bench.relative_error(math.inf, math.inf) == 0.0
    assert bench.relative_error(1.0, math.inf) == math.inf
    assert math.isnan(bench.relative_error(math.nan, 1.0))


# --------------------------------------------------------------------------- delay margins


def test_python_control_delay_margin_of_the_paper_loop(bench: ModuleType) -> None:
    eq = paper_equation(0.3, 1.0)
    result = delay_margin(eq)
    # Document 000, §4.1 Step 3: τ* = 0.04713 s, printed to five decimals.
    assert result.tau_star == pytest.approx(0.04713, abs=0.5e-5)
    exact = bench.Answer(result.tau_star, result.omega_c)
    for answer in bench.pc_delay_margin(bench.loop_tf(eq)):
        assert answer.value == pytest.approx(result.tau_star, rel=AGREE)
        assert answer.omega == pytest.approx(result.omega_c, rel=AGREE)
        assert bench.classify(exact, answer) is None


def test_default_form_misses_the_resonant_crossover(bench: ModuleType) -> None:
    eq = _two_crossover_loop()
    result = delay_margin(eq)
    assert result.classification == "delay-dependent"
    exact = bench.Answer(result.tau_star, result.omega_c)
    default, every = bench.pc_delay_margin(bench.loop_tf(eq))
    assert len(every.candidates) == 3
    # The default form keeps the crossover of smallest |PM|, the slow one: ten times too large.
    assert default.value > 10 * result.tau_star
    assert bench.classify(exact, default) == bench.MISSED
    assert every.value == pytest.approx(result.tau_star, rel=AGREE)
    assert bench.classify(exact, every) is None


def test_delay_independent_loop_is_unbounded_in_both_tools(bench: ModuleType) -> None:
    eq = _equation(Rational.from_descending([0.5], [1.0, 1.0]))  # |L| ≤ 0.5: no crossover
    result = delay_margin(eq)
    assert result.classification == "delay-independent"
    exact = bench.Answer(result.tau_star, result.omega_c)
    for answer in bench.pc_delay_margin(bench.loop_tf(eq)):
        assert answer.value == math.inf
        assert bench.classify(exact, answer) is None


def test_delay_margin_group_on_two_loops(bench: ModuleType) -> None:
    loops = [(f"Kp={kp}", paper_equation(kp, 1.0)) for kp in (0.1, 0.9)]
    group = bench.delay_margin_group(loops, repeats=1)
    assert [len(m.errors) for m in group.methods] == [2, 2, 2, 2]
    assert all(e <= AGREE for m in group.methods for e in m.errors)
    assert group.cases == []


# --------------------------------------------------------------------------- Padé limits


def test_bisected_pade_limit_matches_stability_limit(bench: ModuleType) -> None:
    eq = paper_equation(0.3, 1.0)
    tau_max = 5.0 * delay_margin(eq).tau_star
    ours, _ = stability_limit(eq, "pade", 2, tau_max)
    theirs = bench.pc_pade_limit(bench.loop_tf(eq), 2, tau_max)
    # Both are refined to ≤ 1e-12 s on a limit of ~0.047 s: 2e-11 relative each.
    assert theirs == pytest.approx(ours, rel=AGREE)


def test_bisection_reports_no_limit_when_stable_over_the_range(bench: ModuleType) -> None:
    eq = paper_equation(0.3, 1.0)
    tau_star = delay_margin(eq).tau_star
    assert bench.pc_pade_limit(bench.loop_tf(eq), 2, 0.5 * tau_star) == math.inf


# --------------------------------------------------------------------------- critical gains


@pytest.mark.parametrize("delay", [0.2, 1.0, 5.0])
def test_closed_forms_put_the_loop_on_minus_one(bench: ModuleType, delay: float) -> None:
    for plant in bench.PLANTS:
        k = bench.closed_form_critical_gain(plant, delay)
        g = Rational.from_descending(plant.num, plant.den)
        point = k.value * g(1j * k.omega) * cmath.exp(-1j * k.omega * delay)
        # K*·G(jω*)e^{-jω*T} = −1 at the crossover; rounding in the brentq root is ~1e-15.
        assert abs(point + 1.0) < 1e-12, plant.name


def test_default_gain_margin_is_not_the_critical_gain_when_the_loop_is_unstable(
    bench: ModuleType,
) -> None:
    plant = bench.PLANTS[1]  # K/(s(s+1)): K* ≈ 0.27 at T = 5 s, so K = 1 is already unstable
    assert plant.name == "K/(s(s+1))"
    exact = bench.closed_form_critical_gain(plant, 5.0)
    tf = control.tf(list(plant.num), list(plant.den))
    default, every = bench.pc_critical_gain(tf, 5.0, 6)
    # python-control returns the gain margin whose log is nearest 0, from another crossover.
    assert bench.classify(exact, default, omega_rtol=math.inf) == bench.MISSED
    # The smallest gain margin is K* to the Padé(6) error, which is ~1e-11 here.
    assert every.value == pytest.approx(exact.value, rel=1e-8)
    assert bench.classify(exact, every, omega_rtol=math.inf) is None


def test_low_order_pade_error_is_inaccurate_not_missed(bench: ModuleType) -> None:
    plant = bench.PLANTS[0]  # K/(s+1)
    exact = bench.closed_form_critical_gain(plant, 0.2)
    tf = control.tf(list(plant.num), list(plant.den))
    default, every = bench.pc_critical_gain(tf, 0.2, 1)
    assert default.value == every.value
    # Padé(1) at ω*T ≈ 1.7 rad is coarse: K* is off by ~30 %.
    assert bench.relative_error(default.value, exact.value) > 0.1
    assert bench.classify(exact, default, omega_rtol=math.inf) == bench.INACCURATE


def test_table_grid(bench: ModuleType) -> None:
    full = bench.table_loops(quick=False)
    assert len(full) == 150  # document 000, Table: 5 values of Kp × 30 of Ki
    assert len({label for label, _ in full}) == 150
    assert len(bench.table_loops(quick=True)) == 9
