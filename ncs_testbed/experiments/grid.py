"""Sweep grids: the paper's, a CSV of gains, or a YAML grid over any parameter of a run (pure).

A YAML grid has ``axes``, whose cartesian product is taken (the first axis varies slowest), and
optional ``fixed`` values that every point shares::

    description: the 12 lab motors of document 003 at three gain pairs   # optional
    axes:
      motor: [lab-1, lab-2]            # an axis named after a parameter: a list of its values
      gains:                           # any other name: a list of mappings, zipped
        - {kp: 2.0, ki: 10.0}
        - {kp: 5.0, ki: 20.0}
    fixed:
      sample_period: 0.001

The parameters (:data:`PARAMETERS`) are the gains ``kp``, ``ki``; ``motor`` (a preset of
:data:`dc_motor_sim.presets.MOTOR_PRESETS`); ``integrator``; ``sample_period`` (s); ``v_max`` (V);
the relays' delay model around the searched delay, ``delay_model`` (``constant``, ``uniform``,
``normal``) with ``jitter`` (s; the half-width of ``uniform``, the standard deviation of
``normal``); the loss model ``loss_model`` (``none``, ``bernoulli``, ``gilbert_elliott``) with
``loss_p`` and the ``ge_*`` probabilities; and ``seed``, the relays' seed. The searched quantity
is always the loop's total (mean) delay. Structure layouts are not a sweep axis yet: a grid
that names one is refused.

Every problem (an unknown key, a bad value, an empty axis, a parameter given twice, a point the
loop would refuse) is raised as :class:`GridError` naming the file and the key, before any run.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from dc_motor_sim.presets import MOTOR_PRESETS
from delay_relay.loss import LOSS_KINDS
from ncs_testbed.experiments.runner import JITTER_MODELS, RunSettings
from ncs_testbed.margins.paper import PAPER_KI, PAPER_KP
from ncs_testbed.spec import SpecError
from pi_controller.law import INTEGRATORS

__all__ = [
    "PARAMETERS",
    "GridError",
    "GridPoint",
    "as_point",
    "load_grid",
    "load_points",
    "point_key",
]

GAINS = ("kp", "ki")
# Keys that would describe a structure's run: not a sweep axis yet (the sweep runs the motor).
_STRUCTURE_KEYS = ("layout", "layouts", "structure", "sensors", "sensor")


class GridError(ValueError):
    """A grid that cannot be run; the message names the file and the key."""


def _number(low: float, high: float, unit: str, *, open_low: bool = False) -> Callable:
    def check(value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"must be a number ({unit}), got {value!r}")
        v = float(value)
        below = v <= low if open_low else v < low
        if not math.isfinite(v) or below or v > high:
            bracket = "(" if open_low else "["
            raise ValueError(f"must be in {bracket}{low:g}, {high:g}] {unit}, got {value!r}")
        return v

    return check


def _choice(options: Iterable[str]) -> Callable:
    options = tuple(options)

    def check(value: Any) -> str:
        if not isinstance(value, str) or value not in options:
            raise ValueError(f"must be one of {', '.join(options)}, got {value!r}")
        return value

    return check


def _seed(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**30:
        raise ValueError(f"must be an integer in [0, 2^30), got {value!r}")
    return value


_PROBABILITY = _number(0.0, 1.0, "(a probability)")

PARAMETERS: dict[str, Callable[[Any], Any]] = {
    "kp": _number(0.0, 1000.0, "V·s/rad"),
    "ki": _number(0.0, 1000.0, "V/rad"),
    "motor": _choice(MOTOR_PRESETS),
    "integrator": _choice(INTEGRATORS),
    "sample_period": _number(1 / 20000, 1.0, "s"),
    "v_max": _number(0.0, 1e6, "V", open_low=True),
    "delay_model": _choice(JITTER_MODELS),
    "jitter": _number(0.0, 3600.0, "s"),
    "loss_model": _choice(LOSS_KINDS),
    "loss_p": _PROBABILITY,
    "ge_p_good_to_bad": _PROBABILITY,
    "ge_p_bad_to_good": _PROBABILITY,
    "ge_loss_good": _PROBABILITY,
    "ge_loss_bad": _PROBABILITY,
    "seed": _seed,
}
"""Every parameter a grid can set, with the check (and normalisation) of its value."""
_SETTINGS_FIELDS = {f.name for f in fields(RunSettings)}


def point_key(kp: float, ki: float) -> str:
    """The folder name of a point of a gain grid (kp, ki only)."""
    return f"kp{kp:g}_ki{ki:g}"


@dataclass(frozen=True)
class GridPoint:
    """One point of a grid: its parameters, in the grid's order (name, value)."""

    params: tuple[tuple[str, Any], ...]

    def as_dict(self) -> dict[str, Any]:
        """The parameters as a dict."""
        return dict(self.params)

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter names."""
        return tuple(name for name, _ in self.params)

    @property
    def key(self) -> str:
        """The point's folder name: unique and stable for its set of parameters.

        A point of gains only is ``kp<Kp>_ki<Ki>``; any other parameter adds a readable
        ``name-value`` part and 10 hex digits of the SHA-1 of the whole set (sorted, as JSON,
        floats written exactly), so that points differing past the readable digits differ too.
        """
        d = self.as_dict()
        if set(d) <= set(GAINS):
            return "_".join(f"{name}{d[name]:g}" for name in GAINS if name in d) or "base"
        readable = [f"{n}{d[n]:g}" for n in GAINS if n in d]
        for name, value in self.params:
            if name not in GAINS:
                text = f"{value:g}" if isinstance(value, float) else str(value)
                readable.append(f"{name}-{text}")
        digest = hashlib.sha1(
            json.dumps(sorted(d.items()), separators=(",", ":")).encode()
        ).hexdigest()[:10]
        stem = "_".join(readable).replace("/", "-")[:100]
        return f"{stem}_{digest}"

    def settings(self, base: RunSettings) -> RunSettings:
        """``base`` with this point's parameters (``sample_period`` sets the rate)."""
        d = self.as_dict()
        if "sample_period" in d:
            d["rate_hz"] = 1.0 / d.pop("sample_period")
        unknown = set(d) - _SETTINGS_FIELDS
        if unknown:  # PARAMETERS and RunSettings disagree: a defect, not a user error
            raise AssertionError(f"RunSettings has no field for {sorted(unknown)}")
        return replace(base, **d)


def as_point(point: GridPoint | tuple[float, float]) -> GridPoint:
    """A GridPoint for a GridPoint or a (kp, ki) pair."""
    if isinstance(point, GridPoint):
        return point
    kp, ki = point
    return GridPoint((("kp", float(kp)), ("ki", float(ki))))


def load_grid(spec: str) -> list[tuple[float, float]]:
    """``"paper"`` (document 000's 5 × 30 Table) or a CSV file with columns ``kp,ki``.

    Raises
    ------
    ValueError
        For a missing file, a missing column or a gain that is not a finite number >= 0.
    """
    if spec == "paper":
        return [(kp, ki) for kp in PAPER_KP for ki in PAPER_KI]
    path = Path(spec)
    if not path.is_file():
        raise ValueError(
            f"grid file not found: {spec} (give 'paper', a CSV with kp,ki or a YAML grid)"
        )
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    points = []
    for i, row in enumerate(rows, start=2):
        try:
            kp, ki = float(row["kp"]), float(row["ki"])
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{spec}:{i}: needs numeric kp and ki columns, got {row}") from None
        if not (math.isfinite(kp) and math.isfinite(ki) and kp >= 0 and ki >= 0):
            raise ValueError(f"{spec}:{i}: gains must be finite and >= 0, got {kp}, {ki}")
        points.append((kp, ki))
    if not points:
        raise ValueError(f"{spec}: no grid points")
    return points


def load_points(spec: str, base: RunSettings | None = None) -> list[GridPoint]:
    """The points of ``"paper"``, a CSV of gains or a YAML grid (``.yaml``/``.yml``).

    Every point is checked against the loop it describes (``base`` with the point's
    parameters, as :meth:`ncs_testbed.spec.LoopSpec.validate` checks a run), so that a bad
    point fails here, before any run.

    Raises
    ------
    GridError
        Naming the file and the key (a ValueError).
    """
    base = base or RunSettings()
    if spec.endswith((".yaml", ".yml")):
        points = _load_yaml(Path(spec))
    else:
        points = [as_point(p) for p in load_grid(spec)]
    for point in dict.fromkeys(points):
        try:
            # Any delay: the spec's checks do not depend on it, only on the point's parameters.
            point.settings(base).spec(0.01, Path("check.mcap")).validate()
        except SpecError as exc:
            raise GridError(f"{spec}: point {point.as_dict()}: {exc}") from None
    return points


def _load_yaml(path: Path) -> list[GridPoint]:
    import yaml

    if not path.is_file():
        raise GridError(f"grid file not found: {path}")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise GridError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(doc, Mapping):
        raise GridError(f"{path}: a grid is a mapping with 'axes' (and optional 'fixed')")
    for key in doc:
        if key not in ("axes", "fixed", "description"):
            raise GridError(f"{path}: unknown key {key!r} (a grid has axes, fixed, description)")
    if not isinstance(doc.get("description", ""), str):
        raise GridError(f"{path}: 'description' must be a string")
    axes = doc.get("axes")
    if not isinstance(axes, Mapping) or not axes:
        raise GridError(f"{path}: 'axes' must be a non-empty mapping of axis name → values")
    fixed = doc.get("fixed") or {}
    if not isinstance(fixed, Mapping):
        raise GridError(f"{path}: 'fixed' must be a mapping of parameter → value")
    seen: dict[str, str] = {}  # parameter → where it is set

    def claim(name: Any, where: str) -> str:
        if not isinstance(name, str):
            raise GridError(f"{path}: {where}: a parameter name must be a string, got {name!r}")
        if name in _STRUCTURE_KEYS:
            raise GridError(
                f"{path}: {where}: structure layouts are not a sweep axis yet (the sweep runs "
                "the motor loop); find a structure's onset per layout (experiments.structure_onset)"
            )
        if name not in PARAMETERS:
            raise GridError(
                f"{path}: {where}: unknown parameter {name!r} (known: {', '.join(PARAMETERS)})"
            )
        if name in seen:
            raise GridError(f"{path}: {where}: {name} is already set in {seen[name]}")
        seen[name] = where
        return name

    def value(name: str, raw: Any, where: str) -> Any:
        try:
            return PARAMETERS[name](raw)
        except ValueError as exc:
            raise GridError(f"{path}: {where}: {name} {exc}") from None

    fixed_params = [(claim(n, f"fixed.{n}"), value(n, v, f"fixed.{n}")) for n, v in fixed.items()]
    choices: list[list[list[tuple[str, Any]]]] = []
    for axis, values in axes.items():
        where = f"axes.{axis}"
        if not isinstance(values, list):
            raise GridError(f"{path}: {where}: an axis is a list of values, got {values!r}")
        if not values:
            raise GridError(f"{path}: {where}: the axis is empty")
        if axis in PARAMETERS or axis in _STRUCTURE_KEYS or not isinstance(axis, str):
            claim(axis, where)
            checked = [value(axis, v, f"{where}[{i}]") for i, v in enumerate(values)]
            choices.append([[(axis, v)] for v in checked])
            continue
        # A zipped axis: every entry a mapping of the same parameters.
        names = None
        entries = []
        if not isinstance(values[0], Mapping):
            claim(axis, where)  # a list of plain values: then the axis must be a parameter
        for i, entry in enumerate(values):
            if not isinstance(entry, Mapping) or not entry:
                raise GridError(
                    f"{path}: {where}[{i}]: an entry of axis {axis!r} (not a parameter name) "
                    f"must be a mapping of parameters, got {entry!r}"
                )
            if names is None:
                names = list(entry)
                for n in names:
                    claim(n, f"{where}[{i}].{n}")
            elif list(entry) != names:
                raise GridError(
                    f"{path}: {where}[{i}]: has {list(entry)}, the axis's first entry {names}"
                )
            entries.append([(n, value(n, entry[n], f"{where}[{i}].{n}")) for n in names])
        choices.append(entries)
    points: list[list[tuple[str, Any]]] = [[]]
    for options in choices:
        points = [p + option for p in points for option in options]
    out = [GridPoint(tuple(_ordered(p + fixed_params))) for p in points]
    keys: dict[str, GridPoint] = {}
    for point in out:
        if point.key in keys:
            raise GridError(f"{path}: the point {point.as_dict()} appears twice")
        keys[point.key] = point
    return out


def _ordered(params: list[tuple[str, Any]]) -> list[tuple[str, Any]]:
    """Gains first (as the table's first columns), then the rest in the grid's order."""
    return sorted(params, key=lambda p: GAINS.index(p[0]) if p[0] in GAINS else len(GAINS))
