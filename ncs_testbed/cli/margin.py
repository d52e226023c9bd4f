"""``ncs-testbed margin``: the delay margin of one loop, in the four steps of document 000."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from dc_motor_sim.presets import get_motor
from ncs_testbed.cli._common import add_loop_options, emit_json, equation_from_args
from ncs_testbed.cli.margin_structure import run_structure_margin
from ncs_testbed.cli.structure_options import add_structure_options
from ncs_testbed.cli.values import bounded
from ncs_testbed.margins.direct_method import DelayMarginResult, delay_margin
from ncs_testbed.margins.frequency import frequency_margins
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.sampled import SampledMargin, sampled_delay_margin
from ncs_testbed.margins.spectral import CrossCheck, crosscheck
from pi_controller.law import DEFAULT_INTEGRATOR, INTEGRATORS

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``margin`` subparser."""
    p = sub.add_parser(
        "margin",
        help="exact delay margin, crossings and stability intervals of the PI loop",
        description="Delay margin of P(s) + Q(s)e^{-sτ} for the motor under PI(D) control.",
    )
    p.add_argument(
        "--system",
        choices=("motor", "structure"),
        default="motor",
        help="motor: document 000's loop (default); structure: document 001's shear frame",
    )
    add_loop_options(p, transfer_function=True)
    # Bounded: the scan lists every crossing up to τ_max, so its work grows with it.
    p.add_argument(
        "--tau-max",
        type=bounded(0.0, 1000.0, low_open=True),
        default=None,
        help="end of the interval scan, s, in (0, 1000]",
    )
    p.add_argument(
        "--sample-period",
        type=bounded(0.0, 1.0, low_open=True),
        default=None,
        metavar="H",
        help="also compute the sampled-data margin τ*_h of the loop as the testbed runs it, "
        "sampled every H s (e.g. 0.001)",
    )
    p.add_argument(
        "--integrator",
        choices=INTEGRATORS,
        default=DEFAULT_INTEGRATOR,
        help=f"discrete PI form for τ*_h (default {DEFAULT_INTEGRATOR})",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_structure_options(p, loop=False)
    p.add_argument(
        "--mu",
        type=bounded(0.0, 1e6, low_open=True),
        default=None,
        help="structure: also count the right-half-plane roots and the scaled-delay margin at "
        "this gain",
    )
    p.add_argument(
        "--root-locus",
        default=None,
        metavar="PNG",
        help="structure: also draw the exact root locus, μ from 0 to 100, to this file",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compute and print; returns the exit code."""
    if args.system == "structure":
        return run_structure_margin(args)
    equation = equation_from_args(args)
    result = delay_margin(equation, tau_max=args.tau_max)
    check = None
    if result.classification == "delay-dependent" and result.tau_star > 0:
        check = crosscheck(equation, result.tau_star, result.omega_c)
    freq = frequency_margins(equation)
    sampled = _sampled(args)
    if args.json:
        out = _as_json(args, result, check, freq.to_dict())
        out["sample_period"] = args.sample_period
        out["integrator"] = args.integrator if sampled is not None else None
        out["tau_star_sampled"] = None if sampled is None else sampled.tau_star_sampled
        out["sampled"] = None if sampled is None else sampled.to_dict()
        emit_json(out)
    else:
        print(_as_text(args, result, check, freq.delay_margin))
        if sampled is not None:
            gap = result.tau_star - sampled.tau_star_sampled
            print(
                f"Sampled-data margin (h = {args.sample_period:g} s, {args.integrator} PI, ZOH "
                f"from each command's arrival): τ*_h = {sampled.tau_star_sampled:.6f} s at "
                f"{sampled.omega:.4f} rad/s; τ* − τ*_h = {gap * 1e3:.4f} ms "
                f"({gap / (args.sample_period / 2):.3f} × h/2)"
            )
    return 0


def _sampled(args: argparse.Namespace) -> SampledMargin | None:
    """τ*_h when --sample-period is given (the physical motor model is needed)."""
    if args.sample_period is None:
        return None
    if getattr(args, "loop_label", None):
        raise MarginError("--sample-period models the motor loop as it runs: use --motor")
    if args.coefficients == "paper":
        raise MarginError("--sample-period needs the motor model: use --coefficients physical")
    if args.kd:
        raise MarginError("--sample-period models the PI controller as it runs: --kd must be 0")
    motor = get_motor(args.motor, alpha=args.alpha, rated_voltage=args.voltage)
    return sampled_delay_margin(
        motor, args.kp, args.ki, h=args.sample_period, integrator=args.integrator
    )


def _as_json(
    args: argparse.Namespace,
    r: DelayMarginResult,
    check: CrossCheck | None,
    freq: dict[str, Any],
) -> dict[str, Any]:
    """The JSON object documented in the README (non-finite numbers become null)."""
    return {
        "plant": getattr(args, "loop_label", None) or args.motor,
        "motor": args.motor,
        "kp": args.kp,
        "ki": args.ki,
        "kd": args.kd,
        "coefficients": args.coefficients,
        "p": r.equation.p.coef.tolist(),
        "q": r.equation.q.coef.tolist(),
        "delay_free_roots": [[z.real, z.imag] for z in r.delay_free_roots],
        "w_coefficients": r.w_coefficients.tolist(),
        "tau_star": r.tau_star,
        "omega_c": r.omega_c,
        "root_tendency": r.root_tendency,
        "classification": r.classification,
        "frequencies": [
            {"omega": f.omega, "root_tendency": f.root_tendency, "multiplicity": f.multiplicity}
            for f in r.frequencies
        ],
        "crossings": [
            {"omega": c.omega, "tau": c.tau, "root_tendency": c.root_tendency} for c in r.crossings
        ],
        "intervals": [list(i) for i in r.intervals],
        "tau_max": r.tau_max,
        "crosscheck": None if check is None else check.to_dict(),
        "frequency_margins": freq,
    }


def _as_text(
    args: argparse.Namespace,
    r: DelayMarginResult,
    check: CrossCheck | None,
    freq_delay_margin: float,
) -> str:
    """Human report following Steps 1–4 of document 000 §4.1."""
    head = getattr(args, "loop_label", None)
    if not head:
        gains = f"Kp = {args.kp:g}, Ki = {args.ki:g}" + (f", Kd = {args.kd:g}" if args.kd else "")
        head = f"motor {args.motor} ({args.coefficients} coefficients), {gains}"
    lines = [
        f"Delay margin: {head}",
        "",
        "Step 1. Characteristic equation, eqs. (5)-(7):",
        f"  Δ(s,τ) = {r.equation.describe()}",
        f"  roots at τ = 0: {_roots(r.delay_free_roots)}",
        f"  right-half-plane roots at τ = 0+: {r.unstable_at_zero}",
        "",
        "Step 2. W(ω²) = |P(jω)|² − |Q(jω)|², eqs. (11)-(13):",
        f"  W = {_w_text(r.w_coefficients)}",
        "  positive roots ω_k: "
        + (", ".join(f"{f.omega:.3f} rad/s" for f in r.frequencies) or "none"),
        "",
        "Step 3. Crossing delays τ_k,r = (θ_k + 2πr)/ω_k, eq. (14):",
    ]
    for f in r.frequencies:
        taus = [c.tau for c in r.crossings if c.omega == f.omega][:4]
        lines.append(
            f"  ω = {f.omega:.3f} rad/s: τ = "
            + ", ".join(f"{t:.5f}" for t in taus)
            + (" ..." if taus else "(none up to tau_max)")
            + f" s  (period {f.period:.5f} s)"
        )
    if not r.frequencies:
        lines.append("  none: no root ever reaches the imaginary axis")
    lines += ["", "Step 4. Root tendency RT = sgn W'(ω²), eq. (26):"]
    for f in r.frequencies:
        word = {1: "destabilising", -1: "stabilising", 0: "tangent, no crossing"}
        rt = f.root_tendency
        lines.append(f"  ω = {f.omega:.3f} rad/s: RT = {rt:+d} ({word[rt]})")
    lines += ["", f"Classification: {r.classification}"]
    if r.classification == "delay-dependent":
        lines.append(f"  τ* = {r.tau_star:.6f} s at ω_c = {r.omega_c:.4f} rad/s (RT = +1)")
    lines.append(f"Stability intervals on [0, {r.tau_max:.4g}] s: {_intervals(r.intervals)}")
    lines.append(f"Frequency domain: min PM/ω_gc = {freq_delay_margin:.6f} s")
    if check is not None:
        lines.append(
            "Cross-check (spectral collocation + Newton): rightmost root at τ* = "
            f"{check.root.real:.2e} {check.root.imag:+.6f}j, |s − jω_c| = {check.distance:.1e}; "
            f"Re s = {check.real_below:.2e} at τ*(1 − {check.rel:g}), "
            f"{check.real_above:.2e} at τ*(1 + {check.rel:g}): "
            + ("confirmed" if check.confirms else "NOT CONFIRMED")
        )
    return "\n".join(lines)


def _roots(roots: np.ndarray) -> str:
    """Roots as ``a ± jb`` pairs and reals, three decimals."""
    out = []
    for z in roots:
        if z.imag > 0:
            out.append(f"{z.real:.3f} ± j{z.imag:.3f}")
        elif z.imag == 0:
            out.append(f"{z.real:.3f}")
    return ", ".join(out)


def _w_text(w: np.ndarray) -> str:
    """W in descending powers of ω, four significant digits, as the paper prints it."""
    text = ""
    for k in range(len(w) - 1, -1, -1):
        if w[k] == 0:
            continue
        power = f"ω^{2 * k}" if k else ""
        magnitude = "" if (abs(w[k]) == 1 and k) else f"{abs(w[k]):.4g}"
        sign = "−" if w[k] < 0 else "+"
        text += (
            f" {sign} {magnitude}{power}"
            if text
            else f"{'−' if w[k] < 0 else ''}{magnitude}{power}"
        )
    return text or "0"


def _intervals(intervals: tuple[tuple[float, float], ...]) -> str:
    """Intervals as ``[a, b)`` in s, or 'none'."""
    if not intervals:
        return "none"
    parts = []
    for a, b in intervals:
        left = "[" if a == 0.0 else "("
        right = "∞)" if math.isinf(b) else f"{b:.5f})"
        parts.append(f"{left}{a:.5f}, {right}")
    return ", ".join(parts)
