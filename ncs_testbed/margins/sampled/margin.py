"""The exact delay margin τ*_h of the sampled loop with zero-order hold and fractional delay.

The continuous margin τ* (:mod:`ncs_testbed.margins.direct_method`) is that of the analog loop
1 + Gc(s)G(s)e^{−sτ} = 0. The testbed does not run that loop: the motor is sampled every h
seconds, the controller is one of the discrete PI forms of :mod:`pi_controller.law`, and each
command is held (zero-order hold) from the instant it arrives. This module gives the exact delay
margin of *that* loop, τ*_h, built from the same difference equations and the same exact motor
discretization (:func:`dc_motor_sim.discretize.discretize_motor`) that the nodes run.

The loop and its timing contract are in :mod:`ncs_testbed.margins.sampled.model`; τ*_h is
found by the crossings of :mod:`ncs_testbed.margins.sampled.crossing` (default) or by the
reference scan of :mod:`ncs_testbed.margins.sampled.scan`.

Small-h behaviour
-----------------
To first order in h the sampled loop is the continuous loop with an extra delay h/2 (sampler and
zero-order hold) and, from the discrete integrator, a change of the proportional gain: by the
Bernoulli expansion 1/(1 − e^{−x}) = 1/x + 1/2 + O(x), the backward form Kp + Ki·h·z/(z − 1) is
Kp + Ki·h/2 + Ki/s + O(h²) at z = e^{sh}, forward is Kp − Ki·h/2 + Ki/s, and tustin is
Kp + Ki/s + O(h²). So τ*_h = τ*(Kp_eff, Ki) − h/2 + O(h²), and the gap τ* − τ*_h is h/2·(1 − Ki·
∂τ*/∂Kp) for backward, h/2·(1 + Ki·∂τ*/∂Kp) for forward and h/2 for tustin. For the Ayasun loop
at Kp = 0.3, Ki = 1 (∂τ*/∂Kp ≈ −0.135 s per V·s/rad) that is 1.135·h/2, 0.865·h/2 and h/2;
the residual τ*_h − (τ*(Kp_eff) − h/2) measures 1.08·h²/s for all three forms (h = 4 ms …
0.125 ms), and ω at the onset is ω_c(Kp_eff)·(1 − 11.7·h²/s²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dc_motor_sim.model import DCMotorParams
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.sampled.crossing import _Crossings, _first_crossing
from ncs_testbed.margins.sampled.model import _controller, _matrix, _motor, _real, split_delay
from ncs_testbed.margins.sampled.scan import _default_scan_range, _scan
from pi_controller.law import DEFAULT_INTEGRATOR

__all__ = ["METHODS", "SampledMargin", "sampled_delay_margin"]


METHODS = ("crossing", "scan")
"""Algorithms of :func:`sampled_delay_margin`: unit-circle crossings (fast, default) or a scan of
the spectral radius (the direct definition, slow; the reference)."""


# ---------------------------------------------------------------- the margin


@dataclass(frozen=True)
class SampledMargin:
    """Exact delay margin of the sampled loop (module docstring).

    Attributes
    ----------
    tau_star_sampled : float
        τ*_h (s): the smallest τ >= 0 at which ρ(M(τ)) = 1, with ρ < 1 just below. ``inf`` when
        the loop is stable for every τ up to ``tau_max``; 0 when it is unstable at τ = 0.
    omega : float
        Frequency of the oscillation at the onset (rad/s): the angle of the critical eigenvalue
        divided by h, in (0, π/h]; nan when there is no onset.
    h : float
        Sampling period (s).
    integrator : str
        Discrete PI form, one of :data:`pi_controller.law.INTEGRATORS`.
    rho_at_zero : float
        ρ(M(0)), the spectral radius without delay.
    delay_periods : int
        d = floor(τ*_h/h), whole periods at the onset (-1 when τ*_h is not finite).
    fraction : float
        f = τ*_h/h − d at the onset (nan when τ*_h is not finite).
    tau_max : float
        End of the range searched (s); ``inf`` for the crossing method without a bound.
    method : str
        One of :data:`METHODS`.
    """

    tau_star_sampled: float
    omega: float
    h: float
    integrator: str
    rho_at_zero: float
    delay_periods: int
    fraction: float
    tau_max: float
    method: str

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict of every field (floats may be inf/nan; the CLI maps them to null)."""
        return {
            "tau_star_sampled": self.tau_star_sampled,
            "omega": self.omega,
            "h": self.h,
            "integrator": self.integrator,
            "rho_at_zero": self.rho_at_zero,
            "delay_periods": self.delay_periods,
            "fraction": self.fraction,
            "tau_max": self.tau_max,
            "method": self.method,
        }


def sampled_delay_margin(
    motor: DCMotorParams,
    kp: float,
    ki: float,
    *,
    h: float,
    integrator: str = DEFAULT_INTEGRATOR,
    tau_max: float | None = None,
    method: str = "crossing",
) -> SampledMargin:
    """Exact delay margin τ*_h of the sampled loop with zero-order hold and fractional delay.

    Parameters
    ----------
    motor : DCMotorParams
        Motor constants.
    kp : float
        Proportional gain (V·s/rad), >= 0.
    ki : float
        Integral gain (V/rad), >= 0; not both zero.
    h : float
        Sampling period (s), finite and > 0.
    integrator : str, optional
        Discrete PI form, one of :data:`pi_controller.law.INTEGRATORS`; default
        :data:`pi_controller.law.DEFAULT_INTEGRATOR`.
    tau_max : float, optional
        Largest delay considered (s), > 0. Default: no bound for the crossing method (it finds the
        first crossing directly, so τ*_h = inf means stable for every delay), and 3·τ* + 2h for
        the scan (200·h when τ* is not finite).
    method : str, optional
        ``"crossing"`` (default, about 2 ms whatever h) or ``"scan"`` (the direct definition:
        ρ(M) at four points per period, then brentq; cost grows like (τ/h)^4).

    Returns
    -------
    SampledMargin
        τ*_h refined to about 1e-15 relative (crossing) or to the accuracy of ρ (scan).

    Raises
    ------
    MarginError
        If an argument is invalid (a ValueError subclass).
    """
    motor = _motor(motor)
    ctrl = _controller(kp, ki, integrator, h)
    if method not in METHODS:
        raise MarginError(f"method must be one of {METHODS}, got {method!r}")
    if tau_max is not None:
        tau_max = _real("tau_max (s)", tau_max)
        if not tau_max > 0.0:
            raise MarginError(f"tau_max must be > 0 (s), got {tau_max!r}")
    rho0 = float(np.max(np.abs(np.linalg.eigvals(_matrix(motor, ctrl, 0, 0.0)[0]))))
    if tau_max is None:
        tau_max = math.inf if method == "crossing" else _default_scan_range(motor, ctrl)
    if rho0 >= 1.0:
        tau, theta = 0.0, math.nan
    elif method == "crossing":
        tau, theta = _first_crossing(_Crossings(motor, ctrl), tau_max)
    else:
        if not math.isfinite(tau_max):
            raise MarginError("the scan method needs a finite tau_max")
        tau, theta = _scan(motor, ctrl, tau_max)
    if math.isfinite(tau) and tau > 0.0:
        d, f = split_delay(tau, ctrl.h)
    elif tau == 0.0:
        d, f = 0, 0.0
    else:
        d, f = -1, math.nan
    return SampledMargin(
        tau_star_sampled=float(tau),
        omega=float(theta / ctrl.h),
        h=ctrl.h,
        integrator=integrator,
        rho_at_zero=rho0,
        delay_periods=d,
        fraction=f,
        tau_max=float(tau_max),
        method=method,
    )
