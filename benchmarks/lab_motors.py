"""Document 003 reproduced: the 12 lab motors' constants, static characteristics and start.

Prints, for the 12 variants of Table 3.1 (U = 220 V, α = 2.5; see the assumptions below):
the derived constants of eqs. 3.18–3.26 with ξ and T; the static speed at rated voltage under
I_S = 0 … I_load (§3.6 item 3) and its open-loop error; the time-domain specifications of the
start at rated voltage (§3.6 item 7) and the starting current; the same at α = 3; the
steady-state error to a rated load step of the speed loop under P and PI control (§3.6 item
6); and the time each computation takes. Writes the figures, CSV tables, this output
(``printed.txt``) and a ``README.md`` to ``docs/results/lab_motors/`` (or ``--out``).

Run: ``.venv/bin/python benchmarks/lab_motors.py [--out DIR]``.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import platform
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

# Compute with the working tree, not a possibly stale installed copy of the package.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
# Single-threaded BLAS, set before numpy loads it: on two shared cores a threaded OpenBLAS makes
# a 2×2 matrix exponential ~200 times slower under load (measured 7.7 ms against 38 µs).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from _timing import median_seconds  # benchmarks/ is on sys.path when a script runs

from dc_motor_sim import LAB_MOTOR_TABLE, SeparatelyExcitedMotor, get_lab_motor
from dc_motor_sim.static import STATIC_LOAD_FRACTIONS, static_family, steady_state_under_load
from ncs_testbed.experiments.lab_figures import plot_start, plot_static_family
from ncs_testbed.experiments.lab_specs import (
    armature_current_step,
    motor_speed_step,
    motor_step_specs,
    starting_current,
    steady_state_load_error,
)

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "docs" / "results" / "lab_motors"

VOLTAGE = 220.0  # V: Table 3.1 gives no armature voltage; an assumption (see the README)
ALPHA = 2.5  # eq. 3.22's α, the middle of the range 2–3 that document 003 §3.5 states
ALPHA_HIGH = 3.0  # the top of that range
# Illustrative speed-loop gains (document 003 gives none): Kp in V per rad/s, Ki in V per rad.
# Every variant's PI loop is stable with them (Ki < (Kp + KΦ)/T_A, Hurwitz).
KP, KI = 10.0, 100.0
TIMING_REPEATS = 21


class Printer:
    """Prints lines and keeps them, for ``printed.txt`` and the README."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def __call__(self, line: str = "") -> None:
        """Print ``line`` and keep it."""
        print(line)
        self.lines.append(line)


def motors(alpha: float) -> list[SeparatelyExcitedMotor]:
    """The 12 lab motors at ``alpha`` and :data:`VOLTAGE`."""
    return [get_lab_motor(p.variant, alpha=alpha, rated_voltage=VOLTAGE) for p in LAB_MOTOR_TABLE]


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A Markdown table, columns padded so that it also reads as plain text."""
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.rjust(w) for c, w in zip(cells, widths, strict=True)) + " |"

    return [line(header), "|" + "|".join("-" * (w + 2) for w in widths) + "|", *map(line, rows)]


def constants_rows(group: list[SeparatelyExcitedMotor]) -> list[list[str]]:
    """One row of derived constants per motor (eqs. 3.18–3.26, ξ and T)."""
    return [
        [
            f"lab-{m.nameplate.variant}",
            f"{m.omega_load:.3f}",
            f"{m.k_phi:.4f}",
            f"{m.omega_no_load:.3f}",
            f"{m.delta_omega:.3f}",
            f"{m.L_A * 1e3:.3f}",
            f"{m.T_A * 1e3:.3f}",
            f"{m.T_M * 1e3:.2f}",
            f"{m.k_M:.4f}",
            f"{m.k_S:.4f}",
            f"{m.T * 1e3:.3f}",
            f"{m.xi:.4f}",
            f"{m.load_torque_rated():.2f}",
        ]
        for m in group
    ]


CONSTANTS_HEADER = [
    "variant",
    "ω_load rad/s",
    "KΦ V·s/rad",
    "ω_no-load rad/s",
    "Δω rad/s",
    "L_A mH",
    "T_A ms",
    "T_M ms",
    "k_M rad/(V·s)",
    "k_S rad/(N·m·s)",
    "T ms",
    "ξ",
    "M_rated N·m",
]


def specs_rows(group: list[SeparatelyExcitedMotor]) -> list[list[str]]:
    """One row of step-response specifications and starting current per motor."""
    rows = []
    for m in group:
        s = motor_step_specs(m)
        c = starting_current(m, m.rated_voltage)
        peak = f"{s.peak_time * 1e3:.2f}" if math.isfinite(s.peak_time) else "–"
        rows.append(
            [
                f"lab-{m.nameplate.variant}",
                f"{s.xi:.4f}",
                s.regime,
                f"{s.final_value:.3f}",
                f"{s.overshoot:.3g}",
                peak,
                f"{s.rise_time * 1e3:.2f}",
                f"{s.settling_time_5 * 1e3:.2f}",
                f"{s.settling_time_2 * 1e3:.2f}",
                f"{c.peak:.1f}",
                f"{c.peak / m.nameplate.i_load_a:.2f}",
                f"{c.time * 1e3:.2f}",
            ]
        )
    return rows


SPECS_HEADER = [
    "variant",
    "ξ",
    "regime",
    "final rad/s",
    "overshoot %",
    "t_peak ms",
    "t_rise ms",
    "t_s 5 % ms",
    "t_s 2 % ms",
    "i_start A",
    "i_start/I_load",
    "t(i_start) ms",
]


def static_rows(group: list[SeparatelyExcitedMotor]) -> list[list[str]]:
    """Static speed at rated voltage under each load fraction, and the error at I_load."""
    rows = []
    for m in group:
        points = steady_state_under_load(m)
        rated = points[-1]
        rows.append(
            [
                f"lab-{m.nameplate.variant}",
                *(f"{p.speed:.3f}" for p in points),
                f"{rated.error:.3f}",
                f"{100.0 * rated.relative_error:.2f}",
            ]
        )
    return rows


STATIC_HEADER = [
    "variant",
    *(f"ω at {f:g}·I_load" for f in STATIC_LOAD_FRACTIONS),
    "error at I_load rad/s",
    "error %",
]


def load_error_rows(group: list[SeparatelyExcitedMotor]) -> list[list[str]]:
    """Steady-state speed error to a rated load step: open loop, P and PI speed loops."""
    rows = []
    for m in group:
        torque = m.load_torque_rated()
        rows.append(
            [
                f"lab-{m.nameplate.variant}",
                f"{torque:.2f}",
                f"{m.k_S * torque:.4f}",
                f"{steady_state_load_error(m, KP):.4f}",
                f"{1.0 + KP * m.k_M:.3f}",
                f"{steady_state_load_error(m, KP, KI):.4g}",
            ]
        )
    return rows


LOAD_HEADER = [
    "variant",
    "M_R N·m",
    "open loop k_S·M_R rad/s",
    f"P (Kp = {KP:g}) rad/s",
    "1 + Kp·k_M",
    f"PI (Ki = {KI:g}) rad/s",
]


def csv_rows(group: list[SeparatelyExcitedMotor]) -> list[dict[str, object]]:
    """Full-precision rows: every constant, specification, starting current and load error."""
    rows = []
    for m in group:
        s = motor_step_specs(m)
        c = starting_current(m, m.rated_voltage)
        rated = steady_state_under_load(m)[-1]
        plate = m.nameplate
        rows.append(
            {
                "variant": plate.variant,
                "motor_type": plate.motor_type,
                "alpha": m.alpha,
                "voltage_V": m.rated_voltage,
                "omega_load_rad_s": m.omega_load,
                "k_phi_V_s_rad": m.k_phi,
                "omega_no_load_rad_s": m.omega_no_load,
                "delta_omega_rad_s": m.delta_omega,
                "L_A_H": m.L_A,
                "T_A_s": m.T_A,
                "T_M_s": m.T_M,
                "k_M_rad_V_s": m.k_M,
                "k_S_rad_N_m_s": m.k_S,
                "T_s": m.T,
                "xi": m.xi,
                "rated_torque_N_m": m.load_torque_rated(),
                "regime": s.regime,
                "final_value_rad_s": s.final_value,
                "overshoot_pct": s.overshoot,
                "peak_time_s": s.peak_time,
                "rise_time_s": s.rise_time,
                "rise_start_s": s.rise_start,
                "rise_end_s": s.rise_end,
                "settling_time_5pct_s": s.settling_time_5,
                "settling_time_2pct_s": s.settling_time_2,
                "starting_current_A": c.peak,
                "starting_current_time_s": c.time,
                "open_loop_error_at_I_load_rad_s": rated.error,
                "open_loop_relative_error": rated.relative_error,
                "p_loop_error_rad_s": steady_state_load_error(m, KP),
                "pi_loop_error_rad_s": steady_state_load_error(m, KP, KI),
            }
        )
    return rows


def write_csv(path: Path, rows: list[dict[str, object]]) -> None:
    """Write dict rows as CSV, floats with 12 significant digits."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: f"{v:.12g}" if isinstance(v, float) else v for k, v in row.items()})


def static_csv_rows(group: list[SeparatelyExcitedMotor]) -> list[dict[str, object]]:
    """Static speed and error at rated voltage per variant and load fraction."""
    return [
        {
            "variant": m.nameplate.variant,
            "fraction_of_I_load": p.fraction,
            "load_current_A": p.load_current,
            "load_torque_N_m": p.load_torque,
            "speed_rad_s": p.speed,
            "error_rad_s": p.error,
            "relative_error": p.relative_error,
        }
        for m in group
        for p in steady_state_under_load(m)
    ]


def family_csv_rows(motor: SeparatelyExcitedMotor) -> list[dict[str, object]]:
    """The static family of one motor: one row per voltage, one speed column per load."""
    family = static_family(motor)
    return [
        {
            "voltage_V": float(u),
            **{
                f"speed_rad_s_at_{f:g}_I_load": float(family.speeds[k, j])
                for k, f in enumerate(family.load_fractions)
            },
        }
        for j, u in enumerate(family.voltages)
    ]


def timings() -> list[tuple[str, float]]:
    """Median wall times of the computations, s."""
    lab1 = get_lab_motor(1)
    lab9 = get_lab_motor(9, alpha=ALPHA_HIGH)
    jobs: list[tuple[str, Callable[[], object]]] = [
        ("specifications, lab-1 (overdamped)", lambda: motor_step_specs(lab1)),
        ("specifications, lab-9 α = 3 (underdamped)", lambda: motor_step_specs(lab9)),
        ("starting current, lab-1", lambda: starting_current(lab1, VOLTAGE)),
        ("PI load error, lab-1", lambda: steady_state_load_error(lab1, KP, KI)),
        ("static family, lab-1", lambda: static_family(lab1)),
        ("all 12 CSV rows", lambda: csv_rows(motors(ALPHA))),
    ]
    return [(name, median_seconds(fn, TIMING_REPEATS)) for name, fn in jobs]


def figures(out: Path) -> list[Path]:
    """The static family and the start of lab-1."""
    lab1 = get_lab_motor(1, alpha=ALPHA, rated_voltage=VOLTAGE)
    specs = motor_step_specs(lab1)
    t = np.linspace(0.0, 1.4 * specs.settling_time_2, 1401)
    return [
        plot_static_family(
            out / "static_family_lab1.png",
            static_family(lab1),
            title="lab-1 (P42, 1.5 kW): static characteristics ω(U_A), document 003 §3.6 item 3",
        ),
        plot_start(
            out / "step_response_lab1.png",
            t,
            motor_speed_step(lab1, t),
            armature_current_step(lab1, t, VOLTAGE),
            specs,
            starting_current(lab1, VOLTAGE),
            title=f"lab-1 switched on at {VOLTAGE:g} V, no load (α = {ALPHA:g})",
        ),
    ]


def report(say: Printer) -> dict[str, list[str]]:
    """Print every table; return them as Markdown lines for the README."""
    nominal, high = motors(ALPHA), motors(ALPHA_HIGH)
    tables = {
        "constants": table(CONSTANTS_HEADER, constants_rows(nominal)),
        "static": table(STATIC_HEADER, static_rows(nominal)),
        "specs": table(SPECS_HEADER, specs_rows(nominal)),
        "specs_high": table(SPECS_HEADER, specs_rows(high)),
        "load": table(LOAD_HEADER, load_error_rows(nominal)),
    }
    say(f"# {platform.python_implementation()} {platform.python_version()}, {platform.machine()}")
    say(f"# U_A = {VOLTAGE:g} V, α = {ALPHA:g} (assumed; see README)")
    say()
    say("Derived constants, document 003 eqs. 3.18-3.26 and the damping formula of §3.5:")
    for line in tables["constants"]:
        say(line)
    say()
    say(f"Static speed at U_A = {VOLTAGE:g} V under I_S = k·I_load (rad/s), open-loop error:")
    for line in tables["static"]:
        say(line)
    say()
    say(f"Start at {VOLTAGE:g} V, no load, α = {ALPHA:g}: specifications of ω(t) and i_a peak:")
    for line in tables["specs"]:
        say(line)
    say()
    say(f"The same at α = {ALPHA_HIGH:g} (top of the range 2-3):")
    for line in tables["specs_high"]:
        say(line)
    say()
    say(
        f"Steady-state speed error after a rated load step (Kp = {KP:g} V·s/rad, "
        f"Ki = {KI:g} V/rad):"
    )
    for line in tables["load"]:
        say(line)
    say()
    # Eq. 3.22 read with n_r in rad/s instead of rpm multiplies L_A by 30/π: the same as α·30/π.
    other = [get_lab_motor(p.variant, alpha=ALPHA * 30.0 / math.pi).xi for p in LAB_MOTOR_TABLE]
    say(
        f"Eq. 3.22 with n_r in rad/s instead of rpm (L_A × 30/π): ξ from {min(other):.3f} "
        f"to {max(other):.3f}, {sum(x < 1.0 for x in other)} of 12 underdamped."
    )
    say()
    say(f"Median wall time of {TIMING_REPEATS} runs:")
    for name, seconds in timings():
        say(f"  {name:<44} {seconds * 1e3:8.3f} ms")
    tables["other_reading"] = [f"{min(other):.3f}", f"{max(other):.3f}"]
    return tables


README_TEMPLATE = """# Document 003 reproduced: the 12 lab motors

Document 003 (Laboratory work 3, *Simulation of a separately excited dc motor*) gives the
nameplates of 12 motors (Table 3.1), derives their model constants (§3.5, eqs. 3.18–3.26 and the
damping factor ξ), and asks for their static characteristics (§3.6 item 3), steady-state errors
(item 6) and time-domain specifications (item 7). This page is that work, computed by
`dc_motor_sim.static` and `ncs_testbed.experiments.lab_specs` and tested by
`tests/test_table_3_1.py`, `tests/test_static_characteristic.py` and `tests/test_lab_specs.py`.

Made by `.venv/bin/python benchmarks/lab_motors.py` (every number and file here is its output;
`printed.txt` is what it printed).

## Assumptions (the document does not state them)

- **Armature voltage U_A = U_load = {voltage:g} V** (eqs. 3.19, 3.20, 3.22): Table 3.1 gives
  none. 220 V is the usual supply of DC motors of this size; with it the implied efficiency
  P_rated/(U·I_load) is {eff_lo:.2f}–{eff_hi:.2f}, plausible for 1.5–19 kW.
- **α = {alpha:g}** in eq. 3.22, the middle of the range "2÷3" the document states; α = {high:g}
  is shown as well, because it changes the regime of lab-9.
- **Eq. 3.22 is read as printed**: `2p` is the table's column "2p" (4) as it stands, and `n_r`
  is in rpm as tabulated (not converted to rad/s). Read with n_r in rad/s, L_A would be 30/π
  times larger and ξ from {other_lo} to {other_hi}: all 12 motors underdamped.
- Settling bands ±5 % and ±2 % of the final value, rise time 10 %→90 %: the document names the
  specifications but defines none.
- The speed-loop gains of the load-error study, Kp = {kp:g} V per rad/s and Ki = {ki:g} V per
  rad, are illustrative (the document gives none); the conclusion (zero error with an
  integrator) holds for any stabilising pair.

## Derived constants (Table 3.1, eqs. 3.18–3.26, ξ and T at the end of §3.5)

{constants}

`lab_motors.csv` holds these at full precision with everything below; `lab_motors_alpha_3.csv`
the same at α = {high:g}.

## Static characteristic (§3.6 item 3)

Eq. 3.11 with its derivatives zeroed: ω = U_A/KΦ − I_S·R_AΣ/KΦ. The lines for
I_S = 0, 0.25, 0.5, 0.75, 1 × I_load are parallel (slope k_M) and spaced by Δω/4; at
I_S = I_load and rated voltage the speed is ω_load. Speeds at U_A = {voltage:g} V, and the
open-loop steady-state error at I_load, k_S·M_R = Δω (eq. 3.14 at s = 0, eq. 3.21), also in %
of the no-load speed (it equals I_load·R_AΣ/U):

{static}

![static characteristics of lab-1](static_family_lab1.png)

`static_characteristics.csv`: every variant and load; `static_family_lab1.csv`: the plotted
family.

## Start at rated voltage, no load (§3.6 items 2.1 and 7)

The step response of eq. 3.13, W(s) = k_M/(T_A·T_M·s² + T_M·s + 1), from its exact closed
form; each instant is a root of that response (the settling time is the last exit from the
band). The starting current is the peak of i_a(t) from the state space.

{specs}

With α = {high:g} lab-9 becomes underdamped (ξ = {lab9_xi:.4f} < 1). Its overshoot is real but
tiny, {lab9_overshoot:.3g} % at {lab9_peak:.3f} s: ξ is so close to 1 that the response is, to
the eye, aperiodic.

{specs_high}

![start of lab-1](step_response_lab1.png)

## Steady-state error to a load step (§3.6 item 6)

The speed loop closed by C(s) = Kp + Ki/s, its disturbance transfer function ω/M_R built from
the block diagram (eqs. 3.15–3.17, 3.27–3.30) and the final value theorem applied to a step of
the rated load torque M_R = KΦ·I_load. With P control the error is k_S·M_R/(1 + Kp·k_M): the
open-loop error divided by 1 + Kp·k_M. With the integrator it is zero (the transfer function's
numerator has the factor s).

{load}

## What the reproduction found in the document

- **Eq. 3.17**: its last form R_AΣ/(T_M·s) has lost a factor 1/KΦ: the middle form,
  KΦ·J·(R_AΣ/(KΦ)²)/(J·s·T_M), is R_AΣ/(KΦ·T_M·s), which is KΦ/(J·s). The code uses KΦ/(J·s).
- **Eq. 3.14**: the disturbance transfer function k_S/(T_A·T_M·s² + T_M·s + 1) holds for a
  constant load only (simplification 3; eq. 3.5 differentiates I_A with M_R held constant). The
  full one, from eq. 3.1 or the state space, is k_S·(T_A·s + 1)/(T_A·T_M·s² + T_M·s + 1) (in
  the document's convention, the load entering eq. 3.12 with a minus). The static gain, and so
  every steady-state error above, is the same.
- **Eq. 3.1**: E_M is listed in V·s and ω in rpm; with KΦ from eq. 3.20 in V·s/rad, E_M is in
  V and ω in rad/s, as used here.

## Timings (this machine)

```
{timings}
```
"""


def main() -> None:
    """Compute, print, and write the figures, CSVs, printed output and README."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    say = Printer()
    tables = report(say)
    write_csv(out / "lab_motors.csv", csv_rows(motors(ALPHA)))
    write_csv(out / "lab_motors_alpha_3.csv", csv_rows(motors(ALPHA_HIGH)))
    write_csv(out / "static_characteristics.csv", static_csv_rows(motors(ALPHA)))
    write_csv(out / "static_family_lab1.csv", family_csv_rows(get_lab_motor(1)))
    written = figures(out)
    timing_lines = [line.strip() for line in say.lines if line.startswith("  ")]
    (out / "printed.txt").write_text("\n".join(say.lines) + "\n", encoding="utf-8")
    lab9 = motor_step_specs(get_lab_motor(9, alpha=ALPHA_HIGH, rated_voltage=VOLTAGE))
    efficiency = [p.p_rated_kw * 1e3 / (VOLTAGE * p.i_load_a) for p in LAB_MOTOR_TABLE]
    readme = README_TEMPLATE.format(
        voltage=VOLTAGE,
        eff_lo=min(efficiency),
        eff_hi=max(efficiency),
        lab9_xi=lab9.xi,
        lab9_overshoot=lab9.overshoot,
        lab9_peak=lab9.peak_time,
        alpha=ALPHA,
        high=ALPHA_HIGH,
        kp=KP,
        ki=KI,
        other_lo=tables["other_reading"][0],
        other_hi=tables["other_reading"][1],
        constants="\n".join(tables["constants"]),
        static="\n".join(tables["static"]),
        specs="\n".join(tables["specs"]),
        specs_high="\n".join(tables["specs_high"]),
        load="\n".join(tables["load"]),
        timings="\n".join(timing_lines),
    )
    (out / "README.md").write_text(readme, encoding="utf-8")
    print(f"\nwrote {', '.join(p.name for p in written)}, 4 CSV files, printed.txt, README.md")
    print(f"to {out}")


if __name__ == "__main__":
    main()
