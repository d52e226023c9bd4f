"""The observed onset of the structure loop: μ_obs at fixed delays, or the delay scale α_obs.

Each evaluation is a recorded lockstep run of the real nodes
(:func:`ncs_testbed.experiments.structure_runner.run_structure_at`), fitted for the growth rate
σ of the closed-loop mode that crosses; :func:`ncs_testbed.experiments.structure_search.
find_onset` brackets σ(p) = 0 from the exact sampled-data prediction ±1 % and refines it by
secant steps. The result sits beside the predictions:

- ``over="mu"``: μ*_h (the loop as it runs, :mod:`ncs_testbed.margins.structure.sampled_margin`),
  μ* (continuous, :mod:`~ncs_testbed.margins.structure.gain_margin`) and the paper's closed form
  when one applies (:func:`~ncs_testbed.margins.structure.paper_bounds.paper_bound`); η_h, η.
- ``over="delay"`` at a fixed μ: α*_h and the continuous α_upper, the end of the stable
  interval about the nominal delays (:meth:`ScaledDelayMargin.about_nominal`).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ncs_testbed.experiments.structure_runner import (
    StructureOutcome,
    StructureRunSettings,
    run_structure_at,
)
from ncs_testbed.experiments.structure_search import StructureOnset, find_onset
from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.structure.delay_margin import scaled_delay_margin
from ncs_testbed.margins.structure.gain_margin import gain_margin
from ncs_testbed.margins.structure.paper_bounds import paper_bound
from ncs_testbed.margins.structure.sampled_margin import (
    sampled_delay_margin_scaled,
    sampled_gain_margin,
)

__all__ = [
    "StructureOnsetError",
    "StructureOnsetResult",
    "find_structure_onset",
    "structure_predictions",
]

_SPREAD = 0.01  # the first two runs: the prediction ±1 %


class StructureOnsetError(RuntimeError):
    """No onset to look for, or none found (the message says why)."""


def structure_predictions(
    settings: StructureRunSettings, over: str, mu: float | None = None
) -> dict[str, Any]:
    """The exact predictions the observed onset is compared with (module docstring)."""
    layout = settings.layout(1.0)
    h = 1.0 / settings.rate_hz
    form, t_u = settings.integrator, settings.t_u
    if over == "mu":
        exact = gain_margin(layout.with_delays(tuple(s.delay + t_u for s in layout.sensors)))
        sampled = sampled_gain_margin(layout, h, integrator=form, t_u=t_u)
        bound = paper_bound(layout) if t_u == 0 else None
        return {
            "mu_star_sampled": sampled.mu_star,
            "eta_sampled": sampled.eta,
            "mu_star": exact.mu_star,
            "eta": exact.eta,
            "paper_bound": None if bound is None else bound.mu,
            "paper_bound_eta": None if bound is None else bound.eta,
            "paper_bound_label": None if bound is None else bound.label,
            "paper_bound_kind": None if bound is None else bound.kind,
        }
    if mu is None:
        raise StructureOnsetError("an onset over the delay needs the fixed gain μ")
    scaled = layout.with_delays(tuple(s.delay + t_u for s in layout.sensors))
    nominal = scaled_delay_margin(scaled, mu).about_nominal()
    sampled_scaled = sampled_delay_margin_scaled(layout, mu, h, integrator=form, t_u=t_u)
    return {
        "mu": mu,
        "alpha_star_sampled": sampled_scaled.alpha_star,
        "eta_sampled": sampled_scaled.eta,
        "alpha_star": math.nan if nominal is None else nominal[1],
        "eta": math.nan if nominal is None else nominal[2],
    }


@dataclass
class StructureOnsetResult:
    """The observed onset, the predictions, and every run made."""

    settings: StructureRunSettings
    over: str
    mu: float | None
    search: StructureOnset
    predictions: dict[str, Any]
    runs: list[StructureOutcome]
    wall_time_s: float

    @property
    def value(self) -> float:
        """μ_obs (over the gain) or α_obs (over the delay scale)."""
        return self.search.p_obs

    @property
    def omega(self) -> float:
        """η_obs: the crossing mode's frequency at the onset, rad/s."""
        return self.search.omega_obs

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, without the traces."""
        s = self.settings
        return finite_or_none(
            {
                "over": self.over,
                "value": self.value,
                "omega": self.omega,
                "mu": self.mu,
                "predictions": self.predictions,
                "rel_diff": self.search.rel_diff,
                "omega_rel_diff": self.search.omega_rel_diff,
                "search": self.search.as_dict(),
                "runs": [r.as_dict() for r in self.runs],
                "wall_time_s": self.wall_time_s,
                "settings": {
                    "preset": s.preset,
                    "actuator": s.actuator,
                    "sensors": [[x.storey, x.weight, x.delay] for x in s.sensors],
                    "pid": [s.pid.K0, s.pid.K1, s.pid.K2],
                    "integrator": s.integrator,
                    "rate_hz": s.rate_hz,
                    "t_u": s.t_u,
                    "duration": s.duration,
                    "fit_start": s.fit_start,
                },
            }
        )


def find_structure_onset(
    settings: StructureRunSettings,
    out_dir: Path,
    *,
    over: str = "mu",
    mu: float | None = None,
    workers: int = 2,
    rtol: float = 1e-6,
    max_runs: int = 12,
) -> StructureOnsetResult:
    """Find the observed onset of the structure loop that ``settings`` describes.

    Parameters
    ----------
    settings : StructureRunSettings
        The loop (its delays are the nominal ones; ``eta`` is set here from the prediction).
    out_dir : pathlib.Path
        Every run is recorded under ``out_dir/runs/``.
    over : {"mu", "delay"}
        Search the gain at fixed delays, or the delay scale α at the fixed gain ``mu``.
    mu : float, optional
        The gain of an onset over the delay.
    workers : int
        Runs side by side (each in its own ROS_DOMAIN_ID).
    rtol : float
        Relative tolerance of the search.
    max_runs : int
        Budget of runs.

    Raises
    ------
    StructureOnsetError
        If the loop has no finite margin to look near, or σ does not change sign.
    """
    t0 = time.monotonic()
    predictions = structure_predictions(settings, over, mu)
    key = "mu_star_sampled" if over == "mu" else "alpha_star_sampled"
    guess = predictions[key]
    if not (math.isfinite(guess) and guess > 0):
        raise StructureOnsetError(
            f"the sampled loop has no finite margin to look near ({key} = {guess}): it is "
            "unstable for every small μ, or never"
        )
    settings = replace(settings, eta=float(predictions["eta_sampled"]))
    numbers = itertools.count(1)
    outcomes: list[StructureOutcome] = []

    def run(p: float) -> Any:
        folder = out_dir / "runs" / f"{next(numbers):03d}_{over}_{p:.9g}"
        gain, alpha = (p, 1.0) if over == "mu" else (float(mu), p)
        outcome = run_structure_at(settings, gain, alpha, folder)
        outcomes.append(outcome)
        return outcome.fit

    refs = {k: predictions[k] for k in (key, key.replace("_sampled", ""), "paper_bound")
            if isinstance(predictions.get(k), float) and predictions[k] > 0}  # fmt: skip
    omega_refs = {k: predictions[k] for k in ("eta_sampled", "eta")
                  if isinstance(predictions.get(k), float) and predictions[k] > 0}  # fmt: skip
    try:
        search = find_onset(
            run, guess * (1 - _SPREAD), guess * (1 + _SPREAD), over=over,
            rising=True, rtol=rtol, max_runs=max_runs, workers=workers,
            references=refs, omega_references=omega_refs,
        )  # fmt: skip
    except RuntimeError as exc:
        raise StructureOnsetError(str(exc)) from None
    outcomes.sort(key=lambda o: o.mu if over == "mu" else o.alpha)
    return StructureOnsetResult(
        settings, over, mu, search, predictions, outcomes, time.monotonic() - t0
    )
