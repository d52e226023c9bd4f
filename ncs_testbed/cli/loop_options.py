"""Loop options of the commands that take any rational plant: a motor preset or ``--num/--den``.

The plant is a motor preset (``--motor``, document 000's ``ayasun`` by default, or a lab motor of
document 003) or a transfer function given by its coefficients in descending powers of s, as
``tf`` takes them: ``--num 1 --den 1 2 1`` is 1/(s+1)². The controller is a constant gain
(``--gain``) or P/PI/PD/PID (``--kp/--ki/--kd``). Unset gains default to document 000's loop
(Kp = 0.3, Ki = 1.0) on a motor preset, and to unity feedback (K = 1) on a transfer function.
"""

from __future__ import annotations

import argparse

from dc_motor_sim.presets import MOTOR_PRESETS, get_motor
from ncs_testbed.cli.values import finite
from ncs_testbed.margins.rational import DelayedLoop, Rational, controller, motor_plant

__all__ = ["MOTOR_DEFAULT_GAINS", "add_plant_options", "loop_from_args"]

# Document 000, §4.1: the PI gains of its worked example, the default loop of the testbed.
MOTOR_DEFAULT_GAINS = {"kp": 0.3, "ki": 1.0, "kd": 0.0}


def _delay(text: str) -> float:
    value = finite(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"a delay must be >= 0 s, got {text}")
    return value


def add_plant_options(parser: argparse.ArgumentParser, *, delay_required: bool = False) -> None:
    """--motor or --num/--den; --gain or --kp/--ki/--kd; --alpha/--voltage; --delay."""
    g = parser.add_argument_group("loop")
    g.add_argument(
        "--motor",
        choices=MOTOR_PRESETS,
        metavar="NAME",
        help="plant: a motor preset, ayasun (document 000, the default) or lab-1 ... lab-12 "
        "(document 003)",
    )
    g.add_argument(
        "--num",
        type=finite,
        nargs="+",
        metavar="B",
        help="plant numerator, descending powers of s (with --den): --num 1 --den 1 2 1",
    )
    g.add_argument("--den", type=finite, nargs="+", metavar="A", help="plant denominator")
    g.add_argument(
        "--gain",
        type=finite,
        help="constant-gain controller K (default on --num/--den: 1, unity feedback)",
    )
    g.add_argument("--kp", type=finite, help="proportional gain (motor default 0.3)")
    g.add_argument("--ki", type=finite, help="integral gain, 1/s (motor default 1.0)")
    g.add_argument("--kd", type=finite, help="derivative gain, s (default 0)")
    g.add_argument(
        "--alpha", type=finite, default=2.5, help="lab motors: L_A coefficient, eq. 3.22"
    )
    g.add_argument(
        "--voltage", type=finite, default=220.0, help="lab motors: rated armature voltage, V"
    )
    g.add_argument(
        "--delay",
        type=_delay,
        required=delay_required,
        default=None if delay_required else 0.0,
        metavar="T",
        help="total loop delay T, s" + ("" if delay_required else " (default 0)"),
    )


def loop_from_args(args: argparse.Namespace) -> DelayedLoop:
    """The :class:`DelayedLoop` the options describe.

    Raises
    ------
    ValueError
        On contradictory options (a preset and coefficients, --gain with --kp, ...).
    """
    if (args.num is None) != (args.den is None):
        raise ValueError("--num and --den go together: give both, or neither for a motor preset")
    pid = {name: getattr(args, name) for name in ("kp", "ki", "kd")}
    given = {name: value for name, value in pid.items() if value is not None}
    if args.gain is not None and given:
        raise ValueError(
            f"--gain is a constant-gain controller; it cannot be combined with "
            f"{', '.join('--' + n for n in given)}"
        )
    if args.num is not None:
        if args.motor is not None:
            raise ValueError("give a plant either as --motor or as --num/--den, not both")
        plant = Rational.from_descending(args.num, args.den)
        name = f"G(s) = {plant.describe()}"
        defaults = {"kp": 0.0, "ki": 0.0, "kd": 0.0}
        if not given and args.gain is None:
            args.gain = 1.0
    else:
        preset = args.motor or "ayasun"
        plant = motor_plant(get_motor(preset, alpha=args.alpha, rated_voltage=args.voltage))
        name = preset
        defaults = MOTOR_DEFAULT_GAINS
    if args.gain is not None:
        ctrl = controller(kp=args.gain)
        law = f"K = {args.gain:g}"
    else:
        gains = {n: (given[n] if n in given else defaults[n]) for n in pid}
        ctrl = controller(**gains)
        law = _law_text(**gains)
    return DelayedLoop(plant, ctrl, getattr(args, "delay", 0.0) or 0.0, f"{name}, {law}")


def _law_text(kp: float, ki: float, kd: float) -> str:
    """``PI Kp = 0.3, Ki = 1`` and the like."""
    kind = "P" + ("I" if ki else "") + ("D" if kd else "")
    terms = [f"Kp = {kp:g}"] + [f"{n} = {v:g}" for n, v in (("Ki", ki), ("Kd", kd)) if v]
    return f"{kind} {', '.join(terms)}"
