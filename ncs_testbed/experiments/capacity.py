"""How many loops an experiment runs side by side by default.

A lockstep loop is a chain of six to eight node processes, each waiting for the one before it,
and keeps about 1.5 cores busy (a 10 s motor run: 10.7 s of CPU in 7.4 s of wall time, start-up
included). Two loops on two cores therefore slow each other down more than they gain: an
onset search on that host took 17.0 s with two runs side by side and 10.6 s with one at a time
(``benchmarks/bench_onset.py``). So the default is one loop per two cores.
"""

from __future__ import annotations

import os

__all__ = ["default_workers"]

CORES_PER_LOOP = 2


def default_workers(cpus: int | None = None) -> int:
    """Loops (runs or sweep points) side by side: one per :data:`CORES_PER_LOOP` cores, ≥ 1.

    Parameters
    ----------
    cpus : int, optional
        The cores to plan for (default: this machine's, ``os.cpu_count()``).
    """
    cpus = cpus if cpus is not None else (os.cpu_count() or 1)
    return max(1, cpus // CORES_PER_LOOP)
