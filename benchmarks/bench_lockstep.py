"""Lockstep (sim-time) benchmark: how much faster than real time the whole loop runs.

For each sample rate, the full loop (motor, PI controller, both relays, the recorder and the
time owner ``lockstep_clock``, six OS processes in their own ``ROS_DOMAIN_ID``) runs in lockstep
for ``--duration`` simulated seconds with a constant feedforward delay τ (``--delay``) and the
recording on (to a temporary MCAP file; ``--no-record`` leaves the recorder out). Every run is
``--repeats`` times, each with fresh processes.

Printed per rate: the simulated time; the time owner's wall time from the start grant to the
end (median over the repeats); its real-time factor, sim / wall (median, min, max); the
launcher's wall time, which includes process start-up and discovery (median); and the loop
messages per owner wall second, with 4 loop messages per sample (state, measurement, command,
delayed command) and ``duration · rate + 1`` samples (both ends included).

Targets: real-time factor ≥ 5× at 1 kHz with τ = 47 ms and the recording on; stretch 10×.

Run: ``.venv/bin/python benchmarks/bench_lockstep.py [--rates 250 1000 4000] [--duration 10]
[--delay 0.047] [--repeats 3] [--no-record] [--json]`` (a few minutes; uses the installed node
executables, so reinstall after changing a node).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from ncs_testbed.ros.lockstep_run import LockstepRunError, run_lockstep
from ncs_testbed.spec import LoopSpec, RelaySpec

MESSAGES_PER_SAMPLE = 4
RTF_TARGET_1KHZ = 5.0
RTF_STRETCH = 10.0


@dataclass
class RateResult:
    """The repeats of one rate."""

    rate_hz: float
    duration: float
    sim_s: list[float] = field(default_factory=list)
    owner_wall_s: list[float] = field(default_factory=list)
    rtf: list[float] = field(default_factory=list)
    launcher_wall_s: list[float] = field(default_factory=list)
    mcap_bytes: list[int] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    @property
    def samples(self) -> int:
        """Motor samples in the run (t = 0 and t = duration both included)."""
        return round(self.duration * self.rate_hz) + 1

    def summary(self) -> dict:
        """Medians and ranges over the successful repeats (None where nothing succeeded)."""
        ok = bool(self.rtf)
        med = statistics.median
        owner = med(self.owner_wall_s) if ok else None
        messages = MESSAGES_PER_SAMPLE * self.samples
        return {
            "rate_hz": self.rate_hz,
            "sim_s": med(self.sim_s) if ok else None,
            "samples": self.samples,
            "messages": messages,
            "repeats_ok": len(self.rtf),
            "repeats_failed": len(self.errors),
            "owner_wall_s_median": owner,
            "rtf_median": med(self.rtf) if ok else None,
            "rtf_min": min(self.rtf) if ok else None,
            "rtf_max": max(self.rtf) if ok else None,
            "launcher_wall_s_median": med(self.launcher_wall_s) if ok else None,
            "messages_per_wall_s": messages / owner if ok and owner else None,
            "mcap_bytes_median": med(self.mcap_bytes) if self.mcap_bytes else None,
            "owner_wall_s": self.owner_wall_s,
            "rtf": self.rtf,
            "launcher_wall_s": self.launcher_wall_s,
            "errors": self.errors,
        }


def one_run(rate: float, duration: float, delay: float, record: bool, workdir: Path) -> dict:
    """Run the loop once in lockstep; return the owner's report and the launcher's wall time.

    Raises
    ------
    LockstepRunError
        If a node exits or the time owner aborts.
    """
    mcap = workdir / "run.mcap"
    spec = LoopSpec(
        time_mode="lockstep",
        duration=duration,
        rate_hz=rate,
        feedforward=RelaySpec(delay=delay),
        record=str(mcap) if record else None,
    )
    run = run_lockstep(spec, workdir)
    return {
        "report": run.report,
        "launcher_wall_s": run.wall_time_s,
        "mcap_bytes": mcap.stat().st_size if record and mcap.is_file() else None,
    }


def measure(args: argparse.Namespace) -> list[RateResult]:
    """Every rate, ``args.repeats`` times, each run in its own temporary folder."""
    results = []
    for rate in args.rates:
        res = RateResult(rate, args.duration)
        for i in range(args.repeats):
            with tempfile.TemporaryDirectory(prefix=f"bench_lockstep_{int(rate)}_") as tmp:
                try:
                    r = one_run(rate, args.duration, args.delay, not args.no_record, Path(tmp))
                except LockstepRunError as exc:
                    res.errors.append(str(exc))
                    _progress(args, f"{rate:g} Hz run {i + 1}: FAILED ({str(exc).splitlines()[0]})")
                    continue
            report = r["report"]
            res.sim_s.append(float(report["sim_time_s"]))
            res.owner_wall_s.append(float(report["wall_time_s"]))
            res.rtf.append(float(report["real_time_factor"]))
            res.launcher_wall_s.append(r["launcher_wall_s"])
            if r["mcap_bytes"] is not None:
                res.mcap_bytes.append(r["mcap_bytes"])
            _progress(
                args,
                f"{rate:g} Hz run {i + 1}: RTF {res.rtf[-1]:.2f}, owner {res.owner_wall_s[-1]:.2f}"
                f" s, launcher {r['launcher_wall_s']:.2f} s",
            )
        results.append(res)
    return results


def _progress(args: argparse.Namespace, text: str) -> None:
    if not args.json:
        print(f"  . {text}", flush=True)


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def print_table(results: list[RateResult], args: argparse.Namespace) -> None:
    """The summary table, then the target check and any errors in full."""
    record = "off" if args.no_record else "on"
    print(
        f"# lockstep, τ_F = {args.delay * 1e3:g} ms (constant), recording {record}, "
        f"{args.repeats} repeat(s); {os.cpu_count()} CPUs, Python {platform.python_version()}"
    )
    print(
        f"{'rate_hz':>8} {'sim s':>6} {'owner wall s':>13} {'RTF med':>8} {'RTF min':>8} "
        f"{'RTF max':>8} {'launcher s':>11} {'msg/wall s':>11} {'ok':>4}"
    )
    for res in results:
        s = res.summary()
        print(
            f"{res.rate_hz:8g} {_fmt(s['sim_s'], '6.1f')} {_fmt(s['owner_wall_s_median'], '13.2f')}"
            f" {_fmt(s['rtf_median'], '8.2f')} {_fmt(s['rtf_min'], '8.2f')}"
            f" {_fmt(s['rtf_max'], '8.2f')} {_fmt(s['launcher_wall_s_median'], '11.2f')}"
            f" {_fmt(s['messages_per_wall_s'], '11.0f')} {s['repeats_ok']:>2}/{args.repeats}"
        )
    at_1k = [r.summary() for r in results if r.rate_hz == 1000.0 and r.rtf]
    if at_1k and not args.no_record and abs(args.delay - 0.047) < 1e-12:
        rtf = at_1k[0]["rtf_median"]
        verdict = "meets" if rtf >= RTF_TARGET_1KHZ else "MISSES"
        stretch = "meets" if rtf >= RTF_STRETCH else "misses"
        print(
            f"1 kHz, τ = 47 ms, recording on: median RTF {rtf:.2f} {verdict} the "
            f"{RTF_TARGET_1KHZ:g}× target ({stretch} the {RTF_STRETCH:g}× stretch)"
        )
    for res in results:
        for i, err in enumerate(res.errors):
            print(f"\n# {res.rate_hz:g} Hz, failed run {i + 1}:\n{err}")


def main() -> None:
    """Parse the options, run every rate, print the table (or JSON)."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--rates", type=float, nargs="+", default=[250.0, 1000.0, 4000.0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated s per run")
    ap.add_argument("--delay", type=float, default=0.047, help="feedforward delay τ_F, s")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-record", action="store_true", help="run without the recorder")
    ap.add_argument("--json", action="store_true", help="print the results as JSON only")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    start = time.monotonic()
    results = measure(args)
    if args.json:
        doc = {
            "delay_s": args.delay,
            "duration_s": args.duration,
            "record": not args.no_record,
            "repeats": args.repeats,
            "cpus": os.cpu_count(),
            "results": [r.summary() for r in results],
            "bench_wall_s": time.monotonic() - start,
        }
        print(json.dumps(doc, indent=2))
    else:
        print_table(results, args)
        print(f"# benchmark wall time {time.monotonic() - start:.0f} s")


if __name__ == "__main__":
    main()
