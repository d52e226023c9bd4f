"""Benchmark: this engine beside python-control, the tool a student would use instead, in one run.

Three groups of loops, each answered by both tools and checked against the exact value:

1. *Delay margins of the 150 loops of document 000's Table* (Kp × Ki grid, the characteristic
   equation with the coefficients printed in §4.1 Step 1). Exact: the direct method,
   ``delay_margin(eq).tau_star`` (document 000, eqs. 11–18). Ours: the direct method and
   ``frequency_margins`` (PM/ω_gc of L = Q/P). python-control: ``stability_margins(L)`` (the
   default form, one phase margin) and ``stability_margins(L, returnall=True)``; the delay
   margin is mod(PM in rad, 2π)/ω_gc, for the returnall form minimised over the crossovers.
2. *Padé stability limits* of the same loops, orders 1–6 (document 002, eqs. 1.4–1.5): ours
   ``stability_limit(eq, "pade", n, 5·τ*)``; python-control ``pade(T, n)`` in series with L and
   the poles of ``feedback`` bisected on T to the same tolerance.
3. *Critical gains* K* at fixed delay T of K/(s+1), K/(s(s+1)), K/(s+1)², K/((s+1)(s+5)) at
   T = 0.2, 1, 5 s. Exact: ``critical_gain`` when that module is installed, else the closed
   forms (always printed as a cross-check column). python-control: the gain margin of
   ``stability_margins(G·pade(T, n))``, n = 1…6, taken as K*.

Printed: for each group the time per loop of each tool and its ratio to ours, the largest and
the median relative error against the exact value, and the cases in which python-control is
wrong: a missed crossing (a margin too large, from another crossover than the critical one), a
finite margin for a delay-independent loop, NaN or inf where a finite value exists, or a
relative error above 1e-6.

Run: ``PYTHONPATH=. .venv/bin/python benchmarks/bench_python_control.py [--quick]``
(``PYTHONPATH=.`` makes a checkout's sources win over an installed copy).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import platform
import statistics
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np
from _timing import median_seconds  # benchmarks/ is on sys.path when a script runs
from scipy.optimize import brentq

from ncs_testbed.margins.approximations import stability_limit
from ncs_testbed.margins.characteristic import paper_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.frequency import frequency_margins
from ncs_testbed.margins.paper import PAPER_KI, PAPER_KP
from ncs_testbed.margins.quasipoly import QuasiPolynomial
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller

# A relative error above this is a wrong answer. Both tools solve the same polynomial equations
# in double precision, so a correct answer is within ~1e-12; 1e-6 leaves six orders of
# rounding headroom and is still 50 times finer than the Table's printed resolution (1e-5 s on
# τ* ≤ 0.21 s, document 000 Table).
RTOL = 1e-6
# Two crossover frequencies within this relative distance are the same crossing: both tools
# take them as roots of the same polynomial |P(jω)|² − |Q(jω)|² (document 000, eq. 11).
OMEGA_RTOL = 1e-6
# Orders of the diagonal Padé approximands compared (document 002, eqs. 1.4–1.5, u = v = n).
PADE_ORDERS = tuple(range(1, 7))
# Searched delay range for the Padé limits, as a multiple of τ* (the default of
# ``approximation_table``): every order here loses stability well inside it.
TAU_MAX_FACTOR = 5.0
# Fixed delays of the critical-gain loops, s (set by the comparison's brief, not by a source).
CRITICAL_DELAYS = (0.2, 1.0, 5.0)

MISSED = "missed crossing"
FALSE_FINITE = "finite for a delay-independent loop"
NONFINITE = "NaN/inf where a finite value exists"
INACCURATE = "relative error > 1e-6"
CASES = (MISSED, FALSE_FINITE, NONFINITE, INACCURATE)


# --------------------------------------------------------------------------- answers & cases


@dataclass(frozen=True)
class Answer:
    """One answer of one tool: a margin, the frequency it came from, the frequencies it saw.

    Parameters
    ----------
    value : float
        The margin: a delay in s or a gain (absolute ratio); ``inf`` for "unbounded".
    omega : float
        Frequency that gave `value`, rad/s; ``nan`` if none.
    candidates : tuple of float
        Every crossover frequency the tool found, rad/s (gain crossovers for a delay margin,
        phase crossovers for a gain margin).
    """

    value: float
    omega: float
    candidates: tuple[float, ...] = ()


def relative_error(value: float, exact: float) -> float:
    """|value − exact|/|exact|; 0 when both are the same infinity, ``nan`` if either is NaN."""
    if math.isnan(value) or math.isnan(exact):
        return math.nan
    if math.isinf(exact) or math.isinf(value):
        return 0.0 if value == exact else math.inf
    return abs(value - exact) / abs(exact)


def classify(
    exact: Answer,
    answer: Answer,
    *,
    rtol: float = RTOL,
    omega_rtol: float = OMEGA_RTOL,
) -> str | None:
    """Which way `answer` is wrong against `exact`, or ``None`` if it is right.

    Parameters
    ----------
    exact : Answer
        The exact margin (``inf`` for a delay-independent loop) and its critical frequency.
    answer : Answer
        The answer judged, with the crossover it was read from and all the crossovers found.
    rtol : float
        Largest relative error of a right answer.
    omega_rtol : float
        Relative distance within which a found crossover is the exact critical one; ``inf`` when
        the answer comes from an approximated loop whose crossovers are shifted (then only the
        choice of crossover is judged, not its accuracy).

    Returns
    -------
    str or None
        One of :data:`CASES`, in that priority: :data:`MISSED` (too large, because the critical
        crossover was not found or another one was used), :data:`FALSE_FINITE`,
        :data:`NONFINITE`, :data:`INACCURATE`.
    """
    e, v = exact.value, answer.value
    if math.isnan(v) or (math.isinf(v) and math.isfinite(e)):
        return NONFINITE
    if math.isinf(e):
        return FALSE_FINITE if math.isfinite(v) else None
    if relative_error(v, e) <= rtol:
        return None
    if v > e and _wrong_crossover(exact.omega, answer, omega_rtol):
        return MISSED
    return INACCURATE


def _wrong_crossover(omega: float, answer: Answer, omega_rtol: float) -> bool:
    """Whether `answer` was not read from the found crossover that is nearest to `omega`."""
    if not answer.candidates or not math.isfinite(omega):
        return True
    nearest = min(answer.candidates, key=lambda w: abs(w - omega))
    if abs(nearest - omega) > omega_rtol * omega:
        return True  # the critical crossover is not among those found
    return answer.omega != nearest


# --------------------------------------------------------------------------- python-control


def loop_tf(eq: QuasiPolynomial) -> Any:
    """L(s) = Q(s)/P(s) of P + Q·e^{-sτ} as a python-control transfer function."""
    return control.tf(eq.q.coef[::-1].tolist(), eq.p.coef[::-1].tolist())


def _delay_from_pm(pm_deg: np.ndarray | float, wgc: np.ndarray | float) -> np.ndarray:
    """mod(PM, 2π)/ω_gc, s: the delay that uses up each phase margin (PM in degrees)."""
    return np.mod(np.radians(pm_deg), 2.0 * math.pi) / np.asarray(wgc, dtype=float)


def pc_delay_margin(loop: Any) -> tuple[Answer, Answer]:
    """Delay margin of L(s)·e^{-sτ} as read from python-control's ``stability_margins``.

    Parameters
    ----------
    loop : control.TransferFunction
        L(s), without the delay.

    Returns
    -------
    default, every : Answer
        ``default``: the single phase margin that ``stability_margins(L)`` returns (the one of
        smallest |PM|) over its ω_gc, s. ``every``: the smallest mod(PM, 2π)/ω_gc over all the
        gain crossovers of ``returnall=True``, s. ``inf`` when there is no gain crossover.
    """
    _, pm, _, _, wgc, _ = control.stability_margins(loop)
    _, pms, _, _, wgcs, _ = control.stability_margins(loop, returnall=True)
    candidates = tuple(float(w) for w in wgcs)
    if math.isinf(pm):  # python-control's "no gain crossover"
        default = Answer(math.inf, math.nan, candidates)
    else:
        default = Answer(float(_delay_from_pm(pm, wgc)), float(wgc), candidates)
    if not candidates:
        return default, Answer(math.inf, math.nan, candidates)
    taus = _delay_from_pm(pms, wgcs)
    i = int(np.argmin(taus))
    return default, Answer(float(taus[i]), candidates[i], candidates)


def pc_critical_gain(plant: Any, delay: float, order: int) -> tuple[Answer, Answer]:
    """K* of plant·e^{-sT} read as the gain margin of plant·pade(T, n) in python-control.

    Parameters
    ----------
    plant : control.TransferFunction
        G(s) at unit gain.
    delay : float
        T, s.
    order : int
        n of ``control.pade(T, n)``.

    Returns
    -------
    default, every : Answer
        ``default``: the gain margin of ``stability_margins`` (python-control returns the one
        whose log is nearest 0). ``every``: the smallest of all gain margins of
        ``returnall=True``. Both absolute ratios, with the phase crossover they came from.
    """
    loop = plant * control.tf(*control.pade(delay, order))
    gm, _, _, wpc, _, _ = control.stability_margins(loop)
    gms, _, _, wpcs, _, _ = control.stability_margins(loop, returnall=True)
    candidates = tuple(float(w) for w in wpcs)
    default = Answer(float(gm), float(wpc), candidates)
    if not candidates:
        return default, Answer(math.inf, math.nan, candidates)
    i = int(np.argmin(gms))
    return default, Answer(float(gms[i]), candidates[i], candidates)


def bisection_tolerance(tau_max: float) -> float:
    """Final bracket width, s: the brentq tolerance of ``stability_limit``, min(1e-12, 1e-13·τ)."""
    return min(1e-12, 1e-13 * tau_max)


def pc_pade_limit(loop: Any, order: int, tau_max: float) -> float:
    """Smallest T at which feedback(L·pade(T, n), 1) has a pole with Re ≥ 0, by bisection.

    The way a python-control user finds it: the loop is stable at T = 0 and, if unstable at
    `tau_max`, the stability boundary is bisected between them.

    Parameters
    ----------
    loop : control.TransferFunction
        L(s).
    order : int
        Padé order n.
    tau_max : float
        Upper end of the search, s.

    Returns
    -------
    float
        The limit, s, to within :func:`bisection_tolerance`; ``inf`` if stable at `tau_max`.
    """

    def stable(delay: float) -> bool:
        closed = control.feedback(loop * control.tf(*control.pade(delay, order)), 1)
        return bool(np.max(closed.poles().real) < 0.0)

    if stable(tau_max):
        return math.inf
    lo, hi, tol = 0.0, tau_max, bisection_tolerance(tau_max)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------- critical gains


@dataclass(frozen=True)
class Plant:
    """A plant K·G(s) with the closed form of its critical gain at delay T.

    The phase crossover ω solves ``lag(ω) + ω·T = target`` and K* = ``gain(ω)`` = 1/|G(jω)|.

    Parameters
    ----------
    name : str
        Label.
    num, den : tuple of float
        G at K = 1, descending coefficients.
    lag : callable
        The phase lag of G(jω) in rad, less any constant part moved into `target`.
    target : float
        The lag plus ωT at the crossover, rad.
    gain : callable
        1/|G(jω)|.
    """

    name: str
    num: tuple[float, ...]
    den: tuple[float, ...]
    lag: Callable[[float], float]
    target: float
    gain: Callable[[float], float]


PLANTS = (
    Plant("K/(s+1)", (1.0,), (1.0, 1.0), math.atan, math.pi, lambda w: math.sqrt(1.0 + w * w)),
    # The integrator's constant −π/2 is moved to the target: atan ω + ωT = π/2.
    Plant(
        "K/(s(s+1))",
        (1.0,),
        (1.0, 1.0, 0.0),
        math.atan,
        math.pi / 2.0,
        lambda w: w * math.sqrt(1.0 + w * w),
    ),
    Plant(
        "K/(s+1)^2",
        (1.0,),
        (1.0, 2.0, 1.0),
        lambda w: 2.0 * math.atan(w),
        math.pi,
        lambda w: 1.0 + w * w,
    ),
    Plant(
        "K/((s+1)(s+5))",
        (1.0,),
        (1.0, 6.0, 5.0),
        lambda w: math.atan(w) + math.atan(w / 5.0),
        math.pi,
        lambda w: math.sqrt((1.0 + w * w) * (25.0 + w * w)),
    ),
)


def closed_form_critical_gain(plant: Plant, delay: float) -> Answer:
    """K* and ω* from the plant's closed form, solved by brentq to ~1e-15 rad/s.

    ``lag(ω) + ωT − target`` is −target < 0 at ω = 0 and ≥ 0 at ω = target/T (the lag is ≥ 0
    there), and increases with ω, so that bracket holds its single root.
    """
    hi = plant.target / delay
    omega = float(brentq(lambda w: plant.lag(w) + w * delay - plant.target, 0.0, hi, xtol=1e-15))
    return Answer(plant.gain(omega), omega)


def delayed_loop(plant: Plant, delay: float) -> DelayedLoop:
    """G(s)·e^{-sT} at unit gain, under a unit proportional controller."""
    return DelayedLoop(
        Rational.from_descending(plant.num, plant.den), controller(kp=1.0), delay, plant.name
    )


def critical_gain_module() -> Any | None:
    """``ncs_testbed.margins.critical_gain`` if it is installed, else ``None``."""
    try:
        from ncs_testbed.margins import critical_gain
    except ImportError:
        return None
    return critical_gain


# --------------------------------------------------------------------------- groups


@dataclass
class Method:
    """One tool's answers on one group, and its time per loop."""

    name: str
    seconds_per_loop: float
    errors: list[float] = field(default_factory=list)
    baseline: float | None = None  # time it is set against, s; default: the group's first


@dataclass(frozen=True)
class Case:
    """A wrong answer: where, which form, how, the exact value and the answer."""

    group: str
    loop: str
    form: str
    case: str
    exact: float
    value: float


@dataclass
class Group:
    """Methods compared on one group of loops, the reference's name, and the wrong cases."""

    title: str
    reference: str
    methods: list[Method]
    cases: list[Case]
    notes: list[str] = field(default_factory=list)


def _per_loop(fn: Callable[[], object], loops: int, repeats: int) -> float:
    """Median time of one pass over the group (after a warm-up pass) divided by its size, s."""
    return median_seconds(fn, repeats) / loops


def _judge(
    cases: list[Case], group: str, loop: str, form: str, exact: Answer, answer: Answer, **kw: Any
) -> float:
    """Record `answer` as a case if wrong; return its relative error."""
    verdict = classify(exact, answer, **kw)
    if verdict is not None:
        cases.append(Case(group, loop, form, verdict, exact.value, answer.value))
    return relative_error(answer.value, exact.value)


def table_loops(quick: bool) -> list[tuple[str, QuasiPolynomial]]:
    """The Table's (Kp, Ki) grid (document 000, Table) as labelled equations; 9 with `quick`."""
    kps = (PAPER_KP[0], PAPER_KP[2], PAPER_KP[-1]) if quick else PAPER_KP
    kis = (PAPER_KI[0], PAPER_KI[14], PAPER_KI[-1]) if quick else PAPER_KI
    return [(f"Kp={kp:g}, Ki={ki:g}", paper_equation(kp, ki)) for ki in kis for kp in kps]


def delay_margin_group(loops: Sequence[tuple[str, QuasiPolynomial]], repeats: int) -> Group:
    """Group 1: the delay margin of each loop by the four methods."""
    name = f"{len(loops)} Table loops: delay margin τ*"
    eqs = [eq for _, eq in loops]
    tfs = [loop_tf(eq) for eq in eqs]
    n = len(eqs)
    direct = Method(
        "ours: direct method (delay_margin)",
        _per_loop(lambda: [delay_margin(eq) for eq in eqs], n, repeats),
    )
    freq = Method(
        "ours: PM/ω_gc (frequency_margins)",
        _per_loop(lambda: [frequency_margins(eq) for eq in eqs], n, repeats),
    )
    pc_default = Method(
        "python-control: stability_margins(L)",
        _per_loop(lambda: [control.stability_margins(t) for t in tfs], n, repeats),
    )
    pc_all = Method(
        "python-control: returnall, min over ω_gc",
        _per_loop(lambda: [control.stability_margins(t, returnall=True) for t in tfs], n, repeats),
    )
    cases: list[Case] = []
    notes: list[str] = []
    multi = 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for (label, eq), tf in zip(loops, tfs, strict=True):
            exact_result = delay_margin(eq)
            exact = Answer(exact_result.tau_star, exact_result.omega_c)
            direct.errors.append(0.0)
            ours = frequency_margins(eq)
            freq.errors.append(relative_error(ours.delay_margin, exact.value))
            default, every = pc_delay_margin(tf)
            multi += len(every.candidates) > 1
            pc_default.errors.append(_judge(cases, name, label, "default", exact, default))
            pc_all.errors.append(_judge(cases, name, label, "returnall", exact, every))
    notes.append(f"loops with more than one gain crossover: {multi}")
    notes.append(f"warnings raised by python-control: {len(caught)}")
    return Group(name, direct.name, [direct, freq, pc_default, pc_all], cases, notes)


def pade_group(loops: Sequence[tuple[str, QuasiPolynomial]], orders: Sequence[int]) -> Group:
    """Group 2: Padé stability limits; each call is timed once (each is tens of ms)."""
    name = f"{len(loops)} Table loops: Padé limits"
    cases: list[Case] = []
    methods: list[Method] = []
    agreement: list[Method] = []
    prepared = [(label, eq, loop_tf(eq), delay_margin(eq).tau_star) for label, eq in loops]
    for order in orders:
        ours = Method(f"ours: stability_limit, n={order}", 0.0)
        pc = Method(f"python-control: pade + poles, bisected, n={order}", 0.0)
        same = Method(f"python-control vs ours, same n={order}", math.nan)
        for label, eq, tf, tau_star in prepared:
            tau_max = TAU_MAX_FACTOR * tau_star
            start = time.perf_counter()
            limit, omega = stability_limit(eq, "pade", order, tau_max)
            mid = time.perf_counter()
            pc_limit = pc_pade_limit(tf, order, tau_max)
            end = time.perf_counter()
            ours.seconds_per_loop += (mid - start) / len(loops)
            pc.seconds_per_loop += (end - mid) / len(loops)
            ours.errors.append(relative_error(limit, tau_star))
            pc.errors.append(relative_error(pc_limit, tau_star))
            # Against the exact τ* a Padé limit is off by the approximation itself; whether
            # python-control is wrong is judged against our limit of the same approximation.
            same.errors.append(
                _judge(
                    cases,
                    name,
                    label,
                    f"n={order}",
                    Answer(limit, omega),
                    Answer(pc_limit, math.nan),
                    rtol=RTOL,
                )
            )
        pc.baseline = ours.seconds_per_loop
        methods += [ours, pc]
        agreement.append(same)
    notes = [
        "errors of the two tools are against the exact τ* (the approximation's own error);",
        "'vs ours' is python-control against our limit of the same Padé order (like for like),",
        f"the cases below are judged on it (bisection to min(1e-12, 1e-13·T_max) s, "
        f"T_max = {TAU_MAX_FACTOR:g}·τ*).",
    ]
    return Group(name, "exact τ* (direct method)", methods + agreement, cases, notes)


@dataclass
class KStarRow:
    """One critical-gain loop: exact K*, the closed form, python-control's answers by order."""

    plant: str
    delay: float
    exact: Answer
    closed: Answer
    answers: dict[int, tuple[Answer, Answer]] = field(default_factory=dict)


def critical_group(orders: Sequence[int], repeats: int) -> tuple[Group, list[KStarRow]]:
    """Group 3: critical gains; returns the group and the per-loop rows for the K* matrix."""
    name = f"{len(PLANTS) * len(CRITICAL_DELAYS)} critical-gain loops: K* at fixed T"
    module = critical_gain_module()
    specs = [(p, t) for p in PLANTS for t in CRITICAL_DELAYS]
    loops = [delayed_loop(p, t) for p, t in specs]
    tfs = [control.tf(list(p.num), list(p.den)) for p, _ in specs]
    n = len(specs)
    cases: list[Case] = []
    notes: list[str] = []
    methods: list[Method] = []
    if module is not None:
        ours = Method(
            "ours: critical_gain (exact)",
            _per_loop(lambda: [module.critical_gain(lo) for lo in loops], n, repeats),
        )
        reference = ours.name
    else:
        ours = Method(
            "closed form by brentq (critical_gain not installed)",
            _per_loop(lambda: [closed_form_critical_gain(p, t) for p, t in specs], n, repeats),
        )
        reference = "closed forms"
        notes.append("ncs_testbed.margins.critical_gain is not installed: exact K* = closed form")
    methods.append(ours)
    closed_errors: list[float] = []
    rows: list[KStarRow] = []
    for (plant, delay), lo in zip(specs, loops, strict=True):
        closed = closed_form_critical_gain(plant, delay)
        if module is not None:
            result = module.critical_gain(lo)
            exact = Answer(float(result.k), float(result.omega))
        else:
            exact = closed
        ours.errors.append(0.0)
        closed_errors.append(relative_error(closed.value, exact.value))
        rows.append(KStarRow(plant.name, delay, exact, closed))
    if module is not None:
        notes.append(
            f"closed forms against critical_gain: max rel. difference {max(closed_errors):.1e}"
        )
    caught_count = 0
    for order in orders:
        pc_default = Method(
            f"python-control: GM of G·pade(T, {order}), default",
            _per_loop(
                lambda order=order: [
                    control.stability_margins(tf * control.tf(*control.pade(d, order)))
                    for tf, (_, d) in zip(tfs, specs, strict=True)
                ],
                n,
                repeats,
            ),
        )
        pc_min = Method(f"python-control: GM of G·pade(T, {order}), min of returnall", math.nan)
        mine = same = None
        if module is not None:
            same = Method(f"python-control default vs ours, same pade n={order}", math.nan)
            mine = Method(
                f"ours: approximate_critical_gain(pade, {order})",
                _per_loop(
                    lambda order=order: [
                        module.approximate_critical_gain(lo, "pade", order) for lo in loops
                    ],
                    n,
                    repeats,
                ),
            )
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for lo, tf, row in zip(loops, tfs, rows, strict=True):
                label, exact = f"{row.plant}, T={row.delay:g} s", row.exact
                default, every = pc_critical_gain(tf, row.delay, order)
                row.answers[order] = (default, every)
                form = f"n={order}"
                pc_default.errors.append(
                    _judge(
                        cases, name, label, f"default {form}", exact, default, omega_rtol=math.inf
                    )
                )
                pc_min.errors.append(
                    _judge(cases, name, label, f"min {form}", exact, every, omega_rtol=math.inf)
                )
                if mine is not None and same is not None:
                    approx = module.approximate_critical_gain(lo, "pade", order)
                    mine.errors.append(relative_error(float(approx.k), exact.value))
                    same.errors.append(relative_error(default.value, float(approx.k)))
        caught_count += len(caught)
        methods += [pc_default, pc_min] + [m for m in (mine, same) if m is not None]
    notes.append(f"warnings raised by python-control: {caught_count}")
    return Group(name, reference, methods, cases, notes), rows


# --------------------------------------------------------------------------- printing


def _fmt_err(values: Sequence[float]) -> tuple[str, str]:
    """Max and median of the finite errors, as text."""
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return "—", "—"
    return f"{max(finite):.1e}", f"{statistics.median(finite):.1e}"


def print_group(group: Group) -> None:
    """The group's method table, notes and wrong cases."""
    print(f"\n## {group.title}   (exact: {group.reference})")
    base = group.methods[0].seconds_per_loop
    print(f"{'method':<52} {'time/loop':>10} {'× ours':>8} {'max err':>9} {'median':>9}")
    for m in group.methods:
        t = m.seconds_per_loop
        ratio = t / (base if m.baseline is None else m.baseline)
        timing = f"{t * 1e3:8.3f} ms {ratio:8.2f}" if math.isfinite(t) else f"{'':>11} {'':>8}"
        mx, med = _fmt_err(m.errors) if m.errors else ("—", "—")
        nonfinite = sum(not math.isfinite(e) for e in m.errors)
        extra = f"  ({nonfinite} non-finite)" if nonfinite else ""
        print(f"{m.name:<52} {timing} {mx:>9} {med:>9}{extra}")
    for note in group.notes:
        print(f"  note: {note}")
    serious = [c for c in group.cases if c.case != INACCURATE]
    inaccurate = [c for c in group.cases if c.case == INACCURATE]
    print(f"python-control wrong: {len(group.cases)} answers", end="")
    counts = {k: sum(c.case == k for c in group.cases) for k in CASES}
    print(" (" + ", ".join(f"{k}: {v}" for k, v in counts.items()) + ")")
    shown = serious + (inaccurate if len(inaccurate) <= 20 else [])
    for c in shown:
        print(
            f"  {c.case:<36} {c.loop:<26} {c.form:<14} exact {c.exact:.10g}  "
            f"python-control {c.value:.10g}"
        )
    if len(inaccurate) > 20:
        print(f"  ({len(inaccurate)} '{INACCURATE}' cases: see the K* matrix below)")


def print_kstar_matrix(rows: Sequence[KStarRow], orders: Sequence[int]) -> None:
    """Per loop: exact K*, closed form, and python-control's relative error at each order."""
    print("\n## K* by python-control against the exact K*: relative error, [M] missed crossing")
    for form_index, form in ((0, "default gain margin"), (1, "smallest of returnall")):
        print(f"\n{form}:")
        head = "".join(f"{'n=' + str(o):>10}" for o in orders)
        print(f"{'plant':<16}{'T/s':>5}{'K* exact':>14}{'closed form':>14}{'ω*':>10}{head}")
        for row in rows:
            cells = ""
            for o in orders:
                ans = row.answers[o][form_index]
                err = relative_error(ans.value, row.exact.value)
                flag = "M" if classify(row.exact, ans, omega_rtol=math.inf) == MISSED else " "
                cells += f"{err:9.1e}{flag}"
            print(
                f"{row.plant:<16}{row.delay:>5g}{row.exact.value:>14.9f}"
                f"{row.closed.value:>14.9f}{row.exact.omega:>10.5f}{cells}"
            )


def main(argv: Sequence[str] | None = None) -> None:
    """Run the three groups and print their tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="smoke run: 9 Table loops, Padé orders 1 and 6"
    )
    parser.add_argument("--repeats", type=int, default=None, help="timed passes per figure")
    args = parser.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 5)
    orders = (1, 6) if args.quick else PADE_ORDERS
    loops = table_loops(args.quick)
    versions = ", ".join(
        f"{pkg} {importlib.metadata.version(pkg)}" for pkg in ("control", "numpy", "scipy")
    )
    print(
        f"# {platform.python_implementation()} {platform.python_version()}, "
        f"{platform.machine()}; {versions}; median of {repeats} timed passes"
        + (" (quick)" if args.quick else "")
    )
    print(
        "# errors are relative to the exact value; '× ours' = time / that of the group's first"
        " row (Padé limits: / ours at the same order)"
    )
    print_group(delay_margin_group(loops, repeats))
    print_group(pade_group(loops, orders))
    group, rows = critical_group(orders, repeats)
    print_group(group)
    print_kstar_matrix(rows, orders)


if __name__ == "__main__":
    main()
