"""Characteristic equation of the delayed PI(D) speed loop of document 000.

With the plant G(s) = N(s)/D(s) of eq. (2) and the controller Gc(s) = Kp + Ki/s (+ Kd·s),
eq. (3), the loop 1 + Gc(s)G(s)e^{-sτ} = 0 of eq. (4) becomes P(s) + Q(s)e^{-sτ} = 0, eq. (5),
with P = s·D and Q = (Kd·s² + Kp·s + Ki)·N. With Ki = 0 the controller has no integrator and
P = D, Q = (Kd·s + Kp)·N, so that P control does not carry a spurious root at s = 0.

τ = τ_B + τ_F is the total loop delay: for the LTI loop only the sum matters (document 000 §2).
"""

from __future__ import annotations

import math

import numpy as np

from dc_motor_sim.model import DCMotorParams
from ncs_testbed.margins.quasipoly import MarginError, QuasiPolynomial

__all__ = [
    "PAPER_COEFFICIENTS",
    "controller_polynomials",
    "loop_equation",
    "paper_equation",
]

# Document 000, §4.1 Step 1, as printed for Kp = 0.3, Ki = 1.0:
# Δ(s, τ) = (s³ + 28.583s² + 60.404s) + (608.948s + 2029.826)e^{-sτ}.
# q1 = K·Kp/(J·La) and q0 = K·Ki/(J·La) (eq. 7), so the printed gain K/(J·La) is
# 2029.826 (q0 at Ki = 1) and q1 scales as 608.948·Kp/0.3.
PAPER_COEFFICIENTS = {"p2": 28.583, "p1": 60.404, "q1_at_kp_0.3": 608.948, "q0_at_ki_1": 2029.826}


def controller_polynomials(kp: float, ki: float, kd: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of Gc(s) = Kp + Ki/s + Kd·s, ascending coefficients.

    Parameters
    ----------
    kp : float
        Proportional gain (V per rad/s).
    ki : float
        Integral gain (V per rad, i.e. V·s⁻¹ per rad/s). 0 gives P or PD control.
    kd : float
        Derivative gain (V·s per rad/s).

    Returns
    -------
    (numerator, denominator) : tuple of numpy.ndarray
    """
    for name, value in (("kp", kp), ("ki", ki), ("kd", kd)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MarginError(f"{name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise MarginError(f"{name} must be finite, got {value}")
    if kp == ki == kd == 0.0:
        raise MarginError("kp, ki and kd are all zero: there is no feedback, so no delay margin")
    if ki == 0.0:
        return np.array([kp, kd], dtype=float), np.array([1.0])
    return np.array([ki, kp, kd], dtype=float), np.array([0.0, 1.0])


def loop_equation(motor: DCMotorParams, kp: float, ki: float, kd: float = 0.0) -> QuasiPolynomial:
    """P(s) + Q(s)e^{-sτ} for the motor under PI(D) control, eqs. (5)–(7) of document 000.

    Parameters
    ----------
    motor : DCMotorParams
        Plant constants.
    kp, ki, kd : float
        Controller gains, see :func:`controller_polynomials`.

    Returns
    -------
    QuasiPolynomial
    """
    num_c, den_c = controller_polynomials(kp, ki, kd)
    num_g, den_g = motor.transfer_function()
    # Ascending coefficients on both sides: the motor gives descending ones.
    p = np.convolve(den_c, np.asarray(den_g, dtype=float)[::-1])
    q = np.convolve(num_c, np.asarray(num_g, dtype=float)[::-1])
    return QuasiPolynomial.from_ascending(p, q)


def paper_equation(kp: float, ki: float) -> QuasiPolynomial:
    """The characteristic equation with the coefficients exactly as printed in document 000.

    §4.1 Step 1 prints p2 = 28.583, p1 = 60.404 and, at Kp = 0.3 and Ki = 1.0, q1 = 608.948 and
    q0 = 2029.826. The listed motor constants give p1 = 60.340 instead (see
    :data:`dc_motor_sim.model.AYASUN_2013`); the published Table was computed with the printed
    values, so this form is the one that reproduces it.

    Parameters
    ----------
    kp, ki : float
        PI gains.

    Returns
    -------
    QuasiPolynomial
    """
    _, den_c = controller_polynomials(kp, ki)
    c = PAPER_COEFFICIENTS
    # q1 and q0 scale linearly with Kp and Ki (eq. 7). The two printed gains agree:
    # 608.948/0.3 = 2029.827 against q0 = 2029.826, equal to the printed digit.
    q1 = c["q1_at_kp_0.3"] * kp / 0.3
    q0 = c["q0_at_ki_1"] * ki
    p = np.convolve(den_c, [c["p1"], c["p2"], 1.0])
    q = [q0, q1] if ki != 0.0 else [q1]
    return QuasiPolynomial.from_ascending(p, q)
