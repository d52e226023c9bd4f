"""Event-driven exact simulator of the shear frame (the pure core of the structure node).

The frame of :mod:`shear_frame_sim.model` under one actuator force u at storey j and the
ground acceleration a_g (document 001 eq. 1, with g(t) = e_j·u(t) − M·1·a_g(t), the "incoming
force per storey" −m_i·a_g of its §6):

    M·x'' + C·x' + K·x = e_j·u − M·1·a_g,

x the storey displacements relative to the ground. With the state z = [x, x'] (2n) this is
z' = A z + b_u u + b_g a_g, A = [[0, I], [−M⁻¹K, −M⁻¹C]], b_u = [0; M⁻¹e_j], b_g = [0; −1].

Between two events both inputs are constant: the force is held from each command's arrival
(zero-order hold), and the ground acceleration is piecewise constant on the record's own grid
(each record value held from its instant to the next, :mod:`shear_frame_sim.ground`), so the
record's breakpoints are events too, just like samples and commands. Over an interval of dt
the state moves by the exact transition

    z ← Φ z + γ_u u + γ_g a_g,  Φ = e^{A dt},  [γ_u γ_g] = ∫₀^dt e^{As} ds · [b_u b_g],

taken from one matrix exponential of the block matrix [[A, B], [0, 0]]·dt (scipy's Padé
scaling-and-squaring ``expm``). The result does not depend on how an interval is split beyond
rounding: there is no step size. The coefficients are cached per interval length (integer ns)
in a small LRU, because in lockstep runs the same intervals recur.

Time is integer nanoseconds throughout. The record's instants (s from its own origin) are placed
at ``ground_start_ns + round(t_k · 1e9)``.
"""

from __future__ import annotations

import itertools
import math
import operator
from collections import OrderedDict
from collections.abc import Sequence
from numbers import Integral, Real
from typing import NamedTuple

import numpy as np
import scipy.linalg

from .ground import GroundMotion
from .model import ShearFrame, ShearFrameError

__all__ = ["FrameSample", "ShearFrameSimulator", "discretize_frame", "state_matrices"]

_NS = 1e-9  # s per ns


class FrameSample(NamedTuple):
    """One measurement of the simulated frame.

    Attributes
    ----------
    t_ns : int
        Time of the sample, ns.
    position : numpy.ndarray
        Storey displacements relative to the ground x_1 … x_n, m.
    velocity : numpy.ndarray
        Storey velocities relative to the ground x'_1 … x'_n, m/s.
    force : float
        Actuator force applied from ``t_ns`` on, N (after the limit, trip or safe state).
    ground_accel : float
        Ground acceleration applied from ``t_ns`` on, m/s² (right-continuous at breakpoints).
    """

    t_ns: int
    position: np.ndarray
    velocity: np.ndarray
    force: float
    ground_accel: float


# ---------------------------------------------------------------- the continuous model


def state_matrices(frame: ShearFrame, actuator: int) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (2n×2n) and ``B = [b_u b_g]`` (2n×2) of z' = A z + B [u, a_g], z = [x, x'].

    Parameters
    ----------
    frame : ShearFrame
        The frame.
    actuator : int
        Storey j (1-based) that the force u (N) acts on.

    Raises
    ------
    ShearFrameError
        If ``actuator`` is not a storey of ``frame``.
    """
    j = frame.check_storey(actuator, "actuator storey")
    n = frame.n
    m_inv = 1.0 / np.asarray(frame.masses)  # M is diagonal
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -m_inv[:, None] * frame.stiffness_matrix
    a[n:, n:] = -m_inv[:, None] * frame.damping_matrix
    b = np.zeros((2 * n, 2))
    b[n + j - 1, 0] = m_inv[j - 1]
    b[n:, 1] = -1.0  # M⁻¹·(−M·1·a_g)
    return a, b


def _transition(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Φ = e^{A h} and Γ = ∫₀ʰ e^{As} ds·B from expm([[A, B], [0, 0]]·h)."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a
    block[:n, n:] = b
    e = scipy.linalg.expm(block * h)
    return e[:n, :n], e[:n, n:]


def discretize_frame(frame: ShearFrame, actuator: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of the frame over ``h`` s.

    Parameters
    ----------
    frame : ShearFrame
        The frame.
    actuator : int
        Actuator storey j (1-based).
    h : float
        Interval, s, finite and >= 0.

    Returns
    -------
    phi : numpy.ndarray
        e^{A h}, shape (2n, 2n), state [x m, x' m/s].
    gamma : numpy.ndarray
        ∫₀ʰ e^{As} ds·[b_u b_g], shape (2n, 2): column 0 per N of actuator force, column 1
        per m/s² of ground acceleration.

    Raises
    ------
    ShearFrameError
        If ``actuator`` is not a storey, or ``h`` is negative or not finite.
    """
    if isinstance(h, bool) or not isinstance(h, Real) or not math.isfinite(h) or h < 0.0:
        raise ShearFrameError(f"h (interval, s) must be finite and >= 0, got {h!r}")
    a, b = state_matrices(frame, actuator)
    return _transition(a, b, float(h))


# ---------------------------------------------------------------- validation


def _positive_or_inf(value: object, label: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or math.isnan(value) or value <= 0:
        raise ShearFrameError(f"{label} must be > 0 (inf: none), got {value!r}")
    return float(value)


def _finite(value: object, label: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise ShearFrameError(f"{label} must be a finite number, got {value!r}")
    return float(value)


def _as_ns(t_ns: object, name: str = "t_ns") -> int:
    """Return ``t_ns`` as an int, refusing floats and bools (times are integer ns)."""
    if type(t_ns) is int:
        return t_ns
    if not isinstance(t_ns, bool):
        try:
            return operator.index(t_ns)  # numpy integers are fine
        except TypeError:
            pass
    raise TypeError(
        f"{name} must be an integer number of ns, got {t_ns!r} of type {type(t_ns).__name__}"
    )


def _vector(values: Sequence[float] | None, n: int, label: str) -> np.ndarray:
    if values is None:
        return np.zeros(n)
    try:
        v = np.array([float(x) for x in values])
    except (TypeError, ValueError):
        raise ShearFrameError(f"{label} must be {n} finite numbers, got {values!r}") from None
    if v.size == 0:
        return np.zeros(n)
    if v.size != n or not np.all(np.isfinite(v)):
        raise ShearFrameError(
            f"{label} must be {n} finite numbers (one per storey), got {values!r}"
        )
    return v


class ShearFrameSimulator:
    """Event-driven exact simulation of the frame under an actuator force and a ground record.

    Parameters
    ----------
    frame : ShearFrame
        The frame.
    actuator : int
        Storey j (1-based) that the force acts on.
    force_limit : float, optional
        Actuator limit, N, > 0: forces are clipped to ±force_limit. ``inf`` (default): none.
    x_trip : float, optional
        Displacement guard, m, > 0: when |x_i| exceeds it on any storey after an advance the
        simulator trips (see :meth:`advance`). ``inf`` (default) disables.
    ground : GroundMotion or None, optional
        Ground record (default None: the ground is at rest).
    ground_start_ns : int, optional
        Time of the record's origin, ns (default ``start_ns``).
    ground_scale : float, optional
        Factor on every record value (default 1).
    start_ns : int, optional
        Time of the initial state, ns. Default 0.
    x0, v0 : sequence of n floats, optional
        Initial displacements (m) and velocities (m/s) relative to the ground; default (or
        empty) zeros.
    cache_size : int, optional
        Number of interval lengths whose coefficients are kept (LRU), >= 1. Default 64.

    Raises
    ------
    ShearFrameError
        If a parameter is invalid; the message names it.
    """

    def __init__(
        self,
        frame: ShearFrame,
        actuator: int,
        *,
        force_limit: float = math.inf,
        x_trip: float = math.inf,
        ground: GroundMotion | None = None,
        ground_start_ns: int | None = None,
        ground_scale: float = 1.0,
        start_ns: int = 0,
        x0: Sequence[float] | None = None,
        v0: Sequence[float] | None = None,
        cache_size: int = 64,
    ) -> None:
        if not isinstance(frame, ShearFrame):
            raise ShearFrameError(f"frame must be a ShearFrame, got {type(frame).__name__}")
        self._frame = frame
        self._actuator = frame.check_storey(actuator, "actuator storey")
        self._a, self._b = state_matrices(frame, self._actuator)
        n = frame.n
        self._force_limit = _positive_or_inf(force_limit, "force_limit (N)")
        self._x_trip = _positive_or_inf(x_trip, "x_trip (m)")
        try:
            self._start_ns = _as_ns(start_ns, "start_ns")
            g0 = self._start_ns if ground_start_ns is None else _as_ns(ground_start_ns)
        except TypeError as exc:
            raise ShearFrameError(str(exc)) from None
        if isinstance(cache_size, bool) or not isinstance(cache_size, Integral) or cache_size < 1:
            raise ShearFrameError(f"cache_size must be an int >= 1, got {cache_size!r}")
        self._cache_size = int(cache_size)
        self._cache: OrderedDict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = OrderedDict()
        self._t = self._start_ns
        self._z = np.concatenate(
            (_vector(x0, n, "x0 (initial displacement, m)"), _vector(v0, n, "v0 (m/s)"))
        )
        self._requested = 0.0  # last commanded force (before the limit), N
        self._u = 0.0  # applied force, N
        self._tripped = False
        self._trip_time_ns: int | None = None
        self._trip_count = 0
        self._scale = _finite(ground_scale, "ground_scale")
        self._ground: GroundMotion | None = None
        self._ground_start_ns = g0
        self._g_ns: list[int] = []
        self._g_val: list[float] = []
        self._g_k = 0  # breakpoints at or before the current time
        self._install_ground(ground, g0)
        self._check_trip(self._t)

    # ------------------------------------------------------------------ ground schedule

    def _install_ground(self, ground: GroundMotion | None, start_ns: int) -> None:
        if ground is not None and not isinstance(ground, GroundMotion):
            raise ShearFrameError(f"ground must be a GroundMotion or None, got {ground!r}")
        times: list[int] = []
        values: list[float] = []
        if ground is not None:
            times = [start_ns + round(t * 1e9) for t in ground.times.tolist()]
            times.append(start_ns + round(ground.end * 1e9))
            values = [*ground.accel.tolist(), 0.0]  # at rest from the end on
            if any(b <= a for a, b in itertools.pairwise(times)):
                raise ShearFrameError(
                    "ground record instants must be at least 1 ns apart once rounded to ns"
                )
        self._ground = ground
        self._ground_start_ns = start_ns
        self._g_ns = times
        self._g_val = values
        k = 0
        while k < len(times) and times[k] <= self._t:
            k += 1
        self._g_k = k

    def _raw_ground(self) -> float:
        k = self._g_k
        return self._g_val[k - 1] if k else 0.0

    # ------------------------------------------------------------------ integration

    def _coeffs(self, dt_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Φ, γ_u, γ_g) over ``dt_ns`` from the LRU cache, computed on a miss."""
        cache = self._cache
        co = cache.get(dt_ns)
        if co is None:
            phi, gamma = _transition(self._a, self._b, dt_ns * _NS)
            co = (phi, gamma[:, 0].copy(), gamma[:, 1].copy())
            cache[dt_ns] = co
            if len(cache) > self._cache_size:
                cache.popitem(last=False)
        else:
            cache.move_to_end(dt_ns)
        return co

    def _step(self, dt_ns: int, ground_accel: float) -> None:
        """Apply the exact transition over ``dt_ns`` > 0 with the held force and ground accel."""
        phi, gu, gg = self._coeffs(dt_ns)
        z = phi @ self._z
        if self._u != 0.0:
            z += self._u * gu
        if ground_accel != 0.0:
            z += ground_accel * gg
        self._z = z

    def advance(self, t_ns: int) -> None:
        """Integrate exactly from :attr:`time_ns` to ``t_ns``.

        The held force applies throughout; the interval is split at the ground record's
        breakpoints inside it (the ground acceleration is right-continuous: a breakpoint at
        ``t_ns`` itself takes effect from ``t_ns`` on). Afterwards the displacement guard is
        checked: if |x_i| > ``x_trip`` on any storey the simulator trips, recording ``t_ns``
        (the event time at which the trip is detected, not the exact crossing instant) as
        :attr:`trip_time_ns`, and holds 0 N until :meth:`reset_trip`.

        Parameters
        ----------
        t_ns : int
            Target time, ns, >= :attr:`time_ns` (equal: no-op).

        Raises
        ------
        ValueError
            If ``t_ns`` is earlier than the current time (time going backwards).
        TypeError
            If ``t_ns`` is not an integer.
        """
        if type(t_ns) is not int:
            t_ns = _as_ns(t_ns)
        t = self._t
        if t_ns <= t:
            if t_ns == t:
                return
            raise ValueError(f"time going backwards: advance to {t_ns} ns from the current {t} ns")
        times = self._g_ns
        k = self._g_k
        scale = self._scale
        while k < len(times) and times[k] <= t_ns:
            if times[k] > t:
                self._step(times[k] - t, scale * (self._g_val[k - 1] if k else 0.0))
                t = times[k]
            k += 1
        self._g_k = k
        if t_ns > t:
            self._step(t_ns - t, scale * self._raw_ground())
        self._t = t_ns
        self._check_trip(t_ns)

    def _check_trip(self, t_ns: int) -> None:
        if not self._tripped and np.max(np.abs(self._z[: self._frame.n])) > self._x_trip:
            self._tripped = True
            self._trip_time_ns = t_ns
            self._trip_count += 1
            self._u = 0.0

    def set_force(self, t_ns: int, force: float) -> float:
        """Advance to ``t_ns``, then hold ``force`` (limited) from ``t_ns`` on.

        A command arriving between two samples thus takes effect at its arrival instant.

        Parameters
        ----------
        t_ns : int
            Arrival time of the command, ns.
        force : float
            Requested actuator force, N, finite.

        Returns
        -------
        float
            The applied force, N: ``force`` clipped to ±force_limit, or 0 while tripped.

        Raises
        ------
        ValueError
            If ``force`` is NaN or infinite (the node counts and drops those before calling),
            or ``t_ns`` is in the past.
        TypeError
            If ``force`` is not a real number or ``t_ns`` not an integer.
        """
        if type(force) is not float:
            if isinstance(force, bool) or not isinstance(force, Real):
                raise TypeError(
                    f"force command must be a real number, got {force!r} of type "
                    f"{type(force).__name__}"
                )
            force = float(force)
        if not math.isfinite(force):
            raise ValueError(f"force command must be finite, got {force!r}")
        self.advance(t_ns)
        self._requested = force
        self._apply_force()
        return self._u

    def _apply_force(self) -> None:
        if self._tripped:
            self._u = 0.0
        else:
            f, lim = self._requested, self._force_limit
            self._u = lim if f > lim else -lim if f < -lim else f

    def safe_state(self, t_ns: int) -> None:
        """Advance to ``t_ns`` and hold 0 N (watchdog expiry; not a trip).

        The next :meth:`set_force` restores control.
        """
        self.advance(t_ns)
        self._requested = 0.0
        self._u = 0.0

    def sample(self, t_ns: int) -> FrameSample:
        """Advance to ``t_ns`` and measure the exact state, the force and a_g from ``t_ns`` on."""
        self.advance(t_ns)
        n = self._frame.n
        return FrameSample(
            self._t,
            self._z[:n].copy(),
            self._z[n:].copy(),
            self._u,
            self._scale * self._raw_ground(),
        )

    def reset_trip(self) -> None:
        """Leave the tripped state; the force stays 0 until the next command.

        The stale command refused during the trip is not re-applied. If a storey still exceeds
        ``x_trip``, the next advance trips again.
        """
        if self._tripped:
            self._tripped = False
            self._trip_time_ns = None
            self._requested = 0.0
            self._u = 0.0

    # ------------------------------------------------------------------ runtime setters
    # They take effect at the current time (time_ns); call advance(t) first to make them take
    # effect at t.

    def set_force_limit(self, force_limit: float) -> None:
        """Change the actuator limit (N, > 0, inf ok); the held command is limited anew."""
        self._force_limit = _positive_or_inf(force_limit, "force_limit (N)")
        self._apply_force()

    def set_x_trip(self, x_trip: float) -> None:
        """Change the displacement guard (m, > 0, inf disables); checked at the next advance."""
        self._x_trip = _positive_or_inf(x_trip, "x_trip (m)")

    def set_ground_scale(self, scale: float) -> None:
        """Change the factor on the record's values from the current time on."""
        self._scale = _finite(scale, "ground_scale")

    def set_ground(self, ground: GroundMotion | None, start_ns: int | None = None) -> None:
        """Replace the ground record, its origin at ``start_ns`` (default: the current one)."""
        try:
            start = self._ground_start_ns if start_ns is None else _as_ns(start_ns, "start_ns")
        except TypeError as exc:
            raise ShearFrameError(str(exc)) from None
        self._install_ground(ground, start)

    # ------------------------------------------------------------------ properties

    @property
    def frame(self) -> ShearFrame:
        """The frame."""
        return self._frame

    @property
    def actuator(self) -> int:
        """Actuator storey j (1-based)."""
        return self._actuator

    @property
    def n(self) -> int:
        """Number of storeys."""
        return self._frame.n

    @property
    def time_ns(self) -> int:
        """Time up to which the state has been integrated, ns."""
        return self._t

    @property
    def start_ns(self) -> int:
        """Time of the initial state, ns."""
        return self._start_ns

    @property
    def state(self) -> np.ndarray:
        """Copy of the state [x_1 … x_n (m), x'_1 … x'_n (m/s)] at :attr:`time_ns`."""
        return self._z.copy()

    @property
    def force(self) -> float:
        """Actuator force applied from :attr:`time_ns` on, N."""
        return self._u

    @property
    def requested_force(self) -> float:
        """Last commanded force before the limit, N (0 after a safe state or a trip reset)."""
        return self._requested

    @property
    def force_limit(self) -> float:
        """Actuator limit, N (inf: none)."""
        return self._force_limit

    @property
    def x_trip(self) -> float:
        """Displacement guard threshold, m (inf: disabled)."""
        return self._x_trip

    @property
    def ground(self) -> GroundMotion | None:
        """The ground record (None: at rest)."""
        return self._ground

    @property
    def ground_start_ns(self) -> int:
        """Time of the record's origin, ns."""
        return self._ground_start_ns

    @property
    def ground_scale(self) -> float:
        """Factor on the record's values."""
        return self._scale

    @property
    def ground_accel(self) -> float:
        """Ground acceleration applied from :attr:`time_ns` on, m/s²."""
        return self._scale * self._raw_ground()

    @property
    def ground_breakpoints_ns(self) -> tuple[int, ...]:
        """The instants (ns) at which the ground acceleration changes, the record's end last."""
        return tuple(self._g_ns)

    @property
    def tripped(self) -> bool:
        """Whether the displacement guard has tripped (force forced to 0)."""
        return self._tripped

    @property
    def trip_time_ns(self) -> int | None:
        """Event time at which the current trip was detected, ns (None if not tripped)."""
        return self._trip_time_ns

    @property
    def trip_count(self) -> int:
        """Number of trips so far."""
        return self._trip_count

    def cache_info(self) -> tuple[int, int]:
        """Return ``(entries, capacity)`` of the coefficient cache."""
        return len(self._cache), self._cache_size
