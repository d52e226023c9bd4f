"""Critical gain K* against delay T, exact and under Padé and cascaded-lag approximations.

Reproduces the comparison of document 002 (Liang 1971), ch. IV §2 (Figs. 4.1–4.6 in its list of
figures) for the plants 1/(s+1), 1/s(s+1), 1/(s+1)² and 1/(s+1)(s+5) under a gain k and the
delay e^{-sT}: for each plant one figure of K* against T (exact, Padé 1–6, lag 1–10, with the
relative error of each approximation below it), a table at T = 0.2, 1 and 5 s, and the CSV
files of both. Everything in the output folder is written by this script, README included, so
that no number in it is copied by hand. It prints the table, its findings and its timings.

Run: ``.venv/bin/python benchmarks/critical_gains.py [--out DIR] [--points N]``
(default ``docs/results/approximations``, 61 delays from 0.05 to 10 s).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import platform
import sys
import textwrap
import time
from pathlib import Path

# Measure the working tree, not a possibly stale installed copy of the package.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from _timing import median_seconds  # benchmarks/ is on sys.path when a script runs
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ncs_testbed.margins.approximations import cascaded_lag, pade
from ncs_testbed.margins.critical_gain import (
    CriticalGainTable,
    approximate_critical_gain,
    critical_gain,
    critical_gain_table,
)
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller

ROOT = Path(__file__).resolve().parents[1]
# Document 002, ch. IV (list of figures 4.1–4.6): the four plants, as (file stem, descending
# denominator); the numerator is the gain K = k.
PLANTS = {
    "1/(s+1)": ("first_order", [1.0, 1.0]),
    "1/s(s+1)": ("integrator", [1.0, 1.0, 0.0]),
    "1/(s+1)^2": ("double_pole", [1.0, 2.0, 1.0]),
    "1/(s+1)(s+5)": ("two_poles", [1.0, 6.0, 5.0]),
}
TABLE_DELAYS = (0.2, 1.0, 5.0)  # s, the delays asked for
PADE_ORDERS = range(1, 7)
LAG_ORDERS = range(1, 11)
T_MIN, T_MAX = 0.05, 10.0  # s, the delay axis of the figures
DPI = 100
# Relative error below which an approximation equals the exact K* within rounding: the exact K*
# agrees with the closed forms of tests/test_critical_gain.py to ~2e-13 over the figures' delays.
_ROUNDING = 1e-12


def loop_of(name: str, delay: float) -> DelayedLoop:
    """k·G(s)·e^{-sT} for the plant ``name`` at delay T (s), k = 1 (the gain is what is found)."""
    _, den = PLANTS[name]
    return DelayedLoop(Rational.from_descending([1.0], den), controller(1.0), delay, name)


def methods() -> list[str]:
    """Row names in table order."""
    return [f"pade-{n}" for n in PADE_ORDERS] + [f"lag-{n}" for n in LAG_ORDERS]


def sweep(name: str, delays: np.ndarray) -> list[CriticalGainTable]:
    """The critical-gain table of plant ``name`` at each delay (s)."""
    return [critical_gain_table(loop_of(name, t), PADE_ORDERS, LAG_ORDERS) for t in delays]


# ---------------------------------------------------------------- figures


def plot_plant(path: Path, name: str, tables: list[CriticalGainTable]) -> None:
    """K* against T (top) and the approximations' relative errors (bottom), log axes."""
    t = np.array([tb.delay for tb in tables])
    exact = np.array([tb.exact.k for tb in tables])
    fig = Figure(figsize=(9.0, 7.5), dpi=DPI, layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    colours = {
        **dict(
            zip(
                (f"pade-{n}" for n in PADE_ORDERS),
                colormaps["Blues"](np.linspace(0.35, 1.0, len(PADE_ORDERS))),
                strict=True,
            )
        ),
        **dict(
            zip(
                (f"lag-{n}" for n in LAG_ORDERS),
                colormaps["Oranges"](np.linspace(0.3, 1.0, len(LAG_ORDERS))),
                strict=True,
            )
        ),
    }
    for method in methods():
        k = np.array([tb.row(method).gain.k for tb in tables])
        rel = np.array([tb.row(method).relative_error for tb in tables])
        label = method if np.any(np.isfinite(k)) else f"{method} (K* = ∞)"
        k[~np.isfinite(k)] = np.nan
        top.plot(t, k, "-", color=colours[method], lw=1.0, label=label)
        over = np.where(np.isfinite(rel) & (rel > 0), rel, np.nan)
        under = np.where(np.isfinite(rel) & (rel < 0), -rel, np.nan)
        bottom.plot(t, over, "-", color=colours[method], lw=1.0)
        bottom.plot(t, under, ":", color=colours[method], lw=1.2)
    top.plot(t, exact, "-", color="k", lw=2.2, label="exact e^(-sT)", zorder=5)
    bottom.axhline(_ROUNDING, color="0.4", lw=0.8, ls="-.")
    for td in TABLE_DELAYS:
        for ax in (top, bottom):
            ax.axvline(td, color="0.5", lw=0.8, ls="--", zorder=0)
        k_mark = next(tb.exact.k for tb in tables if tb.delay == td)
        top.plot([td], [k_mark], "o", color="k", ms=5, zorder=6)
        top.annotate(f"T = {td:g} s", (td, k_mark), xytext=(4, 6), textcoords="offset points")
    top.set_xscale("log")
    top.set_yscale("log")
    bottom.set_yscale("log")
    top.set_ylabel("critical gain K*")
    top.set_title(f"K·{name}·e^(-sT): critical gain against delay (document 002, ch. IV)")
    bottom.set_ylabel("|K*_approx / K*_exact − 1|")
    bottom.set_xlabel("delay T (s)")
    for ax in (top, bottom):
        ax.grid(True, which="both", alpha=0.3)
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    bottom.legend(
        handles=[
            Line2D([], [], color="k", ls="-", label="over-estimate"),
            Line2D([], [], color="k", ls=":", label="under-estimate"),
            Line2D([], [], color="0.4", ls="-.", label=f"rounding level {_ROUNDING:g}"),
        ],
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=7,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, format="png", dpi=DPI)


# ---------------------------------------------------------------- files


def write_table_csv(path: Path, tables: dict[str, list[CriticalGainTable]]) -> None:
    """One row per (plant, T, method) at the table delays; inf/nan as Python writes them."""
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["plant", "delay_s", "method", "k_star", "omega_rad_s", "error", "rel_error"])
        for name, rows in tables.items():
            for tb in rows:
                w.writerow([name, _g(tb.delay), "exact", _g(tb.exact.k), _g(tb.exact.omega)])
                for r in tb.rows:
                    w.writerow(
                        [
                            name,
                            _g(tb.delay),
                            r.gain.method,
                            _g(r.gain.k),
                            _g(r.gain.omega),
                            _g(r.error),
                            _g(r.relative_error),
                        ]
                    )


def write_curves_csv(path: Path, curves: dict[str, list[CriticalGainTable]]) -> None:
    """The figures' data: one row per (plant, T) with K* of every method."""
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["plant", "delay_s", "exact", *methods()])
        for name, rows in curves.items():
            for tb in rows:
                w.writerow(
                    [name, _g(tb.delay), _g(tb.exact.k)] + [_g(tb.row(m).gain.k) for m in methods()]
                )


def _g(x: float) -> str:
    """The shortest text that reads back as the same float; ``inf``/``nan`` as words."""
    return repr(float(x))


def _pct(x: float) -> str:
    """A relative error as a signed percentage with 3 significant digits (∞ for inf)."""
    if math.isinf(x):
        return "∞"
    return f"{100.0 * x:+.3g} %"


# ---------------------------------------------------------------- findings


def findings(
    tables: dict[str, list[CriticalGainTable]], curves: dict[str, list[CriticalGainTable]]
) -> list[str]:
    """Statements about the comparison, each computed from the numbers it states."""
    out = []
    cells = [tb for rows in tables.values() for tb in rows]
    all_curve = [tb for rows in curves.values() for tb in rows]
    for family, orders in (("Padé", PADE_ORDERS), ("lag", LAG_ORDERS)):
        prefix = "pade" if family == "Padé" else "lag"
        rels = [tb.row(f"{prefix}-{n}").relative_error for tb in all_curve for n in orders]
        finite = [r for r in rels if math.isfinite(r)]
        over = sum(r > _ROUNDING for r in finite)
        under = [r for r in finite if r < -_ROUNDING]
        infinite = sum(math.isinf(r) for r in rels)
        worst_under = f" (the largest by {_pct(min(under))})" if under else ""
        out.append(
            f"- {family}, over all {len(all_curve)} (plant, T) points of the figures and every "
            f"order ({len(rels)} K*): {over} over-estimates, {len(under)} under-estimates"
            f"{worst_under}, {len(finite) - over - len(under)} equal to the exact K* within "
            f"rounding (|error| ≤ {_ROUNDING:g}), {infinite} with no finite limit where the "
            "exact K* is finite."
        )
    # Monotone convergence in order, at every delay of the figures.
    for family, prefix, orders in (("Padé", "pade", PADE_ORDERS), ("lag", "lag", LAG_ORDERS)):
        bad = []
        for tb in all_curve:
            errs = [abs(tb.row(f"{prefix}-{n}").relative_error) for n in orders]
            # At the rounding level the error need not fall further.
            if any(a <= b and a > _ROUNDING for a, b in itertools.pairwise(errs)):
                bad.append(f"{tb.label} at T = {tb.delay:.3g} s")
        if bad:
            out.append(f"- The {family} error does not fall with every order at: {bad}.")
        else:
            out.append(
                f"- The {family} error falls with every order at every delay of the figures "
                f"(down to the rounding level, {_ROUNDING:g})."
            )
    # How the errors move with the delay: rising along the whole axis, or peaking inside it.
    for family, prefix, orders in (("Padé", "pade", PADE_ORDERS), ("lag", "lag", LAG_ORDERS)):
        rising, peaks = 0, []
        for name, rows in curves.items():
            peak_t = []
            for n in orders:
                pairs = [(abs(tb.row(f"{prefix}-{n}").relative_error), tb.delay) for tb in rows]
                pairs = [(e, t) for e, t in pairs if math.isfinite(e) and e > _ROUNDING]
                if not pairs:
                    continue
                if all(a[0] < b[0] for a, b in itertools.pairwise(pairs)):
                    rising += 1
                else:
                    peak_t.append(max(pairs)[1])
            if peak_t:
                peaks.append(
                    f"{name}: {len(peak_t)} orders, peak at T = "
                    f"{min(peak_t):.2g}–{max(peak_t):.2g} s"
                )
        text = f"- The {family} error grows with T over the whole axis on {rising} (plant, order) "
        text += "curves" if rising != 1 else "curve"
        if peaks:
            text += f"; elsewhere it has its largest value inside the axis ({'; '.join(peaks)})"
        out.append(text + ".")
    # The best lag against the Padé approximands, cell by cell in the table.
    best_lag = f"lag-{LAG_ORDERS[-1]}"
    for n in PADE_ORDERS:
        worse = sum(
            abs(tb.row(best_lag).relative_error) > abs(tb.row(f"pade-{n}").relative_error)
            for tb in cells
        )
        if worse < len(cells):
            out.append(
                f"- {best_lag} errs more than pade-{n} in {worse} of the table's {len(cells)} "
                "cells."
            )
        else:
            out.append(
                f"- {best_lag} errs more than pade-{n} (and every higher Padé order) in all "
                f"{len(cells)} cells of the table."
            )
            break
    # Why the sign: at the exact crossover, the approximation's phase lag against ωT.
    ratios = {"pade": [], "lag": []}
    gains = []
    for tb in all_curve:
        w = tb.exact.omega
        for prefix, orders in (("pade", PADE_ORDERS), ("lag", LAG_ORDERS)):
            for n in orders:
                lag_rad, gain = approximation_response(prefix, n, tb.delay, w)
                ratios[prefix].append(lag_rad / (w * tb.delay))
                if prefix == "lag":
                    gains.append(gain)
    never_under = all(r.relative_error >= -_ROUNDING for tb in all_curve for r in tb.rows)
    most = max(ratios["pade"] + ratios["lag"])
    if most <= 1.0 + _ROUNDING:
        text = (
            "- Why: at the exact phase crossover ω_pc of every point of the figures, the phase "
            "lag −∠R(jω_pc) of each approximation R is at most the delay's ω_pc·T (ratio "
            f"{min(ratios['pade']):.3f}–{max(ratios['pade']):.6f} for Padé, "
            f"{min(ratios['lag']):.3f}–{max(ratios['lag']):.6f} for the lags; a ratio within "
            f"{_ROUNDING:g} of 1 is rounding), and the lags also attenuate (|C_n(jω_pc)| = "
            f"{min(gains):.3f}–{max(gains):.6f}; a Padé approximand has gain 1, document 002 "
            "§1.2). So the approximated loop reaches −180° only at a higher frequency, where "
            "these plants' |G| is smaller, and its critical gain is larger"
        )
        if never_under:
            text += ": every approximation promises more gain than the delayed loop tolerates"
        out.append(text + ".")
    else:
        out.append(
            f"- At the exact phase crossover some approximation lags more than the delay "
            f"(ratio up to {most:.6f})."
        )
    # The exact K* against T.
    falling = [
        name
        for name, rows in curves.items()
        if all(a.exact.k > b.exact.k for a, b in itertools.pairwise(rows))
    ]
    out.append(
        f"- The exact K* falls as T grows on {len(falling)} of {len(curves)} plants "
        f"({', '.join(falling)}) over {T_MIN:g}–{T_MAX:g} s."
    )
    # Document 002, eq. 1.12: Padé-1 and lag-2 have the same phase lag, so the same phase
    # crossover, and lag-2 attenuates by 1/(1 + (ωT/2)²); its K* is Padé-1's times that factor.
    dev = 0.0
    for tb in all_curve:
        p1, l2 = tb.row("pade-1").gain, tb.row("lag-2").gain
        if math.isfinite(p1.k) and math.isfinite(l2.k):
            predicted = p1.k * (1.0 + (p1.omega * tb.delay / 2.0) ** 2)
            dev = max(dev, abs(l2.k / predicted - 1.0), abs(l2.omega / p1.omega - 1.0))
    out.append(
        "- Document 002, eq. 1.12 (Padé-1 and lag-2 give the same phase lag −2·atan(ωT/2)): "
        "lag-2's K* is Padé-1's times 1 + (ω_pc·T/2)² at the same ω_pc, at every delay of the "
        f"figures, to {dev:.1e} relative."
    )
    return out


def approximation_response(kind: str, order: int, delay: float, w: float) -> tuple[float, float]:
    """(phase lag −∠R(jω), rad, continuous from ω = 0; gain |R(jω)|) of the approximation R."""
    num, den = (pade if kind == "pade" else cascaded_lag)(order, delay)
    # 2000 steps from 0 to ω: each changes the phase by far less than π, so unwrap is exact.
    grid = np.linspace(0.0, w, 2001)
    r = num(1j * grid) / den(1j * grid)
    return float(-np.unwrap(np.angle(r))[-1]), float(abs(r[-1]))


# ---------------------------------------------------------------- README


def worst_by_order(tables: dict[str, list[CriticalGainTable]]) -> list[str]:
    """Markdown: the largest error of each order over the table's cells, and where."""
    cells = [tb for rows in tables.values() for tb in rows]

    def worst(method: str) -> str:
        rels = [tb.row(method).relative_error for tb in cells]
        top = max(rels, key=abs)
        where = [
            f"{tb.label}, T = {tb.delay:g} s"
            for tb in cells
            if tb.row(method).relative_error == top
        ]
        place = where[0] if len(where) == 1 else f"{len(where)} cells: {'; '.join(where)}"
        return f"{_pct(top)} ({place})"

    lines = [
        f"| order | Padé: largest error over the {len(cells)} cells | "
        "lag: largest error over the cells |",
        "|---:|---|---|",
    ]
    for n in range(1, max(PADE_ORDERS[-1], LAG_ORDERS[-1]) + 1):
        p = worst(f"pade-{n}") if n in PADE_ORDERS else ""
        lag = worst(f"lag-{n}") if n in LAG_ORDERS else ""
        lines.append(f"| {n} | {p} | {lag} |")
    return lines


def markdown_table(name: str, rows: list[CriticalGainTable]) -> list[str]:
    """One plant: methods down, the table delays across (K* and relative error)."""
    head = "| method | " + " | ".join(f"K* (T = {tb.delay:g} s) | error" for tb in rows) + " |"
    lines = [f"### K·{name}·e^(-sT)", "", head, "|---|" + "---:|---:|" * len(rows)]
    exact = " | ".join(f"{tb.exact.k:.6g} (ω = {tb.exact.omega:.4g}) | —" for tb in rows)
    lines.append(f"| exact | {exact} |")
    for m in methods():
        cells = []
        for tb in rows:
            r = tb.row(m)
            k = "∞" if math.isinf(r.gain.k) else f"{r.gain.k:.6g}"
            cells.append(f"{k} | {_pct(r.relative_error)}")
        lines.append(f"| {m} | {' | '.join(cells)} |")
    return [*lines, ""]


def write_readme(
    path: Path,
    tables: dict[str, list[CriticalGainTable]],
    found: list[str],
    timing: dict[str, float],
    points: int,
) -> None:
    """The folder's README: how it was made, the table, the findings and the timings."""
    figures = [
        f"- `critical_gain_{stem}.png`: K·{name}·e^(-sT)" for name, (stem, _) in PLANTS.items()
    ]
    text = [
        "# Critical gain under delay approximations (document 002, ch. IV)",
        "",
        "Written by `benchmarks/critical_gains.py`; every number and figure here comes from that "
        "run (nothing is copied by hand). Command:",
        "",
        "    .venv/bin/python benchmarks/critical_gains.py",
        "",
        "What is compared. For each plant G of document 002's ch. IV (1/(s+1), 1/s(s+1), "
        "1/(s+1)², 1/(s+1)(s+5)) under negative unity feedback with a gain k and a delay T, the "
        "critical gain K* is the smallest k > 0 at which k·G(s)·e^{-sT} is not stable. It is "
        "computed exactly (`ncs_testbed.margins.critical_gain.critical_gain`: the smallest gain "
        "margin 1/|G(jω)| over all phase crossovers ∠G(jω) − ωT = −π, found by brentq on a "
        "continuous phase up to a proven frequency bound) and with e^{-sT} replaced by the Padé "
        "approximand of order 1–6 (document 002, eqs. 1.4–1.8) or the cascaded lag of order "
        "1–10 (eq. 1.14) (`approximate_critical_gain`: from the real roots of the polynomial "
        "Im[G(jω)·N(jω)/D(jω)] = 0, confirmed by the roots of the characteristic polynomial). "
        "The error of an approximation is K*_approx/K*_exact − 1: positive means that it "
        "promises more gain than the delayed loop tolerates.",
        "",
        "Not compared with printed values: the text of document 002 available here has the list "
        "of figures of ch. IV (4.1–4.2 root loci of K/(s+1) and K/s(s+1) with various "
        "approximands, 4.3 phase angles, 4.4–4.6 overshoot against gain for K/(s+1), "
        "K/(s+1)(s+5) and K/(s+1)²) but not the figures or their numbers. The exact K* is "
        "checked instead in `tests/test_critical_gain.py` against the closed forms "
        "(e.g. ωT + atan ω = π, K* = √(1 + ω²) for 1/(s+1)) and against the direct method of "
        "document 000 (stable at K*(1 − 10⁻⁶), unstable at K*(1 + 10⁻⁶)), and the approximated "
        "K* against closed forms (Padé-1, lag-1, lag-2 of 1/(s+1)) and a root-count scan.",
        "",
        "Files:",
        "",
        *figures,
        f"  (top: K* against T on log axes, {points} delays from {T_MIN:g} to {T_MAX:g} s, exact "
        "in black, Padé in blues, lags in oranges, the table's delays marked; a gap is an "
        "infinite K*. Bottom: |relative error|, solid where the approximation over-estimates "
        f"K*, dotted where it under-estimates; below the dash-dotted line at {_ROUNDING:g} the "
        "error is rounding.)",
        "- `critical_gains.csv`: the table below (plant, delay_s, method, k_star, "
        "omega_rad_s, error, rel_error).",
        "- `critical_gain_curves.csv`: the figures' data (K* of every method at every delay).",
        "",
        "## What it shows",
        "",
        *found,
        "",
        *worst_by_order(tables),
        "",
        "## The table",
        "",
        "K* is dimensionless (a factor on the loop gain); ω (rad/s) is the frequency of the roots "
        "on the imaginary axis at the exact K*; ∞: the approximated loop is stable for every "
        "gain.",
        "",
    ]
    for name, rows in tables.items():
        text += markdown_table(name, rows)
    text += [
        "## Timing",
        "",
        f"On {platform.python_implementation()} {platform.python_version()}, "
        f"{platform.machine()}: the whole script (sweep, table, figures, files) took "
        f"{timing['total']:.1f} s, of which the {timing['calls']:.0f} critical-gain "
        f"computations of the sweep took {timing['sweep']:.1f} s. One exact K* (1/(s+1)(s+5), "
        f"T = 1 s) takes {timing['exact'] * 1e3:.2f} ms, one Padé-6 K* "
        f"{timing['pade'] * 1e3:.2f} ms, one lag-10 K* {timing['lag'] * 1e3:.2f} ms "
        "(medians of 21 runs).",
        "",
    ]
    path.write_text("\n".join(_wrapped(line) for line in text), encoding="utf-8")


def _wrapped(line: str) -> str:
    """Prose and bullets folded at 100 columns; tables, headings and code left alone."""
    if len(line) <= 100 or line.startswith(("|", "#", "    ")):
        return line
    indent = "  " if line.startswith(("- ", "  ")) else ""
    return textwrap.fill(line, width=100, subsequent_indent=indent, break_on_hyphens=False)


# ---------------------------------------------------------------- main


def main() -> None:
    """Compute the sweep and the table, write the folder, print the table and timings."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs/results/approximations")
    parser.add_argument("--points", type=int, default=61, help="delays on the figures' axis")
    args = parser.parse_args()
    if args.points < 2:
        parser.error("--points must be at least 2")
    start = time.perf_counter()
    delays = np.unique(np.concatenate([np.geomspace(T_MIN, T_MAX, args.points), TABLE_DELAYS]))

    sweep_start = time.perf_counter()
    curves = {name: sweep(name, delays) for name in PLANTS}
    sweep_s = time.perf_counter() - sweep_start
    tables = {
        name: [tb for tb in rows if tb.delay in TABLE_DELAYS] for name, rows in curves.items()
    }

    args.out.mkdir(parents=True, exist_ok=True)
    for name, (stem, _) in PLANTS.items():
        plot_plant(args.out / f"critical_gain_{stem}.png", name, curves[name])
    write_table_csv(args.out / "critical_gains.csv", tables)
    write_curves_csv(args.out / "critical_gain_curves.csv", curves)
    found = findings(tables, curves)

    probe = loop_of("1/(s+1)(s+5)", 1.0)
    timing = {
        "sweep": sweep_s,
        "calls": len(PLANTS) * delays.size * (1 + len(PADE_ORDERS) + len(LAG_ORDERS)),
        "exact": median_seconds(lambda: critical_gain(probe), 21),
        "pade": median_seconds(lambda: approximate_critical_gain(probe, "pade", 6), 21),
        "lag": median_seconds(lambda: approximate_critical_gain(probe, "lag", 10), 21),
    }
    timing["total"] = time.perf_counter() - start
    write_readme(args.out / "README.md", tables, found, timing, args.points)

    print(f"# {platform.python_implementation()} {platform.python_version()}, {platform.machine()}")
    for name, rows in tables.items():
        print(f"\nK·{name}·e^(-sT)")
        print(
            f"{'method':<8}"
            + "".join(f"{'T = ' + format(tb.delay, 'g') + ' s':>26}" for tb in rows)
        )
        print(
            f"{'exact':<8}"
            + "".join(f"{tb.exact.k:>14.6g} (ω {tb.exact.omega:6.4g})" for tb in rows)
        )
        for m in methods():
            cells = "".join(
                f"{tb.row(m).gain.k:>14.6g} {_pct(tb.row(m).relative_error):>11}" for tb in rows
            )
            print(f"{m:<8}{cells}")
    print()
    print("\n".join(found))
    print("\n".join(worst_by_order(tables)))
    print()
    print(
        f"sweep: {timing['calls']:.0f} critical gains in {sweep_s:.2f} s "
        f"({sweep_s / timing['calls'] * 1e3:.2f} ms each)"
    )
    for key, label in (("exact", "exact"), ("pade", "Padé-6"), ("lag", "lag-10")):
        print(f"one {label:<7} K* (1/(s+1)(s+5), T = 1 s): {timing[key] * 1e3:8.3f} ms median")
    print(f"total: {timing['total']:.2f} s; wrote {args.out}")


if __name__ == "__main__":
    main()
