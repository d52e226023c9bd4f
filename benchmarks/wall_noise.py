"""Run-to-run noise of a wall-mode run's growth rate σ, per scheduling setting.

Near the onset (τ ≈ 45.6 ms total for the default loop Kp = 0.3, Ki = 1) one wall run's σ,
fitted from the recorded speed by :func:`ncs_testbed.experiments.modefit.fit_dominant_mode`,
scatters from run to run, because the middleware's latency on top of the configured delay
varies. This script makes ``--runs`` wall runs at one fixed total delay for each of

- ``default``: as the onset search makes them (normal scheduling, unpinned, recorded);
- ``spread``: ``cpu_affinity="spread"`` (the motor alone on the highest CPU, the rest on the
  others; on 2 CPUs the motor on CPU 1, everything else on CPU 0);
- ``fifo50``: every node under SCHED_FIFO 50 (``realtime_priority=50``);
- ``fifo50+spread``: both;
- ``2x duration``: the default run, twice as long (the fit window grows by the same length);
- ``no recorder``: the default run without the recorder process, σ fitted from the speed the
  launcher's own monitor subscribes to (the motor's stamped samples, as the recording has them;
  samples the monitor lost are interpolated, and their share is printed).

and prints two tables. σ: per setting the mean σ (± its standard error) and the standard
deviation of σ over the runs with its own uncertainty std/√(2(N−1)) (normal theory), over the
"clean" fits (accepted, ω within 5 % of the predicted ω_h and σ_se <= 1 1/s: the onset mode,
well determined, not a fit to timing noise) and over every accepted fit; the clean std's ratio
to the default's with the two-sided F-test p of equal variances; the median σ_se the fit
reports. Timing: the extra latency (the motor's median command age − the configured delay) per
run, its mean and std, its correlation with σ, and the share of speed samples that never
arrived. The settings run interleaved (one run of each in turn), so that a change of the
machine's load during the benchmark falls on all of them alike. Optional follow-ups
(``--configs``): SCHED_FIFO with the motor and recorder on one CPU and the controller and relays
on the other, and SCHED_FIFO with a 2× run.

:class:`ncs_testbed.experiments.runner.RunSettings` has no scheduling fields, so the runs go
through :class:`TunedSettings`, which sets them on the LoopSpec it builds.

Run: ``.venv/bin/python benchmarks/wall_noise.py [--runs 9] [--delay 0.0455] [--json PATH]``
(about 1 min per run of all six settings); ``--from-json PATH`` prints the tables again.
It uses the INSTALLED executables (re-run the bootstrap after changing the code); as root, for
SCHED_FIFO.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from datetime import datetime
from pathlib import Path

import numpy as np
from scipy import stats

from ncs_nodekit.status_names import MOTOR
from ncs_testbed.experiments.modefit import ModeFit, fit_dominant_mode
from ncs_testbed.experiments.onset import predictions, with_duration
from ncs_testbed.experiments.runner import (
    RunOutcome,
    RunSettings,
    clipped_samples,
    run_at_delay,
    split_delay_ns,
    watch_wall_run,
)
from ncs_testbed.recording.arrays import load
from ncs_testbed.spec import LoopSpec


@dataclass(frozen=True)
class TunedSettings(RunSettings):
    """RunSettings whose LoopSpec also has a SCHED_FIFO priority and a CPU affinity."""

    realtime_priority: int = 0
    cpu_affinity: str | None = None

    def spec(self, delay_s: float, record: Path) -> LoopSpec:
        """The base LoopSpec at total delay ``delay_s`` (s), with the scheduling fields set."""
        base = super().spec(delay_s, record)
        return replace(
            base, realtime_priority=self.realtime_priority, cpu_affinity=self.cpu_affinity
        )


@dataclass(frozen=True)
class Config:
    """One setting under test."""

    name: str
    realtime_priority: int = 0
    cpu_affinity: str | None = None
    duration_factor: float = 1.0
    recorder: bool = True


CONFIGS = (
    Config("default"),
    Config("spread", cpu_affinity="spread"),
    Config("fifo50", realtime_priority=50),
    Config("fifo50+spread", realtime_priority=50, cpu_affinity="spread"),
    Config("2x duration", duration_factor=2.0),
    Config("no recorder", recorder=False),
)
# Follow-ups, run only when named in --configs: SCHED_FIFO with the motor and the recorder on
# CPU 1 and the controller and relays on CPU 0 (about equal CPU time each side), and with a
# longer run.
EXTRA_CONFIGS = (
    Config("fifo50+pairs", realtime_priority=50, cpu_affinity="dc_motor_sim=1;recorder=1;*=0"),
    Config("fifo50 2x", realtime_priority=50, duration_factor=2.0),
)


@dataclass
class Sample:
    """What one run gave."""

    sigma: float  # 1/s, NaN if the fit was rejected
    sigma_se: float  # 1/s
    omega: float  # rad/s
    latency_extra_s: float | None
    missing: float  # share of the fit's speed samples that were interpolated (not received)
    wall_s: float
    reason: str = ""


def base_settings(duration_factor: float) -> TunedSettings:
    """The default loop in wall mode, with the onset search's run length and fit window."""
    settings = TunedSettings(time_mode="wall")
    pred = predictions(settings)
    settings = with_duration(settings, pred["omega_sampled"] or pred["omega_c"])
    return replace(settings, duration=settings.duration * duration_factor)


def _wall_run_traces(spec: LoopSpec, out_dir: Path):
    """A wall run without recorder: the step (ns), the monitor's traces, the command age (s)."""
    from ncs_testbed.ros.launcher import running_loop  # rclpy only here

    with running_loop(spec, out_dir) as loop:
        mon = loop.monitor
        start = watch_wall_run(loop)
        # One more diagnostics round, so that the motor's command age covers the whole run.
        mon.spin_for(2 * spec.diagnostics_period + 0.1)
        age = mon.diagnostics.get(MOTOR, {}).get("command_age_median_s")
        speed, command = mon.traces["speed"], mon.traces["command"]
        traces = (
            np.array(speed.stamps_ns, dtype=np.int64),
            np.array(speed.values, dtype=float),
            np.array(command.received_ns, dtype=np.int64),
            np.array(command.values, dtype=float),
        )
    return start, traces, age if isinstance(age, float) and math.isfinite(age) else None


def fit_without_recorder(settings: TunedSettings, delay_s: float, out_dir: Path) -> Sample:
    """One run without the recorder process, σ fitted as runner.run_at_delay fits it."""
    t0 = time.monotonic()
    spec = replace(settings.spec(delay_s, out_dir / "unused.mcap"), record=None)
    start, (stamps, speed, cmd_ns, cmd_v), age = _wall_run_traces(spec, out_dir)
    keep = stamps >= start
    t = (stamps[keep] - start) * 1e-9
    y = speed[keep]
    h = 1.0 / settings.rate_hz
    grid = np.arange(0.0, t[-1] + 0.5 * h, h)
    # Samples the timer skipped or the monitor lost: both are filled in on the nominal grid,
    # as the runner fills in the recording's skipped ticks.
    missing = 1.0 - len(np.unique(np.round(t / h))) / len(grid)
    y = np.interp(grid, t, y)
    # The commands' arrival at the monitor stands for their arrival at the motor (one DDS hop,
    # about 0.2 ms): only the clipping mask uses it.
    clipped = clipped_samples(grid, (cmd_ns - start) * 1e-9, cmd_v, spec.v_max_applied())
    saturated = clipped | (np.abs(y) >= 0.9 * settings.omega_trip)
    fit = fit_dominant_mode(
        grid, y, t_start=settings.fit_start, saturated=saturated, omega_band=settings.omega_band
    )
    latency = None if age is None else age - sum(split_delay_ns(delay_s)) * 1e-9
    return _sample(fit, latency, missing, time.monotonic() - t0)


def _sample(fit: ModeFit, latency: float | None, missing: float, wall: float) -> Sample:
    sigma = fit.sigma if fit.accepted else math.nan
    return Sample(
        sigma=sigma,
        sigma_se=getattr(fit, "sigma_se", math.nan),
        omega=fit.omega,
        latency_extra_s=latency,
        missing=missing,
        wall_s=wall,
        reason="" if fit.accepted else fit.reason,
    )


def one_run(config: Config, delay_s: float, out_dir: Path) -> Sample:
    """One run of ``config`` at total delay ``delay_s`` (s), recorded under ``out_dir``."""
    settings = replace(
        base_settings(config.duration_factor),
        realtime_priority=config.realtime_priority,
        cpu_affinity=config.cpu_affinity,
    )
    if not config.recorder:
        return fit_without_recorder(settings, delay_s, out_dir)
    outcome = run_at_delay(settings, delay_s, out_dir)
    return _sample(
        outcome.fit, outcome.latency_extra_s, _recorded_missing(outcome), outcome.wall_time_s
    )


def _recorded_missing(outcome: RunOutcome) -> float:
    """Share of the run's speed grid (from the step on) with no recorded sample."""
    state = load(Path(outcome.mcap), ["/motor/state"]).topics["/motor/state"]
    stamps = state.stamp_ns if state.stamp_ns is not None else state.log_time_ns
    # The grid ends at the last sample; it spans outcome.t[-1] s back to the step.
    first = stamps.max() - round(outcome.t[-1] * 1e9) - 500_000  # half a tick of 1 kHz, ns
    return max(0.0, 1.0 - np.count_nonzero(stamps >= first) / len(outcome.t))


# A fit counts as "clean" when it is accepted, its ω is within CLEAN_OMEGA of the sampled
# loop's predicted crossing frequency ω_h, and its own standard error is at most CLEAN_SE. Near
# the onset the mode's frequency moves by well under 1 % (see onset.with_duration), while the
# fits to timing noise that the wide search band admits land 9-45 % away (measured: 12-28 rad/s
# against 18.97) or come with σ_se of 1.4-150 1/s; a σ_se above 1 1/s (twice the largest mean σ
# compared here) says nothing about σ at the scale of the differences measured.
CLEAN_OMEGA = 0.05
CLEAN_SE = 1.0  # 1/s


def _spread(values: list[float]) -> tuple[float, float]:
    """(sample std, its standard error std/√(2(N−1)) for normal samples); NaN below 2."""
    if len(values) < 2:
        return math.nan, math.nan
    std = statistics.stdev(values)
    return std, std / math.sqrt(2 * (len(values) - 1))


def _f_test(values: list[float], reference: list[float]) -> tuple[float, float]:
    """(std ratio to ``reference``'s, two-sided F-test p of equal variance); NaN if undefined."""
    if len(values) < 2 or len(reference) < 2 or statistics.stdev(reference) == 0:
        return math.nan, math.nan
    ratio = statistics.stdev(values) / statistics.stdev(reference)
    cdf = stats.f.cdf(ratio**2, len(values) - 1, len(reference) - 1)
    return ratio, float(2 * min(cdf, 1 - cdf))


def is_clean(sample: Sample, omega_h: float) -> bool:
    """Whether the run's fit is the onset mode, well determined (see CLEAN_OMEGA, CLEAN_SE)."""
    return (
        math.isfinite(sample.sigma)
        and abs(sample.omega / omega_h - 1) <= CLEAN_OMEGA
        and sample.sigma_se <= CLEAN_SE
    )


def clean_sigmas(samples: list[Sample], omega_h: float) -> list[float]:
    """σ of the clean fits (:func:`is_clean`)."""
    return [s.sigma for s in samples if is_clean(s, omega_h)]


def summarize(
    samples: list[Sample], omega_h: float, reference: list[Sample] | None
) -> dict[str, float]:
    """σ's spread over the runs (all accepted fits, and the onset-mode ones), and the timing.

    ``reference`` (the default setting's runs) gives the ratio and F-test of the clean σ's std.
    """
    nan = math.nan
    accepted = [s.sigma for s in samples if math.isfinite(s.sigma)]
    clean = clean_sigmas(samples, omega_h)
    std_all, unc_all = _spread(accepted)
    std, unc = _spread(clean)
    out: dict[str, float] = {
        "runs": len(samples),
        "accepted": len(accepted),
        "clean": len(clean),
        "mean": statistics.fmean(clean) if clean else nan,
        "mean_se": std / math.sqrt(len(clean)) if len(clean) > 1 else nan,
        "std": std,
        "std_unc": unc,
        "std_all": std_all,
        "std_all_unc": unc_all,
        "ratio": nan,
        "p_equal": nan,
    }
    if reference is not None:
        out["ratio"], out["p_equal"] = _f_test(clean, clean_sigmas(reference, omega_h))
    ses = [s.sigma_se for s in samples if math.isfinite(s.sigma) and math.isfinite(s.sigma_se)]
    out["sigma_se_median"] = statistics.median(ses) if ses else nan
    pairs = [
        (s.latency_extra_s * 1e3, s.sigma)
        for s in samples
        if s.latency_extra_s is not None and is_clean(s, omega_h)
    ]
    lat = [s.latency_extra_s * 1e3 for s in samples if s.latency_extra_s is not None]
    out["latency_ms"] = statistics.fmean(lat) if lat else nan
    out["latency_std_ms"] = statistics.stdev(lat) if len(lat) > 1 else nan
    out["corr_latency_sigma"] = (
        float(np.corrcoef(np.array(pairs).T)[0, 1]) if len(pairs) > 2 else nan
    )
    out["missing"] = statistics.fmean(s.missing for s in samples) if samples else nan
    out["wall_s"] = statistics.fmean(s.wall_s for s in samples if s.wall_s > 0) if samples else nan
    return out


def _fmt(value: float, spec: str) -> str:
    return "n/a" if value is None or not math.isfinite(value) else format(value, spec)


def print_tables(results: dict[str, list[Sample]], omega_h: float) -> dict[str, dict]:
    """The σ table and the timing table of every setting; returns their figures."""
    reference = results.get("default")
    table = {
        name: summarize(samples, omega_h, None if name == "default" else reference)
        for name, samples in results.items()
    }
    print(
        f"\nσ, 1/s (clean: accepted fit, ω within {CLEAN_OMEGA:.0%} of ω_h = "
        f"{omega_h:.2f} rad/s, σ_se <= {CLEAN_SE:g} 1/s)"
    )
    print(
        f"{'setting':>14} {'ok/clean/N':>10} {'mean σ ± se (clean)':>20} "
        f"{'std σ ± unc (clean)':>20} {'/default':>8} {'p(F)':>5} "
        f"{'std σ ± unc (all ok)':>21} {'σ_se med':>8}"
    )
    for name, s in table.items():
        counts = f"{s['accepted']}/{s['clean']}/{s['runs']}"
        print(
            f"{name:>14} {counts:>10} "
            f"{_fmt(s['mean'], '+.4f'):>10} ± {_fmt(s['mean_se'], '.4f'):<7} "
            f"{_fmt(s['std'], '.4f'):>10} ± {_fmt(s['std_unc'], '.4f'):<7} "
            f"{_fmt(s['ratio'], '.2f'):>8} {_fmt(s['p_equal'], '.3f'):>5} "
            f"{_fmt(s['std_all'], '.4f'):>11} ± {_fmt(s['std_all_unc'], '.4f'):<7} "
            f"{_fmt(s['sigma_se_median'], '.4f'):>8}"
        )
    print("\ntiming")
    print(
        f"{'setting':>14} {'extra latency mean ± std':>25} {'corr(lat, σ)':>12} "
        f"{'interpolated':>12} {'run':>6}"
    )
    for name, s in table.items():
        print(
            f"{name:>14} {_fmt(s['latency_ms'], '.2f'):>13} ± "
            f"{_fmt(s['latency_std_ms'], '.2f')} ms "
            f"{_fmt(s['corr_latency_sigma'], '+.2f'):>12} {_fmt(100 * s['missing'], '.1f'):>10} % "
            f"{_fmt(s['wall_s'], '.1f'):>5}s"
        )
    print(
        "\nstd unc = std/√(2(N−1)); /default, p(F): ratio of the clean std to the default's and "
        "its two-sided F-test p (equal variances); σ_se med: median σ_se the fit reports (accepted "
        "fits); extra latency: RunOutcome.latency_extra_s per run (without recorder: the motor's "
        "median command age − configured delay); "
        "corr(lat, σ): over the clean runs; interpolated: share of the fit grid's speed samples "
        "that were not received (the motor's timer skipped the tick, or the monitor lost it)."
    )
    return table


def main(argv: list[str] | None = None) -> int:
    """Run the settings interleaved, print the tables; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9, help="runs per setting (9)")
    parser.add_argument("--delay", type=float, default=0.0455, help="total delay, s (0.0455)")
    parser.add_argument(
        "--configs",
        default=",".join(c.name for c in CONFIGS),
        help="comma-separated settings to run (default: all but the follow-ups "
        f"{', '.join(c.name for c in EXTRA_CONFIGS)})",
    )
    parser.add_argument("--json", default=None, metavar="PATH", help="write every run's figures")
    parser.add_argument(
        "--from-json", default=None, metavar="PATH", help="print the tables of a --json file"
    )
    parser.add_argument("--out", default=None, help="keep the runs' folders here (default: temp)")
    args = parser.parse_args(argv)
    base = base_settings(1.0)
    omega_h = predictions(base)["omega_sampled"]
    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
        runs = {n: [Sample(**r) for r in v] for n, v in data["runs"].items()}
        print(f"{args.from_json}: total delay {data['delay_s'] * 1e3:g} ms")
        print_tables(runs, omega_h)
        return 0
    if args.runs < 2:
        parser.error("--runs must be >= 2 (a standard deviation needs two runs)")
    if not 0.0 < args.delay < 1.0:
        parser.error(f"--delay must be in (0, 1) s, got {args.delay}")
    by_name = {c.name: c for c in (*CONFIGS, *EXTRA_CONFIGS)}
    names = [n.strip() for n in args.configs.split(",") if n.strip()]
    if unknown := [n for n in names if n not in by_name]:
        parser.error(f"unknown setting(s) {', '.join(unknown)}: choose from {', '.join(by_name)}")
    configs = [by_name[n] for n in names]
    if any(c.realtime_priority for c in configs) and os.geteuid() != 0:
        parser.error("SCHED_FIFO settings need root (or CAP_SYS_NICE)")

    print(
        f"wall-mode σ noise: default loop Kp = {base.kp:g}, Ki = {base.ki:g}, "
        f"{base.rate_hz:g} Hz, total delay {args.delay * 1e3:g} ms, run {base.duration:.2f} s "
        f"(fit from {base.fit_start:.2f} s, band {base.omega_band[0]:.1f}–"
        f"{base.omega_band[1]:.1f} rad/s), {args.runs} runs per setting, interleaved"
    )
    print(
        f"host: {os.cpu_count()} CPUs, usable {sorted(os.sched_getaffinity(0))}, load average "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; {datetime.now():%Y-%m-%d %H:%M}",
        flush=True,
    )
    results: dict[str, list[Sample]] = {c.name: [] for c in configs}
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="wall_noise-") as tmp:
        root = Path(args.out) if args.out else Path(tmp)
        for i in range(args.runs):
            for c in configs:
                folder = root / f"{c.name.replace(' ', '_')}-{i}"
                try:
                    sample = one_run(c, args.delay, folder)
                except RuntimeError as exc:
                    sample = Sample(math.nan, math.nan, math.nan, None, 0.0, 0.0, str(exc)[:200])
                results[c.name].append(sample)
                note = f" ({sample.reason})" if sample.reason else ""
                print(
                    f"  run {i + 1}/{args.runs} {c.name:>14}: σ = {_fmt(sample.sigma, '+.4f')} "
                    f"1/s, σ_se {_fmt(sample.sigma_se, '.4f')}, ω {_fmt(sample.omega, '.3f')}, "
                    f"extra latency {_fmt((sample.latency_extra_s or math.nan) * 1e3, '.2f')} "
                    f"ms, interpolated {100 * sample.missing:.1f} %, {sample.wall_s:.1f} s{note}",
                    flush=True,
                )
    elapsed = time.monotonic() - started
    table = print_tables(results, omega_h)
    print(
        f"Total {elapsed / 60:.1f} min; load average now "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}."
    )
    if args.json:
        data = {
            "delay_s": args.delay,
            "runs": {n: [vars(s) for s in v] for n, v in results.items()},
            "summary": table,
        }
        Path(args.json).write_text(json.dumps(data, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
