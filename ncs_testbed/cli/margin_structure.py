"""``ncs-testbed margin --system structure``: document 001's margins for one layout.

The exact gain margin μ* and its crossing frequency η at the layout's delays, the paper's closed
form that applies (with its equation), the small-gain test, the right-half-plane root count at a
given μ (argument principle, confirmed by spectral collocation), the delay margin α* when the
delays scale together, and with ``--sample-period`` the same margins of the loop as it runs
(μ*_h, α*_h).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ncs_testbed.cli._common import emit_json
from ncs_testbed.cli.structure_options import pid_from_args, preset_name, sensors_from_args
from ncs_testbed.jsonable import finite_or_none
from ncs_testbed.margins.structure.characteristic import characteristic
from ncs_testbed.margins.structure.counting import rhp_count
from ncs_testbed.margins.structure.delay_margin import scaled_delay_margin
from ncs_testbed.margins.structure.gain_margin import gain_margin
from ncs_testbed.margins.structure.layout import LayoutError, StructureLayout
from ncs_testbed.margins.structure.paper_bounds import (
    NotApplicableError,
    damped_small_gain_terms,
    paper_bound,
    poles_move_left,
    small_gain_terms,
)
from ncs_testbed.margins.structure.root_locus import root_locus
from ncs_testbed.margins.structure.sampled_margin import (
    sampled_delay_margin_scaled,
    sampled_gain_margin,
)
from ncs_testbed.margins.structure.spectral import spectral_rhp_count
from ncs_testbed.spec import SpecError
from shear_frame_sim.model import get_frame

__all__ = ["run_structure_margin", "structure_layout_from_args"]

MU_MAX = 1000.0  # the largest gain searched for μ* and μ*_h
LOCUS_MU_MAX = 100.0  # document 001's loci run from μ = 0 to 100


def structure_layout_from_args(args: argparse.Namespace) -> StructureLayout:
    """The layout the options describe (raises SpecError for a bad one)."""
    try:
        return StructureLayout(
            get_frame(preset_name(args)), args.actuator, sensors_from_args(args),
            pid_from_args(args),
        )  # fmt: skip
    except LayoutError as exc:
        raise SpecError(str(exc)) from None


def _small_gain(layout: StructureLayout) -> dict[str, Any]:
    """The small-gain test: eq. 26 on an undamped frame, eq. 60 on a damped one, and eq. 22."""
    try:
        terms, equation = small_gain_terms(layout), "26"
    except NotApplicableError:
        terms, equation = damped_small_gain_terms(layout), "60"
    return {
        "equation": equation,
        "terms": [float(v) for v in terms],
        "stable_for_small_mu": bool(all(v > 0 for v in terms)),
        "poles_move_left": poles_move_left(layout),  # eq. 22 with eq. 20's exact rates
    }


def structure_margins(args: argparse.Namespace) -> dict[str, Any]:
    """Every figure of the command as one JSON-ready dictionary."""
    layout = structure_layout_from_args(args)
    frame = layout.frame
    modes = frame.modes
    gm = gain_margin(layout, mu_max=MU_MAX)
    bound = paper_bound(layout)
    out: dict[str, Any] = {
        "system": "structure",
        "preset": preset_name(args),
        "actuator": layout.actuator,
        "sensors": [
            {"storey": s.storey, "weight": s.weight, "delay": s.delay} for s in layout.sensors
        ],
        "pid": {"K0": layout.pid.K0, "K1": layout.pid.K1, "K2": layout.pid.K2},
        "frequencies": [float(w) for w in modes.frequencies],
        "periods": [float(p) for p in modes.periods],
        "damping_ratios": [float(z) for z in frame.damping_ratios],
        "gain_margin": {
            "mu": gm.mu_star,
            "eta": gm.eta,
            "small_gain_unstable": gm.small_gain_unstable,
            "crossings": [{"eta": e, "mu": m} for e, m in gm.crossings],
            "mu_max": MU_MAX,
        },
        "paper_bound": None if bound is None else bound.as_dict(),
        "small_gain": _small_gain(layout),
        "mu": args.mu,
        "unstable_roots": None,
        "unstable_roots_collocation": None,
        "delay_margin_scaled": None,
        "sample_period": args.sample_period,
        "integrator": args.integrator if args.sample_period else None,
        "gain_margin_sampled": None,
        "delay_margin_scaled_sampled": None,
    }
    if args.mu is not None:
        out["unstable_roots"] = rhp_count(characteristic(layout), args.mu)
        out["unstable_roots_collocation"] = spectral_rhp_count(layout, args.mu)
        out["delay_margin_scaled"] = scaled_delay_margin(layout, args.mu).as_dict()
    if args.sample_period:
        h, form = args.sample_period, args.integrator
        out["gain_margin_sampled"] = sampled_gain_margin(
            layout, h, integrator=form, mu_max=MU_MAX
        ).as_dict()
        if args.mu is not None:
            out["delay_margin_scaled_sampled"] = sampled_delay_margin_scaled(
                layout, args.mu, h, integrator=form
            ).as_dict()
    return finite_or_none(out)


def run_structure_margin(args: argparse.Namespace) -> int:
    """Compute and print; returns the exit code."""
    out = structure_margins(args)
    if args.root_locus:
        out["root_locus_file"] = str(_draw_root_locus(args, out))
    if args.json:
        emit_json(out)
    else:
        print(_as_text(out))
    return 0


def _draw_root_locus(args: argparse.Namespace, out: dict[str, Any]) -> Path:
    """The exact root locus, μ from 0 to 100, as a PNG (matplotlib only here)."""
    from ncs_testbed.experiments.structure_figures import plot_root_locus

    layout = structure_layout_from_args(args)
    locus = root_locus(layout, mu_max=LOCUS_MU_MAX)
    sensors = ", ".join(f"{s['storey']}:{s['weight']:g}:{s['delay']:g}" for s in out["sensors"])
    return plot_root_locus(
        args.root_locus, locus.mu, locus.roots, tracked=True,
        title=f"{out['preset']}, force on {out['actuator']}, sensors {sensors}",
    )  # fmt: skip


def _num(v: object, fmt: str = ".6g") -> str:
    return format(v, fmt) if isinstance(v, (int, float)) and math.isfinite(v) else "none"


def _as_text(o: dict[str, Any]) -> str:
    sensors = ", ".join(f"storey {s['storey']} (a = {s['weight']:g}, T = {s['delay']:g} s)"
                        for s in o["sensors"])  # fmt: skip
    pid = o["pid"]
    gm = o["gain_margin"]
    lines = [
        f"Structure {o['preset']}: force on storey {o['actuator']}; sensors {sensors}; "
        f"K0 = {pid['K0']:g}, K1 = {pid['K1']:g}, K2 = {pid['K2']:g}",
        "  natural frequencies (rad/s): " + ", ".join(f"{w:.4f}" for w in o["frequencies"]),
        f"  gain margin μ* = {_num(gm['mu'])} at η = {_num(gm['eta'])} rad/s"
        + ("  (unstable for every small μ > 0)" if gm["small_gain_unstable"] else ""),
    ]
    b = o["paper_bound"]
    if b is None:
        lines.append("  paper's closed form: none applies to this layout")
    else:
        gap = (b["mu"] - gm["mu"]) / gm["mu"] * 100 if gm["mu"] else None
        lines.append(
            f"  paper's closed form ({b['label']}, {b['kind']}): μ = {_num(b['mu'])}"
            + (f" at η = {_num(b['eta'])} rad/s" if b.get("eta") is not None else "")
            + (f"; {gap:+.3f} % from μ*" if gap is not None else "")
        )
    sg = o["small_gain"]
    lines.append(
        f"  small-gain test (eq. {sg['equation']}): "
        + ("stable" if sg["stable_for_small_mu"] else "unstable")
        + " for vanishingly small μ"
    )
    if o["mu"] is not None:
        lines.append(
            f"  at μ = {o['mu']:g}: {o['unstable_roots']} right-half-plane roots (argument "
            f"principle; collocation: {o['unstable_roots_collocation']})"
        )
        d = o["delay_margin_scaled"]
        if d["alpha_upper"] is None and d["alpha_lower"] is None:
            scaled = "unstable at the given delays (α = 1)"
        else:
            scaled = (
                f"stable for α in ({_num(d['alpha_lower'])}, {_num(d['alpha_upper'])}); "
                f"it loses stability at α = {_num(d['alpha_upper'])} "
                f"(η = {_num(d['eta_upper'])} rad/s)"
            )
        lines.append("  delays scaled together (T_k = α·T_k0): " + scaled)
    s = o["gain_margin_sampled"]
    if s is not None:
        lines.append(
            f"  sampled at h = {o['sample_period']:g} s ({o['integrator']}, ZOH): "
            f"μ*_h = {_num(s.get('mu_star'))} at η_h = {_num(s.get('eta'))} rad/s"
        )
        d = o["delay_margin_scaled_sampled"]
        if d is not None:
            lines.append(
                f"  sampled, delays scaled: α*_h = {_num(d.get('alpha_star'))} "
                f"(lower end {_num(d.get('alpha_lower'))})"
            )
    return "\n".join(lines)
