"""Event-driven exact simulator of the DC motor (the pure core of the motor node).

Between two events (a sample, a command, a load step) the armature voltage and
the load torque are constant, so the state ``x = [ω rad/s, i_a A, θ rad]``
moves by the exact zero-order-hold transition of :mod:`dc_motor_sim.discretize`
over the interval.  The simulator applies it from event to event, so the result
does not depend on how an interval is split (no step size, no integration error
beyond rounding).  Coefficients are cached per interval length (ns) in a small
LRU, because in lockstep runs the same intervals recur.

Time is integer nanoseconds throughout; load-step instants (s since the
simulator's start) are rounded to the nearest ns.
"""

from __future__ import annotations

import math
import operator
from collections import OrderedDict
from collections.abc import Sequence
from numbers import Integral, Real
from typing import NamedTuple

import numpy as np

from .discretize import _coefficients, _discretize
from .load import LoadSchedule
from .model import DCMotorParams, MotorParameterError

__all__ = [
    "MotorSimulator",
    "Sample",
]

_NS = 1e-9  # s per ns


class Sample(NamedTuple):
    """One measurement of the simulated motor.

    Attributes
    ----------
    t_ns : int
        Time of the sample, ns.
    position : float
        Shaft angle θ, rad (true value).
    velocity : float
        Shaft speed ω, rad/s, with the measurement noise added (the only
        noisy field).
    current : float
        Armature current i_a, A (true value).
    voltage : float
        Armature voltage applied from ``t_ns`` on, V (after saturation, trip
        or safe state).
    load_torque : float
        Load torque at ``t_ns``, N·m (right-continuous at load steps).
    """

    t_ns: int
    position: float
    velocity: float
    current: float
    voltage: float
    load_torque: float


# ---------------------------------------------------------------- validation


def _check_v_max(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or math.isnan(value) or value <= 0:
        raise MotorParameterError(f"v_max (V) must be > 0 (inf: no saturation), got {value!r}")
    return float(value)


def _check_noise_std(value: object) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, Real)
        or not math.isfinite(value)
        or value < 0
    ):
        raise MotorParameterError(
            f"noise_std (velocity noise, rad/s) must be finite and >= 0, got {value!r}"
        )
    return float(value)


def _check_omega_trip(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or math.isnan(value) or value <= 0:
        raise MotorParameterError(
            f"omega_trip (rad/s) must be > 0 (inf: never trips), got {value!r}"
        )
    return float(value)


def _check_seed(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or value < 0:
        raise MotorParameterError(f"seed must be an int >= 0, got {value!r}")
    return int(value)


def _check_params(value: object) -> DCMotorParams:
    if not isinstance(value, DCMotorParams):
        raise MotorParameterError(
            f"params must be a DCMotorParams, got {value!r} of type {type(value).__name__}"
        )
    return value


def _check_load(value: object) -> LoadSchedule:
    if not isinstance(value, LoadSchedule):
        raise MotorParameterError(
            f"load must be a LoadSchedule, got {value!r} of type {type(value).__name__}"
        )
    return value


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


# Noise is drawn in blocks: one numpy call per sample would cost more than the integration.
_NOISE_BLOCK = 256


class MotorSimulator:
    """Event-driven exact simulation of the DC motor of doc 000 eq. (1).

    Between events the armature voltage is held and the load torque follows its
    piecewise-constant schedule; each :meth:`advance` applies the exact
    transition over the elapsed time (:mod:`dc_motor_sim.discretize`), split at
    load-step instants.  All times are integer ns on the node's clock.

    Parameters
    ----------
    params : DCMotorParams
        Motor constants.
    v_max : float, optional
        Voltage limit, V, > 0: commands are saturated to ±v_max.  ``inf``
        (default) means no limit.
    load : LoadSchedule, optional
        Load torque schedule, times in s since ``start_ns``.  Default no load.
    noise_std : float, optional
        Standard deviation of the white Gaussian noise added to the *reported*
        velocity only, rad/s, finite >= 0 (default 0).  Position and current
        are reported exactly; the true state never sees the noise.
    seed : int, optional
        Seed (>= 0) of ``numpy.random.default_rng`` for the noise: the same
        seed and the same call sequence give the same samples.  Default 0.
    omega_trip : float, optional
        Divergence guard, rad/s, > 0: when |ω| exceeds it after an advance the
        simulator trips (see :meth:`advance`).  ``inf`` (default) disables.
    start_ns : int, optional
        Time of the initial state, ns (the origin of the load schedule).
        Default 0.
    x0 : sequence of 3 floats, optional
        Initial state ``[ω rad/s, i_a A, θ rad]``; default zeros.
    cache_size : int, optional
        Number of interval lengths whose coefficients are kept (LRU), >= 1.
        Default 64.

    Raises
    ------
    MotorParameterError
        If a parameter is invalid; the message names it.
    """

    def __init__(
        self,
        params: DCMotorParams,
        *,
        v_max: float = math.inf,
        load: LoadSchedule = LoadSchedule(()),  # noqa: B008 - immutable (frozen) default
        noise_std: float = 0.0,
        seed: int = 0,
        omega_trip: float = math.inf,
        start_ns: int = 0,
        x0: Sequence[float] | None = None,
        cache_size: int = 64,
    ) -> None:
        self._params = _check_params(params)
        self._co = _coefficients(self._params)
        self._v_max = _check_v_max(v_max)
        self._noise_std = _check_noise_std(noise_std)
        self._omega_trip = _check_omega_trip(omega_trip)
        try:
            self._start_ns = _as_ns(start_ns, "start_ns")
        except TypeError as exc:
            raise MotorParameterError(str(exc)) from None
        if isinstance(cache_size, bool) or not isinstance(cache_size, Integral) or cache_size < 1:
            raise MotorParameterError(f"cache_size must be an int >= 1, got {cache_size!r}")
        self._cache_size = int(cache_size)
        self._cache: OrderedDict[int, tuple[float, ...]] = OrderedDict()
        self._t = self._start_ns
        self._w, self._i, self._th = self._parse_x0(x0)
        self._requested = 0.0  # last commanded voltage (before saturation), V
        self._u = 0.0  # applied voltage, V
        self._tripped = False
        self._trip_time_ns: int | None = None
        self._trip_count = 0
        self._rng = np.random.default_rng(_check_seed(seed))
        self._noise_buf: list[float] = []
        self._load = LoadSchedule(())
        self._load_ns: list[int] = []
        self._load_tq: list[float] = []
        self._load_k = 0  # number of load steps at or before the current time
        self._torque = 0.0
        self._install_load(_check_load(load))

    @staticmethod
    def _parse_x0(x0: Sequence[float] | None) -> tuple[float, float, float]:
        if x0 is None:
            return 0.0, 0.0, 0.0
        try:
            values = [float(v) for v in x0]
        except (TypeError, ValueError):
            raise MotorParameterError(
                f"x0 must be 3 finite numbers [ω rad/s, i_a A, θ rad], got {x0!r}"
            ) from None
        if len(values) != 3 or not all(math.isfinite(v) for v in values):
            raise MotorParameterError(
                f"x0 must be 3 finite numbers [ω rad/s, i_a A, θ rad], got {x0!r}"
            )
        return values[0], values[1], values[2]

    # ------------------------------------------------------------------ integration

    def _coeffs(self, dt_ns: int) -> tuple[float, ...]:
        """Coefficients over ``dt_ns`` from the LRU cache, computed on a miss."""
        cache = self._cache
        co = cache.get(dt_ns)
        if co is None:
            co = _discretize(self._co, dt_ns * _NS)
            cache[dt_ns] = co
            if len(cache) > self._cache_size:
                cache.popitem(last=False)
        else:
            cache.move_to_end(dt_ns)
        return co

    def _step(self, dt_ns: int, torque: float) -> None:
        """Apply the exact transition over ``dt_ns`` > 0 with the held voltage and ``torque``."""
        c = self._coeffs(dt_ns)
        w, i, u = self._w, self._i, self._u
        self._w = c[0] * w + c[1] * i + c[6] * u + c[9] * torque
        self._i = c[2] * w + c[3] * i + c[7] * u + c[10] * torque
        self._th += c[4] * w + c[5] * i + c[8] * u + c[11] * torque

    def advance(self, t_ns: int) -> None:
        """Integrate exactly from :attr:`time_ns` to ``t_ns``.

        The held voltage applies throughout; the interval is split at the
        load-step instants inside it.  Afterwards the divergence guard is
        checked: if |ω| > ``omega_trip`` the simulator trips, recording
        ``t_ns`` (the event time at which the trip is detected, not the exact
        crossing instant) as :attr:`trip_time_ns`, and holds 0 V until
        :meth:`reset_trip`.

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
        times = self._load_ns
        k = self._load_k
        if k < len(times) and times[k] <= t_ns:
            # Split at every load step up to and including t_ns (right-continuous torque).
            torque = self._torque
            while k < len(times) and times[k] <= t_ns:
                if times[k] > t:
                    self._step(times[k] - t, torque)
                    t = times[k]
                torque = self._load_tq[k]
                k += 1
            self._load_k = k
            self._torque = torque
        if t_ns > t:
            self._step(t_ns - t, self._torque)
        self._t = t_ns
        if not self._tripped and abs(self._w) > self._omega_trip:
            self._tripped = True
            self._trip_time_ns = t_ns
            self._trip_count += 1
            self._u = 0.0

    def set_voltage(self, t_ns: int, volts: float) -> float:
        """Advance to ``t_ns``, then hold ``volts`` (saturated) from ``t_ns`` on.

        A command arriving between two samples thus takes effect at its
        arrival instant.

        Parameters
        ----------
        t_ns : int
            Arrival time of the command, ns.
        volts : float
            Requested armature voltage, V, finite.

        Returns
        -------
        float
            The applied voltage, V: ``volts`` clipped to ±v_max, or 0 while
            tripped.

        Raises
        ------
        ValueError
            If ``volts`` is NaN or infinite (the node counts and drops those
            before calling), or ``t_ns`` is in the past.
        TypeError
            If ``volts`` is not a real number or ``t_ns`` not an integer.
        """
        if type(volts) is not float:
            if isinstance(volts, bool) or not isinstance(volts, Real):
                raise TypeError(
                    f"voltage command must be a real number, got {volts!r} of type "
                    f"{type(volts).__name__}"
                )
            volts = float(volts)
        v = volts
        if not math.isfinite(v):
            raise ValueError(f"voltage command must be finite, got {v!r}")
        self.advance(t_ns)
        self._requested = v
        self._apply_voltage()
        return self._u

    def _apply_voltage(self) -> None:
        if self._tripped:
            self._u = 0.0
        else:
            v, lim = self._requested, self._v_max
            self._u = lim if v > lim else -lim if v < -lim else v

    def safe_state(self, t_ns: int) -> None:
        """Advance to ``t_ns`` and hold 0 V (watchdog expiry; not a trip).

        The next :meth:`set_voltage` restores control.
        """
        self.advance(t_ns)
        self._requested = 0.0
        self._u = 0.0

    def sample(self, t_ns: int) -> Sample:
        """Advance to ``t_ns`` and measure.

        Returns
        -------
        Sample
            True position and current, velocity plus ``N(0, noise_std²)``
            noise (drawn only while ``noise_std > 0``), the applied voltage and
            the load torque at ``t_ns``.
        """
        self.advance(t_ns)
        velocity = self._w
        if self._noise_std > 0.0:
            if not self._noise_buf:
                # Reversed so that pop() yields the block in generation order.
                self._noise_buf = self._rng.standard_normal(_NOISE_BLOCK).tolist()[::-1]
            velocity += self._noise_std * self._noise_buf.pop()
        return Sample(self._t, self._th, velocity, self._i, self._u, self._torque)

    def reset_trip(self) -> None:
        """Leave the tripped state; the voltage stays 0 until the next command.

        The stale command that was refused during the trip is not re-applied.
        If |ω| still exceeds ``omega_trip``, the next advance trips again.
        """
        if self._tripped:
            self._tripped = False
            self._trip_time_ns = None
            self._requested = 0.0
            self._u = 0.0

    # ------------------------------------------------------------------ runtime setters
    # They take effect at the current time (time_ns); call advance(t) first to
    # make them take effect at t.

    def set_v_max(self, v_max: float) -> None:
        """Change the voltage limit (V, > 0, inf ok); the held command is re-saturated."""
        self._v_max = _check_v_max(v_max)
        if self._u != 0.0 or self._requested != 0.0:
            self._apply_voltage()

    def set_noise(self, std: float, seed: int | None = None) -> None:
        """Change the velocity noise std (rad/s, finite >= 0); reseed if ``seed`` is given."""
        std = _check_noise_std(std)
        if seed is not None:
            self._rng = np.random.default_rng(_check_seed(seed))
            self._noise_buf = []
        self._noise_std = std

    def set_load(self, load: LoadSchedule) -> None:
        """Replace the load schedule (times still relative to ``start_ns``)."""
        self._install_load(_check_load(load))

    def _install_load(self, load: LoadSchedule) -> None:
        times = [self._start_ns + round(t * 1e9) for t in load.times]
        self._load = load
        self._load_ns = times
        self._load_tq = list(load.torques)
        k = 0
        while k < len(times) and times[k] <= self._t:
            k += 1
        self._load_k = k
        self._torque = self._load_tq[k - 1] if k else 0.0

    def set_omega_trip(self, omega_trip: float) -> None:
        """Change the divergence guard (rad/s, > 0, inf disables); checked at the next advance."""
        self._omega_trip = _check_omega_trip(omega_trip)

    def set_params(self, params: DCMotorParams) -> None:
        """Change the motor constants from the current time on (state kept, cache cleared)."""
        self._params = _check_params(params)
        self._co = _coefficients(self._params)
        self._cache.clear()

    # ------------------------------------------------------------------ properties

    @property
    def params(self) -> DCMotorParams:
        """Current motor constants."""
        return self._params

    @property
    def time_ns(self) -> int:
        """Time up to which the state has been integrated, ns."""
        return self._t

    @property
    def start_ns(self) -> int:
        """Time of the initial state and origin of the load schedule, ns."""
        return self._start_ns

    @property
    def state(self) -> np.ndarray:
        """Copy of the true state ``[ω rad/s, i_a A, θ rad]`` at :attr:`time_ns`."""
        return np.array([self._w, self._i, self._th])

    @property
    def voltage(self) -> float:
        """Armature voltage applied from :attr:`time_ns` on, V."""
        return self._u

    @property
    def requested_voltage(self) -> float:
        """Last commanded voltage before saturation, V (0 after a safe state or trip reset)."""
        return self._requested

    @property
    def load(self) -> LoadSchedule:
        """Current load schedule."""
        return self._load

    @property
    def load_torque(self) -> float:
        """Load torque at :attr:`time_ns`, N·m."""
        return self._torque

    @property
    def v_max(self) -> float:
        """Voltage limit, V (inf: none)."""
        return self._v_max

    @property
    def noise_std(self) -> float:
        """Velocity measurement noise std, rad/s."""
        return self._noise_std

    @property
    def omega_trip(self) -> float:
        """Divergence guard threshold, rad/s (inf: disabled)."""
        return self._omega_trip

    @property
    def tripped(self) -> bool:
        """Whether the divergence guard has tripped (voltage forced to 0)."""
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
