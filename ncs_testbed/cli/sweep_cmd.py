"""``ncs-testbed sweep``: the observed onset over a grid, against τ* and τ*_h.

``--grid`` is ``paper``, a CSV of kp,ki or a YAML grid over any parameter of a run
(:mod:`ncs_testbed.experiments.grid`); ``--scheduler`` runs the points here (``local:N``, the
default, a thread pool) or on a ``dask.distributed`` cluster (its scheduler's address).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

from ncs_nodekit.stop import on_first_signal
from ncs_testbed.cli._common import emit_json
from ncs_testbed.cli.values import bounded, positive_count
from ncs_testbed.experiments.capacity import default_workers
from ncs_testbed.experiments.grid import load_points
from ncs_testbed.experiments.onset import OnsetError, find_onset, predictions, with_duration
from ncs_testbed.experiments.runner import RunSettings
from ncs_testbed.experiments.sweep import parse_scheduler, run_sweep
from ncs_testbed.ros.lockstep_run import LockstepRunError
from pi_controller.law import INTEGRATORS

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` subparser."""
    p = sub.add_parser(
        "sweep",
        help="the observed onset over a gain grid (document 000's Table), in parallel",
        description="Run `ncs-testbed onset` (lockstep) at every point of a grid, in "
        "parallel on separate ROS_DOMAIN_IDs, here or on a Dask cluster. Points already in "
        "--out are skipped (resume). See docs/sweeps.md.",
    )
    p.add_argument(
        "--grid",
        default="paper",
        help="'paper' (5 × 30), a CSV with kp,ki, or a YAML grid (.yaml: axes and fixed values "
        "of any run parameter, see config/grids/); the grid's values win over the options",
    )
    p.add_argument(
        "--workers", type=positive_count, default=None, help="points side by side (1 per 2 CPUs)"
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="'local:N' (N points side by side here; the default, with --workers) or the "
        "address of a dask.distributed scheduler (tcp://HOST:8786) whose workers run the points",
    )
    p.add_argument("--out", default="results/sweep", help="output folder (results/sweep)")
    p.add_argument("--motor", default="ayasun", help="motor preset (ayasun)")
    p.add_argument(
        "--sample-period", type=bounded(1 / 20000, 1.0), default=1e-3, help="h, s (0.001)"
    )
    p.add_argument("--integrator", choices=INTEGRATORS, default="backward")
    p.add_argument(
        "--rtol", type=bounded(0.0, 0.1), default=1e-4, help="relative tolerance per point (1e-4)"
    )
    p.add_argument(
        "--pair",
        type=bounded(0.0, 1000.0),
        nargs=2,
        default=(0.3, 1.0),
        metavar=("KP", "KI"),
        help="gain pair whose full onset (three delays, σ(τ), quality) the report shows",
    )
    p.add_argument("--no-pair", action="store_true", help="no detailed gain pair")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Sweep, then the figures and the report."""
    kind, n = parse_scheduler(args.scheduler)  # ValueError: exit 2 before anything runs
    base = RunSettings(
        motor=args.motor, rate_hz=1.0 / args.sample_period, integrator=args.integrator
    )
    # The options' types have checked every number's range; the grid checks its own points.
    points = load_points(args.grid, base)
    from ncs_testbed.experiments.report import write_sweep_report  # matplotlib only here

    out = Path(args.out)
    workers = (n if isinstance(n, int) else None) or args.workers or default_workers()
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, on_first_signal(stop.set))
    t0 = time.monotonic()
    try:
        rows = run_sweep(
            points,
            out,
            base=base,
            workers=workers,
            rtol=args.rtol,
            stop=stop,
            scheduler=args.scheduler if kind == "dask" else None,
        )
        pair = None
        if not args.no_pair and not stop.is_set():
            settings = replace(base, kp=args.pair[0], ki=args.pair[1])
            settings = with_duration(settings, predictions(settings)["omega_sampled"])
            try:
                pair = find_onset(settings, out / "pair", workers=workers)
            except (OnsetError, LockstepRunError, RuntimeError) as exc:
                print(f"ncs-testbed sweep: the detailed pair failed: {exc}", file=sys.stderr)
    finally:
        signal.signal(signal.SIGINT, previous)
    write_sweep_report(rows, out, pair=pair)
    if stop.is_set():
        print(f"ncs-testbed sweep: interrupted; run it again to resume ({out})", file=sys.stderr)
        return 130
    ok = [r for r in rows if isinstance(r.get("tau_observed"), float)]
    if args.json:
        emit_json(rows)
    else:
        worst = max((abs(r["rel_diff_tau_star_sampled"]) for r in ok), default=math.nan)
        print(
            f"{len(ok)}/{len(rows)} points with an observed onset in "
            f"{(time.monotonic() - t0) / 60:.1f} min; largest |τ_obs − τ*_h|/τ*_h = "
            f"{worst * 100:.2e} %; table {out / 'sweep.csv'}, report {out / 'report.md'}"
        )
    return 0 if len(ok) == len(rows) else 1
