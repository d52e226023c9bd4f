"""A ROS 2 parameters file checked before any node starts (pure).

A node that is given a malformed file fails in rcl with a traceback, and one that is given an
unknown node key or parameter name silently ignores it; both are caught here instead, with one
line naming the problem. The loop nodes' parameter names come from their cores' tables. The
values with a physical range (``v_max`` and ``load_torque`` of the motor, ``setpoint`` of the
controller) are checked against the motor preset's (:mod:`dc_motor_sim.limits`), as the nodes
check them; other values' types and ranges are left to the nodes.

One key is not a node: ``load_scenario`` holds document 003's load scenario (§3.6 item 2) for
``ncs-testbed run`` and the launch file, which turn it into the motor's ``load_torque``::

    load_scenario:
      ros__parameters:
        scenario: load_in_steady_state   # no_load, load_at_start, load_in_steady_state, 2.1-2.3
        t_on: 1.0                        # s from the set-point step (optional)
        t_off: 2.0                       # s (optional)
        fraction: 1.0                    # I_S / I_load (optional, default 1: the rated load)
        # torque: 0.05                   # N·m, instead of fraction (required for ayasun)

rcl reads the section as the parameters of a node named ``load_scenario``, which no process
has, so the nodes ignore it. Here its names and types are checked; the ranges, which depend on
the motor and the run's duration, are checked by :class:`ncs_testbed.spec.LoadScenario`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from dc_motor_sim.limits import preset_limits
from dc_motor_sim.load import LOAD_SCENARIOS, LoadSchedule
from dc_motor_sim.parameters import PARAMETERS as MOTOR_PARAMETERS
from delay_relay.parameters import PARAMETERS as RELAY_PARAMETERS
from ncs_nodekit.table import TIME_MODE
from pi_controller.law import check_setpoint
from pi_controller.parameters import PARAMETERS as CONTROLLER_PARAMETERS

__all__ = [
    "LOAD_SCENARIO_FIELDS",
    "LOAD_SCENARIO_KEY",
    "LOAD_SCENARIO_NAMES",
    "MAX_BYTES",
    "ParamsFileError",
    "check_params_file",
    "file_load_scenario",
    "file_motor",
    "file_sets_load_torque",
    "known_parameters",
]

MAX_BYTES = 1_000_000
"""A parameters file larger than this is refused (a real one is a few kB)."""

LOAD_SCENARIO_KEY = "load_scenario"
"""The section of a parameters file that holds the load scenario (read by no node)."""
LOAD_SCENARIO_FIELDS = ("scenario", "t_on", "t_off", "fraction", "torque")
"""Its keys: the scenario (required), switching times (s), I_S/I_load, the torque (N·m)."""
# Document 003, §3.6 item 2: the scenarios by name, and their item numbers as aliases.
LOAD_SCENARIO_NAMES: tuple[str, ...] = (*LOAD_SCENARIOS, "2.1", "2.2", "2.3")
"""Every name a load scenario may be given by (``dc_motor_sim.load.scenario`` takes them all)."""

# Every rclpy node declares these itself.
_BUILTIN = {"use_sim_time", "start_type_description_service", "qos_overrides"}
_BUILTIN_PREFIXES = ("qos_overrides.",)


class ParamsFileError(ValueError):
    """The parameters file cannot be used; the message says why, in one line."""


def known_parameters() -> dict[str, set[str] | None]:
    """Node name → the parameters it declares (None: a node whose names are not checked).

    The recorder and the time owner are ROS modules, whose tables cannot be read from pure
    code; their node keys are accepted, their parameter names are left to the node.
    """
    names = {
        "dc_motor_sim": {p.name for p in MOTOR_PARAMETERS},
        "pi_controller": {p.name for p in CONTROLLER_PARAMETERS},
        "feedback": {p.name for p in RELAY_PARAMETERS},
        "feedforward": {p.name for p in RELAY_PARAMETERS},
    }
    out: dict[str, set[str] | None] = {k: v | {TIME_MODE.name} for k, v in names.items()}
    out.update({"recorder": None, "lockstep_clock": None})
    return out


def _node_name(key: str) -> str:
    """The node name of a parameters-file key (``/ns/node``, ``node``, ``/**``)."""
    return key.rsplit("/", 1)[-1]


def _is_builtin(name: str) -> bool:
    return name in _BUILTIN or name.startswith(_BUILTIN_PREFIXES)


def _is_wildcard(node: str) -> bool:
    return node in ("**", "*")


def file_motor(data: dict[str, Any]) -> str | None:
    """The motor preset that a checked parameters file sets for the motor node, if any."""
    for key, entry in data.items():
        node = _node_name(key)
        if node == "dc_motor_sim" or _is_wildcard(node):
            params = entry["ros__parameters"]
            if "motor" in params:
                return params["motor"]
    return None


def file_sets_load_torque(data: dict[str, Any]) -> bool:
    """Whether a checked parameters file sets the motor node's ``load_torque``."""
    return any(
        (_node_name(key) == "dc_motor_sim" or _is_wildcard(_node_name(key)))
        and "load_torque" in entry["ros__parameters"]
        for key, entry in data.items()
    )


def file_load_scenario(data: dict[str, Any]) -> dict[str, Any] | None:
    """The ``load_scenario`` section of a checked file as ``LoadScenario`` fields, or None.

    Returns
    -------
    dict or None
        ``name`` (the scenario, a str) and those of ``t_on``, ``t_off`` (s), ``fraction``
        (I_S/I_load) and ``torque`` (N·m) that the section gives, as floats.
    """
    sections = [e for k, e in data.items() if _node_name(k) == LOAD_SCENARIO_KEY]
    if not sections:
        return None
    params = sections[0]["ros__parameters"]
    fields: dict[str, Any] = {"name": params["scenario"]}
    fields.update({k: float(params[k]) for k in LOAD_SCENARIO_FIELDS[1:] if k in params})
    return fields


def _check_load_scenario(p: Path, key: str, params: dict[str, Any]) -> None:
    """The section's names and types (its ranges need the motor and the run's duration)."""
    where = f"params file {p}: {key!r}"
    for name in params:
        if name not in LOAD_SCENARIO_FIELDS:
            raise ParamsFileError(
                f"{where} has no key {name!r} (keys: {', '.join(LOAD_SCENARIO_FIELDS)})"
            )
    if "scenario" not in params:
        names = ", ".join(LOAD_SCENARIO_NAMES)
        raise ParamsFileError(f"{where} needs 'scenario' (one of {names})")
    # YAML reads 2.1 as a number: the item numbers must be quoted, as strings.
    if not isinstance(params["scenario"], str) or params["scenario"] not in LOAD_SCENARIO_NAMES:
        raise ParamsFileError(
            f"{where}: scenario must be one of {', '.join(LOAD_SCENARIO_NAMES)} (item numbers "
            f"quoted, '2.3'), got {params['scenario']!r}"
        )
    units = {"t_on": "s", "t_off": "s", "fraction": "I_S/I_load", "torque": "N·m"}
    for name, unit in units.items():
        value = params.get(name, 0.0)
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not (number and math.isfinite(value)):
            raise ParamsFileError(
                f"{where}: {name} must be a finite number ({unit}), got {value!r}"
            )


def _check_ranges(p: Path, key: str, node: str, params: dict[str, Any], motor: str) -> None:
    """The physical ranges of the motor preset, as the nodes apply them."""
    try:
        limits = preset_limits(motor)
        if node == "dc_motor_sim" or _is_wildcard(node):
            if "v_max" in params:
                limits.check_v_max(params["v_max"])
            if "load_torque" in params:
                LoadSchedule.from_flat(params["load_torque"] or [], limits.load_torque)
        if (node == "pi_controller" or _is_wildcard(node)) and "setpoint" in params:
            check_setpoint(params["setpoint"], params.get("setpoint_limit", limits.setpoint))
    except ValueError as exc:  # the cores' MotorParameterError and ControllerConfigError
        raise ParamsFileError(f"params file {p}: {key!r}: {exc}") from None


def check_params_file(path: str | Path, motor: str = "ayasun") -> dict[str, Any]:
    """Parse and check a parameters file; return its content.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    motor : str, optional
        The run's motor preset, whose ranges apply unless the file sets another one for the
        motor node. Default ``ayasun`` (the motor node's default).

    Raises
    ------
    ParamsFileError
        If the file is missing, not a regular file, too large, not UTF-8 YAML, not a mapping
        of node keys to ``{ros__parameters: {...}}``, or names a node or a parameter that no
        node of the loop has, or an unknown motor preset, or a ``v_max``, ``load_torque`` or
        ``setpoint`` out of the preset's range. A wildcard key (``/**``, ``/*``) may set any
        known parameter. A ``load_scenario`` section with an unknown key, no or an unknown
        ``scenario``, or a value of the wrong type; or more than one such section.
    """
    p = Path(path)
    if not p.is_file():
        raise ParamsFileError(f"params file not found or not a regular file: {p}")
    if p.stat().st_size > MAX_BYTES:
        raise ParamsFileError(f"params file {p} is larger than {MAX_BYTES} bytes")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ParamsFileError(f"params file {p} is not UTF-8 text") from None
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise ParamsFileError(f"params file {p} is not valid YAML{line}") from None
    if not isinstance(data, dict) or not data:
        raise ParamsFileError(
            f"params file {p}: expected a mapping of node names, got {data!r:.60}"
        )
    known = known_parameters()
    every = set().union(*(v for v in known.values() if v is not None))
    sections = 0
    for key, entry in data.items():
        if not isinstance(key, str):
            raise ParamsFileError(f"params file {p}: node key {key!r} is not a name")
        node = _node_name(key)
        wildcard = _is_wildcard(node)
        if not wildcard and node not in known and node != LOAD_SCENARIO_KEY:
            raise ParamsFileError(
                f"params file {p}: unknown node {key!r} (the loop's nodes: {', '.join(known)}; "
                f"and the section {LOAD_SCENARIO_KEY})"
            )
        params = entry.get("ros__parameters") if isinstance(entry, dict) else None
        if not isinstance(params, dict) or set(entry) != {"ros__parameters"}:
            raise ParamsFileError(f"params file {p}: {key!r} must hold one 'ros__parameters' map")
        if node == LOAD_SCENARIO_KEY:
            sections += 1
            if sections > 1:
                raise ParamsFileError(f"params file {p}: more than one {LOAD_SCENARIO_KEY} section")
            _check_load_scenario(p, key, params)
            continue
        allowed = every if wildcard else known[node]
        if allowed is None:
            continue
        for name in params:
            if not (isinstance(name, str) and (name in allowed or _is_builtin(name))):
                raise ParamsFileError(f"params file {p}: {key!r} has no parameter {name!r}")
    preset = file_motor(data) or motor
    for key, entry in data.items():
        if _node_name(key) != LOAD_SCENARIO_KEY:
            _check_ranges(p, key, _node_name(key), entry["ros__parameters"], preset)
    return data
