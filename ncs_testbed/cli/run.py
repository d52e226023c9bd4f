"""``ncs-testbed run``: start the four-node loop over DDS, show its status, print a summary."""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from dc_motor_sim.load import LoadSchedule
from dc_motor_sim.presets import get_motor
from ncs_nodekit.stop import on_first_signal
from ncs_testbed.cli._common import add_deprecated_alias, emit_json
from ncs_testbed.cli.load_options import (
    add_load_options,
    load_from_args,
    refuse_motor_load_options,
)
from ncs_testbed.cli.run_structure import (
    MOTOR_ONLY,
    add_run_options,
    run_structure,
    structure_spec_from_args,
)
from ncs_testbed.cli.values import count, finite, positive
from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.load_spec import motor_defaults
from ncs_testbed.ros.lockstep_run import LockstepRunError, run_lockstep
from ncs_testbed.ros.lockstep_summary import summarize_lockstep
from ncs_testbed.spec import LoopSpec, RelaySpec, SpecError
from ncs_testbed.structure_spec import StructureSpec

__all__ = ["delay_fields", "parse_model", "register", "run"]

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

# Short keys of --*-delay / --*-loss → RelaySpec fields, per model kind.
_DELAY_KEYS = {
    "constant": {"delay": "delay"},
    "uniform": {"low": "delay_low", "high": "delay_high"},
    "normal": {"mean": "delay_mean", "std": "delay_std", "min": "delay_min"},
    "shifted_exponential": {"min": "delay_min", "mean": "delay_mean"},
    "trace": {"file": "trace_file"},
}
_LOSS_KEYS = {
    "none": {},
    "bernoulli": {"p": "loss_p"},
    "gilbert_elliott": {
        "p_gb": "ge_p_good_to_bad",
        "p_bg": "ge_p_bad_to_good",
        "loss_good": "ge_loss_good",
        "loss_bad": "ge_loss_bad",
    },
}


def parse_model(text: str, table: dict[str, dict[str, str]], kind_field: str) -> dict[str, Any]:
    """``KIND[:key=value,...]`` → RelaySpec fields, e.g. ``uniform:low=0.01,high=0.03``.

    Raises
    ------
    SpecError
        On an unknown kind or key, or a value that is not a number (except trace files).
    """
    kind, _, rest = text.partition(":")
    if kind not in table:
        raise SpecError(f"unknown model {kind!r}: choose from {', '.join(table)}")
    fields: dict[str, Any] = {kind_field: kind}
    seen: set[str] = set()
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq or key not in table[kind]:
            keys = ", ".join(table[kind]) or "none"
            raise SpecError(f"{kind}: unknown parameter {key!r} (parameters: {keys})")
        if key in seen:
            raise SpecError(f"{kind}: {key} is given twice")
        seen.add(key)
        target = table[kind][key]
        if target == "trace_file":
            fields[target] = value
            continue
        try:
            fields[target] = float(value)
        except ValueError:
            raise SpecError(f"{kind}: {key} must be a number, got {value!r}") from None
    return fields


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``run`` subparser."""
    p = sub.add_parser(
        "run",
        help="run the delayed loop as separate ROS 2 processes over DDS",
        description="Start dc_motor_sim, pi_controller and two delay_relay processes.",
    )
    p.add_argument(
        "--system",
        choices=("motor", "structure"),
        default="motor",
        help="motor: document 000's DC motor loop (default); structure: document 001's shear "
        "frame with delayed sensor channels",
    )
    g = p.add_argument_group(
        "controller and motor",
        "Unset, --kp, --ki and --setpoint are the motor's defaults: for ayasun document 000's "
        "0.3 V·s/rad, 1.0 V/rad and 10 rad/s; for a lab motor (document 003, whose k_M = 1/KΦ "
        "is about 0.4 (rad/s)/V, so that document 000's gains give it a loop gain of 0.1) "
        "Kp = KΦ (eq. 3.20, Kp·k_M = 1), Ki = Kp/T_M (eq. 3.24) and half the rated speed "
        "ω_load/2 (eq. 3.18), where the rated load still leaves the voltage limit headroom "
        "(lab-1: Kp = 2.439, Ki = 27.59, 39.27 rad/s; delay margin 130 ms).",
    )
    g.add_argument(
        "--kp", type=finite, default=None, help="proportional gain, V·s/rad (motor default)"
    )
    g.add_argument("--ki", type=finite, default=None, help="integral gain, V/rad (motor default)")
    g.add_argument("--integrator", default="backward", help="forward, backward or tustin")
    g.add_argument(
        "--setpoint",
        type=finite,
        default=None,
        help="speed step, rad/s, within 2 x the motor's no-load speed (motor default)",
    )
    g.add_argument("--motor", default="ayasun", help="ayasun or lab-1 ... lab-12")
    g.add_argument("--rate-hz", type=finite, default=1000.0, help="motor sampling rate (1000)")
    g.add_argument("--command-timeout", type=finite, default=0.5, help="watchdog, s (0.5)")
    g.add_argument("--omega-trip", type=finite, default=1000.0, help="trip speed, rad/s (1000)")
    g.add_argument(
        "--v-max",
        type=finite,
        default=None,
        help="voltage limit, V, in (0, 2 x rated] (default: the motor's rated voltage)",
    )
    g.add_argument("--noise-std", type=finite, default=0.0, help="speed noise, rad/s (0)")
    g = p.add_argument_group("network (one relay on each path)")
    for path, tau in (("feedback", "τ_B"), ("feedforward", "τ_F")):
        g.add_argument(
            f"--{path}-delay",
            default=None,
            metavar="S|MODEL",
            help=f"{tau}: a constant in s (e.g. 0.02), or constant:delay=S | uniform:low=S,high=S "
            "| normal:mean=S,std=S,min=S | shifted_exponential:min=S,mean=S | trace:file=CSV",
        )
        # The old name of a constant delay: it read too much like --<path>-delay. Its value is
        # only required finite here, so that it warns first and then meets the same check.
        add_deprecated_alias(
            g, f"--delay-{path}", f"--{path}-delay S", dest=f"{path}_delay_old",
            value_type=finite, metavar="S",
        )  # fmt: skip
        g.add_argument(
            f"--{path}-loss",
            default="none",
            metavar="MODEL",
            help="none | bernoulli:p=P | gilbert_elliott:p_gb=P,p_bg=P,loss_good=P,loss_bad=P",
        )
        g.add_argument(f"--{path}-order", default="fifo", help="fifo, reorder or drop_stale")
    g.add_argument("--seed", type=count, default=0, help="seed of every random draw (0)")
    g.add_argument(
        "--realtime-priority",
        type=count,
        default=None,
        help="SCHED_FIFO priority of every node (default 10 when run as root, else 0 = off)",
    )
    g.add_argument(
        "--cpu-affinity",
        default=None,
        metavar="spread|NODE=CPUS;...",
        help="wall mode: pin the nodes to CPUs with taskset -c. spread: the motor alone on the "
        "highest CPU, the other nodes on the rest; or e.g. 'dc_motor_sim=1;*=0' ('*': the nodes "
        "not named). Default: unpinned",
    )
    add_load_options(p)
    g = p.add_argument_group("run")
    g.add_argument(
        "--time-mode",
        choices=("wall", "lockstep"),
        default="wall",
        help="wall (real time) or lockstep (sim time: exact, deterministic, faster than real "
        "time; always recorded, to --record or OUT/run.mcap)",
    )
    g.add_argument(
        "--lockstep-timeout",
        type=positive,
        default=10.0,
        help="lockstep: abort after this many wall s without progress (10)",
    )
    g.add_argument(
        "--duration", type=positive, default=5.0, help="run time, s (5; sim s in lockstep)"
    )
    g.add_argument(
        "--namespace",
        default="",
        metavar="NS",
        help="ROS namespace of every node (-r __ns:=/NS), so loops can share a domain (default: "
        "the root)",
    )
    g.add_argument("--params-file", default=None, help="ROS 2 parameters YAML for all nodes")
    g.add_argument("--out", default=None, help="run folder (default runs/<time>)")
    g.add_argument("--record", default=None, metavar="PATH", help="record the run to MCAP")
    g.add_argument(
        "--report",
        default=None,
        metavar="DIR",
        help="write DIR/report.md and PNG plots of speed, armature current and load torque, "
        "with the step and load specifications read from the recording (records to --record, "
        "or OUT/run.mcap)",
    )
    g.add_argument("--startup-timeout", type=positive, default=30.0, help="s to wait for the loop")
    g.add_argument("--json", action="store_true", help="print the summary as JSON")
    g.add_argument("--no-status", action="store_true", help="no live status line")
    add_run_options(p)
    p.set_defaults(run=run, motor_defaults={n: p.get_default(n) for n in MOTOR_ONLY})


def delay_fields(text: str) -> dict[str, Any]:
    """``--*-delay``: a number of s (a constant delay) or a model spec → RelaySpec fields.

    Raises
    ------
    SpecError
        As :func:`parse_model`, for what is not a number.
    """
    try:
        seconds = float(text)
    except ValueError:
        return parse_model(text, _DELAY_KEYS, "delay_model")
    return {"delay_model": "constant", "delay": seconds}


def _relay(args: argparse.Namespace, path: str) -> RelaySpec:
    model = getattr(args, f"{path}_delay")
    constant = getattr(args, f"{path}_delay_old", None)
    if model is not None and constant is not None:
        raise SpecError(f"give --{path}-delay only (--delay-{path} is its deprecated alias)")
    fields = delay_fields(model) if model else {}
    if constant is not None:
        fields = {"delay_model": "constant", "delay": float(constant)}
    fields |= parse_model(getattr(args, f"{path}_loss"), _LOSS_KEYS, "loss_model")
    fields["order"] = getattr(args, f"{path}_order")
    # Distinct, reproducible streams per relay from the one --seed.
    fields["seed"] = args.seed * 2 + (0 if path == "feedback" else 1)
    return RelaySpec(**fields)


def default_priority(requested: int | None) -> int:
    """10 for root with chrt available (timing is markedly better, see LoopSpec), else 0."""
    if requested is not None:
        return requested
    return 10 if os.geteuid() == 0 and shutil.which("chrt") else 0


def spec_from_args(args: argparse.Namespace) -> LoopSpec:
    """The LoopSpec the options describe, validated (raises SpecError)."""
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise SpecError(f"--duration must be a positive number of s, got {args.duration}")
    if args.seed < 0:
        raise SpecError(f"--seed must be >= 0, got {args.seed}")
    defaults = motor_defaults(args.motor)
    spec = LoopSpec(
        kp=defaults["kp"] if args.kp is None else args.kp,
        ki=defaults["ki"] if args.ki is None else args.ki,
        integrator=args.integrator,
        setpoint=defaults["setpoint"] if args.setpoint is None else args.setpoint,
        motor=args.motor,
        rate_hz=args.rate_hz,
        command_timeout=args.command_timeout,
        omega_trip=args.omega_trip,
        v_max=args.v_max,
        noise_std=args.noise_std,
        seed=args.seed,
        feedback=_relay(args, "feedback"),
        feedforward=_relay(args, "feedforward"),
        params_file=args.params_file,
        # Lockstep timing does not depend on scheduling: no SCHED_FIFO unless asked for.
        realtime_priority=default_priority(args.realtime_priority)
        if args.time_mode == "wall" or args.realtime_priority is not None
        else 0,
        cpu_affinity=args.cpu_affinity,
        record=_record_path(args),
        time_mode=args.time_mode,
        duration=args.duration,
        lockstep_timeout=args.lockstep_timeout,
        namespace=args.namespace,
        load=load_from_args(args),
    )
    spec.validate()
    return spec


def _record_path(args: argparse.Namespace) -> str | None:
    """--record, or OUT/run.mcap when a report is asked for (it is read from the recording)."""
    if args.record:
        return str(Path(args.record).resolve())
    if getattr(args, "report", None):
        return str((_out_dir(args) / "run.mcap").resolve())
    return None


def _out_dir(args: argparse.Namespace) -> Path:
    """--out, or runs/run-<time>, fixed once per invocation."""
    if not args.out:
        args.out = f"runs/run-{datetime.now():%Y%m%d-%H%M%S}"
    return Path(args.out)


def run(args: argparse.Namespace) -> int:
    """Validate, start, watch, summarise; returns the exit code."""
    if args.system == "structure":
        if args.cpu_affinity is not None:
            raise SpecError("--cpu-affinity: the motor loop's option, not the structure's")
        refuse_motor_load_options(args)
        # SpecError (a ValueError) → exit 2 before anything starts.
        spec = structure_spec_from_args(args, _relay, args.motor_defaults)
    else:
        _refuse_structure_options(args)
        spec = spec_from_args(args)
    out = _out_dir(args)
    show = not args.no_status and sys.stderr.isatty()
    # Ctrl-C or SIGTERM ends the run early but cleanly: teardown and a summary, exit 130.
    stop = threading.Event()
    handler = on_first_signal(stop.set)
    previous = {sig: signal.signal(sig, handler) for sig in _STOP_SIGNALS}
    try:
        if isinstance(spec, StructureSpec):
            return run_structure(spec, args, out, stop)
        if spec.lockstep:
            return _run_lockstep(spec, args, out, stop)
        return _run(spec, args, out, show, stop)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _refuse_structure_options(args: argparse.Namespace) -> None:
    """Structure options given to the motor loop are an error, not silently ignored."""
    if args.sensor or args.ground or args.initial_velocity or args.undamped:
        raise SpecError("--sensor, --ground, --initial-velocity and --undamped need "
                        "--system structure")  # fmt: skip


def _run(
    spec: LoopSpec, args: argparse.Namespace, out: Path, show: bool, stop: threading.Event
) -> int:
    # This process joins DDS only in a wall-clock run: rclpy is imported here, not by a
    # lockstep run (which only supervises its processes).
    from ncs_testbed.ros.launcher import NotRespondingError, running_loop
    from ncs_testbed.ros.load_switch import LoadSwitch
    from ncs_testbed.ros.monitor import SetpointError
    from ncs_testbed.ros.summary import status_line, summarize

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
        failed = loop.group.failed()
        if stop.is_set():
            print("ncs-testbed run: interrupted during start-up", file=sys.stderr)
            return 130
        if failed is not None or not started or not mon.traces["command"]:
            return _abort(loop, failed, f"the loop did not start within {args.startup_timeout} s")
        loop.watch_from_now()
        if spec.record and not mon.wait_for_recorder(args.startup_timeout, stop):
            print("ncs-testbed run: warning: the recorder has not subscribed to every topic",
                  file=sys.stderr)  # fmt: skip
        switch = LoadSwitch(mon, spec)
        try:
            if not switch.ready(args.startup_timeout):
                return _abort(loop, loop.group.failed(), "the motor's parameter service is absent")
            if switch.pending:
                # Published, switched, then confirmed: a load at t = 0 comes with the step, not a
                # confirmation (a diagnostics period) later. The topic is transient-local.
                start_ns = mon.publish_setpoint(spec.setpoint)
                switch.switch_due(start_ns)
                mon.confirm_setpoint(spec.setpoint, start_ns, args.startup_timeout)
            else:
                start_ns = mon.step_setpoint(spec.setpoint)
        except (SetpointError, TimeoutError, RuntimeError) as exc:
            # A frozen node is the cause worth naming, when there is one.
            silent = "; ".join(s.describe() for s in loop.not_responding())
            return _abort(loop, loop.group.failed(), silent or str(exc))
        deadline = time.monotonic() + args.duration
        while (left := deadline - time.monotonic()) > 0 and not stop.is_set():
            mon.spin_for(min(left, 0.2, switch.next_in(start_ns)))
            try:
                switch.switch_due(start_ns)
            except RuntimeError as exc:
                return _abort(loop, loop.group.failed(), str(exc))
            if (failed := loop.group.failed()) is not None:
                return _abort(loop, failed, "a node exited during the run")
            try:
                loop.check_alive()
            except NotRespondingError as exc:
                return _abort(loop, None, str(exc))
            if show:
                line = status_line(mon, spec, (time.time_ns() - start_ns) * 1e-9)
                print(f"\r{line}", end="", file=sys.stderr, flush=True)
        interrupted = stop.is_set()
        if show:
            print(file=sys.stderr)
        # One more round of diagnostics, so the counters cover the whole run.
        mon.spin_for(2 * spec.diagnostics_period + 0.1)
        summary = summarize(mon, spec, start_ns, args.duration)
    codes = loop.group.shutdown()
    summary["exit_codes"] = codes
    summary["interrupted"] = interrupted
    summary["domain"] = loop.domain
    summary["out"] = str(out)
    summary["realtime_priority"] = spec.realtime_priority
    summary["cpu_affinity"] = {name: list(cpus) for name, cpus in spec.cpu_affinity_map().items()}
    summary["recording"] = spec.record
    _finish(summary, spec, args, out, switch.applied(), start_ns)
    if args.json:
        emit_json(summary)
    else:
        print(_as_text(summary))
    return 130 if interrupted else 0


def _finish(
    summary: dict[str, Any],
    spec: LoopSpec,
    args: argparse.Namespace,
    out: Path,
    applied: LoadSchedule,
    t0_ns: int,
) -> None:
    """The load and the report into the summary; the summary into OUT/summary.json."""
    chosen = spec.load_scenario()
    if chosen is not None:
        summary["load"] = {
            "scenario": chosen.canonical,
            "description": chosen.describe(spec.motor, spec.duration),
            "applied": [list(step) for step in applied.steps],
        }
    if args.report:
        summary["report"] = _write_report(spec, Path(args.report), applied, t0_ns)
    (out / "summary.json").write_text(json.dumps(finite_or_none(summary), indent=2))


def _write_report(spec: LoopSpec, folder: Path, applied: LoadSchedule, t0_ns: int) -> dict:
    """DIR/report.md, its figures and analysis.json, from the run's recording."""
    # matplotlib is imported only when a report is asked for.
    from ncs_testbed.experiments.run_report import analyse_run, load_trace, write_run_report

    trace = load_trace(spec.record, namespace=spec.ns, t0_ns=t0_ns, t_end=spec.duration)
    analysis = analyse_run(
        trace, get_motor(spec.motor), kp=spec.kp, ki=spec.ki, setpoint=spec.setpoint,
        schedule=applied, v_max=spec.v_max_applied(),
    )  # fmt: skip
    chosen = spec.load_scenario()
    header = [
        f"motor {spec.motor}, Kp = {spec.kp:.6g} V·s/rad, Ki = {spec.ki:.6g} V/rad "
        f"({spec.integrator}), set-point {spec.setpoint:.6g} rad/s, v_max "
        f"{spec.v_max_applied():g} V",
        f"sampling {spec.rate_hz:g} Hz, delay τ_B + τ_F = {spec.mean_delay() * 1e3:g} ms, "
        f"{spec.time_mode} mode",
        "load: " + (chosen.describe(spec.motor, spec.duration) if chosen else "none"),
        f"recording: {spec.record}",
    ]
    files = write_run_report(folder, trace, analysis, applied, header=header)
    files["analysis"] = folder / "analysis.json"
    data = finite_or_none(analysis.as_dict())
    files["analysis"].write_text(json.dumps(data, indent=2))
    return {"files": {k: str(v) for k, v in files.items()}, **data}


def _run_lockstep(spec: LoopSpec, args: argparse.Namespace, out: Path, stop) -> int:
    """A lockstep run: to the end of its simulated duration, then the summary from its MCAP."""
    if spec.record is None:
        spec.record = str((out / "run.mcap").resolve())
    try:
        result = run_lockstep(spec, out, stop=stop)
    except LockstepRunError as exc:
        if stop.is_set():
            print("ncs-testbed run: interrupted", file=sys.stderr)
            return 130
        print(f"ncs-testbed run: error: {exc}", file=sys.stderr)
        return 1
    summary = summarize_lockstep(result)
    summary.update(
        exit_codes=result.exit_codes,
        interrupted=False,
        domain=result.domain,
        out=str(out),
        realtime_priority=spec.realtime_priority,
        recording=spec.record,
        time_mode="lockstep",
    )
    # Sim time 0 is the step, and the motor ran the schedule exactly.
    _finish(summary, spec, args, out, spec.load_schedule(), 0)
    if args.json:
        emit_json(summary)
    else:
        report = summary["lockstep"]
        print(_as_text(summary))
        print(
            f"  lockstep: {report.get('sim_time_s')} s simulated in "
            f"{report.get('wall_time_s', float('nan')):.2f} s wall, real-time factor "
            f"{report.get('real_time_factor', float('nan')):.2f}"
        )
    return 0


def _abort(loop, failed, reason: str) -> int:
    """Tear down and say which node failed and what it printed."""
    loop.group.shutdown()
    if failed is not None:
        print(
            f"ncs-testbed run: error: node {failed.name} exited with code {failed.returncode()}; "
            f"its last output ({failed.log_path}):\n{failed.log_tail()}",
            file=sys.stderr,
        )
    else:
        print(f"ncs-testbed run: error: {reason}; logs in {loop.out_dir / 'logs'}", file=sys.stderr)
    return 1


def _as_text(s: dict[str, Any]) -> str:
    """Human summary."""
    r = s["response"]

    def f(v: object, unit: str = "", scale: float = 1.0, fmt: str = ".4f") -> str:
        return f"{v * scale:{fmt}}{unit}" if isinstance(v, (int, float)) else "n/a"

    lines = [
        f"Run summary ({s['out']}, ROS_DOMAIN_ID {s['domain']})",
        f"  gains Kp = {s['kp']:g}, Ki = {s['ki']:g}; setpoint {s['setpoint']:g} rad/s",
        f"  {s['samples']} samples over {s['duration_s']:.2f} s "
        f"(largest gap {f(s['max_sample_gap_s'], ' ms', 1e3, '.2f')})",
        f"  speed: final {f(r.get('final'), ' rad/s')}, "
        f"overshoot {f(r.get('overshoot'), ' %', 1, '.1f')}, "
        f"peak time {f(r.get('peak_time'), ' s', 1, '.3f')}, "
        f"settling (2 %) {f(r.get('settling_time'), ' s', 1, '.3f')}",
        f"  delay configured τ_B + τ_F = {f(s['delay_configured_s'], ' ms', 1e3, '.3f')}; "
        f"command age at the motor: median {f(s['command_age_median_s'], ' ms', 1e3, '.3f')}, "
        f"p99 {f(s['command_age_p99_s'], ' ms', 1e3, '.3f')}",
        f"  middleware latency on top of the configured delay: "
        f"{f(s['latency_extra_s'], ' ms', 1e3, '.3f')}",
        f"  watchdog expiries {s['watchdog_expiries']}, tripped {s['tripped']}",
    ]
    for name in ("feedback", "feedforward"):
        d = s["nodes"].get(name, {})
        lines.append(
            f"  {name} relay: received {d.get('received')}, lost {d.get('lost')}, "
            f"dropped {d.get('dropped_overflow')}+{d.get('dropped_stale')}, "
            f"release error median {f(d.get('release_error_median_s'), ' µs', 1e6, '.0f')}, "
            f"p99 {f(d.get('release_error_p99_s'), ' µs', 1e6, '.0f')}"
        )
    if "load" in s:
        lines.append(f"  load: {s['load']['description']}")
    if "report" in s:
        for p in s["report"]["phases"]:
            lines.append(
                f"  {p['name']} ({p['start']:.3g}–{p['end']:.3g} s, M_R {p['torque']:.4g} N·m): "
                f"ω {f(p['speed'], ' rad/s')} (static theory {f(p['predicted']['speed'])}), "
                f"i_a {f(p['current'], ' A')} ({f(p['predicted']['current'])})"
            )
        lines.append(f"  report: {s['report']['files']['report']}")
    lines.append(
        f"  exit codes: {s['exit_codes']}" + (" (interrupted)" if s["interrupted"] else "")
    )
    return "\n".join(lines)
