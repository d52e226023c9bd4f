"""Repeated wall-mode onsets: the interval's half-width, its wall time, and the prediction inside.

For each gain pair, runs ``ncs-testbed onset --time-mode wall`` (the installed command: run
``bash scripts/bootstrap.sh`` after changing the code) ``--repeats`` times, one after another,
and prints per onset the loop delay at the onset τ_loop (configured + measured latency), its
95 % interval and half-width as a fraction of τ*_h, the prediction for the loop as it ran
(τ*_h at its mean sample interval) and whether it lies in the interval, the configured onset
τ_obs with its interval, the latency and the wall time; then how many onsets met each
acceptance figure (half-width ≤ 1 % of τ*_h within 5 minutes, the prediction inside).

    .venv/bin/python benchmarks/bench_wall_onset.py --repeats 5
    .venv/bin/python benchmarks/bench_wall_onset.py --gains 0.3,1.0 0.5,0.8 --repeats 2
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXE = str(Path(sys.executable).parent / "ncs-testbed")


def one_onset(kp: float, ki: float, out: Path, budget: int) -> dict:
    """One wall-mode onset's JSON (and its wall time, s, under ``bench_wall_s``)."""
    t0 = time.monotonic()
    done = subprocess.run(
        [EXE, "onset", "--time-mode", "wall", "--kp", str(kp), "--ki", str(ki),
         "--max-runs", str(budget), "--json", "--out", str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"onset failed: {done.stderr.strip()}")
    d = json.loads(done.stdout)
    d["bench_wall_s"] = time.monotonic() - t0
    return d


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gains", nargs="+", default=["0.3,1.0"], help="Kp,Ki pairs (0.3,1.0)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--budget", type=int, default=40, help="runs per onset (40)")
    p.add_argument("--out", default=None, help="keep the onsets' folders here")
    args = p.parse_args()
    root = Path(args.out or tempfile.mkdtemp(prefix="bench_wall_onset-"))
    for pair in args.gains:
        kp, ki = (float(v) for v in pair.split(","))
        print(f"# Kp = {kp:g}, Ki = {ki:g}: {args.repeats} wall-mode onsets, budget {args.budget}")
        print(
            f"{'#':>2} {'τ_loop ms':>9} {'95 % interval ms':>19} {'±% τ*_h':>8} "
            f"{'τ*_h(h̄) ms':>10} {'inside':>6} {'τ_obs ms':>9} {'95 % interval ms':>19} "
            f"{'runs':>4} {'wall s':>7} {'latency ms':>10}"
        )
        met_width = inside = 0
        for i in range(1, args.repeats + 1):
            d = one_onset(kp, ki, root / f"kp{kp:g}_ki{ki:g}_{i}", args.budget)
            interval, configured = (
                f"{lo * 1e3:.3f}–{hi * 1e3:.3f}" if lo is not None and hi is not None
                else "not bounded"
                for lo, hi in (d["tau_loop_observed_ci"], d["tau_observed_ci"])
            )  # fmt: skip
            rel = d["relative_halfwidth"]
            ok_width = rel is not None and rel <= 0.01 and d["wall_time_s"] <= 300
            met_width += ok_width
            inside += bool(d["prediction_inside"])
            print(
                f"{i:>2} {d['tau_loop_observed'] * 1e3:>9.3f} {interval:>19} "
                f"{(rel or float('nan')) * 100:>8.2f} {d['predicted_loop'] * 1e3:>10.3f} "
                f"{'yes' if d['prediction_inside'] else 'NO':>6} "
                f"{d['tau_observed'] * 1e3:>9.3f} {configured:>19} {len(d['runs']):>4} "
                f"{d['wall_time_s']:>7.1f} {d['latency_extra_s'] * 1e3:>10.3f}",
                flush=True,
            )
        tau_h = d["tau_star_sampled"]
        print(
            f"  τ*_h = {tau_h * 1e3:.3f} ms; half-width ≤ 1 % within 300 s: {met_width} of "
            f"{args.repeats}; prediction inside: {inside} of {args.repeats}\n"
        )
    print(f"folders: {root}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
