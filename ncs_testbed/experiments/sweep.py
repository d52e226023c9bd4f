"""The observed onset over a grid: parallel or on a Dask cluster, resumable, with a progress bar.

Every grid point (:class:`ncs_testbed.experiments.grid.GridPoint`: gains and any other
parameters of the run) is one :func:`~ncs_testbed.experiments.point.run_point`, the single
entry point of a point: one :func:`ncs_testbed.experiments.onset.find_onset`, its runs one after
the other. Points run
side by side either here, ``workers`` at a time in a thread pool, each run in its own
ROS_DOMAIN_ID (the default, and ``scheduler="local:N"``), or on the workers of a
``dask.distributed`` cluster (``scheduler="HOST:PORT"``, :mod:`ncs_testbed.experiments.cluster`).

Here, not a LocalCluster: every run is already a set of separate node processes, so the points
need no processes of their own (a thread only supervises them), and a LocalCluster would add a
scheduler, worker processes and the pickling of every result for nothing. Both ways the results
come back to this process, which alone writes them: a point's row (its parameters and what was
found) goes to ``points/<key>/onset.json`` as soon as it is known, and the table (``sweep.csv``,
``sweep.json``) is rewritten after every point. A point whose file exists is not run again, so
an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

from ncs_testbed.experiments.grid import GridPoint, as_point, load_grid, point_key
from ncs_testbed.experiments.point import run_point
from ncs_testbed.experiments.runner import RunSettings
from ncs_testbed.jsonable import finite_or_none

__all__ = [
    "COLUMNS",
    "columns",
    "load_grid",
    "parse_scheduler",
    "point_key",
    "run_point",
    "run_sweep",
]

COLUMNS = (
    "kp", "ki", "tau_star", "omega_c", "tau_star_sampled", "omega_sampled", "tau_observed",
    "omega_observed", "rel_diff_tau_star_sampled", "rel_diff_tau_star", "rel_diff_omega_c",
    "rel_diff_omega_sampled",
    "converged", "runs", "wall_time_s", "error",
)  # fmt: skip
"""The table's columns of a gain grid; a grid's other parameters follow ``kp`` and ``ki``."""


def columns(names: Iterable[str]) -> tuple[str, ...]:
    """The table's columns for a grid whose points set the parameters ``names``."""
    extra = [n for n in dict.fromkeys(names) if n not in COLUMNS]
    return (*COLUMNS[:2], *extra, *COLUMNS[2:])


def parse_scheduler(text: str | None) -> tuple[str, int | str | None]:
    """``None`` or ``"local"`` → ("local", None); ``"local:N"`` → ("local", N); else ("dask", text).

    Raises
    ------
    ValueError
        For ``local:`` with anything but a positive integer.
    """
    if text is None or text == "local":
        return "local", None
    if text.startswith("local:"):
        n = text.removeprefix("local:")
        if not (n.isdigit() and int(n) > 0):
            raise ValueError(f"--scheduler local:N needs a positive integer N, got {text!r}")
        return "local", int(n)
    return "dask", text


def _run_point(base: RunSettings, kp: float, ki: float, out: Path, rtol: float) -> dict[str, Any]:
    """One point in the local pool: ``base`` holds the point's parameters but the gains."""
    return run_point(replace(base, kp=kp, ki=ki), out, rtol)


def _local(
    jobs: list[tuple[GridPoint, RunSettings, Path]],
    workers: int,
    rtol: float,
    stop: threading.Event | None,
) -> Iterator[tuple[GridPoint, dict[str, Any]]]:
    """The points' results from a thread pool, as they finish."""
    with ThreadPoolExecutor(max(1, workers)) as pool:
        futures = {}
        for point, settings, folder in jobs:
            if stop is not None and stop.is_set():
                break
            fut = pool.submit(_run_point, settings, settings.kp, settings.ki, folder, rtol)
            futures[fut] = point
        for fut in as_completed(futures):
            if fut.cancelled():  # not started before a stop: no result, the point stays to do
                continue
            yield futures[fut], fut.result()
            if stop is not None and stop.is_set():
                for other in futures:
                    other.cancel()


class _Progress:
    """A one-line progress bar with the elapsed time and an ETA, on a terminal (or each line)."""

    def __init__(self, total: int, done: int, stream: TextIO = sys.stderr) -> None:
        self.total, self.done, self.new = total, done, 0
        self.start = time.monotonic()
        self.stream = stream
        self.tty = stream.isatty()

    def update(self, label: str) -> None:
        self.done += 1
        self.new += 1
        elapsed = time.monotonic() - self.start
        left = self.total - self.done
        eta = elapsed / self.new * left if self.new else math.nan
        width = 30
        fill = round(width * self.done / self.total) if self.total else width
        line = (
            f"[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} points  "
            f"{elapsed / 60:5.1f} min elapsed, ETA {eta / 60:5.1f} min  ({label})"
        )
        self.stream.write(f"\r{line}" if self.tty else f"{line}\n")
        self.stream.flush()


def run_sweep(
    points: Iterable[GridPoint | tuple[float, float]],
    out_dir: Path,
    *,
    base: RunSettings | None = None,
    workers: int = 2,
    rtol: float = 1e-4,
    stop: threading.Event | None = None,
    progress: Callable[[str], None] | None = None,
    scheduler: str | None = None,
) -> list[dict[str, Any]]:
    """Find the onset at every grid point; returns the rows of the table (grid order).

    Parameters
    ----------
    points : iterable of GridPoint or (kp, ki)
        The grid (a repeated point runs once).
    out_dir : pathlib.Path
        Results: ``points/<key>/`` per point, ``sweep.csv`` and ``sweep.json``.
    base : RunSettings, optional
        Everything a point does not set (default: lockstep, 1 kHz, backward).
    workers : int
        Points run side by side in the local pool (``scheduler`` None or ``"local"``).
    rtol : float
        Relative tolerance of each search (1e-4 is 5 times finer than the 0.05 % tolerance).
    stop : threading.Event, optional
        Set it to stop starting new points (the running ones finish).
    progress : callable, optional
        Called with a point's key when it is done (default: the progress bar on stderr).
    scheduler : str, optional
        None or ``"local"``: the local pool of ``workers``; ``"local:N"``: of N; otherwise the
        address of a ``dask.distributed`` scheduler (``tcp://HOST:PORT``).

    Raises
    ------
    ValueError
        For a bad ``scheduler``.
    OSError
        If a Dask scheduler cannot be reached.
    """
    kind, n = parse_scheduler(scheduler)
    base = base or RunSettings()
    grid = list(dict.fromkeys(as_point(p) for p in points))
    cols = columns(name for p in grid for name in p.names)
    out_dir.mkdir(parents=True, exist_ok=True)
    results: dict[GridPoint, dict[str, Any]] = {}
    jobs = []
    for point in grid:
        folder = out_dir / "points" / point.key
        f = folder / "onset.json"
        if f.is_file():
            try:
                results[point] = json.loads(f.read_text())
                continue
            except json.JSONDecodeError:
                pass  # a file cut by a crash: run the point again
        jobs.append((point, point.settings(base), folder))
    bar = _Progress(len(grid), len(results))
    loops = contextlib.ExitStack()
    if kind == "local":
        if base.time_mode == "lockstep":
            # One set of node processes per worker thread, kept for the whole sweep.
            from ncs_testbed.ros.lockstep_loop import reusing_loops

            loops.enter_context(reusing_loops(out_dir / "loops"))
        stream = _local(jobs, n if isinstance(n, int) else workers, rtol, stop)
    else:
        from ncs_testbed.experiments.cluster import dask_results

        stream = dask_results(str(n), jobs, rtol, stop)
    with loops:
        for point, result in stream:
            # Collected in this thread only, as the points finish: no lock needed.
            row = {**result, **point.as_dict()}  # the grid's own values, exactly as given
            _write_json(out_dir / "points" / point.key / "onset.json", row)
            results[point] = row
            _write_table(out_dir, [results[p] for p in grid if p in results], cols)
            (progress or bar.update)(point.key)
    if bar.tty:
        sys.stderr.write("\n")
    rows = [results[p] for p in grid if p in results]
    _write_table(out_dir, rows, cols)
    return rows


def _write_json(path: Path, value: Any) -> None:
    """Write JSON atomically: a crash leaves the old file or the new one, never half of one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(finite_or_none(value), indent=2))
    tmp.replace(path)


def _write_table(out_dir: Path, rows: list[dict[str, Any]], cols: tuple[str, ...]) -> None:
    table = [{c: r.get(c) for c in cols} for r in rows]
    with (out_dir / "sweep.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in table:
            w.writerow({k: "" if v is None else v for k, v in r.items()})
    (out_dir / "sweep.json").write_text(json.dumps(finite_or_none(table), indent=1))
