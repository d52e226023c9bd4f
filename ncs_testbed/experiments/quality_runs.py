"""How long a quality-of-response run must be: long enough to hold its settled response.

The quality figure's runs (overshoot, peak time, settling time, steady-state error against
the delay, :mod:`ncs_testbed.experiments.response`) need a record that reaches the settling
band and then stays in it for the judging tail. Well below the onset the step settles in a
fraction of a second (0.33 s at 0.1·τ*_h for the reference loop), while the search's run
length is set by the onset mode (twelve of its periods, 4.0 s), and in lockstep a run at a
small delay is the costliest one: its laps carry few samples (the loop delay is the
lookahead), so a simulated second costs about a second of wall time at 0.1·τ*_h on 2 cores.

In lockstep with constant delays and no loss, the loop's exact model
(:func:`ncs_testbed.experiments.timing_replay.simulate_loop`: the motor integrated exactly
between events, the PI law stepped as the node steps it, each command applied exactly τ after
its sample) is the loop the nodes run, so it predicts the response. A quality run then ends one
judging tail after the response is steady to :data:`STEADY` of the step, twenty times finer
than the 2 % settling band: the final value, and so the steady-state error and the overshoot
measured from it, are resolved to 0.1 % of the step (a slow real root near −Ki/Kp, with a
residue well inside the band, would otherwise still show in the tail). It is never longer
than the search's runs. The measures are still those of the recording: a recorded run that
has not settled is run again at the full length (``find_onset``), so the model chooses only
where a record ends.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dc_motor_sim.presets import get_motor
from ncs_testbed.experiments.response import DEFAULT_TAIL
from ncs_testbed.experiments.runner import RunSettings, split_delay_ns
from ncs_testbed.experiments.timing_replay import simulate_loop

__all__ = ["STEADY", "model_speed", "quality_run_length"]

# A quality run's record goes on until the response stays within this fraction of the step of
# the set-point (then one judging tail more).
STEADY = 1e-3


def model_speed(settings: RunSettings, delay_s: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The speed of a lockstep run at ``delay_s`` by the loop's exact model.

    Parameters
    ----------
    settings : RunSettings
        The loop, over its ``duration`` (simulated s).
    delay_s : float
        Total loop delay, s.

    Returns
    -------
    tuple of numpy.ndarray or None
        (t s from the step, ω rad/s) at every sample instant, or None where the model is not
        the loop as run (wall mode, random delays, loss) or the motor would trip.
    """
    if not settings.exact:
        return None
    h_ns = round(1e9 / settings.rate_hz)  # the motor's sample period in lockstep
    # The time owner ends the run at round(duration) ns, and the motor samples at every
    # multiple of its period up to it.
    samples = np.arange(round(settings.duration * 1e9) // h_ns + 1, dtype=np.int64) * h_ns
    tau_b, tau_f = split_delay_ns(delay_s)
    v_max = settings.spec(delay_s, Path("model.mcap")).v_max_applied()
    speed = simulate_loop(
        get_motor(settings.motor),
        settings.kp,
        settings.ki,
        settings.integrator,
        settings.setpoint,
        samples,
        samples + (tau_b + tau_f),
        v_max=v_max,
    )
    if not np.all(np.isfinite(speed)) or np.max(np.abs(speed)) >= 0.9 * settings.omega_trip:
        return None  # the motor would trip: a record of the trip, not of a response
    return samples * 1e-9, speed


def quality_run_length(settings: RunSettings, delay_s: float) -> float:
    """Length (s) of a quality run at ``delay_s``: until steady (:data:`STEADY`), then a tail.

    Parameters
    ----------
    settings : RunSettings
        The loop; its ``duration`` (simulated s) is the longest a quality run may be.
    delay_s : float
        Total loop delay, s.

    Returns
    -------
    float
        The time after which the model's response stays within ``STEADY·|setpoint|`` of the
        set-point (the step is from rest), plus :data:`ncs_testbed.experiments.response.
        DEFAULT_TAIL`, at most ``settings.duration``; ``settings.duration`` itself where the
        model does not describe the run (:func:`model_speed`) or the response is not
        steady before the end.
    """
    model = model_speed(settings, delay_s)
    if model is None:
        return settings.duration
    t, speed = model
    off = np.flatnonzero(np.abs(speed - settings.setpoint) > STEADY * abs(settings.setpoint))
    if len(off) and off[-1] == len(t) - 1:
        return settings.duration
    steady_from = t[off[-1] + 1] if len(off) else 0.0
    return min(settings.duration, float(steady_from) + DEFAULT_TAIL)
