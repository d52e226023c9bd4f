"""Benchmark of the delay-margin engine: prints median wall times on the machine it runs on.

Targets: the 150-entry Table < 50 ms, one margin < 0.3 ms, one spectral cross-check < 20 ms.
Run: ``.venv/bin/python benchmarks/bench_margin.py``.
"""

from __future__ import annotations

import platform

from _timing import median_seconds  # benchmarks/ is on sys.path when a script runs

from ncs_testbed.margins.characteristic import paper_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.frequency import frequency_margins
from ncs_testbed.margins.spectral import crosscheck
from ncs_testbed.margins.table import delay_margin_table


def main() -> None:
    """Time each operation and print one line per figure."""
    eq = paper_equation(0.3, 1.0)
    result = delay_margin(eq)
    figures = [
        ("table (150 margins)", median_seconds(lambda: delay_margin_table("paper"), 21), 50e-3),
        ("one margin", median_seconds(lambda: delay_margin(eq), 21, inner=200), 0.3e-3),
        (
            "one spectral cross-check",
            median_seconds(lambda: crosscheck(eq, result.tau_star, result.omega_c), 21),
            20e-3,
        ),
        ("one frequency-margin set", median_seconds(lambda: frequency_margins(eq), 21), None),
    ]
    print(
        f"# {platform.python_implementation()} {platform.python_version()}, "
        f"{platform.machine()}, median of 21 runs"
    )
    for name, seconds, target in figures:
        verdict = (
            ""
            if target is None
            else (f"  target < {target * 1e3:g} ms: {'met' if seconds < target else 'MISSED'}")
        )
        print(f"{name:<28} {seconds * 1e3:9.3f} ms{verdict}")


if __name__ == "__main__":
    main()
