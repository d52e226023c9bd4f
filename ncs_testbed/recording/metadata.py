"""What a run was: the ``ncs_testbed.run`` metadata record written into every recording.

It holds everything needed to trace an observed onset back to its configuration and to the
analytic prediction made at record time: motor constants, gains and integrator, each relay's
delay and loss models with their seeds, the time mode, the package version and git commit, the
host, the start time, and τ*, ω_c and the sampled-data margin τ*_h at the run's sampling rate.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import platform
import socket
import subprocess
from pathlib import Path
from typing import Any

from dc_motor_sim.presets import get_motor
from ncs_testbed import __version__
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.sampled import sampled_delay_margin
from ncs_testbed.spec import LoopSpec, RelaySpec

__all__ = ["git_commit", "provenance", "relay_metadata", "run_metadata"]


def git_commit(path: Path | None = None) -> str | None:
    """The commit of the source tree the package runs from, if it is a git checkout."""
    here = path or Path(__file__).resolve().parent
    try:
        done = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=5, check=False,
        )  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def run_metadata(spec: LoopSpec, *, time_mode: str | None = None) -> dict[str, Any]:
    """The metadata of a run of ``spec`` (JSON-ready; non-finite numbers become None).

    Parameters
    ----------
    spec : LoopSpec
        The loop as started.
    time_mode : str, optional
        ``wall`` or ``lockstep``; default the spec's.
    """
    time_mode = time_mode or spec.time_mode
    motor = get_motor(spec.motor)
    try:
        margin = delay_margin(loop_equation(motor, spec.kp, spec.ki))
        sampled = sampled_delay_margin(
            motor, spec.kp, spec.ki, h=1.0 / spec.rate_hz, integrator=spec.integrator
        )
        prediction = {
            "tau_star": margin.tau_star if math.isfinite(margin.tau_star) else None,
            "omega_c": margin.omega_c if math.isfinite(margin.omega_c) else None,
            "classification": margin.classification,
            # The margin of the loop as sampled at rate_hz with this PI form (margins.sampled).
            "tau_star_sampled": sampled.tau_star_sampled
            if math.isfinite(sampled.tau_star_sampled)
            else None,
            "sample_period": 1.0 / spec.rate_hz,
        }
    except MarginError as exc:
        prediction = {"error": str(exc)}
    relays = {name: relay_metadata(getattr(spec, name)) for name in ("feedback", "feedforward")}
    return {
        "motor": {"preset": spec.motor, **dataclasses.asdict(motor)},
        "controller": {
            "kp": spec.kp,
            "ki": spec.ki,
            "integrator": spec.integrator,
            "setpoint": spec.setpoint,
        },
        "sampling": {"rate_hz": spec.rate_hz},
        "relays": relays,
        "time_mode": time_mode,
        "lockstep": {"duration": spec.duration, "window": spec.lockstep_window}
        if time_mode == "lockstep"
        else None,
        **provenance(),
        "prediction": prediction,
    }


def relay_metadata(relay: RelaySpec) -> dict[str, Any]:
    """A relay's delay and loss models (as the node builds them), order policy and seed."""
    return {
        "delay": relay.delay_model_object().describe(),
        "loss": relay.loss_model_object().describe(),
        "order": relay.order,
        "seed": relay.seed,
    }


def provenance() -> dict[str, Any]:
    """Package version, git commit, host and start time of a run (JSON-ready)."""
    return {
        "package_version": __version__,
        "git_commit": git_commit(),
        "host": {
            "name": socket.gethostname(),
            "platform": platform.platform(),
            "python": platform.python_version(),
        },
        "start_time": datetime.datetime.now(datetime.UTC).isoformat(),
    }
