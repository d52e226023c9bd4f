"""Every derived constant of document 003 Table 3.1, all 12 variants, in exact arithmetic.

The reference is computed here, independently of ``dc_motor_sim.presets``: the nameplate is
transcribed from Table 3.1 as decimal strings, each equation of document 003 §3.5 (eqs.
3.18–3.26 and the damping formula ξ, T at its end) is evaluated in ``fractions.Fraction``
arithmetic (exact) with π as a 60-digit Fraction (error < 1e-59), and the two square roots of
the damping formula are taken with ``decimal`` at 50 digits. So the reference is exact to far
below the tolerance, and the comparison measures the float error of the code alone.

Tolerance: relative 1e-12. The code evaluates each constant with at most about a dozen float
operations on inputs that are themselves rounded to binary (relative error ≤ 1.1e-16 each); the
only subtraction, ``U − I_load·R_AΣ`` in eq. 3.20, loses at most a factor U/(U − I·R) ≤ 1.15
(lab-1, the largest drop). The float error is therefore below ~30·2.2e-16 ≈ 7e-15 (measured:
≤ 2.4e-16), and 1e-12 leaves a wide margin for it while any wrong formula, constant or unit (a
factor 2 in 2p, n_r in rad/s instead of rpm, a transposed digit in the table) is off by 1e-4 or
far more.

Assumptions that document 003 does not state, made by the code and by this reference alike:

- the armature voltage ``U_load = U_A`` of eqs. 3.19, 3.20, 3.22 is 220 V (Table 3.1 gives
  none; 220 V is the usual supply of DC motors of 1.5–19 kW, and ``test_motor_presets`` checks
  it gives a plausible efficiency);
- α of eq. 3.22 is 2.5, the middle of the range "2÷3" stated under it; the ends 2 and 3 are
  checked too, and 440 V once, so that both inputs are seen to enter where they should;
- in eq. 3.22 ``2p`` is the number in the table's column "2p" (4), used as it stands, and
  ``n_r`` is the rated speed in rpm as tabulated (not converted to rad/s): the equation is
  empirical and the document writes it in those units.

What ``tests/test_motor_presets.py`` already checks (lab-1 by hand, identities such as
``ω_no-load − Δω = ω_load``, ``2ξT = T_M``, the transcription of the table) is not repeated.
"""

from __future__ import annotations

from decimal import Decimal, localcontext
from fractions import Fraction

import pytest

from dc_motor_sim import get_lab_motor

# π to 60 decimals (truncated, so its error is below 1e-60).
PI = Fraction("3.141592653589793238462643383279502884197169399375105820974944")

# Document 003, Table 3.1, as printed: variant, n_r (rpm), I_load (A), R_A + R_AP (Ω),
# J (kg·m²), 2p. (P_rated and Φ enter no equation of §3.5.)
TABLE_3_1 = {
    1: ("750", "9.75", "2.92", "0.18", "4"),
    2: ("1000", "13.3", "1.75", "0.18", "4"),
    3: ("1500", "25.4", "0.78", "0.18", "4"),
    4: ("750", "19.0", "1.078", "0.40", "4"),
    5: ("1000", "25.2", "0.632", "0.40", "4"),
    6: ("1500", "43.5", "0.259", "0.40", "4"),
    7: ("750", "33.5", "0.531", "0.65", "4"),
    8: ("1000", "43.0", "0.328", "0.65", "4"),
    9: ("1500", "73.5", "0.1275", "0.65", "4"),
    10: ("750", "42.0", "0.546", "1.4", "4"),
    11: ("1000", "63.0", "0.300", "1.4", "4"),
    12: ("1500", "103.0", "0.1235", "1.4", "4"),
}

TOLERANCE = Fraction(1, 10**12)  # relative; see the module docstring

# (α, U in V): the assumed 2.5 and 220 V for every variant, then the ends of α's range and a
# second voltage.
CASES = [(v, "2.5", "220") for v in TABLE_3_1] + [
    (v, alpha, volts) for v in (1, 9, 12) for alpha, volts in (("2", "220"), ("3", "220"))
]
CASES += [(7, "2.5", "440")]


def _sqrt(x: Fraction) -> Fraction:
    """Square root of a positive Fraction to 50 significant digits, as a Fraction."""
    with localcontext() as ctx:
        ctx.prec = 50
        return Fraction((Decimal(x.numerator) / Decimal(x.denominator)).sqrt())


def exact_constants(variant: int, alpha: str, volts: str) -> dict[str, Fraction]:
    """Every derived constant of document 003 §3.5, in exact arithmetic."""
    n_r, i_load, r_a, inertia, two_p = (Fraction(x) for x in TABLE_3_1[variant])
    a, u = Fraction(alpha), Fraction(volts)
    omega_load = PI * n_r / 30  # eq. 3.18, rad/s
    k_phi = (u - i_load * r_a) / omega_load  # eq. 3.20, V·s/rad
    omega_no_load = u / k_phi  # eq. 3.19, rad/s
    delta_omega = i_load * r_a / k_phi  # eq. 3.21, rad/s (at I = I_load)
    l_a = a * u / (two_p * n_r * i_load)  # eq. 3.22, H
    t_a = l_a / r_a  # eq. 3.23, s
    t_m = inertia * r_a / k_phi**2  # eq. 3.24, s
    k_m = 1 / k_phi  # eq. 3.25, rad/(V·s)
    k_s = r_a / k_phi**2  # eq. 3.26, rad/(N·m·s)
    t_char = _sqrt(t_a * t_m)  # T = sqrt(T_A·T_M), end of §3.5, s
    xi = t_m / (2 * t_char)  # ξ = T_M/(2·sqrt(T_A·T_M)), end of §3.5
    return {
        "omega_load": omega_load,
        "k_phi": k_phi,
        "omega_no_load": omega_no_load,
        "delta_omega": delta_omega,
        "L_A": l_a,
        "T_A": t_a,
        "T_M": t_m,
        "k_M": k_m,
        "k_S": k_s,
        "T": t_char,
        "xi": xi,
        # the rated static load M_R = KΦ·I_load (eq. 3.1, 4'), N·m, used by the load studies
        "load_torque_rated": k_phi * i_load,
    }


@pytest.mark.parametrize(("variant", "alpha", "volts"), CASES)
def test_derived_constants_match_exact_arithmetic(variant: int, alpha: str, volts: str) -> None:
    motor = get_lab_motor(variant, alpha=float(alpha), rated_voltage=float(volts))
    exact = exact_constants(variant, alpha, volts)
    wrong = {}
    for name, reference in exact.items():
        attribute = getattr(motor, name)
        value = attribute() if callable(attribute) else attribute
        relative = abs(Fraction(value) - reference) / abs(reference)
        if relative > TOLERANCE:
            wrong[name] = (value, float(reference), float(relative))
    assert not wrong, f"lab-{variant} (α = {alpha}, U = {volts} V): {wrong}"


def test_the_reference_is_not_vacuous() -> None:
    # The exact reference must tell apart the readings of eq. 3.22 that the docstring rules
    # out: n_r in rad/s scales L_A by 30/π, p instead of 2p by 2.
    exact = exact_constants(1, "2.5", "220")
    l_a = get_lab_motor(1).L_A
    for wrong_reading in (l_a * 30 / 3.141592653589793, l_a * 2, l_a / 2):
        assert abs(Fraction(wrong_reading) - exact["L_A"]) / exact["L_A"] > TOLERANCE
