"""``ncs-testbed onset``: find the observed instability onset and set it beside τ* and τ*_h."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import threading
from dataclasses import replace
from datetime import datetime
from pathlib import Path

from ncs_testbed.cli._common import emit_result
from ncs_testbed.cli.onset_structure import add_onset_options, run_structure_onset
from ncs_testbed.cli.run import default_priority
from ncs_testbed.cli.structure_options import add_structure_options
from ncs_testbed.cli.values import bounded, positive, positive_count
from ncs_testbed.experiments.capacity import default_workers
from ncs_testbed.experiments.onset import OnsetError, find_onset, predictions, with_duration
from ncs_testbed.experiments.runner import RunSettings
from ncs_testbed.ros.lockstep_loop import reusing_loops
from ncs_testbed.ros.lockstep_run import LockstepRunError
from ncs_testbed.ros.netns import netns_prefix
from pi_controller.law import INTEGRATORS

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``onset`` subparser."""
    p = sub.add_parser(
        "onset",
        help="find the delay at which the ROS loop goes unstable, against τ* and τ*_h",
        description="Run the loop (separate ROS 2 processes over DDS, each run recorded to MCAP) "
        "at several delays, fit the dominant mode of the recorded speed, and solve σ(τ) = 0 "
        "by bracketing and secant steps.",
    )
    p.add_argument("--kp", type=bounded(0.0, 1000.0), default=0.3, help="proportional gain (0.3)")
    p.add_argument("--ki", type=bounded(0.0, 1000.0), default=1.0, help="integral gain (1.0)")
    p.add_argument("--motor", default="ayasun", help="motor preset (ayasun)")
    p.add_argument("--time-mode", choices=("lockstep", "wall"), default="lockstep")
    p.add_argument(
        "--sample-period", type=bounded(1 / 20000, 1.0), default=1e-3, help="h, s (0.001)"
    )
    p.add_argument("--integrator", choices=INTEGRATORS, default="backward")
    p.add_argument("--out", default=None, help="output folder (default results/onset-<time>)")
    p.add_argument(
        "--workers",
        type=positive_count,
        default=None,
        help="runs side by side (default: one per two CPUs)",
    )
    p.add_argument(
        "--duration",
        type=positive,
        default=None,
        help="length of each run, s (default: 12 periods of the predicted onset mode, "
        "fitted after two; docs/experiments.md)",
    )
    p.add_argument(
        "--rtol",
        type=bounded(0.0, 0.1),
        default=None,
        help="relative tolerance (1e-5 in lockstep; 2e-3 in wall mode, about the spread that "
        "timer jitter gives σ)",
    )
    p.add_argument(
        "--max-runs",
        type=positive_count,
        default=None,
        help="budget of search runs (10 in lockstep; 40 in wall mode, the first included)",
    )
    p.add_argument(
        "--target-halfwidth",
        type=bounded(0.0, 0.5, low_open=True),
        default=0.01,
        metavar="FRACTION",
        help="wall mode: stop once the 95 %% interval on τ_obs is at most this fraction of "
        "τ*_h wide on each side (0.01)",
    )
    p.add_argument(
        "--motor-netns",
        default=None,
        metavar="NAME",
        help="wall mode across two hosts: run the motor in this network namespace (ip netns), "
        "the other nodes where this command runs, with discovery over the subnet",
    )
    p.add_argument(
        "--no-figures", action="store_true", help="skip the extra runs of the figures and report"
    )
    p.add_argument(
        "--fresh-processes",
        action="store_true",
        help="lockstep: start the loop's processes for every run instead of reusing them",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument(
        "--system",
        choices=("motor", "structure"),
        default="motor",
        help="motor: document 000's loop, over the delay (default); structure: document 001's "
        "shear frame, over the gain μ or the delay scale (lockstep)",
    )
    add_structure_options(p, loop=False)
    p.add_argument(
        "--mu",
        type=bounded(0.0, 1e6, low_open=True),
        default=None,
        help="structure, --over delay: the fixed gain μ",
    )
    add_onset_options(p)
    p.set_defaults(run=run)


def settings_from_args(args: argparse.Namespace) -> RunSettings:
    """The run settings the options describe (raises ValueError on bad values)."""
    # The options' own types (ncs_testbed.cli.values) have checked every number's range.
    if args.rtol is None:
        args.rtol = 1e-5 if args.time_mode == "lockstep" else 2e-3
    settings = RunSettings(
        kp=args.kp,
        ki=args.ki,
        integrator=args.integrator,
        motor=args.motor,
        rate_hz=1.0 / args.sample_period,
        time_mode=args.time_mode,
        # Wall mode under SCHED_FIFO where permitted, as ``ncs-testbed run`` does.
        realtime_priority=default_priority(None) if args.time_mode == "wall" else 0,
    )
    if args.motor_netns is not None:
        if args.time_mode != "wall":
            raise ValueError("--motor-netns needs --time-mode wall (lockstep runs on one host)")
        netns_prefix(args.motor_netns)  # ValueError naming the namespace if it does not exist
        settings = replace(settings, motor_netns=args.motor_netns)
    pred = predictions(settings)
    settings = with_duration(settings, pred["omega_sampled"] or pred["omega_c"])
    if args.duration is not None:
        if not (math.isfinite(args.duration) and args.duration > settings.fit_start + 1):
            raise ValueError(f"--duration must be > {settings.fit_start + 1:g} s")
        settings = replace(settings, duration=args.duration)
    return settings


def run(args: argparse.Namespace) -> int:
    """Find the onset, write the report, print the comparison."""
    if args.system == "structure":
        return run_structure_onset(args)
    settings = settings_from_args(args)
    from ncs_testbed.experiments.report import write_onset_report  # matplotlib only here

    out = Path(args.out or f"results/onset-{datetime.now():%Y%m%d-%H%M%S}")
    if settings.time_mode == "wall":
        return _run_wall(args, settings, out)
    workers = args.workers or default_workers()
    with contextlib.ExitStack() as loops:
        # The search's pool of loops, opened here so that its processes end while the report
        # is drawn (ending needs only their end of input, and the report none of them).
        pool = None if args.fresh_processes else loops.enter_context(reusing_loops(out / "loops"))
        try:
            result = find_onset(
                settings,
                out,
                workers=workers,
                rtol=args.rtol,
                max_runs=args.max_runs or 10,
                extras=not args.no_figures,
                reuse=not args.fresh_processes,
            )
        except (OnsetError, LockstepRunError, RuntimeError) as exc:
            print(f"ncs-testbed onset: error: {exc}", file=sys.stderr)
            return 1
        closer = threading.Thread(target=pool.close, name="close-loops") if pool else None
        if closer is not None:
            closer.start()
        files = write_onset_report(result, out) if not args.no_figures else {}
        if closer is not None:
            closer.join()
    d = result.as_dict()
    emit_result(d, files, args.json, lambda: _as_text(d, out))
    return 0


def _run_wall(args: argparse.Namespace, settings: RunSettings, out: Path) -> int:
    """Wall mode: the onset as a measurement, with its interval and the as-run prediction."""
    from ncs_testbed.experiments.wall_onset import find_wall_onset
    from ncs_testbed.experiments.wall_report import write_wall_report  # matplotlib only here

    try:
        result = find_wall_onset(
            settings, out, budget_runs=args.max_runs or 40, target=args.target_halfwidth
        )
    except (OnsetError, RuntimeError, ValueError) as exc:
        print(f"ncs-testbed onset: error: {exc}", file=sys.stderr)
        return 1
    files = write_wall_report(result, out, figures=not args.no_figures)
    d = result.as_dict()
    emit_result(d, files, args.json, lambda: wall_text(d, out))
    return 0


def wall_text(d: dict, out: Path) -> str:
    """The wall-mode summary: the onset ± its interval, ω_obs, the loop as it ran, the margins."""

    def ms(v: float) -> str:
        return f"{v * 1e3:.3f} ms"

    def interval(lo: float | None, hi: float | None) -> tuple[bool, str]:
        ok = lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi)
        return ok, f"{ms(lo)} – {ms(hi)}" if ok else "not bounded"

    level = f"{d['confidence'] * 100:g} %"
    bounded_, loop_interval = interval(*d["tau_loop_observed_ci"])
    _, cfg_interval = interval(*d["tau_observed_ci"])
    wlo, whi = d["omega_observed_ci"]
    c = d["crossing"]
    half = d["tau_loop_halfwidth"]
    inside = "inside" if d["prediction_inside"] else "OUTSIDE"
    left = ", ".join(
        f"{k} {v * 1e3:+.4f} ms (± {d['left_out_se'][k] * 1e3:.4f})"
        for k, v in d["left_out"].items()
    )
    return "\n".join(
        [
            f"Onset of the loop Kp = {d['kp']:g}, Ki = {d['ki']:g} ({d['motor']}), wall, "
            f"h = {d['sample_period'] * 1e3:g} ms, {d['integrator']}:",
            f"  loop delay at the onset (configured + measured latency): τ_loop = "
            f"{ms(d['tau_loop_observed'])} ± {ms(half) if bounded_ else '∞'} ({level}: "
            f"{loop_interval}; ± {d['relative_halfwidth'] * 100:.2f} % of τ*_h)",
            f"  prediction for the loop as it ran: τ*_h(h̄ = {ms(d['h_effective_s'])}) = "
            f"{ms(d['predicted_mean_timing'])}, {d['timing_shift_s'] * 1e3:+.4f} ms for its "
            f"recorded timing (replayed) = {ms(d['predicted_loop'])}: {inside} the interval",
            f"  configured delay at the onset: τ_obs = {ms(d['tau_observed'])} ({level}: "
            f"{cfg_interval}) at a mean extra latency of {ms(d['latency_extra_s'])}; "
            f"predicted {ms(d['predicted_as_run'])}",
            f"  ω_obs = {d['omega_observed']:.4f} rad/s ({level}: {wlo:.4f} – {whi:.4f})",
            f"  left out (measured): {left}",
            f"  τ*_h = {ms(d['tau_star_sampled'])}   τ* = {ms(d['tau_star'])}",
            f"  {len(d['runs'])} runs ({d['runs_used']} in the regression, stopped by "
            f"{c['stopped_by']}) in {d['wall_time_s']:.1f} s; report: {out / 'report.md'}",
        ]
    )


def _as_text(d: dict, out: Path) -> str:
    def ms(v: float) -> str:
        return f"{v * 1e3:.6f} ms"

    def pct(v: float) -> str:
        return f"{v * 100:+.1e} %" if abs(v) < 1e-5 else f"{v * 100:+.4f} %"

    lines = [
        f"Onset of the loop Kp = {d['kp']:g}, Ki = {d['ki']:g} ({d['motor']}), "
        f"{d['time_mode']}, h = {d['sample_period'] * 1e3:g} ms, {d['integrator']}:",
        f"  τ_obs  = {ms(d['tau_observed'])}   ω_obs = {d['omega_observed']:.4f} rad/s"
        + ("" if d["converged"] else "   (not converged)"),
        f"  τ*     = {ms(d['tau_star'])}   ω_c   = {d['omega_c']:.4f} rad/s   "
        f"τ_obs − τ*   = {pct(d['rel_diff_tau_star'])}",
        f"  τ*_h   = {ms(d['tau_star_sampled'])}   ω_h   = {d['omega_sampled']:.4f} rad/s   "
        f"τ_obs − τ*_h = {pct(d['rel_diff_tau_star_sampled'])}",
        f"  ω_obs − ω_c = {pct(d['rel_diff_omega_c'])}",
    ]
    if d["time_mode"] == "wall" and d.get("latency_extra_s") is not None:
        lines.append(
            f"  middleware latency {d['latency_extra_s'] * 1e3:.3f} ms: τ_obs + latency = "
            f"{ms(d['tau_observed_plus_latency'])}, "
            f"{pct(d['rel_diff_tau_plus_latency_sampled'])} from τ*_h"
        )
    starts = d.get("process_starts")
    started = "" if starts is None else f", the loop's processes started {starts}×"
    lines.append(
        f"  {len(d['runs'])} search runs (+{len(d['extra_runs'])} for the figures) in "
        f"{d['wall_time_s']:.1f} s{started}; report: {out / 'report.md'}"
    )
    lines += [f"  loop event: {e}" for e in d.get("loop_events", [])]
    return "\n".join(lines)
