"""Ground-acceleration records for the shear frame (pure: no ROS import).

PEER NGA ``.AT2`` files, CSV files and a seeded synthetic Kanai–Tajimi record.

A record is a :class:`GroundMotion`: sample instants t_k (s, from the record's own origin),
values a_k (m/s²) and an end time. The plant holds each value from its instant to the next
(zero-order hold on the record's own grid, :mod:`shear_frame_sim.simulator`), and the ground is
at rest (a_g = 0) before the first instant and from the end on.

Sources (:func:`load_ground` picks one from the node's ``ground`` parameter):

- ``.AT2``: the PEER NGA strong-motion format. Four header lines: a title, the event and
  station, ``ACCELERATION TIME SERIES IN UNITS OF G``, then ``NPTS= <n>, DT= <dt> SEC`` (the
  older ``<n> <dt> NPTS, DT`` order is read too); then the n values, in g, any number per line.
  Values are converted with the standard gravity g = 9.80665 m/s² (:data:`G`).
- ``.csv``: two columns, time (s) and ground acceleration (m/s²), one sample per row; blank
  lines and lines starting with ``#`` are skipped, and the first row may be a header. The times
  must increase strictly; they need not be uniform. The last sample holds for the same interval
  as the one before it.
- ``synthetic``: Kanai–Tajimi filtered white noise (Kanai 1957, Tajimi 1960) under the
  Amin–Ang envelope (Amin & Ang 1968), exactly reproducible from its seed
  (:func:`synthetic_record`, defaults in :class:`KanaiTajimi`).

The 1940 Imperial Valley El Centro S00E record that document 001 (§6) applies is not offered by
name: no package on the Python registry was found to carry it with its source, component and
sampling interval stated. (quakeio 0.1.21 has an unlabelled "El Centro" series in
``quakeio/elcentro.py``, 3995 values in g marked dt = 0.02 s; at that interval its peak falls at
4.3 s and its 5–95 % energy spans 48 s, about twice the S00E record's, so its interval or its
identity is in doubt.) A user with the PEER NGA file reads it as ``.AT2``.

Every malformed file is refused with a :class:`GroundMotionError` that names the file and the
line.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from numbers import Integral, Real
from pathlib import Path

import numpy as np
import scipy.linalg

__all__ = [
    "SYNTHETIC",
    "G",
    "GroundMotion",
    "GroundMotionError",
    "KanaiTajimi",
    "amin_ang_envelope",
    "kanai_tajimi_psd",
    "kanai_tajimi_variance",
    "load_ground",
    "read_at2",
    "read_csv",
    "synthetic_record",
]

G = 9.80665
"""Standard gravity, m/s² (the unit g of PEER NGA records)."""

SYNTHETIC = "synthetic"
"""The name of the synthetic record in :func:`load_ground`."""


class GroundMotionError(ValueError):
    """A ground record that cannot be used (the message names the file, line or value)."""


@dataclass(frozen=True, eq=False)
class GroundMotion:
    """A ground-acceleration record, held constant from each sample to the next.

    Parameters
    ----------
    times : array_like
        Sample instants t_k, s, >= 0, strictly increasing (the record's own origin).
    accel : array_like
        Ground acceleration a_k held on [t_k, t_{k+1}), m/s², finite; same length as ``times``.
    end : float
        End of the last sample's interval, s, > the last instant; a_g = 0 from here on.
    name : str
        A label (the file name, or ``synthetic(seed=…)``).

    Raises
    ------
    GroundMotionError
        If the arrays are empty, of different lengths, not finite, or the times do not
        increase strictly from >= 0 to ``end``.
    """

    times: np.ndarray
    accel: np.ndarray
    end: float
    name: str = ""

    def __post_init__(self) -> None:
        t = np.array(self.times, dtype=float).ravel()
        a = np.array(self.accel, dtype=float).ravel()
        end = float(self.end)
        if t.size == 0 or t.size != a.size:
            raise GroundMotionError(
                f"a record needs as many times as values, at least one: got {t.size} times "
                f"and {a.size} values"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a)) and math.isfinite(end)):
            raise GroundMotionError("record times, values and end must be finite")
        if t[0] < 0.0:
            raise GroundMotionError(f"record times must be >= 0 s, the first is {t[0]!r}")
        if t.size > 1 and not np.all(np.diff(t) > 0.0):
            k = int(np.argmin(np.diff(t) > 0.0))
            raise GroundMotionError(
                f"record times must increase strictly: t[{k + 1}] = {t[k + 1]!r} s after "
                f"t[{k}] = {t[k]!r} s"
            )
        if not end > t[-1]:
            raise GroundMotionError(
                f"record end {end!r} s must be after its last instant {t[-1]!r}"
            )
        t.flags.writeable = False
        a.flags.writeable = False
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "accel", a)
        object.__setattr__(self, "end", end)

    @classmethod
    def uniform(cls, dt: float, accel: object, name: str = "") -> GroundMotion:
        """A record sampled every ``dt`` s from t = 0; it ends at N·dt.

        Raises
        ------
        GroundMotionError
            If ``dt`` is not a finite number > 0, or the values are bad.
        """
        if isinstance(dt, bool) or not isinstance(dt, Real) or not (math.isfinite(dt) and dt > 0):
            raise GroundMotionError(f"record interval dt must be a finite number > 0 s, got {dt!r}")
        a = np.asarray(accel, dtype=float).ravel()
        return cls(np.arange(a.size) * float(dt), a, a.size * float(dt), name)

    @property
    def duration(self) -> float:
        """Length of the record, s (its end)."""
        return self.end

    @property
    def pga(self) -> float:
        """Peak ground acceleration max |a_k|, m/s²."""
        return float(np.max(np.abs(self.accel)))

    def at(self, t: float) -> float:
        """The held value at ``t`` s, m/s² (right-continuous; 0 outside [t_0, end))."""
        if t < self.times[0] or t >= self.end:
            return 0.0
        return float(self.accel[np.searchsorted(self.times, t, side="right") - 1])

    def scaled(self, factor: float) -> GroundMotion:
        """The same record with every value times ``factor``."""
        return GroundMotion(self.times, self.accel * float(factor), self.end, self.name)


# ---------------------------------------------------------------- file readers

_NPTS_DT = re.compile(
    r"NPTS\s*=\s*(?P<n>[0-9]+)\s*,?\s*DT\s*=\s*(?P<dt>[-+0-9.EeDd]+)", re.IGNORECASE
)
_OLD_NPTS_DT = re.compile(
    r"^\s*(?P<n>[0-9]+)\s+(?P<dt>[-+0-9.EeDd]+)\s+NPTS\s*,\s*DT", re.IGNORECASE
)
_UNITS_G = re.compile(r"\bUNITS\s+OF\s+G\b", re.IGNORECASE)
_HEADER_LINES = 4


def _number(token: str) -> float:
    """A Fortran-style real (``.1234E-02``, ``1.0D-3``) as a float; ValueError if not one."""
    return float(token.replace("D", "E").replace("d", "e"))


def _read_text(path: str | Path) -> tuple[Path, list[str]]:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="strict")
    except FileNotFoundError:
        raise GroundMotionError(f"{p}: no such ground record file") from None
    except UnicodeDecodeError as exc:
        raise GroundMotionError(f"{p}: not a text file ({exc.reason})") from None
    except OSError as exc:
        raise GroundMotionError(f"{p}: cannot be read ({exc.strerror})") from None
    return p, text.splitlines()


def read_at2(path: str | Path) -> GroundMotion:
    """Read a PEER NGA ``.AT2`` acceleration record (values in g) as m/s².

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    GroundMotion
        Uniform record, t_k = k·DT s, a_k = value_k · :data:`G` m/s², ending at NPTS·DT; its
        name is the file name.

    Raises
    ------
    GroundMotionError
        Missing header lines, a third line that is not an acceleration in units of g, no NPTS
        and DT on line 4, a value that is not a finite number (with its line), or a count of
        values other than NPTS.
    """
    p, lines = _read_text(path)
    if len(lines) < _HEADER_LINES:
        raise GroundMotionError(
            f"{p}: an AT2 file has {_HEADER_LINES} header lines, this one has {len(lines)} lines"
        )
    if not _UNITS_G.search(lines[2]):
        raise GroundMotionError(
            f"{p}: line 3: expected 'ACCELERATION TIME SERIES IN UNITS OF G', got "
            f"{lines[2].strip()!r}"
        )
    m = _NPTS_DT.search(lines[3]) or _OLD_NPTS_DT.search(lines[3])
    if m is None:
        raise GroundMotionError(
            f"{p}: line 4: expected 'NPTS= <n>, DT= <s> SEC', got {lines[3].strip()!r}"
        )
    npts = int(m.group("n"))
    try:
        dt = _number(m.group("dt"))
    except ValueError:
        raise GroundMotionError(f"{p}: line 4: DT {m.group('dt')!r} is not a number") from None
    if not (math.isfinite(dt) and dt > 0):
        raise GroundMotionError(f"{p}: line 4: DT must be > 0 s, got {dt!r}")
    if npts < 1:
        raise GroundMotionError(f"{p}: line 4: NPTS must be >= 1, got {npts}")
    values: list[float] = []
    for number, line in enumerate(lines[_HEADER_LINES:], start=_HEADER_LINES + 1):
        for token in line.replace(",", " ").split():
            try:
                v = _number(token)
            except ValueError:
                raise GroundMotionError(f"{p}: line {number}: {token!r} is not a number") from None
            if not math.isfinite(v):
                raise GroundMotionError(f"{p}: line {number}: {token!r} is not finite")
            values.append(v)
        if len(values) > npts:
            raise GroundMotionError(
                f"{p}: line {number}: more values than NPTS = {npts} given on line 4"
            )
    if len(values) < npts:
        raise GroundMotionError(
            f"{p}: NPTS = {npts} on line 4, but the file has only {len(values)} values "
            f"(it ends at line {len(lines)})"
        )
    return GroundMotion.uniform(dt, np.asarray(values) * G, p.name)


def read_csv(path: str | Path) -> GroundMotion:
    """Read a two-column CSV record: time (s), ground acceleration (m/s²).

    Parameters
    ----------
    path : str or pathlib.Path
        The file. Blank lines and ``#`` comments are skipped; the first row may be a header
        (a row whose first field is not a number).

    Returns
    -------
    GroundMotion
        The samples as given; the last one holds for the interval before it.

    Raises
    ------
    GroundMotionError
        A row without exactly two fields, a field that is not a finite number, times that do
        not increase strictly or are negative, or fewer than two samples (each with its line).
    """
    p, lines = _read_text(path)
    times: list[float] = []
    accel: list[float] = []
    rows: list[int] = []
    header_allowed = True
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = [f.strip() for f in line.split(",")]
        try:
            first = float(fields[0])
        except ValueError:
            if header_allowed:
                header_allowed = False
                continue
            raise GroundMotionError(
                f"{p}: line {number}: time {fields[0]!r} is not a number"
            ) from None
        header_allowed = False
        if len(fields) != 2:
            raise GroundMotionError(
                f"{p}: line {number}: expected 2 fields (t s, a_g m/s²), got {len(fields)}"
            )
        try:
            second = float(fields[1])
        except ValueError:
            raise GroundMotionError(
                f"{p}: line {number}: acceleration {fields[1]!r} is not a number"
            ) from None
        if not (math.isfinite(first) and math.isfinite(second)):
            raise GroundMotionError(f"{p}: line {number}: values must be finite, got {line!r}")
        if first < 0.0:
            raise GroundMotionError(f"{p}: line {number}: time {first!r} s is negative")
        if times and not first > times[-1]:
            raise GroundMotionError(
                f"{p}: line {number}: time {first!r} s does not follow {times[-1]!r} s on line "
                f"{rows[-1]} (times must increase strictly)"
            )
        times.append(first)
        accel.append(second)
        rows.append(number)
    if len(times) < 2:
        raise GroundMotionError(f"{p}: a CSV record needs at least 2 samples, found {len(times)}")
    end = times[-1] + (times[-1] - times[-2])
    return GroundMotion(np.asarray(times), np.asarray(accel), end, p.name)


# ---------------------------------------------------------------- synthetic record


@dataclass(frozen=True)
class KanaiTajimi:
    """Parameters of the synthetic record (Kanai–Tajimi noise under an Amin–Ang envelope).

    The stationary process is the absolute acceleration of a linear soil filter driven by white
    noise w(t) of two-sided spectral density S0 (autocorrelation 2π·S0·δ(τ)):
    x'' + 2ζ_g ω_g x' + ω_g² x = −w,  a = −(2ζ_g ω_g x' + ω_g² x), whose two-sided spectral
    density is :func:`kanai_tajimi_psd`. It is multiplied by the envelope
    :func:`amin_ang_envelope` and, if ``pga`` is given, scaled so that max |a_g| = pga.

    Parameters
    ----------
    omega_g : float
        Soil filter frequency ω_g, rad/s, > 0. Default 15.6 (a value often used for firm soil).
    zeta_g : float
        Soil filter damping ratio ζ_g, > 0. Default 0.6 (likewise).
    s0 : float
        White-noise intensity S0, two-sided, m²/s³ (per rad/s), > 0. Default 1e-2. It sets the
        level only when ``pga`` is None.
    pga : float or None
        Peak ground acceleration to scale to, m/s², > 0; None keeps the level set by S0.
        Default 3.0 (about 0.31 g).
    duration : float
        Record length, s, > 0. Default 30.
    dt : float
        Sample interval, s, > 0. Default 0.01 (100 samples per second, as common records).
    rise : float
        Envelope rise time t1, s, >= 0: (t/t1)² before it. Default 2.
    plateau_end : float
        End of the envelope's plateau t2, s, >= rise. Default 12.
    decay : float
        Envelope decay rate c after t2, 1/s, >= 0: exp(−c (t − t2)). Default 0.25.

    The envelope times and rate are illustrative choices (a strong phase of 10 s), not taken
    from a record.
    """

    omega_g: float = 15.6
    zeta_g: float = 0.6
    s0: float = 1e-2
    pga: float | None = 3.0
    duration: float = 30.0
    dt: float = 0.01
    rise: float = 2.0
    plateau_end: float = 12.0
    decay: float = 0.25

    def __post_init__(self) -> None:
        checks = (
            ("omega_g", lambda v: v > 0, "> 0 rad/s"),
            ("zeta_g", lambda v: v > 0, "> 0"),
            ("s0", lambda v: v > 0, "> 0 m²/s³"),
            ("duration", lambda v: v > 0, "> 0 s"),
            ("dt", lambda v: v > 0, "> 0 s"),
            ("rise", lambda v: v >= 0, ">= 0 s"),
            ("plateau_end", lambda v: v >= self.rise, f">= rise ({self.rise!r} s)"),
            ("decay", lambda v: v >= 0, ">= 0 1/s"),
        )
        for name, ok, rule in checks:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, Real) or not math.isfinite(v) or not ok(v):
                raise GroundMotionError(f"Kanai–Tajimi {name} must be finite and {rule}, got {v!r}")
        pga = self.pga
        if pga is not None and (
            isinstance(pga, bool)
            or not isinstance(pga, Real)
            or not (math.isfinite(pga) and pga > 0)
        ):
            raise GroundMotionError(f"Kanai–Tajimi pga must be None or a number > 0, got {pga!r}")
        if self.duration / self.dt > 1e8:
            raise GroundMotionError("Kanai–Tajimi record too long: more than 1e8 samples")


def kanai_tajimi_psd(
    omega: np.ndarray | float, omega_g: float, zeta_g: float, s0: float
) -> np.ndarray:
    """Two-sided spectral density of Kanai–Tajimi ground acceleration, (m/s²)²/(rad/s).

    S(ω) = S0·(ω_g⁴ + 4ζ_g²ω_g²ω²) / ((ω_g² − ω²)² + 4ζ_g²ω_g²ω²), ω in rad/s; its integral
    over (−∞, ∞) is the variance (:func:`kanai_tajimi_variance`).
    """
    w2 = np.asarray(omega, dtype=float) ** 2
    g2 = omega_g * omega_g
    d = 4.0 * zeta_g * zeta_g * g2 * w2
    return s0 * (g2 * g2 + d) / ((g2 - w2) ** 2 + d)


def kanai_tajimi_variance(omega_g: float, zeta_g: float, s0: float) -> float:
    """Variance of stationary Kanai–Tajimi acceleration, π·S0·ω_g·(1 + 4ζ_g²)/(2ζ_g), (m/s²)².

    The integral of :func:`kanai_tajimi_psd` over all ω (the filter's steady-state output
    covariance for white noise of autocorrelation 2π·S0·δ).
    """
    return math.pi * s0 * omega_g * (1.0 + 4.0 * zeta_g * zeta_g) / (2.0 * zeta_g)


def amin_ang_envelope(t: np.ndarray, rise: float, plateau_end: float, decay: float) -> np.ndarray:
    """Amin–Ang envelope: (t/t1)² on [0, t1), 1 on [t1, t2], exp(−c (t − t2)) after; 0 for t < 0.

    ``t`` in s, ``rise`` = t1 and ``plateau_end`` = t2 in s, ``decay`` = c in 1/s.
    """
    t = np.asarray(t, dtype=float)
    up = np.clip(t / rise, 0.0, 1.0) ** 2 if rise > 0 else (t >= 0).astype(float)
    down = np.exp(-decay * np.clip(t - plateau_end, 0.0, None))
    return np.where(t < 0, 0.0, up * down)


def _filter_matrices(omega_g: float, zeta_g: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Soil filter x'' + 2ζω x' + ω² x = −w as state space: A, B (noise input), C (accel)."""
    a = np.array([[0.0, 1.0], [-omega_g * omega_g, -2.0 * zeta_g * omega_g]])
    b = np.array([[0.0], [-1.0]])
    c = np.array([-omega_g * omega_g, -2.0 * zeta_g * omega_g])
    return a, b, c


def _sqrt_psd(q: np.ndarray) -> np.ndarray:
    """A factor L with L·Lᵀ = q for a symmetric positive semi-definite 2×2 q."""
    w, v = np.linalg.eigh(0.5 * (q + q.T))
    return v * np.sqrt(np.clip(w, 0.0, None))


def synthetic_record(params: KanaiTajimi | None = None, seed: int = 0) -> GroundMotion:
    """A seeded synthetic record: Kanai–Tajimi noise, sampled exactly, under the envelope.

    The filter state is sampled exactly at t_k = k·dt: it starts from the stationary
    distribution and moves by s_{k+1} = Φ s_k + L ξ_k, with Φ = e^{A dt}, L·Lᵀ the noise
    covariance accumulated over one interval (Van Loan's block exponential) and ξ_k standard
    normal draws. So the samples a_k = C s_k have exactly the autocovariance of the continuous
    process at the lags k·dt (no discretisation error), and their spectrum is the continuous
    one aliased at the sampling rate. Then a_k is multiplied by the envelope at t_k and scaled
    to ``pga``.

    Parameters
    ----------
    params : KanaiTajimi, optional
        The process, envelope and sampling (default :class:`KanaiTajimi()`).
    seed : int
        Seed (>= 0) of ``numpy.random.default_rng``: the same seed gives the same record, value
        for value, with the same numpy (its Generator's streams are fixed within a version).

    Returns
    -------
    GroundMotion
        Uniform record of round(duration/dt) samples, m/s², named ``synthetic(seed=<seed>)``.

    Raises
    ------
    GroundMotionError
        If ``seed`` is not an int >= 0.
    """
    p = params if params is not None else KanaiTajimi()
    if isinstance(seed, bool) or not isinstance(seed, Integral) or seed < 0:
        raise GroundMotionError(f"ground seed must be an int >= 0, got {seed!r}")
    n = max(1, round(p.duration / p.dt))
    a, b, c = _filter_matrices(p.omega_g, p.zeta_g)
    q = 2.0 * math.pi * p.s0 * (b @ b.T)
    # Van Loan: expm([[-A, Q], [0, Aᵀ]]·dt) = [[., F12], [0, F22]], Φ = F22ᵀ, Qd = Φ·F12.
    block = np.zeros((4, 4))
    block[:2, :2] = -a
    block[:2, 2:] = q
    block[2:, 2:] = a.T
    f = scipy.linalg.expm(block * p.dt)
    phi = f[2:, 2:].T
    qd = phi @ f[:2, 2:]
    stationary = scipy.linalg.solve_continuous_lyapunov(a, -q)
    rng = np.random.default_rng(int(seed))
    s = _sqrt_psd(stationary) @ rng.standard_normal(2)
    xi = rng.standard_normal((n, 2)) @ _sqrt_psd(qd).T
    # The recursion on Python floats: several times faster than 2×2 numpy products per step.
    p00, p01, p10, p11 = (float(v) for v in phi.ravel())
    c0, c1 = float(c[0]), float(c[1])
    x, v = float(s[0]), float(s[1])
    values = [0.0] * n
    for k, (e0, e1) in enumerate(xi.tolist()):
        values[k] = c0 * x + c1 * v
        x, v = p00 * x + p01 * v + e0, p10 * x + p11 * v + e1
    out = np.asarray(values)
    t = np.arange(n) * p.dt
    out *= amin_ang_envelope(t, p.rise, p.plateau_end, p.decay)
    if p.pga is not None:
        peak = float(np.max(np.abs(out)))
        if peak > 0.0:
            out *= p.pga / peak
    return GroundMotion.uniform(p.dt, out, f"{SYNTHETIC}(seed={int(seed)})")


# ---------------------------------------------------------------- by name


def load_ground(spec: str, *, seed: int = 0) -> GroundMotion | None:
    """The record that the node's ``ground`` parameter names.

    Parameters
    ----------
    spec : str
        ``''`` (no ground motion), ``'synthetic'`` (:func:`synthetic_record` with the default
        :class:`KanaiTajimi`), or a path to a ``.AT2`` or ``.csv`` file (case-insensitive
        suffix).
    seed : int
        Seed of the synthetic record (ignored for files).

    Returns
    -------
    GroundMotion or None
        None for ``''``.

    Raises
    ------
    GroundMotionError
        An unknown suffix, or a file that cannot be read (see :func:`read_at2`, :func:`read_csv`).
    """
    if not isinstance(spec, str):
        raise GroundMotionError(f"ground must be a string, got {spec!r}")
    text = spec.strip()
    if not text:
        return None
    if text == SYNTHETIC:
        return synthetic_record(seed=seed)
    suffix = Path(text).suffix.lower()
    if suffix == ".at2":
        return read_at2(text)
    if suffix == ".csv":
        return read_csv(text)
    raise GroundMotionError(
        f"ground must be '', '{SYNTHETIC}', or a path to a .AT2 or .csv file, got {spec!r}"
    )
