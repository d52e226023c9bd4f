"""One recorded run of the ROS loop at a given delay, and what the onset search needs from it.

A run starts the real node processes (:func:`ncs_testbed.ros.lockstep_run.run_lockstep`, or a
wall-clock run), records it to MCAP, and then reads the recording back: the dominant mode of the
speed (:func:`ncs_testbed.experiments.modefit.fit_dominant_mode`), the step-response quality
(:func:`ncs_testbed.experiments.response.step_quality`) and, in wall mode, the latency the
middleware added to the configured delay.

The motor clips its voltage to ±v_max (the preset's rated voltage unless the settings give
another), and a loop above its delay margin grows until it does. Clipped, the loop is no longer
the linear one whose modes σ ± jω are fitted: a clipped oscillation settles into a limit
cycle, whose "σ" is near 0 (or, fitted across the transition, anything). So the fit window ends
at the first speed sample that a clipped command acted on (:func:`clipped_samples`).

The delay τ is split evenly over the two relays, in integer nanoseconds (τ_B = ⌊τ/2⌉ ns,
τ_F = τ − τ_B), so the loop's total delay is exactly the τ asked for, to the ns. A delay model
other than ``constant`` (:attr:`RunSettings.delay_model`) draws each message's delay around
the relay's share as its mean, so τ stays the searched total mean delay; a loss model drops
messages on both relays; both draw from the relays' seeds (:attr:`RunSettings.seed`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ncs_nodekit.status_names import MOTOR, field_name
from ncs_testbed.experiments.as_run import AsRun, loop_as_run
from ncs_testbed.experiments.modefit import ModeFit, fit_dominant_mode
from ncs_testbed.experiments.response import StepQuality, step_quality
from ncs_testbed.recording.arrays import load
from ncs_testbed.ros.netns import netns_prefix
from ncs_testbed.spec import LoopSpec, RelaySpec, SpecError

__all__ = [
    "JITTER_MODELS",
    "RunOutcome",
    "RunSettings",
    "clipped_samples",
    "run_at_delay",
    "split_delay_ns",
    "watch_wall_run",
]

JITTER_MODELS = ("constant", "uniform", "normal")
"""The relays' delay models a run can have around its searched delay (see RunSettings)."""

_STATE = "/motor/state"
_COMMAND = "/motor/command"
_AGE = field_name(MOTOR, "command_age_median_s")


def split_delay_ns(delay_s: float) -> tuple[int, int]:
    """(τ_B, τ_F) in ns for a total delay in s: an even split, exact in the sum."""
    total = round(delay_s * 1e9)
    half = total // 2
    return half, total - half


@dataclass(frozen=True)
class RunSettings:
    """Everything about a run but its delay."""

    kp: float = 0.3
    ki: float = 1.0
    integrator: str = "backward"
    motor: str = "ayasun"
    rate_hz: float = 1000.0
    setpoint: float = 10.0
    time_mode: str = "lockstep"
    duration: float = 4.0  # s (simulated in lockstep, wall in wall mode)
    fit_start: float = 1.0  # s after the step: where the mode fit starts
    omega_trip: float = 1000.0  # rad/s
    v_max: float | None = None  # V; None: the motor preset's rated voltage
    # Only a mode in this band (rad/s) counts as the onset mode: about the predicted crossing
    # frequency (set by onset.with_duration). None: any oscillatory mode.
    omega_band: tuple[float, float] | None = None
    # The relays' delay model around each relay's share of the searched delay (its mean):
    # "constant"; "uniform" on share ± jitter (the half-width is narrowed to the share where
    # it would reach below 0, so the mean stays the share); "normal" with mean share and
    # standard deviation jitter, truncated at 0 (redrawn; its mean then lies above the share).
    delay_model: str = "constant"
    jitter: float = 0.0  # s
    # The relays' loss model and its parameters, as the delay_relay node names them.
    loss_model: str = "none"
    loss_p: float = 0.0
    ge_p_good_to_bad: float = 0.0
    ge_p_bad_to_good: float = 1.0
    ge_loss_good: float = 0.0
    ge_loss_bad: float = 1.0
    # Seeds of the relays' draws: 2·seed (feedback) and 2·seed + 1 (feedforward).
    seed: int = 0
    # Lockstep: the ROS_DOMAIN_ID of every run (None: any free one). Taken by another run at
    # the time, the run falls back to any free domain.
    domain: int | None = None
    # Wall mode: SCHED_FIFO priority of every node (0: normal scheduling). Measured on the
    # 2-core host it cuts the run-to-run scatter of σ 8–21× and the extra latency from 5.2 to
    # 1.4 ms (docs/results/wall_noise.md).
    realtime_priority: int = 0
    # Wall mode across two "hosts": the motor runs in this network namespace (``ip netns``),
    # the other nodes and this process in the one this process is in, discovery over the
    # subnet (the two-host layout, :mod:`ncs_testbed.ros.netns`). None: all on one host.
    motor_netns: str | None = None

    @property
    def exact(self) -> bool:
        """Whether a run's record holds the loop alone: lockstep, constant delays, no loss.

        Such a run is the loop's exact model
        (:func:`ncs_testbed.experiments.quality_runs.model_speed`).
        """
        return (
            self.time_mode == "lockstep"
            and self.delay_model == "constant"
            and self.loss_model == "none"
        )

    def relay(self, delay_ns: int, seed: int) -> RelaySpec:
        """The RelaySpec of one relay whose share of the delay is ``delay_ns`` (ns)."""
        share = delay_ns * 1e-9
        if self.delay_model not in JITTER_MODELS:
            raise SpecError(
                f"delay_model must be one of {', '.join(JITTER_MODELS)}, got {self.delay_model!r}"
            )
        if not (isinstance(self.jitter, (int, float)) and 0.0 <= self.jitter < math.inf):
            raise SpecError(f"jitter must be a finite number of s >= 0, got {self.jitter!r}")
        delay: dict[str, Any] = {"delay_model": self.delay_model, "delay": share}
        if self.delay_model == "uniform":
            half = min(float(self.jitter), share)
            delay.update(delay_low=share - half, delay_high=share + half)
        elif self.delay_model == "normal":
            delay.update(delay_mean=share, delay_std=float(self.jitter), delay_min=0.0)
        return RelaySpec(
            **delay,
            loss_model=self.loss_model,
            loss_p=self.loss_p,
            ge_p_good_to_bad=self.ge_p_good_to_bad,
            ge_p_bad_to_good=self.ge_p_bad_to_good,
            ge_loss_good=self.ge_loss_good,
            ge_loss_bad=self.ge_loss_bad,
            seed=seed,
        )

    def spec(self, delay_s: float, record: Path) -> LoopSpec:
        """The LoopSpec of a run at total delay ``delay_s`` (s), recorded to ``record``.

        Raises
        ------
        ncs_testbed.spec.SpecError
            For a delay model or seed the relays cannot have.
        """
        if not (isinstance(self.seed, int) and not isinstance(self.seed, bool)):
            raise SpecError(f"seed must be an integer, got {self.seed!r}")
        if not 0 <= self.seed < 2**30:
            raise SpecError(f"seed must be in [0, 2^30), got {self.seed}")
        tau_b, tau_f = split_delay_ns(delay_s)
        return LoopSpec(
            kp=self.kp,
            ki=self.ki,
            integrator=self.integrator,
            motor=self.motor,
            rate_hz=self.rate_hz,
            setpoint=self.setpoint,
            omega_trip=self.omega_trip,
            v_max=self.v_max,
            time_mode=self.time_mode,
            duration=self.duration,
            feedback=self.relay(tau_b, 2 * self.seed),
            feedforward=self.relay(tau_f, 2 * self.seed + 1),
            record=str(record),
            realtime_priority=self.realtime_priority if self.time_mode == "wall" else 0,
        )

    def longer(self, factor: float) -> RunSettings:
        """The same settings with a longer run."""
        return replace(self, duration=self.duration * factor)


@dataclass
class RunOutcome:
    """A finished run: its delay, its recording and what was measured from it."""

    delay: float  # s, total, as run (integer ns)
    mcap: str
    fit: ModeFit
    quality: StepQuality | None
    latency_extra_s: float | None  # wall mode: mean extra delay of the two paths, s
    wall_time_s: float
    real_time_factor: float | None
    t: np.ndarray  # s from the step, uniform
    speed: np.ndarray  # rad/s
    as_run: AsRun | None = None  # wall mode: the sampling and latency the loop really had
    duration: float | None = None  # s (simulated in lockstep): the run's length

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, without the trace."""
        return {
            "as_run": None if self.as_run is None else self.as_run.to_dict(),
            "delay": self.delay,
            "duration": self.duration,
            "sigma": self.fit.sigma,
            "omega": self.fit.omega,
            "fit": self.fit.as_dict(),
            "quality": self.quality.as_dict() if self.quality is not None else None,
            "latency_extra_s": self.latency_extra_s,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": self.real_time_factor,
            "mcap": self.mcap,
        }


def clipped_samples(
    t: np.ndarray, command_t: np.ndarray, command_v: np.ndarray, v_max: float
) -> np.ndarray:
    """Which speed samples a clipped command acted on.

    Sample k (at ``t[k]``) follows the voltage held over [t[k−1], t[k]): the command in force
    just before t[k−1] and every command that arrived from t[k−1] to before t[k] (a command
    arriving at a sample instant acts after that sample, as the motor node orders them). It is
    marked when one of them asked for more than ±``v_max`` (clipped by the motor).

    Parameters
    ----------
    t : numpy.ndarray
        Speed sample times, s, increasing.
    command_t : numpy.ndarray
        Arrival times of the commands at the motor, s (same origin), non-decreasing.
    command_v : numpy.ndarray
        The commanded voltages, V.
    v_max : float
        The motor's voltage limit, V.

    Returns
    -------
    numpy.ndarray
        Boolean mask, shape of ``t``.
    """
    t = np.asarray(t, dtype=float)
    clipped = np.abs(np.asarray(command_v, dtype=float)) > v_max
    if not clipped.any():
        return np.zeros(t.shape, dtype=bool)
    # count[i] = clipped commands among the first i; searchsorted counts those arrived before.
    count = np.concatenate(([0], np.cumsum(clipped)))
    previous = np.concatenate(([-np.inf], t[:-1]))
    n_prev = np.searchsorted(command_t, previous, side="left")  # arrived before t[k−1]
    n_now = np.searchsorted(command_t, t, side="left")  # arrived before t[k]
    in_force = np.zeros(t.shape, dtype=bool)
    has = n_prev > 0
    in_force[has] = clipped[n_prev[has] - 1]
    return in_force | (count[n_now] > count[n_prev])


def _speed_trace(
    path: Path, rate_hz: float, start_ns: int, *, with_age: bool, v_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | None]:
    """Uniform (t, ω, clipped) from the step on, and (``with_age``) the last median command age.

    ``clipped`` marks the samples a command beyond ±``v_max`` acted on (:func:`clipped_samples`).
    """
    topics = [_STATE, _COMMAND, "/diagnostics"] if with_age else [_STATE, _COMMAND]
    rec = load(path, topics)
    state = rec.topics.get(_STATE)
    if state is None or len(state) < 10:
        raise RuntimeError(f"{path}: the recording has no speed samples")
    stamps = state.stamp_ns if state.stamp_ns is not None else state.log_time_ns
    keep = stamps >= start_ns
    t = (stamps[keep] - start_ns) * 1e-9
    y = state.fields["velocity"][keep]
    h = 1.0 / rate_hz
    grid = np.arange(0.0, t[-1] + 0.5 * h, h)
    if len(t) != len(grid) or np.max(np.abs(t - grid[: len(t)])) > 1e-9:
        # Wall mode: the timer skips ticks now and then; put the samples on the nominal grid.
        y = np.interp(grid, t, y)
        t = grid
    clipped = np.zeros(t.shape, dtype=bool)
    command = rec.topics.get(_COMMAND)
    if command is not None and len(command):
        # The recorder logs a command when it arrives (exactly the motor's instant in lockstep).
        arrival = (command.log_time_ns - start_ns) * 1e-9
        clipped = clipped_samples(t, arrival, command.fields["effort"], v_max)
    age = None
    diag = rec.topics.get("/diagnostics")
    if diag is not None and _AGE in diag.fields:
        ages = diag.fields[_AGE][np.isfinite(diag.fields[_AGE])]
        age = float(ages[-1]) if ages.size else None
    return t, y, clipped, age


def watch_wall_run(loop: Any) -> int:
    """In a started wall-mode loop: step the set-point once it runs, watch it ``duration`` s.

    Parameters
    ----------
    loop : ncs_testbed.ros.launcher.RunningLoop
        The loop, just started.

    Returns
    -------
    int
        The wall time of the step, ns.

    Raises
    ------
    RuntimeError
        If the loop does not start within 30 s, a node exits, or one stops responding
        (NotRespondingError).
    """
    spec, mon, out_dir = loop.spec, loop.monitor, loop.out_dir
    if not mon.spin_until(
        lambda: len(mon.traces["command"]) > 0 or loop.group.failed() is not None, 30.0
    ):
        raise RuntimeError(f"the loop did not start within 30 s; logs in {out_dir}")
    if (failed := loop.group.failed()) is not None:
        raise RuntimeError(f"{failed.name} exited: {failed.log_tail()}")
    if spec.record:
        # The step must be in the recording too (the recorder subscribes as topics appear).
        mon.wait_for_recorder(30.0)
    start = mon.step_setpoint(spec.setpoint)
    loop.watch_from_now()
    deadline = time.monotonic() + spec.duration
    while (left := deadline - time.monotonic()) > 0:
        mon.spin_for(min(left, 0.2))
        if (failed := loop.group.failed()) is not None:
            raise RuntimeError(f"{failed.name} exited during the run: {failed.log_tail()}")
        loop.check_alive()  # NotRespondingError, a RuntimeError, names the silent node
    return start


def _run_wall(spec: LoopSpec, out_dir: Path, motor_netns: str | None = None) -> int:
    """A wall-clock run, recorded (:func:`watch_wall_run`); returns the step's time, ns.

    With ``motor_netns`` the motor runs in that network namespace, and discovery goes over
    the subnet instead of localhost.
    """
    from ncs_testbed.ros.launcher import running_loop  # rclpy only for wall runs

    prefixes = None if motor_netns is None else {"dc_motor_sim": netns_prefix(motor_netns)}
    with running_loop(spec, out_dir, prefixes=prefixes, localhost_only=motor_netns is None) as loop:
        return watch_wall_run(loop)


def run_at_delay(settings: RunSettings, delay_s: float, out_dir: Path) -> RunOutcome:
    """Run the loop at total delay ``delay_s`` (s), record it in ``out_dir``, and measure it.

    Raises
    ------
    ncs_testbed.ros.lockstep_run.LockstepRunError, RuntimeError
        If the run fails (a node exits, the time owner aborts).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    mcap = out_dir / "run.mcap"
    spec = settings.spec(delay_s, mcap)
    t0 = time.monotonic()
    rtf = None
    if settings.time_mode == "lockstep":
        from ncs_testbed.ros.environment import DomainError
        from ncs_testbed.ros.lockstep_run import run_lockstep

        try:
            result = run_lockstep(spec, out_dir, domain=settings.domain)
        except DomainError:
            if settings.domain is None:
                raise
            result = run_lockstep(spec, out_dir)
        start_ns = 0
        rtf = result.report.get("real_time_factor")
    else:
        start_ns = _run_wall(spec, out_dir, settings.motor_netns)
    wall = time.monotonic() - t0
    wall_mode = settings.time_mode == "wall"
    t, y, clipped, age = _speed_trace(
        mcap, settings.rate_hz, start_ns, with_age=wall_mode, v_max=spec.v_max_applied()
    )
    # Past 90 % of the trip speed the motor is about to trip (then held at 0 V): not a mode.
    saturated = clipped | (np.abs(y) >= 0.9 * settings.omega_trip)
    fit = fit_dominant_mode(
        t, y, t_start=settings.fit_start, saturated=saturated, omega_band=settings.omega_band
    )
    try:
        quality = step_quality(t, y, reference=settings.setpoint)
    except ValueError:
        quality = None
    tau_b, tau_f = split_delay_ns(delay_s)
    configured = (tau_b + tau_f) * 1e-9
    latency = None
    as_run = None
    if wall_mode:
        # Over the run's window only: the motor's last diagnostics may come from the shutdown.
        as_run = loop_as_run(
            mcap,
            nominal_rate_hz=settings.rate_hz,
            configured_delays=(tau_b * 1e-9, tau_f * 1e-9),
            start_ns=start_ns,
            duration_s=settings.duration,
        )
        if as_run.total is not None:
            latency = as_run.latency_extra_mean_s
        elif age is not None and math.isfinite(age):
            latency = age - configured
    return RunOutcome(
        configured, str(mcap), fit, quality, latency, wall, rtf, t, y, as_run, settings.duration
    )
