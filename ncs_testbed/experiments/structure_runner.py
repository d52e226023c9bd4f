"""One recorded lockstep run of the structure loop at a given gain or delay scale, and its fit.

A run starts the real node processes (plant, controller, one relay per sensor channel, the
command relay, the recorder and the time owner) through
:func:`ncs_testbed.ros.lockstep_run.run_lockstep`, then reads the recording back
(:func:`ncs_testbed.experiments.structure_trace.load_structure`) and fits the growth rate σ and
frequency ω of the closed-loop mode that crosses
(:func:`ncs_testbed.experiments.structure_fit.fit_crossing_mode`).

The loop is excited by an initial velocity of the top storey (every mode shape of a shear
frame is non-zero there, so every mode is excited) and left free: no ground motion, so that the
fit window holds the loop's own modes only. Delays scale in integer ns:
T_k = round(α·T_k0·1e9) ns, so every run's delays are exact.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ncs_testbed.experiments.structure_fit import CrossingFit, fit_crossing_mode
from ncs_testbed.experiments.structure_trace import StructureTrace, load_structure
from ncs_testbed.margins.structure.layout import Pid, Sensor, StructureLayout
from ncs_testbed.spec import RelaySpec
from ncs_testbed.structure_spec import StructureSpec
from shear_frame_sim.model import get_frame

__all__ = ["StructureOutcome", "StructureRunSettings", "run_structure_at", "scaled_delay_ns"]


def scaled_delay_ns(delay_s: float, alpha: float) -> int:
    """α·T in integer ns (the delay a relay runs with)."""
    return round(alpha * delay_s * 1e9)


@dataclass(frozen=True)
class StructureRunSettings:
    """Everything about a structure run but its gain μ and delay scale α."""

    preset: str = "udwadia5"
    actuator: int = 4
    sensors: tuple[Sensor, ...] = (Sensor(4, 1.0, 0.018),)
    pid: Pid = field(default_factory=lambda: Pid(0.0, 1.0, 0.0))
    integrator: str = "backward"
    rate_hz: float = 1000.0
    t_u: float = 0.0  # command-path delay, s
    duration: float = 4.0  # simulated s
    fit_start: float = 0.5  # s: after the longest delay's history has passed
    kick: float = 0.1  # initial velocity of the top storey, m/s
    # Ground motion instead of the kick (the report's response figures): "" or "synthetic".
    ground: str = ""
    ground_seed: int = 0
    eta: float = 0.0  # expected crossing frequency, rad/s (the fit looks near it; > 0)

    def layout(self, alpha: float = 1.0) -> StructureLayout:
        """The layout on the preset's frame with the delays scaled by α (as run, in ns)."""
        sensors = tuple(
            Sensor(s.storey, s.weight, scaled_delay_ns(s.delay, alpha) * 1e-9) for s in self.sensors
        )
        return StructureLayout(get_frame(self.preset), self.actuator, sensors, self.pid)

    def spec(self, mu: float, alpha: float, record: Path) -> StructureSpec:
        """The StructureSpec of a lockstep run at gain μ and delay scale α, recorded."""
        n = get_frame(self.preset).n
        kick = () if self.ground else tuple(self.kick if i == n - 1 else 0.0 for i in range(n))
        layout = self.layout(alpha)
        return StructureSpec(
            preset=self.preset,
            actuator=self.actuator,
            sensors=layout.sensors,
            mu=mu,
            k0=self.pid.K0,
            k1=self.pid.K1,
            k2=self.pid.K2,
            integrator=self.integrator,
            rate_hz=self.rate_hz,
            initial_velocity=kick,
            ground=self.ground,
            ground_seed=self.ground_seed,
            feedforward=RelaySpec(delay=scaled_delay_ns(self.t_u, alpha) * 1e-9, seed=1),
            time_mode="lockstep",
            duration=self.duration,
            record=str(record),
        )

    def longer(self, factor: float) -> StructureRunSettings:
        """The same settings with a longer run."""
        return replace(self, duration=self.duration * factor)


@dataclass
class StructureOutcome:
    """A finished run: its gain, delay scale, recording and the fit of the crossing mode."""

    mu: float
    alpha: float
    mcap: str
    fit: CrossingFit | None
    wall_time_s: float
    real_time_factor: float | None
    trace: StructureTrace

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, without the trace."""
        return {
            "mu": self.mu,
            "alpha": self.alpha,
            "sigma": None if self.fit is None else self.fit.sigma,
            "omega": None if self.fit is None else self.fit.omega,
            "fit": None if self.fit is None else self.fit.as_dict(),
            "wall_time_s": self.wall_time_s,
            "real_time_factor": self.real_time_factor,
            "mcap": self.mcap,
        }


def run_structure_at(
    settings: StructureRunSettings, mu: float, alpha: float, out_dir: Path, *, fit: bool = True
) -> StructureOutcome:
    """Run the structure loop at gain ``mu`` and delay scale ``alpha``, and fit it.

    With ``fit`` false (the report's ground-motion runs) the fit is left out (None).

    Raises
    ------
    ncs_testbed.ros.lockstep_run.LockstepRunError
        If the run fails (a node exits, the time owner aborts).
    """
    from ncs_testbed.ros.lockstep_run import run_lockstep  # rclpy-free callers import this too

    out_dir.mkdir(parents=True, exist_ok=True)
    mcap = out_dir / "run.mcap"
    t0 = time.monotonic()
    result = run_lockstep(settings.spec(mu, alpha, mcap), out_dir)
    wall = time.monotonic() - t0
    trace = load_structure(mcap)
    rtf = result.report.get("real_time_factor")
    if not fit:
        return StructureOutcome(mu, alpha, str(mcap), None, wall, rtf, trace)
    crossing = fit_crossing_mode(
        trace.t, trace.x, trace.v, settings.layout(alpha).frame, settings.eta,
        t_start=settings.fit_start,
    )  # fmt: skip
    return StructureOutcome(mu, alpha, str(mcap), crossing, wall, rtf, trace)
