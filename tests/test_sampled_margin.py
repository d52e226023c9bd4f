"""τ*_h against the same loop simulated event by event with the cores (the shared semantics).

The sampled-data margin (ncs_testbed.margins.sampled) models: samples at t_k = k·h, the PI law of
pi_controller.law run once per sample with h_k = h, and each command held from its arrival at
t_k + τ. Here that loop is simulated with the real cores (MotorSimulator, exact between events,
and PILaw), in integer ns, and its growth or decay is compared with the prediction.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dc_motor_sim.model import AYASUN_2013
from dc_motor_sim.presets import get_motor
from dc_motor_sim.simulator import MotorSimulator
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.sampled import sampled_delay_margin, spectral_radius
from pi_controller.law import PILaw

TAU_STAR = delay_margin(loop_equation(AYASUN_2013, 0.3, 1.0)).tau_star


def simulate(tau: float, integrator: str, h: float = 1e-3, seconds: float = 20.0) -> np.ndarray:
    """Speed at the samples of the delayed loop: the semantics of ncs_testbed.margins.sampled."""
    sim = MotorSimulator(AYASUN_2013)
    law = PILaw(0.3, 1.0, integrator=integrator)
    h_ns, tau_ns = round(h * 1e9), round(tau * 1e9)
    pending: list[tuple[int, float]] = []
    out = []
    for k in range(round(seconds / h)):
        t = k * h_ns
        while pending and pending[0][0] <= t:  # commands arriving by this sample, in order
            sim.set_voltage(*pending.pop(0))
        y = sim.sample(t).velocity
        out.append(y)
        pending.append((t + tau_ns, law.update(10.0 - y, 0.0 if k == 0 else h)))
    return np.asarray(out)


def envelope_ratio(y: np.ndarray) -> float:
    """Oscillation amplitude (about the setpoint) in the last quarter over the second quarter."""
    n = len(y) // 4
    return float(np.ptp(y[3 * n :]) / np.ptp(y[n : 2 * n]))


@pytest.mark.parametrize("integrator", ["backward", "forward", "tustin"])
def test_simulated_loop_decays_below_and_grows_above_tau_star_h(integrator):
    margin = sampled_delay_margin(AYASUN_2013, 0.3, 1.0, h=1e-3, integrator=integrator)
    tau = margin.tau_star_sampled
    # 1 % either side: the dominant pair's growth rate is then about ±0.06 1/s, a factor of
    # about e^{±0.6} over the 10 s between the two quarters compared; 0.9/1.1 leave margin
    # for the transient of the other modes.
    assert envelope_ratio(simulate(0.99 * tau, integrator)) < 0.9
    assert envelope_ratio(simulate(1.01 * tau, integrator)) > 1.1
    assert spectral_radius(AYASUN_2013, 0.3, 1.0, integrator, 1e-3, 0.9999 * tau) < 1.0
    assert spectral_radius(AYASUN_2013, 0.3, 1.0, integrator, 1e-3, 1.0001 * tau) > 1.0


def test_converges_to_tau_star_as_h_goes_to_zero():
    gaps = []
    for h in (4e-3, 1e-3, 2.5e-4):
        m = sampled_delay_margin(AYASUN_2013, 0.3, 1.0, h=h, integrator="tustin")
        gaps.append(TAU_STAR - m.tau_star_sampled)
    assert all(g > 0 for g in gaps)
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 2e-4  # 0.25 ms sampling: within 0.2 ms of τ*


@pytest.mark.parametrize(
    ("integrator", "low", "high"),
    [
        # Tustin's integrator has no phase error at low frequency: the gap is the ZOH's h/2.
        ("tustin", 0.95, 1.05),
        # Backward Euler's integral path leads by Ki·h (its D is Kp + Ki·h): that is like a
        # smaller phase margin, so the gap is a little larger than h/2; forward Euler lags and
        # the gap is a little smaller. Measured at h = 1 ms: 1.13 and 0.86 × h/2.
        ("backward", 1.0, 1.3),
        ("forward", 0.7, 1.0),
    ],
)
def test_gap_at_1_ms_is_close_to_half_a_period(integrator, low, high):
    h = 1e-3
    m = sampled_delay_margin(AYASUN_2013, 0.3, 1.0, h=h, integrator=integrator)
    ratio = (TAU_STAR - m.tau_star_sampled) / (h / 2)
    assert low < ratio < high, ratio
    # The onset frequency stays that of the continuous loop (18.944 rad/s) within 0.5 %.
    assert m.omega == pytest.approx(18.944, rel=5e-3)


@pytest.mark.parametrize("name", ["lab-1", "lab-7"])
def test_unit_dc_loop_gain_is_delay_independent(name: str) -> None:
    # P control with Kp·k_M = 1 (Kp = KΦ, document 003 eq. 3.25) puts |L| = 1 exactly at DC,
    # where no delay can move a root (z^{-n} = 1 at z = 1). The overdamped lab motors have
    # |L(jω)| < 1 for every ω > 0, so the continuous loop is delay-independent, and the sampled
    # one must say so too rather than chase the DC point.
    motor = get_motor(name)
    continuous = delay_margin(loop_equation(motor, motor.K, 0.0))
    assert continuous.classification == "delay-independent"
    result = sampled_delay_margin(motor, motor.K, 0.0, h=1e-3)
    assert math.isinf(result.tau_star_sampled)
