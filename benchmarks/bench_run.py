"""Whole-process benchmark: one lockstep ``ncs-testbed run``, from the shell's view.

It runs ``.venv/bin/ncs-testbed run --time-mode lockstep --duration D --feedforward-delay τ
--out DIR --no-status`` ``--repeats`` times (fresh processes each time: the command line, the
run metadata, six node processes, the loop, the teardown and the printed summary) and prints,
per repeat and as the median:

- whole: the command's wall time (s) and its real-time factor D / whole (target ≥ 3×);
- loop: the time owner's wall time from the start grant to the end (s), from its report;
- before and after: the wall time before the loop started and after it ended (s). The owner
  writes its report when the loop ends, so the report file's modification time splits the
  rest: before = (mtime − loop) − command start, after = command end − mtime.

Run: ``.venv/bin/python benchmarks/bench_run.py [--duration 10] [--delay 0.047] [--repeats 3]``
(uses the installed command and nodes: re-run the bootstrap after changing the code).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WHOLE_TARGET = 3.0


def one_run(duration: float, delay: float, out: Path) -> dict[str, float]:
    """Time one ``ncs-testbed run``; the figures of the module docstring (s, and the factor)."""
    command = Path(sys.executable).with_name("ncs-testbed")
    argv = [str(command), "run", "--time-mode", "lockstep", "--duration", f"{duration:g}"]
    argv += ["--feedforward-delay", f"{delay:g}", "--out", str(out), "--no-status"]
    start = time.time()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.time()
    report_file = out / "lockstep_report.json"
    loop = float(json.loads(report_file.read_text())["wall_time_s"])
    written = os.stat(report_file).st_mtime
    return {
        "whole": end - start,
        "factor": duration / (end - start),
        "loop": loop,
        "before": written - loop - start,
        "after": end - written,
    }


def main() -> None:
    """Parse the arguments, run, print."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--duration", type=float, default=10.0, help="simulated s (default 10)")
    ap.add_argument("--delay", type=float, default=0.047, help="feedforward delay, s")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            rows.append(one_run(args.duration, args.delay, Path(tmp) / f"run{i}"))
            r = rows[-1]
            print(
                f"  run {i + 1}: whole {r['whole']:.2f} s ({r['factor']:.2f}× real time): "
                f"before {r['before']:.2f} s, loop {r['loop']:.2f} s, after {r['after']:.2f} s",
                flush=True,
            )
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    verdict = "meets" if med["factor"] >= WHOLE_TARGET else "misses"
    print(
        f"lockstep run of {args.duration:g} s, whole process: median {med['whole']:.2f} s = "
        f"{med['factor']:.2f}× real time ({verdict} the {WHOLE_TARGET:g}× target); before the "
        f"loop {med['before']:.2f} s, loop {med['loop']:.2f} s, after {med['after']:.2f} s"
    )


if __name__ == "__main__":
    main()
