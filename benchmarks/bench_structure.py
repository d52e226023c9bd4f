"""Structure benchmark: the 5-storey loop in lockstep with three sensor channels, and one onset.

1. Real-time factor: document 001's Fig. 13 layout (force on storey 3; sensors 2, 4 and 5 with
   a = 1, −1, 1 and T = 0.025, 0.0835, 0.055 s; velocity feedback, μ = 10) on the damped
   ``udwadia5`` frame at ``--rate`` Hz, recorded, for ``--duration`` simulated s: eight OS
   processes (plant, controller, three channel relays, the command relay, the recorder and the
   time owner). Printed: the time owner's real-time factor (sim / wall from the start grant to
   the end; median, min, max over ``--repeats``) and the launcher's wall time per run.
2. One gain onset (``--onset``): μ_obs of Ex. 6.1 (T4 = 0.018 s) found by the lockstep search,
   and the wall time it took.

Targets: real-time factor ≥ 2× at 1 kHz with three channels; one gain onset ≤ 90 s.

Run: ``.venv/bin/python benchmarks/bench_structure.py [--rate 1000] [--duration 5]
[--repeats 3] [--onset] [--json]`` (uses the installed node executables).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from ncs_testbed.margins.structure.layout import Sensor
from ncs_testbed.ros.lockstep_run import run_lockstep
from ncs_testbed.structure_spec import StructureSpec

RTF_TARGET = 2.0
ONSET_TARGET_S = 90.0
FIG13 = (Sensor(2, 1.0, 0.025), Sensor(4, -1.0, 0.0835), Sensor(5, 1.0, 0.055))


def rtf_runs(rate: float, duration: float, repeats: int) -> dict[str, object]:
    """Real-time factors of ``repeats`` fresh lockstep runs of the Fig. 13 layout."""
    rtf, wall = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            out = Path(tmp) / f"run{i}"
            spec = StructureSpec(
                actuator=3, sensors=FIG13, mu=10.0, k1=1.0, rate_hz=rate,
                initial_velocity=(0.0, 0.0, 0.0, 0.0, 0.1), time_mode="lockstep",
                duration=duration, record=str(out / "run.mcap"),
            )  # fmt: skip
            t0 = time.monotonic()
            result = run_lockstep(spec, out)
            wall.append(time.monotonic() - t0)
            rtf.append(float(result.report["real_time_factor"]))
    return {
        "rate_hz": rate,
        "duration_s": duration,
        "channels": len(FIG13),
        "rtf_median": statistics.median(rtf),
        "rtf_min": min(rtf),
        "rtf_max": max(rtf),
        "launcher_wall_s_median": statistics.median(wall),
        "target": RTF_TARGET,
    }


def one_onset() -> dict[str, object]:
    """μ_obs of Ex. 6.1 at T4 = 0.018 s and the wall time of the search."""
    from ncs_testbed.experiments.structure_onset import find_structure_onset
    from ncs_testbed.experiments.structure_runner import StructureRunSettings

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        result = find_structure_onset(StructureRunSettings(), Path(tmp), over="mu")
        wall = time.monotonic() - t0
    return {
        "mu_obs": result.value,
        "mu_star_sampled": result.predictions.get("mu_star_sampled"),
        "runs": len(result.runs),
        "wall_s": wall,
        "target_s": ONSET_TARGET_S,
    }


def main() -> None:
    """Parse the options, run, print."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--onset", action="store_true", help="also time one gain onset")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    out: dict[str, object] = {
        "host": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "lockstep": rtf_runs(args.rate, args.duration, args.repeats),
    }
    if args.onset:
        out["onset"] = one_onset()
    if args.json:
        print(json.dumps(out, indent=2))
        return
    r = out["lockstep"]
    print(
        f"structure lockstep, {r['channels']} channels at {r['rate_hz']:g} Hz, "
        f"{r['duration_s']:g} s simulated: real-time factor median {r['rtf_median']:.2f} "
        f"(min {r['rtf_min']:.2f}, max {r['rtf_max']:.2f}; target ≥ {RTF_TARGET:g}); "
        f"launcher wall {r['launcher_wall_s_median']:.1f} s per run"
    )
    if args.onset:
        o = out["onset"]
        print(
            f"gain onset (Ex. 6.1, T4 = 0.018 s): μ_obs = {o['mu_obs']:.6f} "
            f"(μ*_h = {o['mu_star_sampled']}), {o['runs']} runs in {o['wall_s']:.1f} s "
            f"(target ≤ {ONSET_TARGET_S:g} s)"
        )


if __name__ == "__main__":
    main()
