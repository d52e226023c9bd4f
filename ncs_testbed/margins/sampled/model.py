"""The sampled loop as lockstep runs it: its timing contract and its augmented-state matrix.

The continuous margin τ* (:mod:`ncs_testbed.margins.direct_method`) is that of the analog loop
1 + Gc(s)G(s)e^{−sτ} = 0. The testbed does not run that loop: the motor is sampled every h
seconds, the controller is one of the discrete PI forms of :mod:`pi_controller.law`, and each
command is held (zero-order hold) from the instant it arrives. This module models *that* loop,
from the same difference equations and the same exact motor discretization
(:func:`dc_motor_sim.discretize.discretize_motor`) that the nodes run; its delay margin τ*_h is
in :mod:`ncs_testbed.margins.sampled.margin`.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from numbers import Real

import numpy as np

from dc_motor_sim.discretize import discretize_motor
from dc_motor_sim.model import DCMotorParams
from ncs_testbed.margins.quasipoly import MarginError
from pi_controller.law import ControllerConfigError, discrete_state_space

__all__ = [
    "hold_matrices",
    "initial_state",
    "sampled_loop_matrix",
    "spectral_radius",
    "split_delay",
]

_EPS = np.finfo(float).eps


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
