"""All four classical criteria on one loop, set against the exact direct method.

The direct method of document 000 (:func:`~ncs_testbed.margins.direct_method.delay_margin`) is
the reference: it gives the stability intervals of the delay exactly, so the loop at delay T is
stable when T lies inside one. Each criterion then either applies and gives a verdict that must
equal the reference, or does not apply and says why:

- Hurwitz and Mikhailov (document 003) test a polynomial: they apply at T = 0 only;
- Nyquist, with the exact count of right-half-plane roots, applies at every T;
- the simple Bode criterion (GM > 1 and PM > 0) applies where it is proven by the Nyquist
  criterion (:attr:`~ncs_testbed.margins.criteria.bode.BodeMargins.conclusive`), and its delay
  margin must then give the exact τ*: T + PM/ω_gc = τ*.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ncs_testbed.margins.criteria.bode import BodeMargins, BodeTableRow, bode_margins, bode_table
from ncs_testbed.margins.criteria.hurwitz import HurwitzResult, hurwitz
from ncs_testbed.margins.criteria.mikhailov import MikhailovResult, mikhailov
from ncs_testbed.margins.criteria.nyquist import NyquistResult, StabilityBoundaryError, nyquist
from ncs_testbed.margins.direct_method import DelayMarginResult, delay_margin
from ncs_testbed.margins.quasipoly import MarginError
from ncs_testbed.margins.rational import DelayedLoop

__all__ = ["CriteriaReport", "Verdict", "assess"]

# T + PM/ω_gc against τ*: both are refined to ~1e-14 relative; 1e-9 leaves room for the
# conditioning of a crossover where |L| is nearly tangent to 1.
_DELAY_RTOL = 1e-9


@dataclass(frozen=True)
class Verdict:
    """One criterion's verdict beside the reference.

    Parameters
    ----------
    name : str
        ``"Hurwitz"``, ``"Mikhailov"``, ``"Nyquist"`` or ``"Bode"``.
    applicable : bool
        Whether the criterion decides this loop.
    stable : bool or None
        Its verdict; None when it does not apply.
    agrees : bool or None
        Whether the verdict (and, for Bode, its delay margin) equals the direct method's;
        None when it does not apply.
    note : str
        The criterion's numbers in one line, or why it does not apply.
    """

    name: str
    applicable: bool
    stable: bool | None
    agrees: bool | None
    note: str

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary for JSON."""
        return {
            "name": self.name,
            "applicable": self.applicable,
            "stable": self.stable,
            "agrees": self.agrees,
            "note": self.note,
        }


@dataclass(frozen=True)
class CriteriaReport:
    """The loop, the reference, each criterion's full result and the verdicts.

    Parameters
    ----------
    loop : DelayedLoop
        The loop, at its delay T.
    direct : DelayMarginResult
        The reference: τ*, its crossings and the stability intervals.
    stable : bool
        The reference verdict at T.
    hurwitz, mikhailov : HurwitzResult, MikhailovResult
        The delay-free criteria (not applicable when T > 0).
    nyquist : NyquistResult or None
        None when a characteristic root lies on the imaginary axis at T (the loop is on the
        stability boundary, and the argument principle has no count to give).
    bode : BodeMargins
        Margins with the exact delay phase.
    approximations : tuple of BodeTableRow
        The same margins under Padé 1–6 and cascaded lags 1–10 (the first row is the exact
        one); empty when they were not computed or could not be.
    verdicts : tuple of Verdict
        Hurwitz, Mikhailov, Nyquist, Bode.
    approximations_note : str
        Why ``approximations`` is empty; "" when it is not.
    """

    loop: DelayedLoop
    direct: DelayMarginResult
    stable: bool
    hurwitz: HurwitzResult
    mikhailov: MikhailovResult
    nyquist: NyquistResult | None
    bode: BodeMargins
    approximations: tuple[BodeTableRow, ...]
    verdicts: tuple[Verdict, ...]
    approximations_note: str = ""

    @property
    def agree(self) -> bool:
        """Whether every criterion that applies agrees with the direct method."""
        return all(v.agrees for v in self.verdicts if v.applicable)

    def agreement_line(self) -> str:
        """One line: do the criteria agree with the direct method, and which do not apply."""
        used = [v.name for v in self.verdicts if v.applicable]
        idle = [v.name for v in self.verdicts if not v.applicable]
        word = "stable" if self.stable else "unstable"
        tail = f"; not applicable: {', '.join(idle)}" if idle else ""
        if self.agree:
            return (
                f"Agreement: {', '.join(used)} agree with the direct method "
                f"({word} at T = {self.loop.delay:g} s){tail}"
            )
        wrong = [v.name for v in self.verdicts if v.applicable and not v.agrees]
        return (
            f"DISAGREEMENT: {', '.join(wrong)} differ from the direct method "
            f"({word} at T = {self.loop.delay:g} s){tail}"
        )

    def to_dict(self) -> dict[str, Any]:
        """Everything, for ``--json``."""
        d = self.direct
        return {
            "loop": self.loop.describe(),
            "delay": self.loop.delay,
            "direct_method": {
                "tau_star": d.tau_star,
                "omega_c": d.omega_c,
                "classification": d.classification,
                "intervals": [list(i) for i in d.intervals],
                "stable": self.stable,
            },
            "verdicts": [v.to_dict() for v in self.verdicts],
            "agree": self.agree,
            "agreement": self.agreement_line(),
            "hurwitz": self.hurwitz.to_dict(),
            "mikhailov": self.mikhailov.to_dict(),
            "nyquist": None if self.nyquist is None else self.nyquist.to_dict(),
            "bode": self.bode.to_dict(),
            "approximations": [r.to_dict() for r in self.approximations],
            "approximations_note": self.approximations_note,
        }


def assess(loop: DelayedLoop, *, approximations: bool = True) -> CriteriaReport:
    """Every criterion on ``loop`` at its delay, each against the direct method.

    Parameters
    ----------
    loop : DelayedLoop
        L(s)e^{-sT}, strictly proper.
    approximations : bool, optional
        Also compute the Bode margins under Padé 1–6 and lags 1–10 (most of the time taken).

    Returns
    -------
    CriteriaReport

    Raises
    ------
    MarginError
        If the loop cannot be analysed (not strictly proper, bad coefficients).
    """
    equation = loop.equation()
    t = loop.delay
    direct = delay_margin(equation)
    if t >= direct.tau_max:
        # The default scan ends before T: extend it past T, so that T's interval is known.
        direct = delay_margin(equation, tau_max=2.0 * t)
    stable = direct.stable_at(t)
    h, m = hurwitz(loop), mikhailov(loop)
    try:
        nyq: NyquistResult | None = nyquist(loop)
        nyq_verdict = Verdict(
            "Nyquist",
            True,
            nyq.stable,
            nyq.stable == stable,
            f"Z = {nyq.unstable_roots} right-half-plane roots, P₊ = {nyq.rhp_poles} open-loop "
            f"poles, N = {nyq.encirclements} clockwise encirclements of −1",
        )
    except StabilityBoundaryError as exc:
        nyq = None
        nyq_verdict = Verdict("Nyquist", False, None, None, f"on the stability boundary: {exc}")
    bode = bode_margins(loop)
    verdicts = (
        _polynomial_verdict("Hurwitz", h, stable, _hurwitz_note(h), t > 0.0),
        _polynomial_verdict("Mikhailov", m, stable, m.verdict, t > 0.0),
        nyq_verdict,
        _bode_verdict(bode, direct, stable),
    )
    table: tuple[BodeTableRow, ...] = ()
    note = "not computed"
    if approximations:
        try:
            table, note = bode_table(loop), ""
        except MarginError as exc:
            # An approximation of a delay far shorter than the loop's time scales has
            # coefficients too disparate to analyse; the exact criteria above still hold.
            note = f"the approximations could not be analysed: {exc}"
    return CriteriaReport(loop, direct, stable, h, m, nyq, bode, table, verdicts, note)


def _hurwitz_note(h: HurwitzResult) -> str:
    if not h.applicable:
        return h.reason
    dets = ", ".join(f"Δ{k + 1} = {v:.6g}" for k, v in enumerate(h.determinants))
    return f"{dets}: {h.verdict}"


def _polynomial_verdict(
    name: str, result: HurwitzResult | MikhailovResult, stable: bool, note: str, delayed: bool
) -> Verdict:
    if not result.applicable or result.stable is None:
        # The full reason stays in the criterion's own result (and its JSON).
        short = "T > 0: P(s) + Q(s)e^{-sT} is not a polynomial" if delayed else ""
        return Verdict(name, False, None, None, short or result.reason or result.verdict)
    return Verdict(name, True, result.stable, result.stable == stable, note)


def _bode_verdict(b: BodeMargins, direct: DelayMarginResult, stable: bool) -> Verdict:
    numbers = (
        f"GM = {b.gain_margin:.6g} ({b.gain_margin_db:.4g} dB) at ω_pc = {b.phase_crossover:.6g}"
        f" rad/s, PM = {b.phase_margin:.6g}° at ω_gc = {b.gain_crossover:.6g} rad/s"
    )
    if b.phase_margin > 0:
        numbers += f", delay margin PM/ω_gc = {b.delay_margin:.6g} s"
    if not b.conclusive:
        return Verdict("Bode", False, None, None, f"{numbers}; inconclusive: {b.reason}")
    agrees = b.stable_by_bode == stable
    end = _interval_end(direct, b.delay) if stable else None
    if end is not None and math.isinf(end):
        agrees = agrees and math.isinf(b.delay_margin)
    elif end is not None:
        # The delay the loop has left must bring it exactly to the end of its stability
        # interval: τ* itself when T is in the first one.
        agrees = agrees and math.isclose(b.delay_limit, end, rel_tol=_DELAY_RTOL)
        numbers += f"; T + PM/ω_gc = {b.delay_limit:.9g} s, the interval ends at {end:.9g} s"
    return Verdict("Bode", True, b.stable_by_bode, agrees, numbers)


def _interval_end(direct: DelayMarginResult, t: float) -> float | None:
    """End of the stability interval that holds T, s; None if the scan cut it short."""
    for a, b in direct.intervals:
        if a < t < b or a == t == 0.0:
            crossing = any(math.isclose(c.tau, b, rel_tol=1e-12) for c in direct.crossings)
            return b if (math.isinf(b) or crossing) else None
    return None
