"""The structure loop as it runs, sampled: hold matrices and the augmented-state matrix (pure).

The continuous theory (:mod:`.gain_margin`) is document 001 eq. 18 with delays T_k. The testbed
runs a sampled loop instead, and this module models *that* loop, following the timing contract
of the project's design brief step by step; its margins are in :mod:`.sampled_margin`.

Timing contract
---------------
1. The plant samples ξ = (x, ẋ) ∈ R^{2n} at t_i = i·h exactly (h in whole ns) and publishes it
   with stamp t_i.
2. Channel k's relay delivers each sample after T_k; the command relay delivers each command
   after T_u (both exact, whole ns).
3. On the arrival of channel k's sample t_i the controller updates channel k's own state: the
   difference equations of :mod:`pi_controller.law` with Kp → K0, Ki → K2, error
   e = x_{s_k}(t_i) and h_i = h, plus K1·ẋ_{s_k}(t_i), giving c_k = a_k·(PI_k + K1·ẋ_{s_k}). It
   publishes u = −μ·Σ_k c_k with the latest c of every channel (0 for a channel not yet heard).
   The force limit is taken as infinite: the margins are those of the linear loop.
4. The plant applies each command at its arrival instant and holds it until the next one.

So the force at time t is −μ·Σ_k c_k(i_k(t)), with i_k(t) = floor((t − D_k)/h) the latest sample
of channel k that has gone through both relays, D_k = T_k + T_u = (d_k + f_k)·h, d_k whole
samples and f_k ∈ [0, 1) (:func:`split_delay`). Over [t_i, t_{i+1}) the force switches at every
channel's own fraction f_k·h, from c_k(i − d_k − 1) to c_k(i − d_k). Sorting the fractions cuts
the interval into sub-intervals with one constant force each; because the plant is linear, the
sum over the sub-intervals regroups channel by channel, and channel k's contribution is held
exactly like one command with a fractional delay (modified z-transform)::

    ξ_{i+1} = Φ·ξ_i − μ·Σ_k (Γ0(f_k)·c_k(i − d_k) + Γ1(f_k)·c_k(i − d_k − 1))
    Φ = e^{A·h},  Γ(τ) = ∫_0^τ e^{A·s} ds·b
    Γ0(f) = Γ((1 − f)·h)                  (the newer contribution, for the rest of the interval)
    Γ1(f) = e^{A·(1 − f)·h}·Γ(f·h)        (the older one, for f·h, then decaying)

with A = [[0, I], [−M⁻¹K, −M⁻¹C]] and b = [0; M⁻¹e_j] (force on storey j; document 001 eq. 1),
both exponentials evaluated exactly (scipy's expm of the augmented matrix), damped or not.
Γ0 + Γ1 = Γ(h), and Γ1 = 0 when f = 0.

Each channel's PI is z_{k,i+1} = z_{k,i} + B·x_{s_k}(t_i), PI_k = z_{k,i} + D·x_{s_k}(t_i), with
(A, B, C, D) = (1, K2·h, 1, D) from :func:`pi_controller.law.discrete_state_space` (D = K0,
K0 + K2·h or K0 + K2·h/2 for the forward, backward or tustin form). With K2 = 0 the integral is
not a state (it stays 0). The augmented state is

    ξ_aug = [x; ẋ; z_1 … z_p (only if K2 ≠ 0); c_1(i−1) … c_1(i−d_1−1); …; c_p(i−1) … c_p(i−d_p−1)]

(a shift register of d_k + 1 past contributions per channel), and ξ_aug,i+1 = M(μ)·ξ_aug,i with
M(μ) = M_0 + μ·E affine in μ (:func:`sampled_loop_matrix`).

Fixed modes. With integral action and p ≥ 2 channels M has the eigenvalue 1 p − 1 times,
whatever μ: the offsets δ of the channels' integrals with Σ_k a_k·δ_k = 0 cancel in the force, so
the state with z_k = δ_k, every register slot of channel k at a_k·δ_k and the plant at rest is
left unchanged by M. They neither grow nor reach the plant, and the continuous law (one integral
of the weighted delayed sum, eq. 24) does not have them. The loop's stability is that of the
other eigenvalues, those of M on the quotient by this invariant subspace (an exact orthogonal
deflation: in a basis [V, W] with V spanning it, M is block triangular), whose spectral radius is
:func:`loop_spectral_radius`.

Continuity in the delays. Within a segment (d_k fixed) Γ0(f_k) and Γ1(f_k) are continuous in f_k,
so M and its eigenvalues are. As f_k → 1, Γ0 → 0 and Γ1 → Γ(h), so channel k acts as
Γ(h)·c_k(i − d_k − 1): exactly the model of d_k + 1 at f_k = 0 (Γ1 = 0, Γ0 = Γ(h) on
c_k(i − (d_k + 1))). That model has one more register slot, whose only input column is then 0, so
it adds one eigenvalue 0 and leaves the others (and the deflated subspace, which keeps its
dimension) as they were: the non-zero eigenvalues, and ρ, are continuous across every whole-sample
boundary of every channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg

from ncs_testbed.margins.structure.layout import LayoutError, StructureLayout
from pi_controller.law import ControllerConfigError, discrete_state_space
from shear_frame_sim.model import ShearFrame

__all__ = [
    "SampledLoop",
    "deflated_loop_matrix",
    "dominant_eigenvalue",
    "fixed_mode_basis",
    "fixed_mode_count",
    "hold_matrices",
    "initial_state",
    "loop_spectral_radius",
    "plant_matrices",
    "sampled_loop",
    "sampled_loop_matrix",
    "split_delay",
]

_EPS = np.finfo(float).eps


# ---------------------------------------------------------------- timing


def _to_ns(value: float, what: str, *, positive: bool = False) -> int:
    """A time in s as whole ns, as the nodes run it (LayoutError if not finite, or negative)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise LayoutError(f"{what} must be a number of seconds, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0.0 or (positive and v <= 0.0):
        rule = "> 0" if positive else ">= 0"
        raise LayoutError(f"{what} must be finite and {rule} (s), got {value!r}")
    ns = round(v * 1e9)
    if positive and ns < 1:
        raise LayoutError(f"{what} must be at least 1 ns, got {value!r} s")
    return int(ns)


def split_delay(delay_ns: float, h_ns: int) -> tuple[int, float]:
    """Split a delay into whole periods and a fraction: D = (d + f)·h.

    Parameters
    ----------
    delay_ns : int or float
        The delay (ns), >= 0. A whole number of ns is split exactly in integers; a non-integral
        value (a scaled delay) by floating point, a quotient within a few ulps of an integer being
        taken as that integer.
    h_ns : int
        Sampling period (ns), >= 1.

    Returns
    -------
    d : int
        floor(D/h), whole periods.
    f : float
        The fraction in [0, 1).

    Raises
    ------
    LayoutError
        If the delay is negative or not finite, or h_ns is not an integer >= 1.
    """
    if isinstance(h_ns, bool) or not isinstance(h_ns, int | np.integer) or h_ns < 1:
        raise LayoutError(f"h_ns must be an integer >= 1 (ns), got {h_ns!r}")
    if not (math.isfinite(delay_ns) and delay_ns >= 0):
        raise LayoutError(f"delay must be finite and >= 0 (ns), got {delay_ns!r}")
    if float(delay_ns).is_integer():
        d, r = divmod(int(delay_ns), int(h_ns))
        return int(d), r / h_ns
    q = float(delay_ns) / h_ns
    d = math.floor(q)
    f = q - d
    snap = 4.0 * _EPS * max(q, 1.0)
    if f <= snap:
        f = 0.0
    elif 1.0 - f <= snap:
        d, f = d + 1, 0.0
    return int(d), float(f)


# ---------------------------------------------------------------- plant


@lru_cache(maxsize=64)
def _plant(frame: ShearFrame, actuator: int) -> tuple[np.ndarray, np.ndarray]:
    n = frame.n
    m_inv = np.diag(1.0 / np.asarray(frame.masses))
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -m_inv @ frame.stiffness_matrix
    a[n:, n:] = -m_inv @ frame.damping_matrix
    b = np.zeros(2 * n)
    b[n + actuator - 1] = 1.0 / frame.masses[actuator - 1]
    for arr in (a, b):
        arr.setflags(write=False)
    return a, b


def plant_matrices(frame: ShearFrame, actuator: int) -> tuple[np.ndarray, np.ndarray]:
    """A and b of ξ' = A·ξ + b·u, ξ = (x m, ẋ m/s), u the force on storey ``actuator`` (N).

    Returns
    -------
    a : numpy.ndarray
        [[0, I], [−M⁻¹K, −M⁻¹C]], shape (2n, 2n), 1/s and 1/s².
    b : numpy.ndarray
        [0; M⁻¹e_j], shape (2n,), 1/kg.
    """
    frame.check_storey(actuator, "actuator storey")
    a, b = _plant(frame, int(actuator))
    return a.copy(), b.copy()


@lru_cache(maxsize=4096)
def _exp(frame: ShearFrame, actuator: int, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{Aτ}, Γ(τ)) from one expm of [[A, b], [0, 0]]·τ."""
    a, b = _plant(frame, actuator)
    n2 = a.shape[0]
    aug = np.zeros((n2 + 1, n2 + 1))
    aug[:n2, :n2] = a
    aug[:n2, n2] = b
    e = scipy.linalg.expm(aug * tau)
    phi, gamma = e[:n2, :n2].copy(), e[:n2, n2].copy()
    for arr in (phi, gamma):
        arr.setflags(write=False)
    return phi, gamma


def _hold(
    frame: ShearFrame, actuator: int, h: float, f: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    phi = _exp(frame, actuator, h)[0]
    phi_new, gamma_new = _exp(frame, actuator, (1.0 - f) * h)
    gamma_old = _exp(frame, actuator, f * h)[1]
    return phi, gamma_new, phi_new @ gamma_old


def hold_matrices(
    frame: ShearFrame, actuator: int, h: float, f: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ, Γ0(f) and Γ1(f) of one channel's hold with a fractional delay (module docstring).

    Parameters
    ----------
    frame : ShearFrame
        The plant.
    actuator : int
        Storey j of the force (1-based).
    h : float
        Sampling period (s), > 0.
    f : float
        The channel's fraction of a period, in [0, 1].

    Returns
    -------
    phi : numpy.ndarray
        e^{A·h}, shape (2n, 2n).
    gamma0 : numpy.ndarray
        Γ((1 − f)·h), shape (2n,), per N (m/N and m/(N·s)).
    gamma1 : numpy.ndarray
        e^{A(1−f)h}·Γ(f·h), shape (2n,), per N.
    """
    frame.check_storey(actuator, "actuator storey")
    if not (isinstance(f, int | float) and 0.0 <= f <= 1.0):
        raise LayoutError(f"f must be in [0, 1], got {f!r}")
    if not (isinstance(h, int | float) and math.isfinite(h) and h > 0.0):
        raise LayoutError(f"h must be finite and > 0 (s), got {h!r}")
    phi, g0, g1 = _hold(frame, int(actuator), float(h), float(f))
    return phi.copy(), g0.copy(), g1


# ---------------------------------------------------------------- the loop


@dataclass(frozen=True)
class SampledLoop:
    """One layout as it runs at period h (the timing of the module docstring).

    Attributes
    ----------
    layout : StructureLayout
        The loop (its sensor delays are T_k).
    h_ns : int
        Sampling period (ns).
    t_u_ns : int
        Command relay delay T_u (ns).
    integrator : str
        Discrete PI form, one of :data:`pi_controller.law.INTEGRATORS`.
    delays_ns : tuple of float
        Total delay D_k = T_k + T_u of each channel (ns; whole ns unless scaled).
    split : tuple of (int, float)
        (d_k, f_k) of each channel.
    pi_b, pi_d : float
        B = K2·h (N/(m·s)·s) and D (N/m) of the discrete PI on position.
    """

    layout: StructureLayout
    h_ns: int
    t_u_ns: int
    integrator: str
    delays_ns: tuple[float, ...]
    split: tuple[tuple[int, float], ...]
    pi_b: float
    pi_d: float

    @property
    def h(self) -> float:
        """Sampling period (s)."""
        return self.h_ns * 1e-9

    @property
    def integral(self) -> bool:
        """Whether each channel carries an integral state (K2 ≠ 0)."""
        return self.layout.pid.K2 != 0.0

    @property
    def size(self) -> int:
        """Dimension of the augmented state."""
        p = len(self.split)
        return (
            2 * self.layout.frame.n
            + (p if self.integral else 0)
            + sum(d + 1 for d, _ in self.split)
        )

    def register_offsets(self) -> tuple[int, ...]:
        """Index of each channel's first register slot c_k(i − 1) in the augmented state."""
        p = len(self.split)
        off = 2 * self.layout.frame.n + (p if self.integral else 0)
        out = []
        for d, _ in self.split:
            out.append(off)
            off += d + 1
        return tuple(out)

    def scaled(self, alpha: float) -> SampledLoop:
        """The same loop with every delay (T_k and T_u) multiplied by α >= 0."""
        if not (math.isfinite(alpha) and alpha >= 0.0):
            raise LayoutError(f"alpha must be finite and >= 0, got {alpha!r}")
        base = [
            _to_ns(s.delay, f"sensor {k + 1} delay") + self.t_u_ns
            for k, s in enumerate(self.layout.sensors)
        ]
        delays = tuple(float(alpha * d) for d in base)
        split = tuple(split_delay(d, self.h_ns) for d in delays)
        return SampledLoop(
            self.layout,
            self.h_ns,
            self.t_u_ns,
            self.integrator,
            delays,
            split,
            self.pi_b,
            self.pi_d,
        )


def _pi(pid_k0: float, pid_k2: float, integrator: str, h: float) -> tuple[float, float]:
    """(B, D) of the law at period h, linear in the gains so that signs are allowed.

    The law's own (A, B, C, D) per unit K2 give the K2 parts; for gains >= 0 the result is the
    law's to the bit (B = K2·h; D = K0 + K2·h or K0 + K2·(h/2), and scaling by 2 is exact).
    """
    try:
        _, b1, _, d1 = discrete_state_space(0.0, 1.0, integrator, h)
    except ControllerConfigError as exc:
        raise LayoutError(str(exc)) from exc
    return pid_k2 * b1, pid_k0 + pid_k2 * d1


def sampled_loop(
    layout: StructureLayout, h: float, *, integrator: str = "backward", t_u: float = 0.0
) -> SampledLoop:
    """The layout's loop at period h with command delay T_u (all times rounded to whole ns).

    Parameters
    ----------
    layout : StructureLayout
        Frame, actuator, sensors (storey, weight, delay T_k in s) and PID gains.
    h : float
        Sampling period (s), > 0.
    integrator : str, optional
        Discrete PI form, one of :data:`pi_controller.law.INTEGRATORS`; default ``backward``.
    t_u : float, optional
        Command relay delay T_u (s), >= 0; default 0.

    Returns
    -------
    SampledLoop
    """
    if not isinstance(layout, StructureLayout):
        raise LayoutError(f"layout must be a StructureLayout, got {type(layout).__name__}")
    h_ns = _to_ns(h, "h", positive=True)
    t_u_ns = _to_ns(t_u, "t_u")
    b, d = _pi(layout.pid.K0, layout.pid.K2, integrator, h_ns * 1e-9)
    delays = tuple(
        float(_to_ns(s.delay, f"sensor {k + 1} delay") + t_u_ns)
        for k, s in enumerate(layout.sensors)
    )
    split = tuple(split_delay(dl, h_ns) for dl in delays)
    return SampledLoop(layout, h_ns, t_u_ns, integrator, delays, split, b, d)


def _contribution_rows(loop: SampledLoop) -> np.ndarray:
    """c_k(i) as rows over ξ_aug,i, one per channel: a_k·(z_k + D·x_{s_k} + K1·ẋ_{s_k})."""
    lay = loop.layout
    n = lay.frame.n
    rows = np.zeros((len(lay.sensors), loop.size))
    for k, s in enumerate(lay.sensors):
        rows[k, s.storey - 1] += s.weight * loop.pi_d
        rows[k, n + s.storey - 1] += s.weight * lay.pid.K1
        if loop.integral:
            rows[k, 2 * n + k] += s.weight
    return rows


def _matrices(loop: SampledLoop) -> tuple[np.ndarray, np.ndarray]:
    """(M_0, E) with M(μ) = M_0 + μ·E (module docstring)."""
    lay = loop.layout
    n = lay.frame.n
    size = loop.size
    m0 = np.zeros((size, size))
    e = np.zeros((size, size))
    rows = _contribution_rows(loop)
    h = loop.h
    m0[: 2 * n, : 2 * n] = _exp(lay.frame, lay.actuator, h)[0]
    for k, ((d, f), off) in enumerate(zip(loop.split, loop.register_offsets(), strict=True)):
        _, g0, g1 = _hold(lay.frame, lay.actuator, h, f)
        newer = rows[k] if d == 0 else np.eye(1, size, off + d - 1)[0]
        e[: 2 * n] -= np.outer(g0, newer)
        e[: 2 * n, off + d] -= g1
        if loop.integral:
            m0[2 * n + k, 2 * n + k] = 1.0
            m0[2 * n + k, lay.sensors[k].storey - 1] += loop.pi_b
        m0[off] = rows[k]
        for slot in range(1, d + 1):
            m0[off + slot, off + slot - 1] = 1.0
    return m0, e


def sampled_loop_matrix(loop: SampledLoop, mu: float) -> np.ndarray:
    """M(μ) of ξ_aug,i+1 = M·ξ_aug,i (layout in the module docstring), fixed modes included.

    Parameters
    ----------
    loop : SampledLoop
        From :func:`sampled_loop` (or its :meth:`SampledLoop.scaled`).
    mu : float
        Controller gain μ (dimensionless), finite.

    Returns
    -------
    numpy.ndarray
        Square matrix of size :attr:`SampledLoop.size`. Rows/columns: x (m), ẋ (m/s), the
        integral states z_k (N, only with K2 ≠ 0), then each channel's register c_k(i − 1) …
        c_k(i − d_k − 1) (N per unit μ).
    """
    if not math.isfinite(mu):
        raise LayoutError(f"mu must be finite, got {mu!r}")
    m0, e = _matrices(loop)
    return m0 + mu * e


def fixed_mode_basis(loop: SampledLoop) -> np.ndarray:
    """Columns spanning the fixed modes (integral offsets that cancel in the force).

    Returns
    -------
    numpy.ndarray
        Shape (N, p − 1) with integral action and p >= 2 channels, else (N, 0): the states with
        z_k = δ_k (N), every register slot of channel k at a_k·δ_k, the plant at rest, for δ in
        an orthonormal basis of {Σ_k a_k δ_k = 0}. M(μ)·v = v for each column, whatever μ.
    """
    p = len(loop.split)
    if not loop.integral or p < 2:
        return np.zeros((loop.size, 0))
    a = np.array([s.weight for s in loop.layout.sensors])
    # Null space of aᵀ: the offsets δ with Σ a_k δ_k = 0.
    null = scipy.linalg.null_space(a[None, :])
    n2 = 2 * loop.layout.frame.n
    v = np.zeros((loop.size, null.shape[1]))
    for k, ((d, _), off) in enumerate(zip(loop.split, loop.register_offsets(), strict=True)):
        v[n2 + k] = null[k]
        v[off : off + d + 1] = a[k] * null[k]
    return v


def deflated_loop_matrix(loop: SampledLoop, mu: float) -> np.ndarray:
    """M(μ) on the quotient by the fixed modes: its eigenvalues are the loop's (docstring)."""
    m = sampled_loop_matrix(loop, mu)
    v = fixed_mode_basis(loop)
    if v.shape[1] == 0:
        return m
    q, _ = np.linalg.qr(v, mode="complete")
    w = q[:, v.shape[1] :]
    return w.T @ m @ w


def fixed_mode_count(loop: SampledLoop) -> int:
    """How many eigenvalues 1 of M are fixed modes (p − 1 with integral action, else 0)."""
    return int(fixed_mode_basis(loop).shape[1])


def loop_spectral_radius(loop: SampledLoop, mu: float) -> float:
    """ρ of the loop's eigenvalues (fixed modes left out): stable iff it is < 1.

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    mu : float
        Controller gain μ, finite.

    Returns
    -------
    float
        Largest modulus of the eigenvalues of M(μ) on the quotient by the fixed modes
        (dimensionless; ρ^i bounds the growth over i samples up to a constant).
    """
    return float(np.max(np.abs(np.linalg.eigvals(deflated_loop_matrix(loop, mu)))))


def dominant_eigenvalue(loop: SampledLoop, mu: float) -> complex:
    """The loop eigenvalue of largest modulus (fixed modes left out)."""
    ev = np.linalg.eigvals(deflated_loop_matrix(loop, mu))
    return complex(ev[int(np.argmax(np.abs(ev)))])


def initial_state(loop: SampledLoop, x0: np.ndarray, v0: np.ndarray) -> np.ndarray:
    """ξ_aug,0 for a run that starts at t_0 with every law just reset and no command yet sent.

    Each law's first sample gives PI = K0·e_0 + I_0 (I_0 = 0) in every form; the state-space form
    then holds from i = 0 with the virtual state z_0 = −(D − K0)·e_0, e_0 = x_{s_k}(t_0)
    (:func:`ncs_testbed.margins.sampled.initial_state` states the same for the motor's law). The
    registers hold 0: no channel has been heard before t_0.

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    x0, v0 : array_like
        Storey displacements (m) and velocities (m/s) at t_0, length n each.

    Returns
    -------
    numpy.ndarray
        ξ_aug,0, the layout of :func:`sampled_loop_matrix`.
    """
    n = loop.layout.frame.n
    x0 = np.asarray(x0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    if (
        x0.shape != (n,)
        or v0.shape != (n,)
        or not (np.isfinite(x0).all() and np.isfinite(v0).all())
    ):
        raise LayoutError(f"x0 and v0 must be {n} finite values each")
    xi = np.zeros(loop.size)
    xi[:n], xi[n : 2 * n] = x0, v0
    if loop.integral:
        for k, s in enumerate(loop.layout.sensors):
            xi[2 * n + k] = -(loop.pi_d - loop.layout.pid.K0) * x0[s.storey - 1]
    return xi
