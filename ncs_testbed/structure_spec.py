"""The structure loop's description: what to start, with which ``--ros-args`` (pure).

Topology (document 001 over DDS, see ``docs/structure.md``)::

    shear_frame_sim ─ structure/state → [channel_k relay, T_k] → controller/channel_k ─┐
          ↑                       (one relay per sensor channel k = 1..N)              │
    structure/command ← [feedforward relay, T_u] ← controller/command ← structure_controller

Everything a user can get wrong is checked in :meth:`StructureSpec.validate` before any process
starts, with the same layout checks the theory uses (:class:`StructureLayout`), so a storey out
of range, a negative delay or a layout without sensors fails fast with a reason.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from ncs_nodekit.status_names import RECORDER, status_name
from ncs_testbed.margins.structure.layout import (
    LayoutError,
    Pid,
    Sensor,
    StructureLayout,
)
from ncs_testbed.spec import (
    RelaySpec,
    SpecError,
    _param,
    in_namespace_with_owner,
    realtime_prefix,
    validate_namespace,
)
from pi_controller.law import INTEGRATORS
from shear_frame_sim.model import PRESETS, ShearFrameError, get_frame
from structure_controller.parameters import GAIN_RANGE

__all__ = ["STRUCTURE_TOPICS", "StructureSpec", "channel_name"]

PLANT = "shear_frame_sim"
CONTROLLER = "structure_controller"
FEEDFORWARD = "feedforward"
# What the recorder writes: the loop's topics (every channel's too) and the statuses.
STRUCTURE_TOPICS = (
    "structure/state",
    "structure/ground",
    "structure/command",
    "controller/command",
    "/diagnostics",
    "/clock",
    "/parameter_events",
    "/rosout",
)


def channel_name(k: int) -> str:
    """The node name of sensor channel k's relay (k = 1, 2, ...)."""
    return f"channel_{k}"


def _array(values: tuple[float, ...] | tuple[int, ...]) -> str:
    return "[" + ",".join(_param(v) for v in values) + "]"


@dataclass
class StructureSpec:
    """Everything that defines one run of the structure loop (document 001, eqs. 1, 7, 24)."""

    preset: str = "udwadia5"
    actuator: int = 4
    sensors: tuple[Sensor, ...] = (Sensor(4, 1.0, 0.018),)
    mu: float = 20.0
    k0: float = 0.0
    k1: float = 1.0
    k2: float = 0.0
    integrator: str = "backward"
    force_limit: float = 1e6  # N
    rate_hz: float = 1000.0
    command_timeout: float = 0.5  # s
    displacement_trip: float = 100.0  # m
    # Ground motion: "" (none), "synthetic" (seeded Kanai–Tajimi record), or an .AT2/.csv file.
    ground: str = ""
    ground_scale: float = 1.0
    ground_seed: int = 0
    ground_start: float = 0.0  # s after the start (wall mode: after the plant starts)
    initial_displacement: tuple[float, ...] = ()  # m per storey, or () for rest
    initial_velocity: tuple[float, ...] = ()  # m/s per storey, or () for rest
    # Every channel relay takes this template's loss, jitter and order settings; its delay
    # (constant model) is the channel's T_k.
    channel: RelaySpec = field(default_factory=RelaySpec)
    feedforward: RelaySpec = field(default_factory=RelaySpec)
    seed: int = 0
    diagnostics_period: float = 0.5
    realtime_priority: int = 0
    record: str | None = None
    time_mode: str = "wall"
    duration: float = 5.0
    lockstep_window: float = 1.0
    lockstep_timeout: float = 10.0
    namespace: str = ""
    lockstep_observers: tuple[str, ...] = ()

    # -- what the theory sees --------------------------------------------------------------
    def layout(self) -> StructureLayout:
        """The control layout on the preset's frame (raises SpecError for a bad one)."""
        try:
            frame = get_frame(self.preset)
            return StructureLayout(
                frame, self.actuator, tuple(self.sensors), Pid(self.k0, self.k1, self.k2)
            )
        except (LayoutError, ShearFrameError, KeyError) as exc:
            raise SpecError(str(exc).strip("'\"")) from None

    def channel_delays(self) -> tuple[float, ...]:
        """T_k + T_u of every channel, s: the total delay each channel acts through."""
        t_u = self.feedforward.delay_model_object().mean_delay()
        return tuple(s.delay + t_u for s in self.sensors)

    # -- checks ------------------------------------------------------------------------------
    def validate(self) -> None:
        """Refuse anything the nodes would refuse, with a reason (raises SpecError)."""
        if self.preset not in PRESETS:
            raise SpecError(f"preset must be one of {', '.join(PRESETS)}, got {self.preset!r}")
        if not self.sensors:
            raise SpecError("the structure loop needs at least one --sensor storey:a:T")
        for k, s in enumerate(self.sensors, start=1):
            if not isinstance(s, Sensor):
                raise SpecError(f"sensor {k} must be a Sensor, got {s!r}")
        self.layout()
        # Gains are ≥ 0 as in eq. 24 (a sign goes in the weights a_k); the controller's ranges.
        numbers = {
            "mu": (self.mu, 0.0, GAIN_RANGE[1]),
            "k0": (self.k0, *GAIN_RANGE),
            "k1": (self.k1, *GAIN_RANGE),
            "k2": (self.k2, *GAIN_RANGE),
            "force_limit": (self.force_limit, 0.0, 1e12),
            "rate_hz": (self.rate_hz, 1.0, 20000.0),
            "command_timeout": (self.command_timeout, 0.0, 3600.0),
            "displacement_trip": (self.displacement_trip, 0.0, 1e9),
            "ground_scale": (self.ground_scale, -100.0, 100.0),
            "ground_start": (self.ground_start, 0.0, 1e6),
        }
        for name, (value, low, high) in numbers.items():
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise SpecError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and low <= value <= high):
                raise SpecError(f"{name} must be in [{low:g}, {high:g}], got {value}")
        if self.force_limit <= 0 or self.displacement_trip <= 0:
            raise SpecError("force_limit and displacement_trip must be positive")
        if self.integrator not in INTEGRATORS:
            raise SpecError(f"integrator must be one of {', '.join(INTEGRATORS)}")
        n = get_frame(self.preset).n
        for name in ("initial_displacement", "initial_velocity"):
            values = tuple(getattr(self, name))
            if values and (len(values) != n or not all(math.isfinite(v) for v in values)):
                raise SpecError(f"{name} must be {n} finite numbers (one per storey), or none")
        ground = self.ground
        if ground not in ("", "synthetic") and not Path(ground).is_file():
            raise SpecError(f"ground motion file {ground!r} does not exist")
        for name, value in (("seed", self.seed), ("ground_seed", self.ground_seed)):
            if not (isinstance(value, int) and 0 <= value < 2**30):
                raise SpecError(f"{name} must be an integer in [0, 2^30), got {value!r}")
        if not (isinstance(self.realtime_priority, int) and 0 <= self.realtime_priority <= 99):
            raise SpecError("realtime_priority must be an integer in [0, 99]")
        for k in range(1, len(self.sensors) + 1):
            self.channel_relay(k).validate(channel_name(k))
        self.feedforward.validate(FEEDFORWARD)
        if self.time_mode not in ("wall", "lockstep"):
            raise SpecError(f"time_mode must be wall or lockstep, got {self.time_mode!r}")
        for name in ("duration", "lockstep_window", "lockstep_timeout", "diagnostics_period"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise SpecError(f"{name} must be a positive number of s, got {value!r}")
        validate_namespace(self.namespace)
        for name in self.lockstep_observers:
            if not (isinstance(name, str) and re.fullmatch(r"/?[A-Za-z][A-Za-z0-9_]*", name)):
                raise SpecError(f"lockstep observer must be a plain node name, got {name!r}")

    # -- processes ---------------------------------------------------------------------------
    def channel_relay(self, k: int) -> RelaySpec:
        """Channel k's relay: the template's loss, order and jitter, offset by the channel's T_k.

        With the template's constant model the relay's delay is exactly T_k; a random template
        model is shifted by T_k (its low/high, mean and minimum), so every channel keeps the
        same jitter about its own delay. Each channel draws from its own seed.
        """
        fields = dict(self.channel.__dict__)
        t_k = float(self.sensors[k - 1].delay)
        if self.channel.delay_model == "constant":
            fields["delay"] = t_k
        elif self.channel.delay_model == "trace":
            raise SpecError("a delay trace cannot be shared by the sensor channels")
        else:
            for name in ("delay_low", "delay_high", "delay_mean", "delay_min"):
                fields[name] = fields[name] + t_k
        fields["seed"] = (self.seed + 7919 * k) % 2**30
        return RelaySpec(**fields)

    @property
    def ns(self) -> str:
        """The absolute namespace of the run's nodes ("" for the root)."""
        return validate_namespace(self.namespace)

    @property
    def lockstep(self) -> bool:
        """Whether the loop runs in lockstep (sim time)."""
        return self.time_mode == "lockstep"

    @property
    def channels(self) -> tuple[str, ...]:
        """The node names of the sensor channels' relays, ``channel_1`` … in sensor order."""
        return tuple(channel_name(k) for k in range(1, len(self.sensors) + 1))

    @property
    def monitor_topics(self) -> tuple[str, str]:
        """The plant's state and command topics, as a live monitor watches them."""
        return ("structure/state", "structure/command")

    @property
    def statuses(self) -> tuple[str, ...]:
        """The diagnostic statuses the run's nodes publish (the recorder's when recording)."""
        relays = [*self.channels, FEEDFORWARD]
        names = (
            status_name(PLANT, "structure"),
            status_name(CONTROLLER, "controller"),
            *(status_name(r, "relay") for r in relays),
        )
        return (*names, *((RECORDER,) if self.record else ()))

    def nodes(
        self, metadata_file: Path | None = None, report_file: Path | None = None
    ) -> list[tuple[str, str, list[str]]]:
        """(name, executable, ros_args) of the processes: owner, recorder, plant first.

        In lockstep every node runs with ``use_sim_time`` and the relays are told their
        message type (nothing is discovered once sim time stands still).
        """
        p = _param
        lockstep = ["-p", "use_sim_time:=true", "-p", "time_mode:=lockstep"]
        common = lockstep if self.lockstep else []
        relay_common = common
        if self.lockstep:
            relay_common = ["-p", "message_type:=sensor_msgs/msg/JointState", *common]
        period = ["-p", f"diagnostics_period:={p(float(self.diagnostics_period))}"]
        plant = [
            "-p", f"preset:={self.preset}",
            "-p", f"actuator:={int(self.actuator)}",
            "-p", f"rate_hz:={p(float(self.rate_hz))}",
            "-p", f"command_timeout:={p(float(self.command_timeout))}",
            "-p", f"force_limit:={p(float(self.force_limit))}",
            "-p", f"displacement_trip:={p(float(self.displacement_trip))}",
            "-p", f"ground:={p(self.ground)}",
            "-p", f"ground_scale:={p(float(self.ground_scale))}",
            "-p", f"ground_seed:={int(self.ground_seed)}",
            "-p", f"ground_start:={p(float(self.ground_start))}",
            *period, *common,
        ]  # fmt: skip
        for name in ("initial_displacement", "initial_velocity"):
            values = tuple(float(v) for v in getattr(self, name))
            if values:
                plant += ["-p", f"{name}:={_array(values)}"]
        controller = [
            "-p", f"sensor_storeys:={_array(tuple(int(s.storey) for s in self.sensors))}",
            "-p", f"sensor_weights:={_array(tuple(float(s.weight) for s in self.sensors))}",
            "-p", f"n_storeys:={get_frame(self.preset).n}",
            "-p", f"actuator_storey:={int(self.actuator)}",
            "-p", f"mu:={p(float(self.mu))}",
            "-p", f"k0:={p(float(self.k0))}",
            "-p", f"k1:={p(float(self.k1))}",
            "-p", f"k2:={p(float(self.k2))}",
            "-p", f"integrator:={self.integrator}",
            "-p", f"force_limit:={p(float(self.force_limit))}",
            *period, *common,
        ]  # fmt: skip
        stats = ["-p", f"statistics_period:={p(float(self.diagnostics_period))}"]
        relays = []
        for k in range(1, len(self.sensors) + 1):
            name = channel_name(k)
            args = [
                "-r", f"__node:={name}", *self.channel_relay(k).ros_args(),
                "-p", "input_topic:=structure/state",
                "-p", f"output_topic:=controller/{name}",
                *stats, *relay_common,
            ]  # fmt: skip
            relays.append((name, "delay_relay", args))
        feedforward = [
            "-r", f"__node:={FEEDFORWARD}", *self.feedforward.ros_args(),
            "-p", "input_topic:=controller/command", "-p", "output_topic:=structure/command",
            *stats, *relay_common,
        ]  # fmt: skip
        recorder = []
        if self.record:
            channels = tuple(f"controller/{channel_name(k)}" for k in range(1, len(relays) + 1))
            topics = (*STRUCTURE_TOPICS, *channels)
            exact = ("structure/state", "structure/ground", "controller/command",
                     "structure/command", *channels)  # fmt: skip
            args = [
                "-p", f"output:={self.record}",
                "-p", "topics:=[" + ",".join(f"'{t}'" for t in topics) + "]",
                "-p", "lockstep_topics:=[" + ",".join(f"'{t}'" for t in exact) + "]",
                *stats,
            ]  # fmt: skip
            if metadata_file is not None:
                args += ["-p", f"metadata_file:={metadata_file}"]
            if self.lockstep:
                args += lockstep
            recorder = [("recorder", "recorder", args)]
        loop = [
            *recorder,
            (PLANT, PLANT, plant),
            (CONTROLLER, CONTROLLER, controller),
            *relays,
            (FEEDFORWARD, "delay_relay", feedforward),
        ]
        return in_namespace_with_owner(self, loop, report_file)

    def realtime_prefix(self) -> list[str]:
        """``chrt -f N`` for every node (see :meth:`ncs_testbed.spec.LoopSpec.realtime_prefix`)."""
        return realtime_prefix(self.realtime_priority)
