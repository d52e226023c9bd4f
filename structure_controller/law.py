"""The multi-channel PID regulator of a shear frame, event-driven per channel (pure, no ROS).

Document 001 (Udwadia & Kumar 1994), eq. 7 with the PID controller of eq. 24: the force at the
actuator's storey is

    u(t) = −μ · Σ_k a_k · (K0·x_{s_k} + K1·ẋ_{s_k} + K2·∫x_{s_k}),     K0, K1, K2 ≥ 0,

with sensor channel k reading storey s_k (1-based), weighted by a_k. Units: x in m, ẋ in m/s,
μ and a_k dimensionless, so K0 is in N/m, K1 in N·s/m, K2 in N/(m·s) and u in N. A sign is
carried by the weights a_k (any finite value); the gains are ≥ 0 as eq. 24 states, and μ ≥ 0
(μ = 0 is the open loop).

The sampled law (the timing contract)
-------------------------------------
Each channel is a sampled input of its own, with its own stamps t_i and intervals. On a sample
of channel k with stamp t_i, position x = x_{s_k}(t_i) and velocity v = ẋ_{s_k}(t_i):

1. channel k's PI form runs one step on the error e = x with h = t_i − t_{i−1} (s), the interval
   between channel k's own consecutive accepted stamps (the first sample of a channel
   integrates nothing). This is :class:`pi_controller.law.PILaw` with Kp → K0 and Ki → K2, in
   the forward, backward or tustin form of that module, reused as it is: its difference
   equations, its first-sample rule and its runtime switches are those of the PI controller.
   Written out::

       forward:  I_i = I_{i−1} + K2·h·x_{i−1}
       backward: I_i = I_{i−1} + K2·h·x_i
       tustin:   I_i = I_{i−1} + K2·h·(x_i + x_{i−1})/2
       PI_k = K0·x_i + I_i

2. channel k's contribution becomes c_k = a_k·(PI_k + K1·v);
3. the output is u = −μ·Σ_k c_k over every channel's latest contribution (a channel not yet
   heard contributes 0), summed in channel order k = 1..N, limited to ±``force_limit``;
4. the output's stamp is the oldest latest stamp among the channels heard so far: the age of
   the oldest measurement the force depends on.

Only channel k's state changes on its sample; every other channel's c_j stays as computed at
its own latest sample. A gain change (K0, K1, K2, the integrator) therefore applies to each
channel from its next sample on, as :meth:`pi_controller.law.PILaw.set_gains` does; μ and the
force limit multiply and bound the sum, and apply from the next output.

Saturation and anti-windup
--------------------------
The limit bounds the total force, but the integrators are per channel, so the clamping rule of
:mod:`pi_controller.law` is applied to the total, one channel at a time: on a sample of channel
k, ΔI is the increment its form would add, and g = −μ·a_k·ΔI its effect on u. With u₀ the output
that channel k's new proportional and velocity terms give without the increment (all other
channels as they are):

- g > 0 (the increment pushes u up): it is cut where u₀ + θ·g reaches +force_limit,
  θ = clamp((force_limit − u₀)/g, 0, 1); g < 0 symmetrically at −force_limit;
- otherwise (g = 0, or the increment stays within the limits) it is applied in full.

So an integrator never integrates while the total is saturated and its increment pushes further;
it always integrates away from a limit; and it is never turned back (clamping, or conditional
integration, not back-calculation). The other channels' integrators are not touched: each is
held by the same rule at its own samples, which is where it would change. The cut increment is
applied by running channel k's PILaw with Ki = θ·K2 for that one step (every form's increment is
linear in Ki), so the difference equations stay those of :mod:`pi_controller.law`. Where a cut
happened the output is set to the limit exactly (u₀ + θ·g is the limit up to one rounding).
:attr:`StructureLaw.saturated` is True whenever the last output was at a limit. With
``force_limit`` = inf nothing is ever cut and the law is the equations above, bit for bit.

A channel with a_k = 0, or μ = 0, has g = 0: its integral runs freely, because it does not move
the output. (It moves it once μ becomes non-zero: the integral is the honest ∫x, not a windup.)

Invalid samples
---------------
A NaN or infinite position or velocity raises :class:`InvalidSampleError`; a stamp that is not
after the channel's previous accepted one (a duplicate, or reordered by the network) raises its
subclass :class:`StampOrderError`. Both leave the law unchanged, so a node counts and drops them.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Integral, Real
from typing import NamedTuple

from pi_controller.law import DEFAULT_INTEGRATOR, INTEGRATORS, ControllerConfigError, PILaw
from pi_controller.law import InvalidSampleError as PIInvalidSampleError

__all__ = [
    "DEFAULT_INTEGRATOR",
    "INTEGRATORS",
    "Channel",
    "Command",
    "InvalidSampleError",
    "StampOrderError",
    "StructureConfigError",
    "StructureLaw",
    "check_settings",
]

_INF = math.inf


class StructureConfigError(ControllerConfigError):
    """A channel, gain, integrator or force limit is invalid (the message says which and why)."""


class InvalidSampleError(PIInvalidSampleError):
    """A sample given to :meth:`StructureLaw.on_sample` is invalid; the law is unchanged."""


class StampOrderError(InvalidSampleError):
    """A sample's stamp is not after its channel's previous accepted stamp (duplicate or stale)."""


@dataclass(frozen=True)
class Channel:
    """One sensor channel: storey s_k (1-based, storey 1 at the base) and weight a_k (1).

    Raises
    ------
    StructureConfigError
        If the storey is not an integer >= 1 or the weight is not a finite number.
    """

    storey: int
    weight: float

    def __post_init__(self) -> None:
        s = self.storey
        if isinstance(s, bool) or not isinstance(s, Integral) or s < 1:
            raise StructureConfigError(f"channel storey must be an integer >= 1, got {s!r}")
        w = self.weight
        if isinstance(w, bool) or not isinstance(w, Real) or not math.isfinite(w):
            raise StructureConfigError(f"channel weight must be a finite number, got {w!r}")
        object.__setattr__(self, "storey", int(s))
        object.__setattr__(self, "weight", float(w))


class Command(NamedTuple):
    """One output of the law: the force (N) and the stamp of the oldest measurement it used (ns)."""

    force: float
    stamp_ns: int


def _number(name: str, value: object, unit: str) -> float:
    """``float(value)`` of a real, finite number >= 0 (refuses bools, NaN, ±inf, negatives)."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise StructureConfigError(f"{name} must be a real number ({unit}), got {value!r}")
    result = float(value)
    if not math.isfinite(result) or result < 0.0:
        # Document 001 eq. 24 takes K0, K1, K2 >= 0; a sign belongs to the weights a_k.
        raise StructureConfigError(f"{name} must be finite and >= 0 ({unit}), got {result!r}")
    return result


def _integrator(name: object) -> str:
    if not isinstance(name, str) or name not in INTEGRATORS:
        raise StructureConfigError(f"integrator must be one of {INTEGRATORS}, got {name!r}")
    return name


def _force_limit(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not float(value) > 0.0:
        raise StructureConfigError(f"force_limit must be > 0 (N; inf: no limit), got {value!r}")
    return float(value)


def check_settings(
    *,
    mu: float,
    k0: float,
    k1: float,
    k2: float,
    integrator: str,
    force_limit: float,
) -> None:
    """Check the law's settings without building one.

    Parameters
    ----------
    mu : float
        Overall gain μ (1), finite and >= 0.
    k0, k1, k2 : float
        Position (N/m), velocity (N·s/m) and integral (N/(m·s)) gains, finite and >= 0.
    integrator : str
        One of :data:`INTEGRATORS`.
    force_limit : float
        Largest |u| (N), > 0; inf means no limit.

    Raises
    ------
    StructureConfigError
        Naming the first invalid setting, its rule and the value.
    """
    _number("mu", mu, "1")
    _number("k0", k0, "N/m")
    _number("k1", k1, "N·s/m")
    _number("k2", k2, "N/(m·s)")
    _integrator(integrator)
    _force_limit(force_limit)


class _State:
    """One channel's state: its PI form, its latest stamp (ns) and contribution c_k (N)."""

    __slots__ = ("contribution", "law", "stamp_ns")

    def __init__(self, law: PILaw) -> None:
        self.law = law
        self.stamp_ns: int | None = None
        self.contribution = 0.0


class StructureLaw:
    """u = −μ·Σ_k a_k·(PI_k + K1·ẋ_{s_k}), updated per channel sample (module docstring).

    Parameters
    ----------
    channels : sequence of Channel
        The sensor channels, k = 1..N in this order; at least one.
    mu : float
        Overall gain μ (1), finite and >= 0.
    k0 : float, optional
        Position gain K0 (N/m), finite and >= 0; default 0.
    k1 : float, optional
        Velocity gain K1 (N·s/m), finite and >= 0; default 0.
    k2 : float, optional
        Integral gain K2 (N/(m·s)), finite and >= 0; default 0.
    integrator : str, optional
        The PI form, one of :data:`INTEGRATORS`; default :data:`DEFAULT_INTEGRATOR`.
    force_limit : float, optional
        Largest |u| (N), > 0; default inf (no limit).

    Raises
    ------
    StructureConfigError
        If a setting is invalid, or there are no channels.
    """

    def __init__(
        self,
        channels: Sequence[Channel],
        *,
        mu: float,
        k0: float = 0.0,
        k1: float = 0.0,
        k2: float = 0.0,
        integrator: str = DEFAULT_INTEGRATOR,
        force_limit: float = _INF,
    ) -> None:
        check_settings(mu=mu, k0=k0, k1=k1, k2=k2, integrator=integrator, force_limit=force_limit)
        chans = tuple(channels)
        if not chans:
            raise StructureConfigError("the law needs at least one channel")
        for c in chans:
            if not isinstance(c, Channel):
                raise StructureConfigError(f"channels must be Channel objects, got {c!r}")
        self._channels = chans
        self._mu, self._k0, self._k1, self._k2 = float(mu), float(k0), float(k1), float(k2)
        self._force_limit = float(force_limit)
        self._states = [_State(PILaw(self._k0, self._k2, integrator=integrator)) for _ in chans]
        self._saturated = False

    def __repr__(self) -> str:
        return (
            f"StructureLaw({list(self._channels)!r}, mu={self._mu!r}, k0={self._k0!r}, "
            f"k1={self._k1!r}, k2={self._k2!r}, integrator={self.integrator!r}, "
            f"force_limit={self._force_limit!r})"
        )

    # -- settings -----------------------------------------------------------------------------

    @property
    def channels(self) -> tuple[Channel, ...]:
        """The channels, k = 1..N."""
        return self._channels

    @property
    def mu(self) -> float:
        """Overall gain μ (1)."""
        return self._mu

    @property
    def k0(self) -> float:
        """Position gain K0 (N/m)."""
        return self._k0

    @property
    def k1(self) -> float:
        """Velocity gain K1 (N·s/m)."""
        return self._k1

    @property
    def k2(self) -> float:
        """Integral gain K2 (N/(m·s))."""
        return self._k2

    @property
    def integrator(self) -> str:
        """The PI form in use, one of :data:`INTEGRATORS`."""
        return self._states[0].law.integrator

    @property
    def force_limit(self) -> float:
        """Largest |u| (N); inf when unlimited."""
        return self._force_limit

    def set_mu(self, mu: float) -> None:
        """Set μ (1, finite and >= 0); it applies from the next output.

        Raises
        ------
        StructureConfigError
            If μ is invalid; then nothing changes.
        """
        self._mu = _number("mu", mu, "1")

    def set_gains(
        self, k0: float | None = None, k1: float | None = None, k2: float | None = None
    ) -> None:
        """Change K0 (N/m), K1 (N·s/m), K2 (N/(m·s)); None keeps one.

        Each channel uses the new gains from its next sample on (its latest contribution stays
        as computed); the integral states are kept, as in :meth:`PILaw.set_gains`.

        Raises
        ------
        StructureConfigError
            If a gain is not finite and >= 0; then none is changed.
        """
        new0 = self._k0 if k0 is None else _number("k0", k0, "N/m")
        new1 = self._k1 if k1 is None else _number("k1", k1, "N·s/m")
        new2 = self._k2 if k2 is None else _number("k2", k2, "N/(m·s)")
        for s in self._states:
            s.law.set_gains(kp=new0, ki=new2)
        self._k0, self._k1, self._k2 = new0, new1, new2

    def set_integrator(self, name: str) -> None:
        """Change every channel's PI form; each uses it from its next sample on.

        Raises
        ------
        StructureConfigError
            If the name is not one of :data:`INTEGRATORS`; then nothing changes.
        """
        _integrator(name)
        for s in self._states:
            s.law.set_integrator(name)

    def set_force_limit(self, force_limit: float) -> None:
        """Set the limit of |u| (N, > 0; inf: none); it applies from the next output.

        Raises
        ------
        StructureConfigError
            If the limit is NaN, not a number or not > 0; then nothing changes.
        """
        self._force_limit = _force_limit(force_limit)

    def reset(self) -> None:
        """Forget every channel: integrals 0, no channel heard, the next output as the first."""
        for s in self._states:
            s.law.reset()
            s.stamp_ns = None
            s.contribution = 0.0
        self._saturated = False

    # -- state --------------------------------------------------------------------------------

    @property
    def saturated(self) -> bool:
        """Whether the last output was at ±force_limit; False before any output."""
        return self._saturated

    def integral(self, channel: int) -> float:
        """Channel ``channel``'s (1-based) integral state I ≈ K2·∫x (N), as in PI_k = K0·x + I."""
        return self._state(channel).law.integral

    def contribution(self, channel: int) -> float:
        """Channel ``channel``'s (1-based) latest c_k = a_k·(PI_k + K1·ẋ) (N); 0 before heard."""
        return self._state(channel).contribution

    def last_stamp_ns(self, channel: int) -> int | None:
        """Channel ``channel``'s (1-based) latest accepted stamp (ns); None before heard."""
        return self._state(channel).stamp_ns

    def _state(self, channel: int) -> _State:
        n = len(self._states)
        if isinstance(channel, bool) or not isinstance(channel, Integral) or not 1 <= channel <= n:
            raise IndexError(f"channel must be an integer in 1..{n}, got {channel!r}")
        return self._states[channel - 1]

    # -- the law ------------------------------------------------------------------------------

    def on_sample(self, channel: int, stamp_ns: int, position: float, velocity: float) -> Command:
        """Take one sample of channel ``channel`` and return the new output.

        Parameters
        ----------
        channel : int
            The channel k, 1-based (the k of ``controller/channel_<k>``).
        stamp_ns : int
            The sampling instant t_i of the measurement (ns), after the channel's previous one.
        position : float
            x_{s_k}(t_i), the storey's displacement relative to the base (m), finite.
        velocity : float
            ẋ_{s_k}(t_i) (m/s), finite.

        Returns
        -------
        Command
            The force u (N, within ±force_limit) and its stamp (ns): the oldest latest stamp
            among the channels heard.

        Raises
        ------
        IndexError
            If ``channel`` is not in 1..N.
        StampOrderError
            If ``stamp_ns`` is not after the channel's previous accepted stamp.
        InvalidSampleError
            If the stamp is not an integer, or the position or velocity is not finite.
            The law is unchanged after either error.
        """
        state = self._state(channel)
        # Chained comparisons are False for NaN, so these refuse NaN and ±inf.
        if not -_INF < position < _INF:
            raise InvalidSampleError(f"position must be finite (m), got {position!r}")
        if not -_INF < velocity < _INF:
            raise InvalidSampleError(f"velocity must be finite (m/s), got {velocity!r}")
        if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, Integral):
            raise InvalidSampleError(f"stamp_ns must be an integer (ns), got {stamp_ns!r}")
        previous = state.stamp_ns
        if previous is not None and stamp_ns <= previous:
            raise StampOrderError(
                f"channel {channel}: stamp {stamp_ns} ns is not after the previous one, "
                f"{previous} ns"
            )
        h = 0.0 if previous is None else (stamp_ns - previous) * 1e-9
        index = channel - 1
        weight = self._channels[index].weight
        mu, limit = self._mu, self._force_limit
        law = state.law

        # The full step on a copy: gives the increment ΔI the form would add (and, when nothing
        # is cut, the updated law itself).
        trial = copy.copy(law)
        pi_full = trial.update(position, h)
        delta = trial.integral - law.integral
        damping = self._k1 * velocity
        others = 0.0
        for j, s in enumerate(self._states):
            if j != index:
                others += s.contribution
        # u without this step's increment, and the increment's effect on u.
        u0 = -mu * (others + weight * (pi_full - delta + damping))
        g = -mu * weight * delta
        theta = 1.0
        if g > 0.0 and u0 + g > limit:
            theta = max(0.0, min(1.0, (limit - u0) / g))
        elif g < 0.0 and u0 + g < -limit:
            theta = max(0.0, min(1.0, (-limit - u0) / g))

        if theta == 1.0:
            state.law = trial
            pi = pi_full
        else:
            law.set_gains(ki=self._k2 * theta)
            try:
                pi = law.update(position, h)
            finally:
                law.set_gains(ki=self._k2)
        contribution = weight * (pi + damping)
        state.contribution = contribution
        state.stamp_ns = int(stamp_ns)

        total = 0.0
        for j, s in enumerate(self._states):
            total += contribution if j == index else s.contribution
        u = -mu * total
        if theta < 1.0:
            u = limit if g > 0.0 else -limit
        if u >= limit:
            u, self._saturated = limit, True
        elif u <= -limit:
            u, self._saturated = -limit, True
        else:
            self._saturated = False
        stamp = min(s.stamp_ns for s in self._states if s.stamp_ns is not None)
        return Command(u, stamp)
