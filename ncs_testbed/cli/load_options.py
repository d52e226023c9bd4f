"""The ``--load-*`` options of ``ncs-testbed run``: document 003's load scenarios (§3.6 item 2).

They describe a :class:`ncs_testbed.load_spec.LoadScenario`, which checks them against the motor
and the run's duration; they are the motor loop's, refused with ``--system structure``.
"""

from __future__ import annotations

import argparse

from ncs_testbed.cli.values import nonnegative, positive
from ncs_testbed.load_spec import LOAD_SCENARIO_NAMES, LoadScenario
from ncs_testbed.spec_error import SpecError

__all__ = ["add_load_options", "load_from_args", "refuse_motor_load_options"]


def add_load_options(p: argparse.ArgumentParser) -> None:
    """Document 003's load scenarios (§3.6 item 2), times from the set-point step."""
    g = p.add_argument_group(
        "load (document 003, §3.6 item 2)",
        "The load torque M_R = KΦ·I_S (eq. 3.15) of a lab motor, I_S = F·I_load (Table 3.1), "
        "switched at times counted from the set-point step (t = 0). The ayasun motor has no "
        "nameplate, so no I_load: give it --load-torque. A params file may hold the same in a "
        "load_scenario section (docs/nodes.md); the file must then not set load_torque.",
    )
    g.add_argument(
        "--load-scenario",
        choices=LOAD_SCENARIO_NAMES,
        default=None,
        metavar="NAME",
        help="no_load (2.1), load_at_start (2.2: on with the step, to the end or --load-off) or "
        "load_in_steady_state (2.3: on at --load-on, off at --load-off)",
    )
    g.add_argument(
        "--load-on",
        type=nonnegative,
        default=None,
        metavar="S",
        help="load switch-on time, s (load_in_steady_state: default 1/3 of --duration; "
        "load_at_start: 0)",
    )
    g.add_argument(
        "--load-off",
        type=positive,
        default=None,
        metavar="S",
        help="load switch-off time, s, before the end (load_in_steady_state: default 2/3 of "
        "--duration; load_at_start: default none, the load stays to the end)",
    )
    g.add_argument(
        "--load-fraction",
        type=positive,
        default=None,
        metavar="F",
        help="I_S = F·I_load (default 1: the rated load of document 003)",
    )
    g.add_argument(
        "--load-torque",
        type=positive,
        default=None,
        metavar="NM",
        help="the load torque while on, N·m, instead of --load-fraction (needed for ayasun)",
    )


_LOAD_OPTIONS = ("load_on", "load_off", "load_fraction", "load_torque")


def load_from_args(args: argparse.Namespace) -> LoadScenario | None:
    """The LoadScenario of the --load-* options, or None (SpecError for a stray option)."""
    given = [n for n in _LOAD_OPTIONS if getattr(args, n, None) is not None]
    if args.load_scenario is None:
        if given:
            names = ", ".join("--" + n.replace("_", "-") for n in given)
            raise SpecError(f"{names} need(s) --load-scenario")
        return None
    return LoadScenario(
        name=args.load_scenario,
        t_on=args.load_on,
        t_off=args.load_off,
        fraction=args.load_fraction,
        torque=args.load_torque,
    )


def refuse_motor_load_options(args: argparse.Namespace) -> None:
    """The load scenarios and the report are the motor loop's: an error with the structure."""
    given = [n for n in ("load_scenario", *_LOAD_OPTIONS, "report") if getattr(args, n, None)]
    if given:
        names = ", ".join("--" + n.replace("_", "-") for n in given)
        raise SpecError(f"{names}: the motor loop's option(s), not the structure's")
