"""The scan of the spectral radius: the direct definition of τ*_h, slow, kept as the reference.

``method="scan"`` of :func:`ncs_testbed.margins.sampled.sampled_delay_margin` evaluates ρ(M)
(:mod:`ncs_testbed.margins.sampled.model`) at max(4, 8·|λ|·h) points per period, then refines
the first τ with ρ >= 1 by brentq on ρ − 1. One eigenvalue computation of M costs 0.5 ms at
d = 47 and 60 ms at d = 400, so the scan is slow; the crossing method
(:mod:`ncs_testbed.margins.sampled.crossing`) is tested against it.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize

from dc_motor_sim.model import DCMotorParams
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.sampled.model import _Controller, _matrix, split_delay

__all__: list[str] = []

_EPS = np.finfo(float).eps

# Points per sample period, and the default range when τ* is not finite.
_SCAN_PER_PERIOD = 4
_SCAN_DEFAULT_PERIODS = 200


# ---------------------------------------------------------------- scan method


def _scan(motor: DCMotorParams, ctrl: _Controller, tau_max: float) -> tuple[float, float]:
    """First τ with ρ(M) = 1 by a grid of a few points per period and brentq on ρ − 1."""

    def rho(tau: float) -> tuple[float, complex]:
        d, f = split_delay(tau, ctrl.h)
        ev = np.linalg.eigvals(_matrix(motor, ctrl, d, f)[0])
        k = int(np.argmax(np.abs(ev)))
        return float(abs(ev[k])), complex(ev[k])

    # A few points per period, more when the plant moves a lot within one (as for _f_grid).
    stiffness = float(np.max(np.abs(np.linalg.eigvals(motor.state_space().A)))) * ctrl.h
    step = ctrl.h / max(_SCAN_PER_PERIOD, math.ceil(2.0 * _SCAN_PER_PERIOD * stiffness))
    count = max(1, math.ceil(tau_max / step))
    prev = 0.0
    for i in range(1, count + 1):
        tau = min(i * step, tau_max)
        if rho(tau)[0] >= 1.0:
            root = scipy.optimize.brentq(
                lambda t: rho(t)[0] - 1.0, prev, tau, xtol=1e-15, rtol=4.0 * _EPS
            )
            return root, abs(math.atan2(rho(root)[1].imag, rho(root)[1].real))
        prev = tau
    return math.inf, math.nan


def _default_scan_range(motor: DCMotorParams, ctrl: _Controller) -> float:
    """A few times the continuous τ*, or a fixed number of periods when τ* is not finite."""
    try:
        tau_c = delay_margin(loop_equation(motor, ctrl.kp, ctrl.ki)).tau_star
    except MarginError:
        tau_c = math.nan
    if math.isfinite(tau_c) and tau_c > 0.0:
        return 3.0 * tau_c + 2.0 * ctrl.h
    return _SCAN_DEFAULT_PERIODS * ctrl.h
