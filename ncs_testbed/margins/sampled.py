"""Sampled-data delay margin τ*_h of the loop exactly as lockstep runs it (pure Python).

The continuous margin τ* (:mod:`ncs_testbed.margins.direct_method`) is that of the analog loop
1 + Gc(s)G(s)e^{−sτ} = 0. The testbed does not run that loop: the motor is sampled every h
seconds, the controller is one of the discrete PI forms of :mod:`pi_controller.law`, and each
command is held (zero-order hold) from the instant it arrives. This module gives the exact delay
margin of *that* loop, τ*_h, built from the same difference equations and the same exact motor
discretization (:func:`dc_motor_sim.simulator.discretize_motor`) that the nodes run.

Timing semantics (the contract)
-------------------------------
This is the one place where the timing of the sampled loop is written down. The loop model below
and the lockstep implementation both follow it; ``tests/test_sampled.py`` checks the model
against an event-driven simulation built from the cores.

1. **Sampling.** The motor samples ω at t_k = t_0 + k·h exactly (k = 0, 1, 2, ...) and
   publishes the measurement y_k = ω(t_k) with stamp t_k.
2. **Control.** The measurement reaches the controller after the feedback delay τ_B. The
   controller computes u_k at once (event mode), from e_k = r − y_k and h_k = t_k − t_{k−1} = h,
   with the discrete PI form in use (``forward``, ``backward`` or ``tustin``, exactly the
   difference equations of :mod:`pi_controller.law`), and sends it with stamp t_k.
3. **Actuation.** The command reaches the motor after the feedforward delay τ_F. The motor
   applies it at its arrival instant t_k + τ, τ = τ_B + τ_F, and holds it (zero-order hold)
   until the next command arrives, at t_{k+1} + τ. Only the sum τ matters, and τ is exact (not
   rounded to the sample grid). Before the first command arrives the voltage is 0 V (an initial
   condition, irrelevant to stability). When a command arrives at the same instant as a sample
   is taken (f = 0 below), the order of the two does not matter: ω is continuous, and the new
   voltage only changes its derivative.

Write τ = (d + f)·h with d = floor(τ/h) whole samples and the fraction f ∈ [0, 1). Over
[t_k, t_{k+1}) the motor then sees u_{k−d−1} on [t_k, t_k + f·h) and u_{k−d} on
[t_k + f·h, t_{k+1}), so, exactly (modified z-transform / augmented state)::

    x_{k+1} = Φ·x_k + Γ1·u_{k−d−1} + Γ0·u_{k−d}
    Φ  = e^{A·h}
    Γ0 = ∫_0^{(1−f)h} e^{A·s} ds · B                   (the new command, for (1−f)·h)
    Γ1 = e^{A·(1−f)h} · ∫_0^{f·h} e^{A·s} ds · B        (the old command, for f·h, then decaying)

(Γ0 + Γ1 = Γ = ∫_0^h e^{As} ds·B; when f = 0, Γ1 = 0.) The motor state is x = (ω, i_a) only:
the shaft angle θ is a pure integral of ω that feeds back into nothing (the loop controls speed),
so it adds a marginal eigenvalue 1 that is not part of the loop, and is left out. The controller
is z_{k+1} = A_c·z_k + B_c·e_k, u_k = C_c·z_k + D_c·e_k from
:func:`pi_controller.law.discrete_state_space` (with Ki = 0 the integral is a constant offset,
not a state, and is left out too).

With r = 0 (stability does not depend on the set-point), the augmented state
ξ_k = [x_k; z_k; u_{k−1}; …; u_{k−d−1}] (a shift register of the last d + 1 commands) obeys
ξ_{k+1} = M(τ)·ξ_k (:func:`sampled_loop_matrix`), and the loop is asymptotically stable iff the
spectral radius ρ(M(τ)) < 1 (:func:`spectral_radius`).

Continuity in τ. Within a segment [d·h, (d+1)·h), Γ0 and Γ1 are continuous in f, so ρ is. At a
segment boundary, f → 1 gives Γ0 → 0 and Γ1 → Γ, that is x_{k+1} = Φx_k + Γu_{k−d−1}, which is
the model of the next segment at f = 0 (Γ1 = 0, Γ0 = Γ acting on u_{k−(d+1)}); the next segment's
matrix has one more register slot, whose input column is then zero, so it only adds an eigenvalue
0. The non-zero eigenvalues, and so ρ, are continuous across boundaries (tested).

Characteristic equation and the crossing method
-----------------------------------------------
With n = d + 1 and K(z) = D_c + C_c·B_c/(z − A_c) the controller's pulse transfer function,
det(zI − M) = χ(z) = z^n·P(z) + Q_f(z), where P(z) = (z − 1)·det(zI − Φ) and
Q_f(z) = (D_c·(z − 1) + C_c·B_c)·c·adj(zI − Φ)·(Γ0·z + Γ1), c = [1, 0] (both of degree 3; without
the integrator, P = det(zI − Φ) and Q_f = Kp·c·adj(zI − Φ)·(Γ0·z + Γ1)). ρ = 1 exactly when a root
is on the unit circle, z = e^{jϑ}:

* |P(e^{jϑ})| = |Q_f(e^{jϑ})|: this depends on f but not on d. Under the bilinear map
  z = (1 + s·h/2)/(1 − s·h/2) the unit circle becomes s = jν, ν = (2/h)·tan(ϑ/2), and the
  condition becomes W_f(ν²) = |P̂(jν)|² − |Q̂_f(jν)|² = 0 with W_f a cubic in ν², as in the
  continuous direct method. P̂ and Q̂_f are built from quantities computed without cancellation
  (det(I − Φ) = det(A)·det(∫_0^h e^{As} ds), 1 − det Φ = −expm1(tr(A)·h), ...), so they tend to
  the continuous P(s) and Q(s) as h → 0 and stay well conditioned at any h (the coefficients of
  P in powers of z tend to those of (z − 1)³ and would lose every digit).
* n·ϑ ≡ ψ_f(ϑ) (mod 2π), ψ_f = arg(−Q_f/P): the phase condition, where the integer n enters.

For each crossing branch ϑ(f), φ_r(f) = (ψ_f + 2πr)/ϑ is a "virtual delay" in samples, and a
root is on the unit circle at τ = (n − 1 + f)·h exactly when φ_r(f) = n. Since Q_1 = Q_0/z,
φ_r(1) = φ_r(0) − 1: over each segment φ sweeps one unit, so each branch typically gives one
crossing per r, and only the first r that gives φ >= 1 matters for the margin. Real roots through
z = −1 satisfy (−1)^n·P(−1) + Q_f(−1) = 0 and are found separately (z = 1 is never a root:
Q_f(1) ≠ 0 = P(1) with an integrator, and 1 + Kp·G(0) > 0 without).

Resolution. The branches are evaluated on a grid of f with 8 cells, or 2·|λ|·h cells when the
plant's fastest mode λ changes a lot within one period (Γ0 and Γ1 contain e^{A(1−f)h}), up to
4096. A cell is bisected (up to 16 times, 40 where the number of branches changes) until each
branch that may hold the first crossing is within 0.05 samples of its chord; the parabola
through each leaf cell's three points then bounds φ, so that a shallow dip through an integer
(a window of instability narrower than a cell) is refined too, by brentq from the first sign
change. A window narrower than this resolves, or a tangential touch of the unit circle, can be
missed. The crossing method was compared with the scan on about 23 000 random motors, gains,
integrators and periods (h from τ*/25 to 3·τ*, |λ|·h <= 20): they agree to 1e-6 relative (mostly
1e-12) except in three cases, all failures of the scan: two nearly degenerate loops
(ρ(0) = 1 − 1e-9), where the crossing result matches the O(h²) asymptotics below and the scan's
does not, and one window of instability narrower than the scan's step.

Cost. A few ms whatever h and d (the work does not grow with d), whereas one eigenvalue
computation of M costs 0.5 ms at d = 47 and 60 ms at d = 400. ``method="scan"`` is the direct
definition instead (ρ(M) at max(4, 8·|λ|·h) points per period, then brentq on ρ − 1): slow, and
kept as the reference that the crossing method is tested against.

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
from functools import lru_cache
from numbers import Real
from typing import Any

import numpy as np
import scipy.optimize
from numpy.polynomial import polynomial as npoly

from dc_motor_sim.model import DCMotorParams
from dc_motor_sim.simulator import discretize_motor
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import MarginError
from pi_controller.law import (
    DEFAULT_INTEGRATOR,
    ControllerConfigError,
    discrete_state_space,
)

__all__ = [
    "METHODS",
    "SampledMargin",
    "hold_matrices",
    "initial_state",
    "sampled_delay_margin",
    "sampled_loop_matrix",
    "spectral_radius",
    "split_delay",
]

METHODS = ("crossing", "scan")
"""Algorithms of :func:`sampled_delay_margin`: unit-circle crossings (fast, default) or a scan of
the spectral radius (the direct definition, slow; the reference)."""

_EPS = np.finfo(float).eps
_TWO_PI = 2.0 * math.pi
# Coarse grid of the fraction f for the crossing method. Each branch's φ sweeps one unit over
# [0, 1], so 8 cells keep each cell's sweep near 1/8; cells where the number of branches changes,
# or a branch moves a lot, are bisected further.
_F_CELLS = 8
_F_CELLS_MAX = 4096
_MAX_DEPTH_SMOOTH = 16
_MAX_DEPTH_COUNT = 40
# Largest deviation of φ from its chord over a cell (samples) for the cell to count as linear.
_LINEAR_TOL = 0.05
# Samples of the branch inside a candidate cell before brentq (to start at the first root).
_REFINE_SAMPLES = 4
# A root x = ν² of W counts as real when |Im x| is below this fraction of |x|. Simple real roots
# of a well-conditioned cubic come out with an imaginary part of zero or a few ulps.
_REAL_TOL = 1e-9
_NEWTON_STEPS = 3
# Branch indices r scanned per block, and the largest r searched (when a branch never passes an
# integer below it, the delay margin is beyond about _R_LIMIT oscillation periods: inf).
_R_CHUNK = 64
_R_LIMIT = 100_000
# Scan method: points per sample period, and the default range when τ* is not finite.
_SCAN_PER_PERIOD = 4
_SCAN_DEFAULT_PERIODS = 200


# ---------------------------------------------------------------- validation


def _real(name: str, value: object) -> float:
    """``float(value)``, refusing bools, non-reals and NaN (MarginError)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Real) or math.isnan(value):
        raise MarginError(f"{name} must be a real number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class _Controller:
    """Validated PI law at a constant period: the state-space form of pi_controller.law."""

    kp: float
    ki: float
    integrator: str
    h: float
    a: float
    b: float
    c: float
    d: float

    @property
    def has_state(self) -> bool:
        """Whether the integral is a state (Ki > 0); with Ki = 0 it is a constant offset."""
        return self.ki > 0.0


def _controller(kp: float, ki: float, integrator: str, h: float) -> _Controller:
    """Validate through the law's own checks and return its (A, B, C, D) at period h."""
    try:
        a, b, c, d = discrete_state_space(kp, ki, integrator, h)
    except ControllerConfigError as exc:
        raise MarginError(str(exc)) from exc
    kp_f, ki_f, h_f = float(kp), float(ki), float(h)
    if kp_f == 0.0 and ki_f == 0.0:
        raise MarginError("kp and ki are both zero: there is no feedback, so no delay margin")
    return _Controller(kp_f, ki_f, integrator, h_f, a, b, c, d)


def _motor(motor: object) -> DCMotorParams:
    if not isinstance(motor, DCMotorParams):
        raise MarginError(f"motor must be a DCMotorParams, got {type(motor).__name__}")
    return motor


def split_delay(tau: float, h: float) -> tuple[int, float]:
    """Split a delay into whole sample periods and a fraction: τ = (d + f)·h.

    Parameters
    ----------
    tau : float
        Total loop delay τ = τ_B + τ_F (s), finite and >= 0.
    h : float
        Sampling period (s), finite and > 0.

    Returns
    -------
    d : int
        floor(τ/h), whole periods.
    f : float
        Fraction in [0, 1). A quotient within a few ulps of an integer is taken as that integer
        (f = 0), so that τ = 3 ms at h = 1 ms is d = 3, f = 0 whatever the rounding of 3e-3/1e-3.

    Raises
    ------
    MarginError
        If tau or h is invalid.
    """
    tau = _real("tau (s)", tau)
    h = _real("h (s)", h)
    if not (math.isfinite(h) and h > 0.0):
        raise MarginError(f"h must be finite and > 0 (s), got {h!r}")
    if not (math.isfinite(tau) and tau >= 0.0):
        raise MarginError(f"tau must be finite and >= 0 (s), got {tau!r}")
    q = tau / h
    d = math.floor(q)
    f = q - d  # exact in floating point
    snap = 4.0 * _EPS * max(q, 1.0)
    if f <= snap:
        f = 0.0
    elif 1.0 - f <= snap:
        d, f = d + 1, 0.0
    return int(d), float(f)


# ---------------------------------------------------------------- plant discretization


@dataclass(frozen=True)
class _Plant:
    """Per-(motor, h) quantities, computed once (see _plant)."""

    phi: np.ndarray  # e^{Ah}, (ω, i_a) block, 2×2
    p_quad: np.ndarray  # det(zI − Φ) under the bilinear map, /h², ascending in s
    p_minus_one: float  # det(−I − Φ) = 1 + tr Φ + det Φ


@lru_cache(maxsize=128)
def _plant(motor: DCMotorParams, h: float) -> _Plant:
    """Φ and the bilinear-mapped det(zI − Φ) of the (ω, i_a) block, free of cancellation."""
    phi3, gam3 = discretize_motor(motor, h)
    phi = phi3[:2, :2].copy()
    # W_h = ∫_0^h e^{As} ds from the two input columns: Γ_u = W_h·[0, 1/La], Γ_T = W_h·[−1/J, 0].
    w_h = np.column_stack((-motor.J * gam3[:2, 1], motor.La * gam3[:2, 0]))
    a = motor.state_space().A
    # I − Φ = −A·W_h, so det(I − Φ) = det(A)·det(W_h): no difference of numbers near 1.
    det_i_minus_phi = float(np.linalg.det(a) * np.linalg.det(w_h))
    tr_a = float(np.trace(a))
    det_phi = math.exp(tr_a * h)  # det e^{Ah} = e^{tr(A)·h}
    one_minus_det = -math.expm1(tr_a * h)
    p_minus_one = 1.0 + float(np.trace(phi)) + det_phi  # no cancellation: every term ≈ +1
    # z = (1 + sh/2)/(1 − sh/2): det(zI − Φ)·(1 − sh/2)²/h² = c0 + c1·s + c2·s², where
    # c0 = det(I − Φ)/h², c1 = (1 − det Φ)/h, c2 = (1 + tr Φ + det Φ)/4.
    p_quad = np.array([det_i_minus_phi / (h * h), one_minus_det / h, p_minus_one / 4.0])
    for arr in (phi, p_quad):
        arr.setflags(write=False)
    return _Plant(phi, p_quad, p_minus_one)


def _hold(motor: DCMotorParams, h: float, f: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Φ, Γ0, Γ1) at fraction f, from the simulator's own exact discretization."""
    phi_new, gam_new = discretize_motor(motor, (1.0 - f) * h)
    _, gam_old = discretize_motor(motor, f * h)
    gamma0 = gam_new[:2, 0]
    # The old command acts for f·h, then its effect decays for the remaining (1 − f)·h.
    gamma1 = phi_new[:2, :2] @ gam_old[:2, 0]
    return _plant(motor, h).phi, gamma0, gamma1


def hold_matrices(
    motor: DCMotorParams, h: float, f: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ, Γ0 and Γ1 of the zero-order hold with a fractional delay (module docstring).

    Parameters
    ----------
    motor : DCMotorParams
        Motor constants.
    h : float
        Sampling period (s), finite and > 0.
    f : float
        Fraction of a period by which each command arrives after a sample, in [0, 1].

    Returns
    -------
    phi : numpy.ndarray
        e^{A·h}, shape (2, 2), states (ω rad/s, i_a A).
    gamma0 : numpy.ndarray
        ∫_0^{(1−f)h} e^{As} ds·B, shape (2,), per V: the command that arrived during the interval.
    gamma1 : numpy.ndarray
        e^{A(1−f)h}·∫_0^{fh} e^{As} ds·B, shape (2,), per V: the command held from before.

    Raises
    ------
    MarginError
        If an argument is invalid.
    """
    motor = _motor(motor)
    h = _real("h (s)", h)
    f = _real("f", f)
    if not (math.isfinite(h) and h > 0.0):
        raise MarginError(f"h must be finite and > 0 (s), got {h!r}")
    if not 0.0 <= f <= 1.0:
        raise MarginError(f"f must be in [0, 1], got {f!r}")
    phi, gamma0, gamma1 = _hold(motor, h, f)
    return phi.copy(), gamma0, gamma1


# ---------------------------------------------------------------- augmented state


def _matrix(motor: DCMotorParams, ctrl: _Controller, d: int, f: float) -> tuple[np.ndarray, int]:
    """M and the index of the first register slot (see sampled_loop_matrix)."""
    phi, gamma0, gamma1 = _hold(motor, ctrl.h, f)
    nz = 1 if ctrl.has_state else 0
    s0 = 2 + nz
    size = s0 + d + 1
    m = np.zeros((size, size))
    # u_k = C·z_k + D·(0 − ω_k) as a row over ξ_k.
    u_row = np.zeros(size)
    u_row[0] = -ctrl.d
    if nz:
        u_row[2] = ctrl.c
    m[:2, :2] = phi
    if d == 0:
        m[:2, :] += np.outer(gamma0, u_row)  # u_{k−d} = u_k: direct feedthrough
    else:
        m[:2, s0 + d - 1] += gamma0  # u_{k−d} is in slot d − 1
    m[:2, s0 + d] += gamma1  # u_{k−d−1} is in the last slot
    if nz:
        m[2, 2] = ctrl.a
        m[2, 0] = -ctrl.b  # z_{k+1} = A·z_k + B·(0 − ω_k)
    m[s0, :] = u_row
    for j in range(1, d + 1):
        m[s0 + j, s0 + j - 1] = 1.0
    return m, s0


def sampled_loop_matrix(
    motor: DCMotorParams, kp: float, ki: float, integrator: str, h: float, tau: float
) -> np.ndarray:
    """Closed-loop matrix M(τ) of the sampled loop, ξ_{k+1} = M·ξ_k (module docstring).

    Parameters
    ----------
    motor : DCMotorParams
        Motor constants.
    kp : float
        Proportional gain (V·s/rad), >= 0.
    ki : float
        Integral gain (V/rad), >= 0; not both zero.
    integrator : str
        Discrete PI form, one of :data:`pi_controller.law.INTEGRATORS`.
    h : float
        Sampling period (s), finite and > 0.
    tau : float
        Total loop delay τ = τ_B + τ_F (s), finite and >= 0.

    Returns
    -------
    numpy.ndarray
        Square matrix of size 2 + (1 if ki > 0) + d + 1, d = floor(τ/h). The state is
        ξ_k = [ω(t_k) (rad/s), i_a(t_k) (A), z_k (V, only if ki > 0), u_{k−1}, …, u_{k−d−1} (V)],
        with z_k the law's state of :func:`pi_controller.law.discrete_state_space` and r = 0.

    Raises
    ------
    MarginError
        If an argument is invalid (a ValueError).
    """
    motor = _motor(motor)
    ctrl = _controller(kp, ki, integrator, h)
    d, f = split_delay(tau, ctrl.h)
    return _matrix(motor, ctrl, d, f)[0]


def spectral_radius(
    motor: DCMotorParams, kp: float, ki: float, integrator: str, h: float, tau: float
) -> float:
    """ρ(M(τ)): the loop is asymptotically stable iff it is < 1.

    Parameters are those of :func:`sampled_loop_matrix`.

    Returns
    -------
    float
        Largest eigenvalue modulus of M(τ) (dimensionless; ρ^k is the worst-case growth factor per
        k samples).

    Raises
    ------
    MarginError
        If an argument is invalid.
    """
    return float(
        np.max(np.abs(np.linalg.eigvals(sampled_loop_matrix(motor, kp, ki, integrator, h, tau))))
    )


def initial_state(
    kp: float,
    ki: float,
    integrator: str,
    h: float,
    tau: float,
    x0: tuple[float, float],
    integral0: float = 0.0,
) -> np.ndarray:
    """ξ_0 for a run that starts at t_0 with the law just reset and no command yet sent.

    The law's first sample gives u_0 = Kp·e_0 + I_0 in every form; the state-space form then holds
    from k = 0 with the virtual state z_0 = I_0 − (D − Kp)·e_0 (for backward z_1 = I_0 and for
    tustin z_1 = I_0 + Ki·h·e_0/2, as :mod:`pi_controller.law` states), and with r = 0,
    e_0 = −ω(t_0). The register holds 0 V: no command has arrived before the first one.

    Parameters
    ----------
    kp, ki, integrator, h, tau
        As for :func:`sampled_loop_matrix`.
    x0 : tuple of float
        Motor state (ω rad/s, i_a A) at t_0.
    integral0 : float, optional
        The law's initial integral I_0 (V), default 0. Must be 0 when ki = 0 (a constant offset
        is not part of the homogeneous loop model).

    Returns
    -------
    numpy.ndarray
        ξ_0, the layout of :func:`sampled_loop_matrix`.

    Raises
    ------
    MarginError
        If an argument is invalid.
    """
    ctrl = _controller(kp, ki, integrator, h)
    d, _ = split_delay(tau, ctrl.h)
    try:
        omega0, current0 = (_real("x0", v) for v in x0)
    except (TypeError, ValueError) as exc:  # not a pair of numbers (MarginError is a ValueError)
        raise MarginError(f"x0 must be (ω rad/s, i_a A), finite, got {x0!r}") from exc
    i0 = _real("integral0 (V)", integral0)
    if not (math.isfinite(omega0) and math.isfinite(current0) and math.isfinite(i0)):
        raise MarginError(f"x0 and integral0 must be finite, got {x0!r}, {integral0!r}")
    nz = 1 if ctrl.has_state else 0
    if not nz and i0 != 0.0:
        raise MarginError("with ki = 0 the initial integral must be 0 (a constant offset)")
    xi = np.zeros(2 + nz + d + 1)
    xi[0], xi[1] = omega0, current0
    if nz:
        xi[2] = i0 - (ctrl.d - ctrl.kp) * (-omega0)
    return xi


# ---------------------------------------------------------------- crossing method


def _abs2_in_x(p: np.ndarray) -> np.ndarray:
    """|p(jν)|² as a polynomial in x = ν², ascending (p real, ascending in s)."""
    mirror = p * (-1.0) ** np.arange(p.size)
    pp = np.convolve(p, mirror)[::2]  # even powers s^{2k} = (−x)^k
    return pp * (-1.0) ** np.arange(pp.size)


class _Crossings:
    """Unit-circle crossings of χ(z) = z^n·P(z) + Q_f(z) for one loop (module docstring)."""

    def __init__(self, motor: DCMotorParams, ctrl: _Controller) -> None:
        self.motor = motor
        self.ctrl = ctrl
        self.h = ctrl.h
        plant = _plant(motor, ctrl.h)
        self.phi = plant.phi
        h = ctrl.h
        if ctrl.has_state:
            # (z − 1)·(1 − sh/2)/h = s; the controller numerator D(z − 1) + C·B becomes
            # h·(D·s + Ki·(1 − sh/2)) with C·B = Ki·h.
            self.p_hat = np.concatenate(([0.0], plant.p_quad))
            cb = ctrl.c * ctrl.b
            self.k_hat = np.array([cb / h, ctrl.d - cb / 2.0])
            self.p_m1 = -2.0 * plant.p_minus_one  # P(−1) = (−2)·det(−I − Φ)
            self.k_m1 = -2.0 * ctrl.d + cb  # D·(−1 − 1) + C·B
        else:
            self.p_hat = plant.p_quad.copy()
            self.k_hat = np.array([ctrl.d])
            self.p_m1 = plant.p_minus_one
            self.k_m1 = ctrl.d
        self.w_p = _abs2_in_x(self.p_hat)
        self._points: dict[float, np.ndarray] = {}
        # |λ|·h of the fastest plant mode: how much Γ0, Γ1 change with f (see _f_grid).
        self.stiffness = float(np.max(np.abs(np.linalg.eigvals(motor.state_space().A)))) * h

    def _n_coefficients(self, f: float) -> tuple[float, float, float]:
        """N(z) = c·adj(zI − Φ)·(Γ0·z + Γ1) = a·z² + b·z + c, for fraction f."""
        _, g0, g1 = _hold(self.motor, self.h, f)
        (p00, p01), (_, p11) = self.phi
        del p00
        return (
            float(g0[0]),
            float(g1[0] - p11 * g0[0] + p01 * g0[1]),
            float(-p11 * g1[0] + p01 * g1[1]),
        )

    def q_hat(self, f: float) -> np.ndarray:
        """Q_f under the bilinear map, scaled like p_hat, ascending in s."""
        a, b, c = self._n_coefficients(f)
        h = self.h
        # N(z)·(1 − sh/2)²/h² with z·(1 − sh/2) = 1 + sh/2.
        n_hat = np.array([(a + b + c) / (h * h), (a - c) / h, (a - b + c) / 4.0])
        return np.convolve(self.k_hat, n_hat)

    def points(self, f: float) -> np.ndarray:
        """(ϑ, ψ) of every unit-circle point of |P| = |Q_f|, ascending ϑ in (0, π); shape (k, 2)."""
        cached = self._points.get(f)
        if cached is None:
            cached = self._points[f] = self._compute_points(f)
        return cached

    def _compute_points(self, f: float) -> np.ndarray:
        q = self.q_hat(f)
        w = self.w_p.copy()
        wq = _abs2_in_x(q)
        w[: wq.size] -= wq
        w = np.trim_zeros(w, "b")
        if w.size < 2:
            return np.empty((0, 2))
        roots = npoly.polyroots(w)
        real = (np.abs(roots.imag) <= _REAL_TOL * np.abs(roots)) & (roots.real > 0.0)
        if not real.any():
            return np.empty((0, 2))
        # The eigenvalue solver gives each root to about eps times the largest one; Newton on
        # W itself makes a small root (a slow mode) accurate to its own size as well. (Scalar
        # Horner: the polynomials have at most 4 coefficients.)
        wc = w[::-1].tolist()
        dc = [c * k for c, k in zip(wc[:-1], range(len(wc) - 1, 0, -1), strict=True)]
        out = []
        pc = self.p_hat[::-1].tolist()
        qc = q[::-1].tolist()
        h = self.h
        for x in sorted(roots.real[real].tolist()):
            for _ in range(_NEWTON_STEPS):
                value = slope = 0.0
                for c in wc:
                    value = value * x + c
                for c in dc:
                    slope = slope * x + c
                if slope == 0.0:
                    break
                step = value / slope
                if not abs(step) < 0.1 * x:
                    break
                x -= step
            nu = math.sqrt(x)
            s_ = 1j * nu
            pv = qv = 0j
            for c in pc:
                pv = pv * s_ + c
            for c in qc:
                qv = qv * s_ + c
            ratio = -qv / pv
            out.append(
                (2.0 * math.atan(nu * h / 2.0), math.atan2(ratio.imag, ratio.real) % _TWO_PI)
            )
        return np.array(out)

    def minus_one_ratio(self, f: float) -> float:
        """Q_f(−1)/P(−1): z = −1 is a root iff this is −(−1)^n."""
        a, b, c = self._n_coefficients(f)
        return self.k_m1 * (a - b + c) / self.p_m1


@dataclass(frozen=True)
class _Cell:
    """One branch over a leaf cell [fa, fb]: (ϑ, ψ) at fa, the midpoint and fb, ψ continuous."""

    fa: float
    fb: float
    theta: tuple[float, float, float]
    psi: tuple[float, float, float]

    def interpolate(self, f: float) -> tuple[float, float]:
        """(ϑ, ψ) at f by the parabola through the three points."""
        t = (f - self.fa) / (self.fb - self.fa) if self.fb > self.fa else 0.0
        return _parabola(self.theta, t), _parabola(self.psi, t)


@dataclass(frozen=True)
class _Candidate:
    """A cell in which branch φ_r may pass the integer n (τ/h in [n − 1 + fa, n − 1 + fb])."""

    n: int
    r: int
    cell: _Cell

    @property
    def lower(self) -> float:
        """Lower bound of τ/h in this cell."""
        return self.n - 1 + self.cell.fa


def _wrap(x: float) -> float:
    """Reduce the angle x (rad) to (−π, π]."""
    return x - _TWO_PI * math.floor((x + math.pi) / _TWO_PI)


def _parabola(y: tuple[float, float, float], t: float) -> float:
    """The parabola through (0, y0), (1/2, y1), (1, y2), at t."""
    c1 = -3.0 * y[0] + 4.0 * y[1] - y[2]
    c2 = 2.0 * y[0] - 4.0 * y[1] + 2.0 * y[2]
    return y[0] + t * (c1 + t * c2)


def _phi_range(
    pa: np.ndarray,
    pm: np.ndarray,
    pb: np.ndarray,
    ta: np.ndarray,
    tm: np.ndarray,
    tb: np.ndarray,
    r: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of φ_r over each cell from its parabola through the three points.

    The range is widened by half the parabola's bow (plus 0.02 samples) to allow for the model's
    error, so that a shallow dip of φ through an integer between the points is not missed; a
    false alarm only costs one refinement that finds no root.
    """
    ya = (pa + _TWO_PI * r) / ta
    ym = (pm + _TWO_PI * r) / tm
    yb = (pb + _TWO_PI * r) / tb
    c1 = -3.0 * ya + 4.0 * ym - yb
    c2 = 2.0 * ya - 4.0 * ym + 2.0 * yb
    with np.errstate(divide="ignore", invalid="ignore"):
        tv = np.where(c2 != 0.0, -c1 / (2.0 * c2), -1.0)
    inside = (tv > 0.0) & (tv < 1.0)
    yv = np.where(inside, ya + tv * (c1 + tv * c2), ya)
    margin = 0.02 + 0.5 * np.abs(ym - 0.5 * (ya + yb))
    lo = np.minimum(np.minimum(ya, yb), yv) - margin
    hi = np.maximum(np.maximum(ya, yb), yv) + margin
    return lo, hi


def _passages(cells: list[_Cell], n_cap: float) -> list[_Candidate]:
    """Every (cell, r, n) where φ_r = (ψ + 2πr)/ϑ may pass an integer n >= 1 that may be first.

    The branch index r is scanned in blocks for all cells at once; φ_r grows by 2π/ϑ >= 2 per
    step of r, so the scan stops as soon as every cell's φ is beyond the smallest n found.
    """
    if not cells:
        return []
    th = np.array([c.theta for c in cells])
    ps = np.array([c.psi for c in cells])
    ta, tm, tb = (th[:, k, None] for k in range(3))
    pa, pm, pb = (ps[:, k, None] for k in range(3))
    out: list[_Candidate] = []
    best = n_cap
    r0 = -1  # ψ may have been unwrapped above 2π, so r = −1 can still give φ > 0
    while r0 <= _R_LIMIT:
        r = np.arange(r0, r0 + _R_CHUNK, dtype=float)[None, :]
        lo, hi = _phi_range(pa, pm, pb, ta, tm, tb, r)
        n = np.maximum(1.0, np.ceil(lo))
        hit = (n <= hi) & (n <= best)
        for i, j in zip(*np.nonzero(hit), strict=True):
            out.append(_Candidate(int(n[i, j]), int(r[0, j]), cells[i]))
        if out:
            # A candidate may turn out empty, so keep those up to one beyond the smallest n.
            best = min(best, min(c.n for c in out) + 1)
        if np.all(lo[:, -1] > best):
            break
        r0 += _R_CHUNK
    return [c for c in out if c.n <= best]


def _f_grid(cx: _Crossings) -> np.ndarray:
    """Base grid of f: 8 cells, or more when the plant moves a lot within one period.

    Γ0 and Γ1 contain e^{A(1−f)h}, so they vary in f on the scale 1/(|λ|·h) of the plant's
    fastest mode λ. Two cells per unit of |λ|·h resolve that (up to 4096 cells, where h is
    hundreds of plant time constants and the sampled loop is an extreme case anyway).
    """
    cells = int(min(_F_CELLS_MAX, max(_F_CELLS, math.ceil(2.0 * cx.stiffness))))
    return np.linspace(0.0, 1.0, cells + 1)


def _first_phi(p: np.ndarray) -> np.ndarray:
    """φ_r = (ψ + 2πr)/ϑ of each branch for the first r that gives φ >= 1."""
    r = np.maximum(-1.0, np.ceil((p[:, 0] - p[:, 1]) / _TWO_PI))
    return (p[:, 1] + _TWO_PI * r) / p[:, 0]


def _n_hint(pts: list[np.ndarray]) -> float:
    """An n by which the first crossing has surely happened, from the base grid (or inf).

    A branch that exists over all of [0, 1] sweeps its φ down by one unit over the segment, so it
    passes an integer n <= max_f φ_{r*}(f) + 1. Branches whose φ stays beyond the smallest such
    bound cannot hold the first crossing, and need no refinement.
    """
    counts = {len(p) for p in pts}
    if len(counts) != 1 or 0 in counts:
        return math.inf
    phi = np.array([_first_phi(p) for p in pts])  # (grid points, branches), ascending ϑ
    return float(np.min(np.max(phi, axis=0))) + 1.0


def _smooth(a: np.ndarray, m: np.ndarray, b: np.ndarray, n_hint: float) -> bool:
    """Whether one branch is nearly linear over a cell: ends a, b and midpoint m, each (ϑ, ψ)."""
    psi_m = a[1] + _wrap(m[1] - a[1])
    psi_b = psi_m + _wrap(b[1] - psi_m)
    if abs(psi_m - a[1]) > math.pi / 2 or abs(psi_b - psi_m) > math.pi / 2:
        return False
    if abs(b[0] - a[0]) > 0.25 * max(a[0], b[0]):
        return False
    # φ_r of the first r that reaches φ >= 1 must be close to its chord (0.05 samples), so that
    # the parabola through the three points models it well (see _phi_range).
    r = max(-1, math.ceil((m[0] - psi_m) / _TWO_PI))
    phi_a = (a[1] + _TWO_PI * r) / a[0]
    phi_m = (psi_m + _TWO_PI * r) / m[0]
    phi_b = (psi_b + _TWO_PI * r) / b[0]
    if min(phi_a, phi_m, phi_b) > n_hint + 1.0:
        return True  # beyond the first crossing: its shape does not matter
    return abs(phi_m - 0.5 * (phi_a + phi_b)) <= _LINEAR_TOL


def _match(pa: np.ndarray, pb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pair the branches at two ends of a cell; an end with more keeps the nearest ones."""
    if len(pa) == len(pb):
        return pa, pb
    # A branch is born or dies inside a cell narrower than 2^-40: it is matched to the nearest
    # one that survives, and the unmatched end is dropped.
    short, long_ = (pa, pb) if len(pa) < len(pb) else (pb, pa)
    long_ = long_[[int(np.argmin(np.abs(long_[:, 0] - p[0]))) for p in short]]
    return (short, long_) if short is pa else (long_, short)


def _cell(fa: float, fb: float, a: np.ndarray, m: np.ndarray | None, b: np.ndarray) -> _Cell:
    """A leaf cell of one branch, ψ unwrapped along it (m None: no matched midpoint, linear)."""
    if m is None:
        m = 0.5 * (a + b)
        m[1] = a[1] + 0.5 * _wrap(b[1] - a[1])
    psi_m = a[1] + _wrap(m[1] - a[1])
    psi_b = psi_m + _wrap(b[1] - psi_m)
    return _Cell(fa, fb, (float(a[0]), float(m[0]), float(b[0])), (float(a[1]), psi_m, psi_b))


def _complex_candidates(cx: _Crossings, n_cap: float) -> list[_Candidate]:
    """Grid f, bisect where branches change or bend, and list each branch's integer passages."""
    fs = _f_grid(cx)
    pts = [cx.points(float(f)) for f in fs]
    n_hint = _n_hint(pts)
    stack = [(float(fs[j]), pts[j], float(fs[j + 1]), pts[j + 1], 0) for j in range(fs.size - 1)]
    cells: list[_Cell] = []
    while stack:
        fa, pa, fb, pb, depth = stack.pop()
        fm = 0.5 * (fa + fb)
        pm = cx.points(fm)
        same = len(pa) == len(pm) == len(pb)
        smooth = same and all(_smooth(a, m, b, n_hint) for a, m, b in zip(pa, pm, pb, strict=True))
        if not smooth and depth < (_MAX_DEPTH_SMOOTH if same else _MAX_DEPTH_COUNT):
            stack.append((fa, pa, fm, pm, depth + 1))
            stack.append((fm, pm, fb, pb, depth + 1))
            continue
        if same:
            cells.extend(_cell(fa, fb, a, m, b) for a, m, b in zip(pa, pm, pb, strict=True))
        else:
            cells.extend(_cell(fa, fb, a, None, b) for a, b in zip(*_match(pa, pb), strict=True))
    return _passages(cells, min(n_cap, n_hint + 1.0))


def _refine(cx: _Crossings, c: _Candidate) -> tuple[float, float] | None:
    """The first root of φ_r(f) = n in the cell, by brentq: (τ (s), ϑ (rad)), or None."""
    cell = c.cell

    def branch(f: float) -> tuple[float, float]:
        theta_i, psi_i = cell.interpolate(f)
        pts = cx.points(f)
        if len(pts) == 0:  # the branch vanished inside the cell (see _match)
            return theta_i, psi_i
        k = int(np.argmin(np.abs(pts[:, 0] - theta_i)))
        return float(pts[k, 0]), psi_i + _wrap(float(pts[k, 1]) - psi_i)

    def g(f: float) -> float:
        theta, psi = branch(f)
        return (psi + _TWO_PI * c.r) / theta - c.n

    fs = list(np.linspace(cell.fa, cell.fb, _REFINE_SAMPLES + 1))
    gs = [g(float(f)) for f in fs]
    # If the end values are on the same side of n, look for a dip through n at the extremum.
    if gs[0] * gs[-1] > 0.0 and all(x * gs[0] > 0.0 for x in gs):
        sign = 1.0 if gs[0] > 0.0 else -1.0
        ext = scipy.optimize.minimize_scalar(
            lambda f: sign * g(f),
            bounds=(cell.fa, cell.fb),
            method="bounded",
            options={"xatol": 1e-12 * max(1.0, cell.fb)},
        )
        if sign * ext.fun >= 0.0:
            return None  # φ stays on one side of n: a false alarm of _phi_range
        k = int(np.searchsorted(fs, ext.x))
        fs.insert(k, float(ext.x))
        gs.insert(k, float(ext.fun) * sign)
    for j in range(len(fs) - 1):
        if gs[j] == 0.0:
            f_root = float(fs[j])
            break
        if gs[j] * gs[j + 1] < 0.0:
            f_root = scipy.optimize.brentq(
                g, fs[j], fs[j + 1], xtol=1e-15, rtol=4.0 * _EPS, maxiter=200
            )
            break
    else:
        if gs[-1] != 0.0:
            return None
        f_root = float(fs[-1])
    theta, _ = branch(f_root)
    return (c.n - 1 + f_root) * cx.h, theta


def _minus_one_crossings(cx: _Crossings, n_cap: float) -> list[tuple[float, float]]:
    """Real roots through z = −1: Q_f(−1)/P(−1) = ∓1, at the first n of the right parity."""
    fs = _f_grid(cx)
    fs = np.linspace(0.0, 1.0, 2 * (fs.size - 1) + 1)
    s = np.array([cx.minus_one_ratio(float(f)) for f in fs])
    out = []
    for target, n in ((1.0, 1), (-1.0, 2)):  # s = 1 needs n odd, s = −1 needs n even
        if n > n_cap:
            continue
        g = s - target
        for j in range(fs.size - 1):
            if g[j] == 0.0 or g[j] * g[j + 1] < 0.0:
                f = float(fs[j])
                if g[j] != 0.0:
                    f = scipy.optimize.brentq(
                        lambda x, t=target: cx.minus_one_ratio(x) - t,
                        fs[j],
                        fs[j + 1],
                        xtol=1e-15,
                        rtol=4.0 * _EPS,
                    )
                out.append(((n - 1 + f) * cx.h, math.pi))
                break
    return out


def _first_crossing(cx: _Crossings, tau_max: float) -> tuple[float, float]:
    """Smallest τ >= 0 at which χ has a root on the unit circle: (τ (s), ϑ (rad)) or (inf, nan)."""
    n_cap = tau_max / cx.h + 1.0 if math.isfinite(tau_max) else math.inf
    found = _minus_one_crossings(cx, n_cap)
    best = min(found) if found else (math.inf, math.nan)
    for c in sorted(_complex_candidates(cx, n_cap), key=lambda c: c.lower):
        if c.lower * cx.h > best[0]:
            break  # every later candidate starts beyond the best crossing found
        found_c = _refine(cx, c)
        if found_c is not None and found_c[0] < best[0]:
            best = found_c
    if best[0] > tau_max:
        return math.inf, math.nan
    return best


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


def _default_scan_range(motor: DCMotorParams, ctrl: _Controller) -> float:
    """A few times the continuous τ*, or a fixed number of periods when τ* is not finite."""
    try:
        tau_c = delay_margin(loop_equation(motor, ctrl.kp, ctrl.ki)).tau_star
    except MarginError:
        tau_c = math.nan
    if math.isfinite(tau_c) and tau_c > 0.0:
        return 3.0 * tau_c + 2.0 * ctrl.h
    return _SCAN_DEFAULT_PERIODS * ctrl.h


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
