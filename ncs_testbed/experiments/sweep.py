"""The observed onset over a gain grid: parallel, resumable, with a table and a progress bar.

Every grid point is one :func:`ncs_testbed.experiments.onset.find_onset` (its runs one after the
other), and ``workers`` points run side by side, each run in its own ROS_DOMAIN_ID. A point's
result is written to ``points/kp<Kp>_ki<Ki>/onset.json`` as soon as it is known, and a point
whose file exists is not run again, so an interrupted sweep resumes where it stopped. The table
(``sweep.csv``, ``sweep.json``) is rewritten after every point.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

from ncs_testbed.experiments.onset import OnsetError, find_onset, predictions, with_duration
from ncs_testbed.experiments.runner import RunSettings
from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.paper import PAPER_KI, PAPER_KP

__all__ = ["COLUMNS", "load_grid", "point_key", "run_sweep"]

COLUMNS = (
    "kp", "ki", "tau_star", "omega_c", "tau_star_sampled", "omega_sampled", "tau_observed",
    "omega_observed", "rel_diff_tau_star_sampled", "rel_diff_tau_star", "rel_diff_omega_c",
    "rel_diff_omega_sampled",
    "converged", "runs", "wall_time_s", "error",
)  # fmt: skip


def load_grid(spec: str) -> list[tuple[float, float]]:
    """``"paper"`` (document 000's 5 × 30 Table) or a CSV file with columns ``kp,ki``.

    Raises
    ------
    ValueError
        For a missing file, a missing column or a gain that is not a finite number >= 0.
    """
    if spec == "paper":
        return [(kp, ki) for kp in PAPER_KP for ki in PAPER_KI]
    path = Path(spec)
    if not path.is_file():
        raise ValueError(f"grid file not found: {spec} (give 'paper' or a CSV with kp,ki)")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    points = []
    for i, row in enumerate(rows, start=2):
        try:
            kp, ki = float(row["kp"]), float(row["ki"])
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{spec}:{i}: needs numeric kp and ki columns, got {row}") from None
        if not (math.isfinite(kp) and math.isfinite(ki) and kp >= 0 and ki >= 0):
            raise ValueError(f"{spec}:{i}: gains must be finite and >= 0, got {kp}, {ki}")
        points.append((kp, ki))
    if not points:
        raise ValueError(f"{spec}: no grid points")
    return points


def point_key(kp: float, ki: float) -> str:
    """The folder name of a grid point."""
    return f"kp{kp:g}_ki{ki:g}"


def _row(result: dict[str, Any]) -> dict[str, Any]:
    return {c: result.get(c) for c in COLUMNS}


def _run_point(base: RunSettings, kp: float, ki: float, out: Path, rtol: float) -> dict[str, Any]:
    settings = replace(base, kp=kp, ki=ki)
    t0 = time.monotonic()
    pred: dict[str, float] = {}
    try:
        pred = predictions(settings)
        settings = with_duration(settings, pred["omega_sampled"], periods=6)
        result = find_onset(settings, out, workers=1, rtol=rtol, extras=False)
        d = result.as_dict()
        d["runs"] = len(result.runs)
    except (OnsetError, RuntimeError, ValueError) as exc:
        # Recorded, not raised: one bad point must not stop a 45-minute sweep.
        d = {"kp": kp, "ki": ki, "error": str(exc), "wall_time_s": time.monotonic() - t0, **pred}
    (out / "onset.json").parent.mkdir(parents=True, exist_ok=True)
    (out / "onset.json").write_text(json.dumps(finite_or_none(d), indent=2))
    return d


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
    points: Iterable[tuple[float, float]],
    out_dir: Path,
    *,
    base: RunSettings | None = None,
    workers: int = 2,
    rtol: float = 1e-4,
    stop: threading.Event | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Find the onset at every grid point; returns the rows of the table (grid order).

    Parameters
    ----------
    points : iterable of (kp, ki)
        The grid.
    out_dir : pathlib.Path
        Results: ``points/<key>/`` per point, ``sweep.csv`` and ``sweep.json``.
    base : RunSettings, optional
        Everything but the gains (default: lockstep, 1 kHz, backward).
    workers : int
        Points run side by side.
    rtol : float
        Relative tolerance of each search (1e-4 is 5 times finer than the 0.05 % tolerance).
    stop : threading.Event, optional
        Set it to stop starting new points (the running ones finish).
    """
    base = base or RunSettings()
    grid = list(dict.fromkeys(points))
    out_dir.mkdir(parents=True, exist_ok=True)
    results: dict[tuple[float, float], dict[str, Any]] = {}
    todo = []
    for kp, ki in grid:
        f = out_dir / "points" / point_key(kp, ki) / "onset.json"
        if f.is_file():
            try:
                results[(kp, ki)] = json.loads(f.read_text())
                continue
            except json.JSONDecodeError:
                pass  # a file cut by a crash: run the point again
        todo.append((kp, ki))
    bar = _Progress(len(grid), len(results))
    with ThreadPoolExecutor(max(1, workers)) as pool:
        futures = {}
        for kp, ki in todo:
            if stop is not None and stop.is_set():
                break
            folder = out_dir / "points" / point_key(kp, ki)
            futures[pool.submit(_run_point, base, kp, ki, folder, rtol)] = (kp, ki)
        for fut in as_completed(futures):
            # Collected in this thread only, as the points finish: no lock needed.
            kp, ki = futures[fut]
            results[(kp, ki)] = fut.result()
            _write_table(out_dir, [results[p] for p in grid if p in results])
            (progress or bar.update)(point_key(kp, ki))
            if stop is not None and stop.is_set():
                for other in futures:
                    other.cancel()
    if bar.tty:
        sys.stderr.write("\n")
    rows = [results[p] for p in grid if p in results]
    _write_table(out_dir, rows)
    return rows


def _write_table(out_dir: Path, rows: list[dict[str, Any]]) -> None:
    table = [_row(r) for r in rows]
    with (out_dir / "sweep.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in table:
            w.writerow({k: "" if v is None else v for k, v in r.items()})
    (out_dir / "sweep.json").write_text(json.dumps(finite_or_none(table), indent=1))
