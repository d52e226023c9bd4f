"""The options that describe a structure loop (document 001), shared by run, margin and onset."""

from __future__ import annotations

import argparse

from ncs_testbed.cli.values import finite, positive_count
from ncs_testbed.margins.structure.layout import LayoutError, Pid, Sensor, parse_sensor
from ncs_testbed.spec import SpecError
from shear_frame_sim.model import PRESETS

__all__ = ["add_structure_options", "pid_from_args", "preset_name", "sensors_from_args"]


def add_structure_options(p: argparse.ArgumentParser, *, loop: bool = True) -> None:
    """``--preset --undamped --actuator --sensor … --K0 --K1 --K2`` (and ``--mu`` if ``loop``)."""
    g = p.add_argument_group("structure (--system structure, document 001)")
    g.add_argument(
        "--preset",
        default="udwadia5",
        help=f"shear frame: {', '.join(k for k in PRESETS if not k.endswith('-undamped'))} "
        "(udwadia5)",
    )
    g.add_argument("--undamped", action="store_true", help="the preset without damping")
    g.add_argument("--actuator", type=positive_count, default=4, help="storey j of the force (4)")
    g.add_argument(
        "--sensor",
        action="append",
        default=None,
        metavar="S:A:T",
        help="sensor channel: storey S, weight A, delay T s (repeat for several; "
        "default 4:1.0:0.018, document 001 Ex. 6.1)",
    )
    if loop:
        g.add_argument("--mu", type=finite, default=20.0, help="loop gain μ (20)")
    g.add_argument("--K0", type=finite, default=0.0, help="position gain K0 (0)")
    g.add_argument("--K1", type=finite, default=1.0, help="velocity gain K1 (1)")
    g.add_argument("--K2", type=finite, default=0.0, help="integral gain K2 (0)")


def preset_name(args: argparse.Namespace) -> str:
    """The frame preset, with ``-undamped`` when asked for (raises SpecError if unknown)."""
    if args.preset not in PRESETS:
        raise SpecError(f"--preset must be one of {', '.join(PRESETS)}, got {args.preset!r}")
    if args.undamped and not args.preset.endswith("-undamped"):
        return f"{args.preset}-undamped"
    return args.preset


def sensors_from_args(args: argparse.Namespace) -> tuple[Sensor, ...]:
    """The ``--sensor`` channels (raises SpecError for a malformed one or a negative delay)."""
    try:
        return tuple(parse_sensor(s) for s in (args.sensor or ["4:1.0:0.018"]))
    except LayoutError as exc:
        raise SpecError(str(exc)) from None


def pid_from_args(args: argparse.Namespace) -> Pid:
    """The PID gains (raises SpecError when all are zero)."""
    try:
        return Pid(args.K0, args.K1, args.K2)
    except LayoutError as exc:
        raise SpecError(str(exc)) from None
