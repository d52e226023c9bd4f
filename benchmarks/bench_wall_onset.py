"""Repeated wall-mode onsets: the interval's half-width, its wall time, and the prediction inside.

For each gain pair, runs ``ncs-testbed onset --time-mode wall`` (the installed command: run
``bash scripts/bootstrap.sh`` after changing the code) ``--repeats`` times, one after another,
and prints per onset the loop delay at the onset τ_loop (configured + measured latency), its
95 % interval and half-width as a fraction of τ*_h, τ*_h at the runs' mean sample interval
(the loop at mean timing) and whether it lies in the interval, the shift of the runs' replayed
timing, the prediction for the loop as it ran (the two together) and whether it lies in the
interval, the configured onset
τ_obs with its interval, the latency and the wall time; then how many onsets met each
acceptance figure (half-width ≤ 1 % of τ*_h within 5 minutes, the prediction inside).

    .venv/bin/python benchmarks/bench_wall_onset.py --repeats 5
    .venv/bin/python benchmarks/bench_wall_onset.py --gains 0.3,1.0 0.5,0.8 --repeats 2
    .venv/bin/python benchmarks/bench_wall_onset.py --two-hosts --repeats 5   # as root

``--two-hosts`` runs each onset across two network namespaces joined by a veth pair
(:func:`ncs_testbed.ros.netns.namespace_pair`): the motor in one, the onset command with the
controller, the relays and the recorder in the other (``--motor-netns``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

from ncs_testbed.ros.netns import namespace_pair

EXE = str(Path(sys.executable).parent / "ncs-testbed")


def _nodes_in(namespace: str) -> set[str]:
    """Names of the loop's node executables running in a network namespace now."""
    done = subprocess.run(
        ["ip", "netns", "pids", namespace], capture_output=True, text=True, check=False
    )
    names = set()
    for pid in done.stdout.split():
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        names |= {Path(a.decode()).name for a in argv if a} & NODES
    return names


NODES = {"dc_motor_sim", "pi_controller", "delay_relay", "recorder"}


def one_onset(kp: float, ki: float, out: Path, budget: int, pair=None) -> dict:
    """One wall-mode onset's JSON (and its wall time, s, under ``bench_wall_s``).

    With a namespace ``pair`` the motor runs in its first namespace, the rest in its second;
    which nodes were seen in each, polled every 2 s, is under ``bench_nodes_seen``.
    """
    t0 = time.monotonic()
    where = [] if pair is None else pair.exec_prefix(pair.b)
    hosts = [] if pair is None else ["--motor-netns", pair.a]
    seen: dict[str, set[str]] = {} if pair is None else {pair.a: set(), pair.b: set()}
    # Files, not pipes: a pipe nobody reads while polling fills up and blocks the onset.
    with tempfile.TemporaryFile("w+") as stdout, tempfile.TemporaryFile("w+") as stderr:
        proc = subprocess.Popen(
            [*where, EXE, "onset", "--time-mode", "wall", "--kp", str(kp), "--ki", str(ki),
             "--max-runs", str(budget), "--json", "--out", str(out), *hosts],
            stdout=stdout, stderr=stderr, text=True,
        )  # fmt: skip
        while proc.poll() is None:
            for ns in seen:
                seen[ns] |= _nodes_in(ns)
            time.sleep(2.0)
        stdout.seek(0)
        stderr.seek(0)
        done = subprocess.CompletedProcess(proc.args, proc.returncode, stdout.read(), stderr.read())
    if done.returncode != 0:
        raise RuntimeError(f"onset failed: {done.stderr.strip()}")
    d = json.loads(done.stdout)
    d["bench_wall_s"] = time.monotonic() - t0
    d["bench_nodes_seen"] = {ns: sorted(names) for ns, names in seen.items()}
    return d


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gains", nargs="+", default=["0.3,1.0"], help="Kp,Ki pairs (0.3,1.0)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--budget", type=int, default=40, help="runs per onset (40)")
    p.add_argument("--out", default=None, help="keep the onsets' folders here")
    p.add_argument(
        "--two-hosts",
        action="store_true",
        help="motor in one network namespace, the rest in another",
    )
    args = p.parse_args()
    root = Path(args.out or tempfile.mkdtemp(prefix="bench_wall_onset-"))
    with namespace_pair() if args.two_hosts else nullcontext() as hosts:
        for gains in args.gains:
            kp, ki = (float(v) for v in gains.split(","))
            onsets(kp, ki, args.repeats, args.budget, root, hosts)
    print(f"folders: {root}")
    return 0


def onsets(kp: float, ki: float, repeats: int, budget: int, root: Path, hosts) -> None:
    """Print ``repeats`` onsets of one gain pair, and how many met each acceptance figure."""
    layout = "" if hosts is None else ", motor and the rest in two network namespaces"
    print(f"# Kp = {kp:g}, Ki = {ki:g}: {repeats} wall-mode onsets, budget {budget}{layout}")
    print(
        f"{'#':>2} {'τ_loop ms':>9} {'95 % interval ms':>19} {'±% τ*_h':>8} "
        f"{'τ*_h(h̄) ms':>10} {'in':>3} {'timing ms':>9} {'predicted':>9} {'inside':>6} "
        f"{'τ_obs ms':>9} {'95 % interval ms':>19} "
        f"{'runs':>4} {'wall s':>7} {'latency ms':>10}"
    )
    met_width = inside = mean_inside = 0
    for i in range(1, repeats + 1):
        d = one_onset(kp, ki, root / f"kp{kp:g}_ki{ki:g}_{i}", budget, hosts)
        interval, configured = (
            f"{lo * 1e3:.3f}–{hi * 1e3:.3f}" if lo is not None and hi is not None
            else "not bounded"
            for lo, hi in (d["tau_loop_observed_ci"], d["tau_observed_ci"])
        )  # fmt: skip
        rel = d["relative_halfwidth"]
        met_width += rel is not None and rel <= 0.01 and d["wall_time_s"] <= 300
        inside += bool(d["prediction_inside"])
        mean_inside += bool(d["mean_timing_inside"])
        print(
            f"{i:>2} {d['tau_loop_observed'] * 1e3:>9.3f} {interval:>19} "
            f"{(rel or float('nan')) * 100:>8.2f} {d['predicted_mean_timing'] * 1e3:>10.3f} "
            f"{'yes' if d['mean_timing_inside'] else 'no':>3} "
            f"{d['timing_shift_s'] * 1e3:>+9.4f} {d['predicted_loop'] * 1e3:>9.3f} "
            f"{'yes' if d['prediction_inside'] else 'NO':>6} "
            f"{d['tau_observed'] * 1e3:>9.3f} {configured:>19} {len(d['runs']):>4} "
            f"{d['wall_time_s']:>7.1f} {d['latency_extra_s'] * 1e3:>10.3f}",
            flush=True,
        )
        if hosts is not None:
            print(f"   nodes seen per namespace: {d['bench_nodes_seen']}", flush=True)
    print(
        f"  τ*_h = {d['tau_star_sampled'] * 1e3:.3f} ms; half-width ≤ 1 % within 300 s: "
        f"{met_width} of {repeats}; prediction inside: {inside} of {repeats} "
        f"(τ*_h(h̄) alone: {mean_inside} of {repeats})\n"
    )


if __name__ == "__main__":
    raise SystemExit(main())
