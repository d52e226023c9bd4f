"""``ncs-testbed run --system structure``: the shear frame, its PID controller and its relays.

Document 001's loop as separate processes over DDS: ``shear_frame_sim``, ``structure_controller``,
one ``delay_relay`` per sensor channel and one on the command path, and the recorder. A
structure run is always recorded (to ``--record`` or ``OUT/run.mcap``): its summary is read
from the recording in both time modes.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

from ncs_testbed.cli._common import emit_json
from ncs_testbed.cli.structure_options import (
    add_structure_options,
    pid_from_args,
    preset_name,
    sensors_from_args,
)
from ncs_testbed.cli.values import count, finite, nonnegative
from ncs_testbed.experiments.structure_summary import summarize_structure
from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.ros.lockstep_run import LockstepRunError, run_lockstep
from ncs_testbed.spec import RelaySpec, SpecError
from ncs_testbed.structure_spec import StructureSpec

__all__ = ["add_run_options", "run_structure", "structure_spec_from_args"]

# Options of the motor loop only: given with --system structure they are an error, not ignored.
MOTOR_ONLY = ("kp", "ki", "setpoint", "motor", "omega_trip", "v_max", "noise_std", "params_file")
# Wall mode: the nodes start and discover each other in a few s; ground motion waits for that.
WALL_GROUND_START_S = 5.0


def add_run_options(p: argparse.ArgumentParser) -> None:
    """The structure loop's options on the ``run`` parser."""
    add_structure_options(p)
    g = p.add_argument_group("structure run")
    g.add_argument("--force-limit", type=finite, default=1e6, help="actuator force limit, N")
    g.add_argument(
        "--ground",
        default="",
        metavar="FILE|synthetic",
        help="ground acceleration: a PEER .AT2 or a two-column CSV (t s, a m/s²), or "
        "'synthetic' (seeded Kanai–Tajimi record; see docs/structure.md)",
    )
    g.add_argument(
        "--ground-scale", type=finite, default=1.0, help="ground motion scale, in [-100, 100] (1)"
    )
    g.add_argument("--ground-seed", type=count, default=0, help="seed of the synthetic record")
    g.add_argument(
        "--ground-start",
        type=nonnegative,
        default=None,
        help=f"s after the start when the ground motion begins (0 in lockstep, "
        f"{WALL_GROUND_START_S:g} in wall mode, once every node is up)",
    )
    g.add_argument(
        "--initial-velocity",
        default=None,
        metavar="V1,V2,...",
        help="initial storey velocities, m/s (one per storey)",
    )
    g.add_argument(
        "--displacement-trip", type=finite, default=100.0, help="trip displacement, m (100)"
    )


def _numbers(text: str | None, what: str) -> tuple[float, ...]:
    if not text:
        return ()
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise SpecError(f"{what} must be comma-separated numbers, got {text!r}") from None


def structure_spec_from_args(
    args: argparse.Namespace, relay: Any, defaults: dict[str, Any]
) -> StructureSpec:
    """The StructureSpec the options describe, validated (raises SpecError).

    ``relay(args, path)`` builds a path's RelaySpec from the wave-1 network options; the
    feedback options become every sensor channel's template (loss, order and jitter about the
    channel's own delay from ``--sensor``); ``defaults`` are the parser's, to refuse the motor's
    options.
    """
    given = [name for name in MOTOR_ONLY if getattr(args, name, None) != defaults.get(name)]
    if given:
        names = ", ".join("--" + n.replace("_", "-") for n in given)
        raise SpecError(f"{names}: the motor loop's option(s), not the structure's")
    channel = relay(args, "feedback")
    if channel.delay_model == "constant" and channel.delay != 0.0:
        raise SpecError("--feedback-delay S: give each channel's delay in --sensor storey:a:T")
    feedforward: RelaySpec = relay(args, "feedforward")
    pid = pid_from_args(args)
    ground_start = args.ground_start
    if ground_start is None:
        ground_start = WALL_GROUND_START_S if args.time_mode == "wall" and args.ground else 0.0
    spec = StructureSpec(
        preset=preset_name(args),
        actuator=args.actuator,
        sensors=sensors_from_args(args),
        mu=args.mu,
        k0=pid.K0,
        k1=pid.K1,
        k2=pid.K2,
        integrator=args.integrator,
        force_limit=args.force_limit,
        rate_hz=args.rate_hz,
        command_timeout=args.command_timeout,
        displacement_trip=args.displacement_trip,
        ground=str(Path(args.ground).resolve()) if args.ground not in ("", "synthetic")
        else args.ground,
        ground_scale=args.ground_scale,
        ground_seed=args.ground_seed,
        ground_start=ground_start,
        initial_velocity=_numbers(args.initial_velocity, "--initial-velocity"),
        channel=channel,
        feedforward=feedforward,
        seed=args.seed,
        realtime_priority=args.realtime_priority or 0,
        record=str(Path(args.record).resolve()) if args.record else None,
        time_mode=args.time_mode,
        duration=args.duration,
        lockstep_timeout=args.lockstep_timeout,
        namespace=args.namespace,
    )  # fmt: skip
    spec.validate()
    return spec


def run_structure(spec: StructureSpec, args: argparse.Namespace, out: Path, stop) -> int:
    """Run the structure loop to its end; print the summary read from its recording."""
    if spec.record is None:
        spec.record = str((out / "run.mcap").resolve())
    start_ns = 0
    try:
        if spec.lockstep:
            result = run_lockstep(spec, out, stop=stop)
            extra: dict[str, Any] = {"lockstep": result.report, "exit_codes": result.exit_codes}
            domain = result.domain
        else:
            start_ns, domain, codes = _run_wall(spec, args, out, stop)
            extra = {"exit_codes": codes}
    except (LockstepRunError, RuntimeError) as exc:
        if stop.is_set():
            print("ncs-testbed run: interrupted", file=sys.stderr)
            return 130
        print(f"ncs-testbed run: error: {exc}", file=sys.stderr)
        return 1
    summary = summarize_structure(spec, spec.record, start_ns)
    summary.update(extra, domain=domain, out=str(out), recording=spec.record,
                   time_mode=spec.time_mode, interrupted=stop.is_set())  # fmt: skip
    (out / "summary.json").write_text(json.dumps(finite_or_none(summary), indent=2))
    if args.json:
        emit_json(summary)
    else:
        print(summary_text(summary))
    return 130 if stop.is_set() else 0


def _run_wall(
    spec: StructureSpec, args: argparse.Namespace, out: Path, stop: threading.Event
) -> tuple[int, int, dict[str, int | None]]:
    """A wall-clock run: wait for the loop and the recorder, then run ``duration`` s."""
    # This process joins DDS only here (see run._run).
    from ncs_testbed.ros.launcher import NotRespondingError, running_loop

    with running_loop(spec, out) as loop:
        pids = {c.name: c.popen.pid for c in loop.group.children}
        (out / "processes.json").write_text(json.dumps(pids, indent=2))
        mon = loop.monitor
        started = mon.spin_until(
            lambda: (
                len(mon.traces["command"]) > 0 or loop.group.failed() is not None or stop.is_set()
            ),
            args.startup_timeout,
        )
        if (failed := loop.group.failed()) is not None:
            raise RuntimeError(f"node {failed.name} exited: {failed.log_tail()}")
        if not started and not stop.is_set():
            raise RuntimeError(f"the loop did not start within {args.startup_timeout} s")
        loop.watch_from_now()
        if not mon.wait_for_recorder(args.startup_timeout, stop):
            print("ncs-testbed run: warning: the recorder has not subscribed to every topic",
                  file=sys.stderr)  # fmt: skip
        start_ns = time.time_ns()
        deadline = time.monotonic() + spec.duration
        while (left := deadline - time.monotonic()) > 0 and not stop.is_set():
            mon.spin_for(min(left, 0.2))
            if (failed := loop.group.failed()) is not None:
                raise RuntimeError(f"node {failed.name} exited during the run: "
                                   f"{failed.log_tail()}")  # fmt: skip
            try:
                loop.check_alive()
            except NotRespondingError as exc:
                raise RuntimeError(str(exc)) from None
        mon.spin_for(2 * spec.diagnostics_period + 0.1)
    codes = loop.group.shutdown()
    return start_ns, loop.domain, codes


def summary_text(s: dict[str, Any]) -> str:
    """Human summary of a structure run."""

    def f(v: object, unit: str = "", scale: float = 1.0, fmt: str = ".4g") -> str:
        return f"{v * scale:{fmt}}{unit}" if isinstance(v, (int, float)) else "n/a"

    peaks = ", ".join(f"{v:.4g}" for v in s["peak_displacement_m"])
    lines = [
        f"Structure run ({s['out']}, ROS_DOMAIN_ID {s['domain']}, {s['time_mode']})",
        f"  {s['preset']}: force on storey {s['actuator']}, sensors "
        f"{' '.join(s['sensors'])}; μ = {s['mu']:g}, K0 = {s['gains']['K0']:g}, "
        f"K1 = {s['gains']['K1']:g}, K2 = {s['gains']['K2']:g}",
        f"  {s['samples']} samples over {s['duration_s']:.3f} s; peak |x| per storey (m): {peaks}",
        f"  peak force {f(s['peak_force_n'], ' N')}, peak ground acceleration "
        f"{f(s['peak_ground_accel'], ' m/s²')}; {s['commands_applied']} commands applied",
        f"  command age at the plant: median {f(s['command_age_median_s'], ' ms', 1e3)}, "
        f"p99 {f(s['command_age_p99_s'], ' ms', 1e3)} (channel delays T_k + T_u: "
        f"{', '.join(f'{d * 1e3:g} ms' for d in s['delays_configured_s'])})",
    ]
    for name, d in s["nodes"].items():
        shown = ", ".join(f"{k} {v}" for k, v in d.items() if v is not None)
        lines.append(f"  {name}: {shown or 'no diagnostics recorded'}")
    report = s.get("lockstep")
    if report:
        lines.append(
            f"  lockstep: {report.get('sim_time_s')} s simulated in "
            f"{f(report.get('wall_time_s'), ' s', 1, '.2f')} wall, real-time factor "
            f"{f(report.get('real_time_factor'), '', 1, '.2f')}"
        )
    lines.append(f"  exit codes: {s['exit_codes']}")
    return "\n".join(lines)
