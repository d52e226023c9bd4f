"""Benchmark of the event-driven motor simulator: prints median costs on the machine it runs on.

Targets: one ``advance()`` over an arbitrary, uncached interval < 20 µs; over a cached
one < 5 µs.  For scale it also times ``zoh_discretize`` (scipy ``expm`` of the augmented
matrix) and each branch of the closed form.
Run: ``.venv/bin/python benchmarks/bench_simulator.py``.
"""

from __future__ import annotations

import math
import platform
import statistics
import time

import numpy as np

from dc_motor_sim.discretize import _coefficients, _discretize
from dc_motor_sim.model import AYASUN_2013, DCMotorParams, zoh_discretize
from dc_motor_sim.presets import get_motor
from dc_motor_sim.simulator import MotorSimulator

REPEATS = 21


def median_per_call(run_block, calls: int) -> float:
    """Median over REPEATS of the mean time per call (s) of ``run_block()`` (``calls`` calls)."""
    run_block()  # warm-up
    samples = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        run_block()
        samples.append((time.perf_counter() - start) / calls)
    return statistics.median(samples)


def uncached_advance(params: DCMotorParams, lo_ns: int, hi_ns: int, calls: int = 20000) -> float:
    """Median over single calls of advance() over random lengths in [lo_ns, hi_ns], none cached.

    Each call is timed on its own with ``perf_counter_ns`` (whose own overhead, ~0.1 µs,
    is included), so this is the median cost of one call, not a mean.
    """
    rng = np.random.default_rng(1)
    steps = rng.integers(lo_ns, hi_ns, size=calls).tolist()
    # cache_size=1 and distinct random lengths: (almost) every call computes its coefficients.
    sim = MotorSimulator(params, cache_size=1)
    sim.set_voltage(0, 1.0)
    clock = time.perf_counter_ns
    advance = sim.advance
    costs = []
    t = 0
    for dt in steps:
        t += dt
        start = clock()
        advance(t)
        costs.append(clock() - start)
    return statistics.median(costs) * 1e-9


def cached_advance(params: DCMotorParams, dt_ns: int, calls: int = 5000) -> float:
    """Median cost of advance() over a recurring interval (cache hit)."""
    sim = MotorSimulator(params)
    sim.set_voltage(0, 1.0)
    state = {"t": 0}

    def block() -> None:
        t = state["t"]
        advance = sim.advance
        for _ in range(calls):
            t += dt_ns
            advance(t)
        state["t"] = t

    return median_per_call(block, calls)


def lockstep_pattern(params: DCMotorParams, calls: int = 5000) -> float:
    """Cost per event of the lockstep pattern: samples every 1 ms, commands 47 ms + 0.3 ms late."""
    sim = MotorSimulator(params)
    state = {"t": 0}

    def block() -> None:
        t = state["t"]
        for _ in range(calls // 2):
            t += 300_000
            sim.set_voltage(t, 1.0)
            t += 700_000
            sim.sample(t)
        state["t"] = t

    return median_per_call(block, calls)


def branch_cost(params: DCMotorParams, h: float, calls: int = 2000) -> float:
    """Median cost of the closed-form discretization alone at interval ``h`` (s)."""
    co = _coefficients(params)

    def block() -> None:
        for _ in range(calls):
            _discretize(co, h)

    return median_per_call(block, calls)


def expm_cost(params: DCMotorParams, h: float, calls: int = 300) -> float:
    """Median cost of zoh_discretize (scipy expm, 5×5 augmented matrix) at ``h`` (s)."""
    ss = params.state_space(with_position=True)
    bu = np.hstack([ss.B, ss.E])

    def block() -> None:
        for _ in range(calls):
            zoh_discretize(ss.A, bu, h)

    return median_per_call(block, calls)


def main() -> None:
    """Time each operation and print one line per figure."""
    lab1 = get_motor("lab-1")
    # Critically damped variant of the Ayasun motor: exercises branch 3 (scaling and squaring).
    p = AYASUN_2013
    ra_crit = p.La * (2.0 * math.sqrt(p.K * p.Ka / (p.J * p.La)) + p.B / p.J)
    critical = DCMotorParams(J=p.J, La=p.La, Ra=ra_crit, B=p.B, K=p.K, Ka=p.Ka)
    figures = [
        ("advance, uncached, 1 µs..50 ms (ayasun)", uncached_advance(p, 1_000, 50_000_000), 20e-6),
        (
            "advance, uncached, 1 µs..50 ms (lab-1) ",
            uncached_advance(lab1, 1_000, 50_000_000),
            20e-6,
        ),
        ("advance, uncached, 1 ns..1 ms (ayasun)", uncached_advance(p, 1, 1_000_000), 20e-6),
        ("advance, uncached, 50 ms..10 s (ayasun)", uncached_advance(p, 50_000_000, 10**10), 20e-6),
        ("advance, cached 1 ms (ayasun)", cached_advance(p, 1_000_000), 5e-6),
        ("lockstep pattern, per event (cached)", lockstep_pattern(p), 5e-6),
        ("branch 1 Taylor, h = 1 ms (ayasun)", branch_cost(p, 1e-3), None),
        ("branch 2 closed form, h = 47 ms (ayasun)", branch_cost(p, 47e-3), None),
        ("branch 3 scaled, h = 47 ms (critical)", branch_cost(critical, 47e-3), None),
        ("branch 3 scaled, h = 10 s (critical)", branch_cost(critical, 10.0), None),
        ("zoh_discretize (scipy expm), h = 1 ms", expm_cost(p, 1e-3), None),
    ]
    print(
        f"# {platform.python_implementation()} {platform.python_version()}, "
        f"{platform.machine()}, median of {REPEATS} runs"
    )
    for name, seconds, target in figures:
        verdict = (
            ""
            if target is None
            else f"  target < {target * 1e6:g} µs: {'met' if seconds < target else 'MISSED'}"
        )
        print(f"{name:<44} {seconds * 1e6:8.2f} µs{verdict}")


if __name__ == "__main__":
    main()
