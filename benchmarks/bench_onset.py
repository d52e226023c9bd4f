"""Onset benchmark: the wall time of one observed-onset search, and of the paper's gain grid.

``one``: ``ncs-testbed onset`` for the default loop (Kp = 0.3, Ki = 1.0, lockstep, h = 1 ms),
``--repeats`` times, with the figures' extra runs (the main job) and without them (the search
alone), its loop's processes reused between runs (the default) and, with ``--fresh``, also
started for every run (``--fresh-processes``). Targets: the search alone ≤ 12 s; the main job,
figures included, ≤ 20 s.

``grid``: ``ncs-testbed sweep --grid paper`` (150 points; the sweep's default workers, one
point at a time on 2 cores, or ``--grid-workers N``), timed. Target: ≤ 10 min on 2 cores. Run
it on its own (``--grid``).

Both print the wall times, the runs used and the largest |τ_obs − τ*_h| / τ*_h.

Run: ``.venv/bin/python benchmarks/bench_onset.py [--repeats 2] [--grid] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXE = str(Path(sys.executable).parent / "ncs-testbed")
ONE_TARGET_S = 12.0
MAIN_JOB_TARGET_S = 20.0
GRID_TARGET_MIN = 10.0


def _onset(out: Path, figures: bool, fresh: bool) -> tuple[float, dict]:
    argv = [EXE, "onset", "--json", "--out", str(out)] + ([] if figures else ["--no-figures"])
    argv += ["--fresh-processes"] if fresh else []
    t0 = time.monotonic()
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    wall = time.monotonic() - t0
    if done.returncode != 0:
        raise SystemExit(f"onset failed ({done.returncode}): {done.stderr}")
    return wall, json.loads(done.stdout)


def bench_one(repeats: int, base: Path, fresh_too: bool) -> None:
    """Print the wall time of the search alone and of the main job."""
    print("# one onset, Kp = 0.3, Ki = 1.0, lockstep, h = 1 ms (wall s, median of repeats)")
    print(f"{'case':40s} {'wall s':>8s} {'min':>7s} {'max':>7s} {'runs':>5s} {'|Δτ|/τ*_h':>11s}")
    cases = [
        (False, False, "search only", ONE_TARGET_S),
        (True, False, "main job (figures, report)", MAIN_JOB_TARGET_S),
    ]
    if fresh_too:
        cases += [
            (False, True, "search only, fresh processes", ONE_TARGET_S),
            (True, True, "main job, fresh processes", MAIN_JOB_TARGET_S),
        ]
    for figures, fresh, name, target in cases:
        walls, gaps, runs = [], [], []
        for i in range(repeats):
            tag = f"{'main' if figures else 'search'}{'_fresh' if fresh else ''}{i}"
            wall, d = _onset(base / tag, figures, fresh)
            walls.append(wall)
            gaps.append(abs(d["rel_diff_tau_star_sampled"]))
            runs.append(len(d["runs"]) + len(d["extra_runs"]))
        print(
            f"{name:40s} {statistics.median(walls):8.1f} {min(walls):7.1f} {max(walls):7.1f} "
            f"{statistics.median(runs):5.0f} {max(gaps):11.2e}  (target ≤ {target:g} s: "
            f"{'met' if statistics.median(walls) <= target else 'MISSED'})"
        )


def bench_grid(out: Path, workers: int | None) -> None:
    """Run the paper grid and print its time and its largest gap."""
    argv = [EXE, "sweep", "--grid", "paper", "--out", str(out)]
    argv += ["--workers", str(workers)] if workers else []
    t0 = time.monotonic()
    done = subprocess.run(argv, check=False)
    minutes = (time.monotonic() - t0) / 60
    with (out / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    ok = [r for r in rows if r["tau_observed"]]
    gap = max(abs(float(r["rel_diff_tau_star_sampled"])) for r in ok) if ok else float("nan")
    runs = sum(int(r["runs"] or 0) for r in rows)
    print(
        f"# paper grid: {len(ok)}/{len(rows)} points, {runs} search runs, {minutes:.1f} min "
        f"(target ≤ {GRID_TARGET_MIN:g} min: {'met' if minutes <= GRID_TARGET_MIN else 'MISSED'}), "
        f"largest |τ_obs − τ*_h|/τ*_h = {gap:.2e}; exit code {done.returncode}"
    )


def main() -> None:
    """Parse the options and run the benchmarks."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--grid", action="store_true", help="also sweep the paper grid (~10–15 min)")
    p.add_argument("--grid-workers", type=int, default=None, help="the sweep's --workers")
    p.add_argument("--fresh", action="store_true", help="also with fresh processes per run")
    p.add_argument("--out", default=None, help="keep the outputs here (default: a temp dir)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.out or tmp)
        bench_one(args.repeats, base, args.fresh)
        if args.grid:
            bench_grid(base / "grid", args.grid_workers)


if __name__ == "__main__":
    main()
