"""The delay-margin grid of document 000 computed anew and set beside the published Table."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

from dc_motor_sim.model import AYASUN_2013
from ncs_testbed.margins.characteristic import loop_equation, paper_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.paper import PAPER_KI, PAPER_KP, PAPER_TABLE, PRINTED_DECIMALS

__all__ = ["KNOWN_DISCREPANCIES", "TOLERANCE", "TableEntry", "delay_margin_table"]

Coefficients = Literal["physical", "paper"]

# One unit in the last printed digit of the Table (five decimals, in s). A small allowance
# for binary rounding of the difference keeps an exact one-unit difference inside.
TOLERANCE = 10.0**-PRINTED_DECIMALS * (1.0 + 1e-9)

# Entries of the published Table that the printed characteristic equation does not reproduce,
# with the reason. Found by `ncs-testbed table --coefficients paper`; tested in test_table.py.
KNOWN_DISCREPANCIES: dict[tuple[float, float], str] = {
    (0.9, 0.2): (
        "likely misprint: the Kp = 0.9 column falls smoothly by 7-8e-5 s per 0.1 of Ki "
        "(0.01675, ?, 0.01659, 0.01652, ...); the printed 0.01671 breaks that pattern, "
        "while the computed 0.01667 fits it"
    ),
}


@dataclass(frozen=True)
class TableEntry:
    """One grid point.

    Attributes
    ----------
    kp, ki : float
        Gains.
    tau_star : float
        Computed delay margin (s).
    omega_c : float
        Computed crossing frequency (rad/s).
    paper : float
        Published τ* (s).
    difference : float
        tau_star − paper (s).
    agrees : bool
        |difference| within one unit of the fifth decimal.
    """

    kp: float
    ki: float
    tau_star: float
    omega_c: float
    paper: float
    difference: float
    agrees: bool

    def to_dict(self) -> dict[str, float | bool]:
        """JSON-ready form."""
        return asdict(self)


def delay_margin_table(coefficients: Coefficients = "paper") -> list[TableEntry]:
    """Compute τ* on the 150-point grid of document 000 and compare with its Table.

    Parameters
    ----------
    coefficients : {"paper", "physical"}
        ``"paper"``: the characteristic equation as printed in §4.1 Step 1
        (:func:`ncs_testbed.margins.characteristic.paper_equation`). ``"physical"``: the one that
        the listed motor constants give (with B = 47.3e-6 N·m·s/rad).

    Returns
    -------
    list of TableEntry
        Ordered by Ki, then Kp, as the published Table's rows.
    """
    if coefficients not in ("paper", "physical"):
        raise ValueError(f"coefficients must be 'paper' or 'physical', got {coefficients!r}")
    out = []
    for ki in PAPER_KI:
        for kp in PAPER_KP:
            eq = (
                paper_equation(kp, ki)
                if coefficients == "paper"
                else loop_equation(AYASUN_2013, kp, ki)
            )
            result = delay_margin(eq)
            published = PAPER_TABLE[(kp, ki)]
            diff = float(result.tau_star - published)
            out.append(
                TableEntry(
                    kp=kp,
                    ki=ki,
                    tau_star=float(result.tau_star),
                    omega_c=float(result.omega_c),
                    paper=published,
                    difference=diff,
                    agrees=bool(math.isfinite(diff) and abs(diff) <= TOLERANCE),
                )
            )
    return out
