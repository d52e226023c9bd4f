"""What a wall run's timing does to its growth rate, from the timing it recorded.

τ*_h(h̄) describes a loop sampled every h̄ whose every command is applied a constant delay
(the run's mean) after its sample. A wall run's sample instants and command ages vary: the
latency has a standard deviation of 0.3–1.2 ms here, with tails to 10 ms, so commands overtake
each other now and then, and the hold of a command ends when the next one arrives. Its
first-order effect (:func:`~ncs_testbed.experiments.as_run.latency_jitter_shift`, a gain
reduction of ω²s²/2) is a few µs of margin; replayed exactly, the recorded timing of the
Kp = 0.6, Ki = 0.8 loop moved σ by −0.04 to +0.01 1/s, tens of µs of margin.

:func:`replay_timing` runs the loop's exact model twice on one recording's timing, with no
other input from it: the motor (:class:`dc_motor_sim.simulator.MotorSimulator`, exact between
events) and the PI law (:class:`pi_controller.law.PILaw`, stepped with each sample's own
interval, as the event-triggered node steps it), from rest, with the set-point step at the
start of the run:

* **as recorded**: a sample at each recorded sample instant (the ``motor/state`` stamps), and
  each command applied when the recording shows it arriving (its log time on
  ``motor/command``, the motor's own arrival to within about 20 µs);
* **ideal**: a sample every h̄ (the recorded instants' mean interval), each command applied the
  run's loop delay after its sample: the loop τ*_h(h̄) describes.

Both are fitted as the run is (:func:`~ncs_testbed.experiments.modefit.fit_dominant_mode`, the
same window and band), so σ_recorded − σ_ideal is the effect of the timing alone: of the
latency's variation, the sampling jitter and the missed ticks, together and to all orders.
The motor's speed is not used, so the replay is a prediction, not a fit to the run: it is the
model's answer for the timing the run had.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dc_motor_sim.model import DCMotorParams
from dc_motor_sim.simulator import MotorSimulator
from ncs_testbed.experiments.as_run import first_by_stamp
from ncs_testbed.experiments.modefit import fit_dominant_mode
from ncs_testbed.recording.arrays import load
from pi_controller.law import PILaw

__all__ = ["TimingReplay", "replay_timing", "simulate_loop"]

_STATE = "/motor/state"
_COMMAND = "/motor/command"


@dataclass(frozen=True)
class TimingReplay:
    """σ of the loop's model on one run's recorded timing, and on ideal timing.

    Attributes
    ----------
    sigma_recorded : float
        σ (1/s) with the recorded sample instants and command arrivals; NaN if its fit was
        rejected.
    sigma_ideal : float
        σ (1/s) with samples every h̄ and every command ``loop_delay_s`` after its sample; NaN
        if rejected.
    h_mean_s : float
        h̄, the recorded instants' mean interval, s.
    loop_delay_s : float
        The constant sample-to-actuation delay of the ideal replay, s.
    commands_missing : int
        Samples after the step with no recorded command (the last loop delay's worth at the
        end, and any the recorder missed): no command is applied for them.
    """

    sigma_recorded: float
    sigma_ideal: float
    h_mean_s: float
    loop_delay_s: float
    commands_missing: int

    @property
    def effect(self) -> float:
        """σ_recorded − σ_ideal, 1/s: what the recorded timing adds to σ."""
        return self.sigma_recorded - self.sigma_ideal


def simulate_loop(
    motor: DCMotorParams,
    kp: float,
    ki: float,
    integrator: str,
    setpoint: float,
    sample_ns: np.ndarray,
    apply_ns: np.ndarray,
    *,
    v_max: float = math.inf,
    previous_ns: int | None = None,
) -> np.ndarray:
    """The speed (rad/s) at each sample instant of the motor under the PI law, from rest.

    Parameters
    ----------
    motor : DCMotorParams
        Motor constants.
    kp, ki : float
        PI gains (V·s/rad, V/rad).
    integrator : str
        Discrete PI form (:data:`pi_controller.law.INTEGRATORS`).
    setpoint : float
        Reference from the first sample on, rad/s.
    sample_ns : numpy.ndarray
        Sample instants, ns, increasing.
    apply_ns : numpy.ndarray
        When the command computed at each sample is applied, ns (negative: never). Commands
        are applied in the order of these times; one applied at a sample instant acts after
        that sample, as the motor node orders them.
    v_max : float
        Voltage limit of the motor, V.
    previous_ns : int or None
        The sample instant before the first one, ns, when the law had already run there with
        zero error (at rest under a zero set-point, as a node does before the step): its first
        update then integrates the interval since, as the node's does. None: the law starts
        at the first sample.

    Returns
    -------
    numpy.ndarray
        The sampled speed, rad/s, one per sample instant.
    """
    sim = MotorSimulator(motor, v_max=v_max)
    law = PILaw(kp, ki, integrator=integrator)
    pending: list[tuple[int, int, float]] = []
    speeds = np.empty(len(sample_ns))
    last = previous_ns
    if previous_ns is not None:
        law.update(0.0, 0.0)
    for k, t in enumerate(sample_ns.tolist()):
        while pending and pending[0][0] < t:
            arrival, _, u = heapq.heappop(pending)
            sim.set_voltage(arrival, u)
        y = sim.sample(t).velocity
        speeds[k] = y
        u = law.update(setpoint - y, 0.0 if last is None else (t - last) * 1e-9)
        last = t
        if apply_ns[k] >= 0:
            heapq.heappush(pending, (int(apply_ns[k]), k, u))
    return speeds


def replay_timing(
    mcap: Path,
    start_ns: int,
    loop_delay_s: float,
    *,
    motor: DCMotorParams,
    kp: float,
    ki: float,
    integrator: str,
    setpoint: float,
    rate_hz: float,
    fit_start: float,
    omega_band: tuple[float, float] | None,
    v_max: float = math.inf,
) -> TimingReplay | None:
    """Replay one wall run's recorded timing through the loop's model (module docstring).

    Parameters
    ----------
    mcap : pathlib.Path
        The run's recording.
    start_ns : int
        The set-point step, ns on the recording's clock; samples from then on are replayed.
    loop_delay_s : float
        The ideal replay's constant sample-to-actuation delay, s (the run's configured delay
        plus its mean extra latency).
    motor, kp, ki, integrator, setpoint, v_max
        The loop, as in :func:`simulate_loop`.
    rate_hz : float
        Nominal sample rate, Hz: both replays are put on its grid for the fit, as a run is.
    fit_start : float
        Start of the fit window after the step, s.
    omega_band : tuple of float or None
        Band of the fitted mode, rad/s.

    Returns
    -------
    TimingReplay or None
        None when the recording has fewer than 10 samples or no command after the step.
    """
    rec = load(mcap, [_STATE, _COMMAND])
    state, command = rec.topics.get(_STATE), rec.topics.get(_COMMAND)
    if state is None or command is None or state.stamp_ns is None or command.stamp_ns is None:
        return None
    samples = np.unique(state.stamp_ns[state.stamp_ns >= start_ns])
    if samples.size < 10:
        return None
    # A command carries the stamp of the sample it was computed from; the first arrival counts.
    order = np.argsort(command.log_time_ns, kind="stable")
    stamps, arrivals = first_by_stamp(command.stamp_ns[order], command.log_time_ns[order])
    where = np.searchsorted(stamps, samples)
    found = (where < stamps.size) & (stamps[np.minimum(where, stamps.size - 1)] == samples)
    if not found.any():
        return None
    apply = np.where(found, arrivals[np.minimum(where, stamps.size - 1)], -1)
    n = samples.size
    h_mean = (int(samples[-1]) - int(samples[0])) / (n - 1)
    ideal = samples[0] + np.round(np.arange(n) * h_mean).astype(np.int64)
    loop = (samples, apply), (ideal, ideal + round(loop_delay_s * 1e9))
    h = 1.0 / rate_hz
    sigmas = []
    for at, applied in loop:
        y = simulate_loop(motor, kp, ki, integrator, setpoint, at, applied, v_max=v_max)
        t = (at - start_ns) * 1e-9
        grid = np.arange(0.0, t[-1] + 0.5 * h, h)
        fit = fit_dominant_mode(
            grid, np.interp(grid, t, y), t_start=fit_start, omega_band=omega_band
        )
        sigmas.append(fit.sigma if fit.accepted else math.nan)
    return TimingReplay(sigmas[0], sigmas[1], h_mean * 1e-9, loop_delay_s, int((~found).sum()))
