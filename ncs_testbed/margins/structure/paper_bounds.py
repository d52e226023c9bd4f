"""Document 001's closed forms: small-gain tests, gain bounds and delay limits (pure).

These are the paper's own conditions, kept beside the exact margins of
:mod:`ncs_testbed.margins.structure.gain_margin` so that the two can be compared. Each function
states the Result it evaluates and refuses (:class:`NotApplicableError`, naming the hypothesis)
a layout outside that Result's hypotheses.

Small gain (μ → 0+):

- eq. 22 (Result 4.1; necessary and sufficient on an undamped frame, Result 4.2): every open-loop
  pole moves left, from the rates ds/dμ of eq. 20 (:func:`poles_move_left`);
- eq. 26 (undamped) and eq. 60 (Result 5.12, damped), −2·Re ds/dμ per mode
  (:func:`small_gain_terms`, :func:`damped_small_gain_terms`);
- eq. 27 (Result 5.1a), one collocated sensor (:func:`collocated_small_gain_terms`);
- the delay below which a collocated loop's poles all move left: Results 5.1(b)–(e) on an
  undamped frame, 5.14(a)–(d) (eqs. 65, 67, 68, 69) on a damped one
  (:func:`collocated_delay_limit`);
- non-collocated control without delay: Result 5.6 (diagonal M) and the necessary condition of
  Result 5.8 (eq. 56) (:func:`undelayed_non_collocated`).

Gain bounds:

- eq. 33 with eqs. 41–42 (Result 5.3), collocated velocity feedback
  (:func:`collocated_velocity_bound`);
- eq. 59 (Result 5.11), one sensor with velocity feedback (:func:`non_collocated_velocity_bound`);
- eq. 32 (Result 5.2, Remarks 5.3 and 5.4), collocated PID without delay
  (:func:`pid_bound_without_delay`);
- eq. 73 (Result 5.15), the first-order bound of a lightly damped frame without delay
  (:func:`approximate_bound`);
- :func:`paper_bound`, which picks the closed form that applies to a layout.

The modal entries t^{(M)}_{i,r} of the paper are the mass-normalised mode shapes φ_r(i)
(:attr:`shear_frame_sim.model.Modes.shapes`), which absorb the weights b = a/(m_s·m_j)^{1/2}
of eq. 21. The paper's ξ_r is the decay rate ζ_r·λ_r (1/s) and (λ_r² − ξ_r²)^{1/2} the damped
frequency ω_r (rad/s). The paper takes K0, K1, K2 ≥ 0 (eq. 24); its sign conditions are stated
here on the products a·K and a·(K1 − K2/λ_r²), which is what they mean for any sign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.structure.characteristic import characteristic
from ncs_testbed.margins.structure.gain_margin import small_gain_rates
from ncs_testbed.margins.structure.layout import Sensor, StructureLayout
from shear_frame_sim.model import ShearFrame

__all__ = [
    "CollocatedBound",
    "DelayLimit",
    "NonCollocatedBound",
    "NotApplicableError",
    "PaperBound",
    "approximate_bound",
    "collocated_delay_limit",
    "collocated_small_gain_terms",
    "collocated_velocity_bound",
    "damped_small_gain_terms",
    "non_collocated_velocity_bound",
    "paper_bound",
    "pid_bound_without_delay",
    "poles_move_left",
    "small_gain_stable",
    "small_gain_terms",
    "undelayed_non_collocated",
]

# A first-order term smaller than this, relative to the size of the products it sums, is a zero
# of rounding (a mode the loop cannot reach, or a pole that moves along the axis).
_ZERO = 1e-12


class NotApplicableError(ValueError):
    """A layout outside the hypotheses of the Result asked for (the message names which)."""


@dataclass(frozen=True)
class PaperBound:
    """What one of document 001's closed forms says about a loop's gain margin.

    Attributes
    ----------
    mu : float
        The loop is stable for 0 < μ < ``mu``: 0 when it is unstable for every small μ > 0,
        ``inf`` when it is stable for every μ > 0.
    eta : float
        Frequency (rad/s) of the root on the imaginary axis at ``mu``; for ``mu`` = 0 the
        frequency of the pole that moves right (or stays on the axis); NaN when there is none.
    label : str
        The Result and equation, e.g. ``"Result 5.3, eq. 33"``.
    why : str
        Why that closed form applies to the layout.
    kind : str
        ``"exact"`` where the paper proves the closed form is the gain margin of such a layout,
        ``"approximate"`` where it only estimates it (first order in μ, or the undamped frame's
        value used for a lightly damped one).
    """

    mu: float
    eta: float
    label: str
    why: str
    kind: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields (``inf``/NaN become None)."""
        return finite_or_none(
            {
                "mu": self.mu,
                "eta": self.eta,
                "label": self.label,
                "why": self.why,
                "kind": self.kind,
            }
        )


def _require_undamped(layout: StructureLayout, what: str) -> None:
    if any(z != 0 for z in layout.frame.damping_ratios):
        raise NotApplicableError(f"{what} holds for an undamped frame (document 001 §5.1)")


def _single_sensor(layout: StructureLayout, what: str, *, collocated: bool | None) -> Sensor:
    """The one sensor of ``layout`` (raises unless there is one, collocated as asked)."""
    if len(layout.sensors) != 1:
        raise NotApplicableError(f"{what} needs exactly one sensor, got {len(layout.sensors)}")
    sensor = layout.sensors[0]
    if collocated is True and sensor.storey != layout.actuator:
        raise NotApplicableError(f"{what} needs the sensor collocated with the actuator")
    if collocated is False and sensor.storey == layout.actuator:
        raise NotApplicableError(f"{what} needs the sensor away from the actuator")
    return sensor


def _is_single_collocated(layout: StructureLayout) -> bool:
    return len(layout.sensors) == 1 and layout.sensors[0].storey == layout.actuator


def _modal_sums(layout: StructureLayout, xi: np.ndarray, omega: np.ndarray) -> tuple:
    """C_r, S_r = Σ_k a_k e^{ξ_r T_k} (cos, sin)(ω_r T_k) t_{s_k,r} t_{j,r}, and Σ_k |a_k t t|."""
    phi = layout.frame.modes.shapes
    j = layout.actuator - 1
    c = np.zeros_like(omega)
    s = np.zeros_like(omega)
    size = np.zeros_like(omega)
    for sensor in layout.sensors:
        w = sensor.weight * phi[sensor.storey - 1, :] * phi[j, :]
        grow = np.exp(xi * sensor.delay)
        c += w * grow * np.cos(omega * sensor.delay)
        s += w * grow * np.sin(omega * sensor.delay)
        size += np.abs(w) * grow
    return c, s, size


# --- small gain ----------------------------------------------------------------------------


def small_gain_terms(layout: StructureLayout) -> np.ndarray:
    """The left-hand side of document 001 eq. 26, one value per mode r (lowest first).

    −(K0/λ_r)·Σ_k a_k sin(λ_r T_k) t_{s_k,r} t_{j,r} + (K1 − K2/λ_r²)·Σ_k a_k cos(λ_r T_k)
    t_{s_k,r} t_{j,r}: its sign is the sign of −Re ds/dμ at μ → 0+ for the pole i·λ_r
    (eqs. 20–25), so a positive term moves that pole into the left half plane.

    Raises
    ------
    NotApplicableError
        For a damped frame (the test is stated for C = 0; eq. 60 is its damped form).
    """
    _require_undamped(layout, "the small-gain test of eq. 26")
    modes = layout.frame.modes
    lam = modes.frequencies
    phi = modes.shapes
    j = layout.actuator - 1
    pid = layout.pid
    sin_sum = np.zeros_like(lam)
    cos_sum = np.zeros_like(lam)
    for s in layout.sensors:
        w = s.weight * phi[s.storey - 1, :] * phi[j, :]
        sin_sum += w * np.sin(lam * s.delay)
        cos_sum += w * np.cos(lam * s.delay)
    return -(pid.K0 / lam) * sin_sum + (pid.K1 - pid.K2 / lam**2) * cos_sum


def small_gain_stable(layout: StructureLayout) -> bool:
    """Whether the undamped loop is stable for vanishingly small μ (Result 4.2 with eq. 26).

    A zero term (a mode the actuator or the sensors cannot reach, Remarks 4.1 and 4.2) leaves
    that pole on the imaginary axis: not asymptotically stable, so the answer is False.
    """
    return bool(np.all(small_gain_terms(layout) > 0))


def damped_small_gain_terms(layout: StructureLayout) -> np.ndarray:
    """The left-hand side of document 001 eq. 60 (Result 5.12), one value per mode r.

    [K1 − K2/λ_r²]·C_r − (1/ω_r)·[K0 − (K1 + K2/λ_r²)·ξ_r]·S_r, with
    C_r, S_r = Σ_k a_k e^{ξ_r T_k} (cos, sin)(ω_r T_k) t_{s_k,r} t_{j,r} and
    ω_r = (λ_r² − ξ_r²)^{1/2}. It is −2·Re ds/dμ at μ → 0+ for the pole
    γ_r = −ξ_r + iω_r (eq. 61), so a positive term moves that pole left; at ξ = 0 it is eq. 26.

    The printed eq. 60 has a plus sign before its sine term. Eq. 61, from which it is derived,
    eqs. 64 and 70, which are derived from it, and eq. 26, to which it must reduce, all have the
    minus sign, and so has the exact rate −Q(γ)/P0'(γ) (tests); the minus sign is used.
    Valid for any frame, damped or not.
    """
    md = layout.frame.modes
    lam = md.frequencies
    xi = md.decay_rates
    omega = np.sqrt(lam**2 - xi**2)
    pid = layout.pid
    c, s, _ = _modal_sums(layout, xi, omega)
    b = pid.K1 - pid.K2 / lam**2
    a = pid.K0 - (pid.K1 + pid.K2 / lam**2) * xi
    return b * c - (a / omega) * s


def poles_move_left(layout: StructureLayout) -> bool:
    """Document 001 eq. 22 (Result 4.1): Re ds/dμ < 0 at μ → 0+ for every open-loop pole.

    The rates are those of eq. 20 (any mass matrix, any number of delays; eq. 21 is the same
    for a diagonal M), from :func:`~ncs_testbed.margins.structure.gain_margin.small_gain_rates`.
    With integral action the controller's own pole at s = 0 is included (the paper's
    r = 1 … n leave it out). On an undamped frame this is necessary and sufficient for
    stability at small μ (Result 4.2). On a damped frame every pole is already in the left half
    plane at μ = 0, so the loop is stable for small enough μ whatever the directions; the
    condition then says that every pole starts towards the left.
    """
    _, rates = small_gain_rates(characteristic(layout))
    return bool(np.all(rates.real < -_ZERO * np.abs(rates)))


def collocated_small_gain_terms(layout: StructureLayout) -> np.ndarray:
    """The left-hand side of document 001 eq. 27 (Result 5.1a), one value per mode r.

    a_j·{−(K0/λ_r)·sin(λ_r T_j) + (K1 − K2/λ_r²)·cos(λ_r T_j)}: for one sensor collocated with
    the actuator on an undamped frame, the loop is stable for small μ if and only if every term
    is positive (eq. 26 divided by the positive t_{j,r}²).

    Raises
    ------
    NotApplicableError
        For a damped frame, or unless there is exactly one sensor, at the actuator's storey.
    """
    _require_undamped(layout, "eq. 27 (Result 5.1a)")
    sensor = _single_sensor(layout, "eq. 27 (Result 5.1a)", collocated=True)
    lam = layout.frame.modes.frequencies
    pid = layout.pid
    t = sensor.delay
    return sensor.weight * (
        -(pid.K0 / lam) * np.sin(lam * t) + (pid.K1 - pid.K2 / lam**2) * np.cos(lam * t)
    )


@dataclass(frozen=True)
class DelayLimit:
    """Below ``delay`` every modal pole of a collocated loop moves left as μ rises from 0.

    Attributes
    ----------
    delay : float
        The limit (s): for T_j in [0, ``delay``) (in (0, ``delay``) when ``includes_zero`` is
        False) the pole of every mode has Re ds/dμ < 0 at μ → 0+. On an undamped frame, and
        without integral action, that is stability for small μ (Result 4.2). It is the
        smallest of ``per_mode``: just above it that mode's pole starts to the right.
    label : str
        The Result and equation.
    per_mode : tuple of float
        Each mode's own limit (s), lowest mode first.
    includes_zero : bool
        Whether T_j = 0 is inside the range (not for proportional feedback, eq. 69: without
        delay its poles move along the imaginary axis, Remark 5.1b).
    """

    delay: float
    label: str
    per_mode: tuple[float, ...]
    includes_zero: bool = True

    def covers(self, delay: float) -> bool:
        """Whether every modal pole moves left at the delay ``delay`` (s)."""
        return (delay > 0.0 or (self.includes_zero and delay == 0.0)) and delay < self.delay


def collocated_delay_limit(layout: StructureLayout) -> DelayLimit:
    """The delay below which a collocated loop's poles all move left (document 001 §5).

    One sensor at the actuator's storey. The direction of pole r at μ → 0+ is the sign of
    a_j·(K1 − K2/λ_r²)·cos(ω_r T_j + φ_r) (eq. 62), φ_r = atan{[K0 − (K1 + K2/λ_r²) ξ_r] /
    [(K1 − K2/λ_r²) ω_r]} (eq. 63), so with a_j·(K1 − K2/λ_r²) > 0 for every r the poles all
    move left while T_j < min_r (π/2 − φ_r)/ω_r (eq. 68, Result 5.14c). Its special cases:

    - velocity feedback (K0 = K2 = 0, a_j K1 > 0): φ_r = −atan(ξ_r/ω_r), eq. 65 (Result 5.14a);
      undamped, T_j < π/(2 λ_max) (Result 5.1b);
    - integral feedback (K0 = K1 = 0, a_j K2 < 0): φ_r = +atan(ξ_r/ω_r), eq. 67 (Result
      5.14b); undamped, T_j < π/(2 λ_max) (Result 5.1c);
    - K0 = 0 on an undamped frame: φ_r = 0, T_j < π/(2 λ_max) (Result 5.1d);
    - proportional feedback (K1 = K2 = 0, a_j K0 < 0): the direction is the sign of
      a_j K0 sin(ω_r T_j), so 0 < T_j < min_r π/ω_r, eq. 69 (Result 5.14d; undamped,
      π/λ_max, Result 5.1e).

    Only the modes' poles are covered, as in the paper. With integral action the controller's
    own pole at s = 0 moves with ds/dμ = −a_j K2 [K̃⁻¹]_jj (eq. 20 there), to the right when
    a_j K2 < 0: so the integral feedback of Result 5.1(c) and Result 5.14(b), which needs
    a_j < 0, has its modes moving left but is unstable for every small μ
    (:func:`poles_move_left` includes that pole).

    Raises
    ------
    NotApplicableError
        Unless there is one collocated sensor and the sign condition of the case holds.
    """
    sensor = _single_sensor(layout, "a collocated delay limit", collocated=True)
    md = layout.frame.modes
    lam = md.frequencies
    xi = md.decay_rates
    omega = np.sqrt(lam**2 - xi**2)
    pid = layout.pid
    a = sensor.weight
    undamped = not np.any(xi)
    if pid.K1 == 0 and pid.K2 == 0:
        if not a * pid.K0 < 0:
            raise NotApplicableError("eq. 69 (Result 5.14d) needs a_j·K0 < 0")
        per = math.pi / omega
        label = "Result 5.1(e)" if undamped else "Result 5.14(d), eq. 69"
        return DelayLimit(float(per.min()), label, tuple(per.tolist()), includes_zero=False)
    b = pid.K1 - pid.K2 / lam**2
    if not np.all(a * b > 0):
        raise NotApplicableError(
            "eq. 68 (Result 5.14c) needs a_j·(K1 − K2/λ_r²) > 0 for every mode: "
            "K1 > K2/λ_min² with a_j > 0, or K1 < K2/λ_max² with a_j < 0"
        )
    phase = np.arctan((pid.K0 - (pid.K1 + pid.K2 / lam**2) * xi) / (b * omega))  # eq. 63
    per = (math.pi / 2 - phase) / omega  # eq. 68
    if pid.K0 == 0 and pid.K2 == 0:
        label = "Result 5.1(b)" if undamped else "Result 5.14(a), eq. 65"
    elif pid.K0 == 0 and pid.K1 == 0:
        label = "Result 5.1(c)" if undamped else "Result 5.14(b), eq. 67"
    elif pid.K0 == 0 and undamped:
        label = "Result 5.1(d)"
    else:
        label = "Result 5.14(c), eq. 68"
    return DelayLimit(float(per.min()), label, tuple(per.tolist()))


def undelayed_non_collocated(layout: StructureLayout) -> PaperBound | None:
    """Results 5.6 and 5.8: non-collocated PID control without delay on an undamped frame.

    With every T_k = 0 the terms of eq. 26 are (K1 − K2/λ_r²)·c_r, c_r = Σ_k a_k t_{s_k,r}
    t_{j,r}. When K1 − K2/λ_r² has one sign for every r (K1 > K2/λ_min² or K1 < K2/λ_max²),
    small-gain stability needs every c_r of that sign, hence (Result 5.7, eq. 45) their sum,
    Σ_k a_k m⁻¹_{s_k,j} (eq. 56), of that sign too: Result 5.8's necessary condition. With a
    diagonal M and no sensor at the actuator that sum is 0 (Remark 5.7), so the loop is
    unstable for every small μ (Result 5.6).

    Returns
    -------
    PaperBound or None
        μ = 0 (exact) when the necessary condition fails; None when it holds, which decides
        nothing.

    Raises
    ------
    NotApplicableError
        When a hypothesis does not hold (the message names it).
    """
    what = "Results 5.6 and 5.8"
    _require_undamped(layout, what)
    if layout.collocated:
        raise NotApplicableError(f"{what} need every sensor away from the actuator")
    if any(s.delay != 0 for s in layout.sensors):
        raise NotApplicableError(f"{what} need every delay 0")
    lam = layout.frame.modes.frequencies
    pid = layout.pid
    b = pid.K1 - pid.K2 / lam**2
    if not (np.all(b > 0) or np.all(b < 0)):
        raise NotApplicableError(f"{what} need K1 > K2/λ_min² or K1 < K2/λ_max²")
    minv = np.linalg.inv(layout.frame.mass_matrix)
    j = layout.actuator - 1
    total = sum(s.weight * minv[s.storey - 1, j] for s in layout.sensors)  # eq. 56
    size = sum(abs(s.weight) for s in layout.sensors) * float(np.abs(minv).max())
    if np.sign(b[0]) * total > _ZERO * size:
        return None
    terms = small_gain_terms(layout)
    worst = int(np.flatnonzero(terms <= 0)[0]) if np.any(terms <= 0) else 0
    diagonal = np.count_nonzero(minv - np.diag(np.diag(minv))) == 0
    label = "Result 5.6" if diagonal else "Result 5.8, eq. 56"
    why = (
        f"no delay, no sensor at the actuator, Σ_k a_k m⁻¹(s_k, j) = {total:.3g} "
        f"{'≤' if b[0] > 0 else '≥'} 0: the pole of mode {worst + 1} moves right"
    )
    return PaperBound(0.0, float(lam[worst]), label, why, "exact")


# --- gain bounds ---------------------------------------------------------------------------


@dataclass(frozen=True)
class CollocatedBound:
    """Result 5.3: the velocity-feedback loop is stable for μ below ``mu``.

    Attributes
    ----------
    mu : float
        The bound of eq. 33 (the lowest of eq. 42's, at m = 0).
    eta : float
        The crossing frequency η_0 = π/(2T_j) of eq. 41, rad/s.
    bounds : tuple of (float, float)
        (η_m, bound of eq. 42) for m = 0, 1, … (increasing, eq. 43).
    """

    mu: float
    eta: float
    bounds: tuple[tuple[float, float], ...]


def collocated_velocity_bound(layout: StructureLayout, orders: int = 4) -> CollocatedBound:
    """The gain bound of document 001 eq. 33 (Result 5.3) and eq. 42 for m < ``orders``.

    Parameters
    ----------
    layout : StructureLayout
        One sensor at the actuator's storey, velocity feedback only (K0 = K2 = 0), on an
        undamped frame, with 0 < T_j < π/(2·λ_max).
    orders : int
        How many of eq. 42's bounds to list.

    Raises
    ------
    NotApplicableError
        When a condition of Result 5.3 does not hold (the message names it).
    """
    _require_undamped(layout, "Result 5.3 (eq. 33)")
    if len(layout.sensors) != 1 or layout.sensors[0].storey != layout.actuator:
        raise NotApplicableError(
            "eq. 33 needs one sensor, collocated with the actuator (Result 5.3)"
        )
    pid = layout.pid
    if pid.K0 != 0 or pid.K2 != 0 or pid.K1 <= 0:
        raise NotApplicableError("eq. 33 is for velocity feedback: K0 = K2 = 0 and K1 > 0")
    sensor = layout.sensors[0]
    if sensor.weight <= 0:
        raise NotApplicableError("eq. 33 needs a_j > 0 (Result 5.1b)")
    lam = layout.frame.modes.frequencies
    delay = sensor.delay
    if not 0 < delay < math.pi / (2 * lam.max()):
        raise NotApplicableError(
            f"eq. 33 needs 0 < T_j < π/(2·λ_max) = {math.pi / (2 * lam.max()):.6g} s, "
            f"got {delay:g} s"
        )
    t_j = layout.frame.modes.shapes[layout.actuator - 1, :]
    bounds = []
    for m in range(orders):
        eta = (4 * m + 1) * math.pi / (2 * delay)  # eq. 41
        denom = sensor.weight * pid.K1 * eta * float(np.sum(t_j**2 / (eta**2 - lam**2)))
        bounds.append((eta, 1.0 / denom))  # eq. 42
    return CollocatedBound(mu=bounds[0][1], eta=bounds[0][0], bounds=tuple(bounds))


@dataclass(frozen=True)
class NonCollocatedBound:
    """Result 5.11: the one-sensor velocity-feedback loop is stable for μ below ``mu`` = G.

    Attributes
    ----------
    mu : float
        G, the smallest positive B_l of eq. 59 (``inf`` if there is none).
    eta : float
        Its frequency η_l = (2l + 1)π/(2 T_{s_1}), rad/s (NaN if none).
    bounds : tuple of (float, float)
        Every (η_l, B_l) with B_l > 0 and η_l below the bound on the modulus of a root on the
        axis at gain G (:meth:`Characteristic.rhp_bound`), by increasing l: the gains at which
        a root is at ±iη_l.
    """

    mu: float
    eta: float
    bounds: tuple[tuple[float, float], ...]


def non_collocated_velocity_bound(layout: StructureLayout) -> NonCollocatedBound:
    """The gain bound G of document 001 eq. 59 (Result 5.11).

    One sensor s_1 with velocity feedback (K0 = K2 = 0) and delay T > 0 on an undamped frame.
    On s = iη the open loop is L = a K1 η sin(ηT) G_{s_1 j}(η) + i·a K1 η cos(ηT) G_{s_1 j}(η),
    G_{s_1 j} = Σ_i t_{s_1,i} t_{j,i}/(λ_i² − η²) real, so a root can be on the axis only where
    cos(ηT) = 0, at η_l = (2l + 1)π/(2T), and there at μ = B_l = −1/L(iη_l) (eq. 59). G, the
    smallest positive B_l, is then the gain margin of a loop that is stable for small μ (the
    paper states it for the layouts of Result 5.10, but the argument holds for any one sensor,
    and with s_1 = j it gives eq. 42). B_l is evaluated for l = 0, 1, … until η_l passes the
    modulus bound R(G) of a root on the axis at a gain ≤ G, beyond which no B_l ≤ G can lie.

    Raises
    ------
    NotApplicableError
        When a hypothesis does not hold, or the loop is unstable for small μ (eq. 26).
    """
    what = "Result 5.11 (eq. 59)"
    _require_undamped(layout, what)
    sensor = _single_sensor(layout, what, collocated=None)
    pid = layout.pid
    if pid.K0 != 0 or pid.K2 != 0:
        raise NotApplicableError(f"{what} is for velocity feedback: K0 = K2 = 0")
    if not sensor.delay > 0:
        raise NotApplicableError(f"{what} needs a delay T > 0")
    if not small_gain_stable(layout):
        raise NotApplicableError(f"{what} presumes the loop stable for small μ (eq. 26 fails)")
    md = layout.frame.modes
    lam = md.frequencies
    t = md.shapes[sensor.storey - 1, :] * md.shapes[layout.actuator - 1, :]
    char = characteristic(layout)
    delay = sensor.delay
    bounds: list[tuple[float, float]] = []
    best, reach = math.inf, math.inf
    for ell in range(1_000_000):
        eta = (2 * ell + 1) * math.pi / (2 * delay)
        if eta >= reach:
            break
        denom = sensor.weight * pid.K1 * eta * math.sin(eta * delay) * np.sum(t / (lam**2 - eta**2))
        if denom < 0:
            b_l = -1.0 / float(denom)  # eq. 59
            bounds.append((eta, b_l))
            if b_l < best:
                best, reach = b_l, char.rhp_bound(b_l)
    eta_best = min(bounds, key=lambda p: p[1])[0] if bounds else math.nan
    return NonCollocatedBound(best, eta_best, tuple(bounds))


def pid_bound_without_delay(layout: StructureLayout) -> PaperBound:
    """The gain bound of document 001 eq. 32 (Result 5.2, Remarks 5.3 and 5.4).

    One collocated sensor, no delay, an undamped frame, a loop stable for small μ (eq. 27 at
    T = 0: a_j(K1 − K2/λ_r²) > 0 for every r, and, which the paper leaves implicit, a_j K2 ≥ 0
    so that the integrator's pole at s = 0 moves left). Then det Â and det Â2 are real on the axis
    (Â(s) = M s² + K̃, Â2 without row and column j), and a root at iη needs
    μ det Â2(−η²)(K1 η − K2/η) = 0 (eq. 31), i.e. η² = K2/K1, and there
    μ = −det Â(−K2/K1) / (a_j K0 det Â2(−K2/K1)) (eq. 32). When that is not positive, when
    K0 = 0 (Remark 5.3) or when K1 = 0 (no finite η solves eq. 31), no root reaches the axis
    and the loop is stable for every μ > 0. With K2 = 0 the crossing is at η = 0, a real root
    through the origin.

    Raises
    ------
    NotApplicableError
        When a hypothesis does not hold (pure proportional feedback included: its poles move
        along the axis, Remark 5.1b).
    """
    what = "eq. 32 (Result 5.2)"
    _require_undamped(layout, what)
    sensor = _single_sensor(layout, what, collocated=True)
    if sensor.delay != 0:
        raise NotApplicableError(f"{what} needs no delay (T_j = 0)")
    pid = layout.pid
    if pid.K1 == 0 and pid.K2 == 0:
        raise NotApplicableError(
            f"{what}: proportional feedback without delay leaves the poles on the axis "
            "(Remark 5.1b)"
        )
    terms = collocated_small_gain_terms(layout)
    if not np.all(terms > 0):
        bad = int(np.argmin(terms)) + 1
        raise NotApplicableError(
            f"{what} needs the loop stable for μ → 0+ (eq. 27 fails, mode {bad})"
        )
    a = sensor.weight
    if pid.K2 != 0 and a * pid.K2 < 0:
        # eq. 20 at the controller's own pole: ds/dμ = −a K2 [K̃⁻¹]_jj, positive here.
        raise NotApplicableError(
            f"{what} needs the loop stable for μ → 0+: with a_j·K2 < 0 the integrator's pole "
            "at s = 0 moves right"
        )
    why = "one collocated sensor, no delay, undamped frame, stable for μ → 0+ (eq. 27)"
    if pid.K0 == 0:
        return PaperBound(math.inf, math.nan, "Remark 5.3", why + "; K0 = 0", "exact")
    if pid.K1 == 0 or pid.K2 / pid.K1 < 0:
        return PaperBound(
            math.inf, math.nan, "Result 5.2, eq. 31", why + "; no real η solves eq. 31", "exact"
        )
    eta2 = pid.K2 / pid.K1
    fr = layout.frame
    a_hat = fr.stiffness_matrix - eta2 * fr.mass_matrix
    keep = [i for i in range(fr.n) if i != layout.actuator - 1]
    det_a = float(np.linalg.det(a_hat))
    det_a2 = float(np.linalg.det(a_hat[np.ix_(keep, keep)])) if keep else 1.0
    if det_a2 == 0:
        return PaperBound(math.inf, math.nan, "Result 5.2, eq. 31", why + "; det Â2 = 0", "exact")
    bound = -det_a / (a * pid.K0 * det_a2)  # eq. 32
    if not bound > 0:
        return PaperBound(
            math.inf, math.nan, "Remark 5.4, eq. 32", why + "; eq. 32 is not positive", "exact"
        )
    return PaperBound(bound, math.sqrt(eta2), "Remark 5.4, eq. 32", why, "exact")


def approximate_bound(layout: StructureLayout) -> PaperBound:
    """The approximate gain bound of document 001 eq. 73 (Result 5.15), without delay.

    On a lightly damped frame with every T_k = 0, a pole γ_r = −ξ_r + iω_r moves with
    Re ds/dμ = δ_r (K1 − K2/λ_r²)/2 at μ → 0+ (eq. 61), δ_r = −Σ_k a_k t_{s_k,r} t_{j,r}
    (eq. 72). Where that is positive the pole reaches the axis at about
    μ_r = 2ξ_r / (δ_r (K1 − K2/λ_r²)) (eq. 73: first order in μ); the bound is the smallest
    μ_r, at the frequency ω_r. Only the modes are considered, not the integrator's pole at
    s = 0. The paper states the estimate without delay only; with delays the first-order
    estimate is poor (Ex. 6.1 at T_4 = 0.025 s: 26.3 against the exact 12.65), so it is not
    offered there.

    Raises
    ------
    NotApplicableError
        On a frame with an undamped mode, with a delay, or when every pole moves left.
    """
    md = layout.frame.modes
    xi = md.decay_rates
    if not np.all(xi > 0):
        raise NotApplicableError("eq. 73 (Result 5.15) needs every mode damped")
    if any(sn.delay != 0 for sn in layout.sensors):
        raise NotApplicableError("eq. 73 (Result 5.15) is stated without delay: every T_k = 0")
    lam = md.frequencies
    phi = md.shapes
    j = layout.actuator - 1
    pid = layout.pid
    delta = -sum(sn.weight * phi[sn.storey - 1] * phi[j] for sn in layout.sensors)  # eq. 72
    size = sum(abs(sn.weight) * np.abs(phi[sn.storey - 1] * phi[j]) for sn in layout.sensors)
    b = pid.K1 - pid.K2 / lam**2
    rate = 0.5 * delta * b  # Re ds/dμ, eq. 61 at T = 0
    right = rate > _ZERO * (abs(pid.K1) + abs(pid.K2) / lam**2) * size
    if not np.any(right):
        raise NotApplicableError("every pole moves left at μ → 0+ (eq. 22): eq. 73 bounds none")
    mus = np.where(right, 2.0 * xi / np.where(right, delta * b, 1.0), math.inf)  # eq. 73
    r = int(np.argmin(mus))
    why = (
        f"damped frame, no delay: the pole of mode {r + 1} moves right at μ → 0+ "
        f"from Re s = −{xi[r]:.4g}/s"
    )
    omega = math.sqrt(lam[r] ** 2 - xi[r] ** 2)
    return PaperBound(float(mus[r]), omega, "Result 5.15, eq. 73", why, "approximate")


# --- the dispatcher ------------------------------------------------------------------------


def paper_bound(layout: StructureLayout, frame: ShearFrame | None = None) -> PaperBound | None:
    """The closed form of document 001 that applies to ``layout``, or None if none does.

    Parameters
    ----------
    layout : StructureLayout
        The loop (its frame, actuator, sensors with weights and delays, PID gains).
    frame : ShearFrame, optional
        Evaluate the same actuator, sensors and gains on this frame instead of the layout's.

    Returns
    -------
    PaperBound or None
        On an undamped frame, in this order: μ = 0 when the integrator's pole moves right
        (eq. 20 at s = 0), when a mode is unreachable (Remarks 4.1, 4.2: its pole stays on the
        axis), or when a mode moves right (Result 5.1a, eq. 27, for one collocated sensor;
        Results 5.6/5.8 without delay and without a collocated sensor; otherwise Result 4.2,
        eq. 26); for a loop stable at small μ, eq. 33 (one collocated sensor, velocity feedback,
        0 < T_j < π/(2λ_max)), eq. 59 (one sensor, velocity feedback, T > 0, otherwise), or
        eq. 32 (one collocated sensor, no delay). All of these are exact. On a damped frame:
        μ = 0 (exact) when the integrator's pole moves right; eq. 73 (approximate) when a mode
        moves right without delay, None when one does with delay; otherwise the undamped
        frame's exact closed form, which the paper finds a good approximation for light
        damping (§6, Figs. 6 and 12). None also when the paper's tests
        leave a pole on the axis at first order, or give no bound (several delayed sensors
        that are stable for small μ, for example Fig. 13).
    """
    if frame is not None:
        layout = StructureLayout(frame, layout.actuator, layout.sensors, layout.pid)
    if any(layout.frame.damping_ratios):
        return _damped_bound(layout)
    return _undamped_bound(layout)


def _integrator_moves_right(layout: StructureLayout) -> PaperBound | None:
    """μ = 0 when the controller's pole at s = 0 moves right at μ → 0+ (eq. 20 there)."""
    char = characteristic(layout)
    if not char.integral:
        return None
    _, rates = small_gain_rates(char)
    if rates[-1].real > _ZERO * abs(rates[-1]):
        why = f"the integrator's pole at s = 0 moves right (ds/dμ = {rates[-1].real:.4g}/s)"
        return PaperBound(0.0, 0.0, "eq. 20 at s = 0", why, "exact")
    return None


def _undamped_bound(layout: StructureLayout) -> PaperBound | None:
    found = _integrator_moves_right(layout)
    if found is not None:
        return found
    md = layout.frame.modes
    lam = md.frequencies
    phi = md.shapes
    j = layout.actuator - 1
    seen = sum(s.weight * np.exp(-1j * lam * s.delay) * phi[s.storey - 1] for s in layout.sensors)
    seen_size = sum(abs(s.weight) * np.abs(phi[s.storey - 1]) for s in layout.sensors)
    no_force = np.abs(phi[j]) <= _ZERO * np.abs(phi).max(axis=0)
    unseen = np.abs(seen) <= _ZERO * seen_size
    if np.any(no_force | unseen):
        r = int(np.flatnonzero(no_force | unseen)[0])
        label = "Remark 4.1" if no_force[r] else "Remark 4.2, eq. 23"
        why = f"the loop cannot move mode {r + 1}: its pole stays on the axis for every μ"
        return PaperBound(0.0, float(lam[r]), label, why, "exact")
    terms = small_gain_terms(layout)
    pid = layout.pid
    _, _, size = _modal_sums(layout, np.zeros_like(lam), lam)
    scale = (abs(pid.K0) / lam + abs(pid.K1) + abs(pid.K2) / lam**2) * size
    negative = terms < -_ZERO * scale
    if np.any(negative):
        r = int(np.flatnonzero(negative)[0])
        why = f"the pole of mode {r + 1} moves right at μ → 0+"
        if _is_single_collocated(layout):
            return PaperBound(0.0, float(lam[r]), "Result 5.1(a), eq. 27", why, "exact")
        try:
            verdict = undelayed_non_collocated(layout)
        except NotApplicableError:
            verdict = None
        if verdict is not None:
            return verdict
        return PaperBound(0.0, float(lam[r]), "Result 4.2, eq. 26", why, "exact")
    if np.any(terms <= _ZERO * scale):
        return None  # a pole leaves the axis only at higher order: the paper does not decide
    if len(layout.sensors) == 1:
        sensor = layout.sensors[0]
        velocity = pid.K0 == 0 and pid.K2 == 0
        if velocity and sensor.delay > 0:
            if _is_single_collocated(layout) and sensor.delay < math.pi / (2 * lam.max()):
                b = collocated_velocity_bound(layout)
                why = "one collocated sensor, velocity feedback, 0 < T_j < π/(2λ_max)"
                return PaperBound(b.mu, b.eta, "Result 5.3, eq. 33", why, "exact")
            nb = non_collocated_velocity_bound(layout)
            why = "one sensor, velocity feedback, T > 0, stable for μ → 0+ (eq. 26)"
            return PaperBound(nb.mu, nb.eta, "Result 5.11, eq. 59", why, "exact")
        if _is_single_collocated(layout) and sensor.delay == 0:
            return pid_bound_without_delay(layout)
    return None


def _damped_bound(layout: StructureLayout) -> PaperBound | None:
    found = _integrator_moves_right(layout)
    if found is not None:
        return found
    terms = damped_small_gain_terms(layout)
    lam = layout.frame.modes.frequencies
    pid = layout.pid
    _, _, size = _modal_sums(layout, layout.frame.modes.decay_rates, lam)
    scale = (abs(pid.K0) / lam + abs(pid.K1) + abs(pid.K2) / lam**2) * size
    if np.any(terms < -_ZERO * scale):
        if all(s.delay == 0 for s in layout.sensors):
            return approximate_bound(layout)
        return None  # the paper has no estimate for a delayed pole that starts to the right
    undamped = _undamped_bound(
        StructureLayout(layout.frame.undamped(), layout.actuator, layout.sensors, layout.pid)
    )
    if undamped is None or undamped.kind != "exact" or undamped.mu == 0:
        return None
    zeta = max(layout.frame.damping_ratios)
    why = (
        f"every pole moves left at μ → 0+; {undamped.why} on the undamped frame, which the "
        f"paper (§6) finds a good approximation for light damping (ζ ≤ {zeta:.2%} here)"
    )
    label = f"{undamped.label} (undamped frame)"
    return PaperBound(undamped.mu, undamped.eta, label, why, "approximate")
