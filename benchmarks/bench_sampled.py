"""Benchmark of the sampled-data delay margin τ*_h: wall times, and τ*_h against h.

Target: one margin < 50 ms at h = 1 ms (document 000's loop, τ ≈ 47 ms, so d ≈ 47 and M is
51×51). Prints the median time of one margin at h = 4, 1 and 0.25 ms by the crossing method, one
by the spectral-radius scan for comparison, and the table of τ*_h against h for the three
discrete PI forms with the gap τ* − τ*_h in units of h/2 and its first-order limit.
Run: ``.venv/bin/python benchmarks/bench_sampled.py`` (after ``pip install .``; from a checkout
without reinstalling, ``PYTHONPATH=. .venv/bin/python benchmarks/bench_sampled.py``).
"""

from __future__ import annotations

import platform

from _timing import median_seconds  # benchmarks/ is on sys.path when a script runs

from dc_motor_sim.model import AYASUN_2013
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.sampled import sampled_delay_margin, sampled_loop_matrix, spectral_radius
from pi_controller.law import INTEGRATORS

KP, KI = 0.3, 1.0
PERIODS = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4)


def timings() -> None:
    """One line per timed operation."""
    print(
        f"# {platform.python_implementation()} {platform.python_version()}, "
        f"{platform.machine()}, median of 11 runs"
    )
    for h in (4e-3, 1e-3, 2.5e-4):
        size = sampled_loop_matrix(AYASUN_2013, KP, KI, "backward", h, 0.047).shape[0]
        t = median_seconds(lambda h=h: sampled_delay_margin(AYASUN_2013, KP, KI, h=h), 11)
        flag = "  (target < 50 ms)" if h == 1e-3 else ""
        print(
            f"one margin, crossing, h = {h * 1e3:g} ms (M {size}x{size} at τ*): "
            f"{t * 1e3:8.2f} ms{flag}"
        )
    t = median_seconds(lambda: spectral_radius(AYASUN_2013, KP, KI, "backward", 1e-3, 0.047), 11)
    print(f"one spectral radius, h = 1 ms, τ = 47 ms:                {t * 1e3:8.2f} ms")
    t = median_seconds(
        lambda: sampled_delay_margin(AYASUN_2013, KP, KI, h=1e-3, method="scan", tau_max=0.06),
        3,
    )
    print(f"one margin, scan of ρ (reference), h = 1 ms:             {t * 1e3:8.2f} ms")


def table() -> None:
    """τ*_h against h for each integrator, with gap/(h/2) and its limit as h → 0."""
    tau_star = delay_margin(loop_equation(AYASUN_2013, KP, KI)).tau_star
    dkp = 1e-4
    slope = (
        delay_margin(loop_equation(AYASUN_2013, KP + dkp, KI)).tau_star
        - delay_margin(loop_equation(AYASUN_2013, KP - dkp, KI)).tau_star
    ) / (2 * dkp)
    limit = {"backward": 1 - KI * slope, "forward": 1 + KI * slope, "tustin": 1.0}
    print()
    print(
        f"Ayasun motor, Kp = {KP}, Ki = {KI}: τ* = {tau_star * 1e3:.9f} ms, "
        f"∂τ*/∂Kp = {slope:.5f} s/(V·s/rad)"
    )
    print(
        f"{'integrator':<10} {'h (ms)':>8} {'τ*_h (ms)':>14} {'gap (µs)':>10} "
        f"{'gap/(h/2)':>10} {'limit':>7} {'ω (rad/s)':>10}"
    )
    for integ in INTEGRATORS:
        for h in PERIODS:
            r = sampled_delay_margin(AYASUN_2013, KP, KI, h=h, integrator=integ)
            gap = tau_star - r.tau_star_sampled
            print(
                f"{integ:<10} {h * 1e3:8.3f} {r.tau_star_sampled * 1e3:14.9f} {gap * 1e6:10.4f} "
                f"{gap / (h / 2):10.6f} {limit[integ]:7.4f} {r.omega:10.5f}"
            )


def main() -> None:
    """Print the timings, then the table."""
    timings()
    table()


if __name__ == "__main__":
    main()
