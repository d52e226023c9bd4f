"""The loop's description: what to start, with which ``--ros-args``, and its checks (pure).

Topology (see ``docs/nodes.md``)::

    dc_motor_sim ─ motor/state → [feedback relay, τ_B] → controller/measurement → pi_controller
        ↑                                                                            │
    motor/command ← [feedforward relay, τ_F] ← controller/command ←──────────────────┘

Everything a user can get wrong is checked in :meth:`LoopSpec.validate` *before* any process
starts, with the same core validators the nodes use, so a bad option fails fast with a reason.
This module never imports rclpy: the experiments and the run metadata build specs without DDS.

The load scenarios and the motor presets' default gains live in :mod:`ncs_testbed.load_spec`,
the error in :mod:`ncs_testbed.spec_error`; both are re-exported here, where runs import them.
"""

from __future__ import annotations

import math
import os
import re
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dc_motor_sim.limits import MotorLimits, preset_limits
from dc_motor_sim.load import LoadSchedule
from dc_motor_sim.model import MotorParameterError
from delay_relay.loss import LossModel
from delay_relay.models import ChannelConfigError, DelayModel
from delay_relay.parameters import delay_model_from_parameters, loss_model_from_parameters
from ncs_nodekit.status_names import LOOP_STATUSES, RECORDER
from ncs_testbed.load_spec import LOAD_SCENARIO_NAMES, LoadScenario, lab_motor, motor_defaults
from ncs_testbed.params_file import (
    ParamsFileError,
    check_params_file,
    file_load_scenario,
    file_motor,
    file_sets_load_torque,
)
from ncs_testbed.spec_error import SpecError
from pi_controller.law import INTEGRATORS

__all__ = [
    "CPU_AFFINITY_PRESETS",
    "LOAD_SCENARIO_NAMES",
    "LOOP_NODE_NAMES",
    "LoadScenario",
    "LoopSpec",
    "RelaySpec",
    "SpecError",
    "affinity_prefix",
    "cpu_list",
    "in_namespace_with_owner",
    "lab_motor",
    "motor_defaults",
    "realtime_prefix",
    "resolve_cpu_affinity",
    "usable_cpus",
    "validate_namespace",
]

# rcl's rules for a namespace: tokens of letters, digits and underscores, none starting with a
# digit, separated by single slashes (no trailing slash, no substitutions such as ~ or {}).
_NAMESPACE = re.compile(r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*")
_NAMESPACE_MAX = 254  # rcl's RMW_NODE_NAME_MAX_NAME_LENGTH less the leading slash, characters


def validate_namespace(namespace: str) -> str:
    """The ROS namespace ``namespace`` as an absolute name ("" stays "": the root).

    Raises
    ------
    SpecError
        If it is not a legal ROS namespace ("a/b" and "/a/b" are; "1a", "a//b", "a/", "~a"
        are not).
    """
    if not isinstance(namespace, str):
        raise SpecError(f"namespace must be a string, got {namespace!r}")
    if namespace in ("", "/"):
        return ""
    if not _NAMESPACE.fullmatch(namespace) or len(namespace.lstrip("/")) > _NAMESPACE_MAX:
        raise SpecError(
            f"namespace {namespace!r} is not a legal ROS namespace: tokens of letters, digits "
            "and underscores, none starting with a digit, separated by single '/'"
        )
    return "/" + namespace.lstrip("/")


def _param(value: Any) -> str:
    """A ROS parameter value on the command line, typed as the node declares it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)  # always has a '.' or an exponent: parsed as a double, not an int
    if value == "":
        return "''"  # YAML for the empty string; an empty override does not parse
    return str(value)


def in_namespace_with_owner(
    spec: Any, loop: list[tuple[str, str, list[str]]], report_file: Path | None
) -> list[tuple[str, str, list[str]]]:
    """The loop's processes under ``spec.ns``, led in lockstep by the time owner that drives them.

    ``spec`` is any run description with ``ns``, ``lockstep``, ``lockstep_observers``,
    ``duration``, ``lockstep_window`` and ``lockstep_timeout`` (the motor loop's or the
    structure's); every process of ``loop`` and every observer is a participant.
    """
    if spec.ns:
        loop = [(name, exe, [*args, "-r", f"__ns:={spec.ns}"]) for name, exe, args in loop]
    if not spec.lockstep:
        return loop
    members = [name for name, _, _ in loop] + [o.strip("/") for o in spec.lockstep_observers]
    names = ",".join(f"'{spec.ns}/{name}'" for name in members)
    owner = [
        "-p", f"participants:=[{names}]",
        "-p", f"duration:={_param(float(spec.duration))}",
        "-p", f"window:={_param(float(spec.lockstep_window))}",
        "-p", f"timeout:={_param(float(spec.lockstep_timeout))}",
    ]  # fmt: skip
    if report_file is not None:
        owner += ["-p", f"report_file:={report_file}"]
    if spec.ns:
        owner += ["-r", f"__ns:={spec.ns}"]
    return [("lockstep_clock", "lockstep_clock", owner), *loop]


def realtime_prefix(priority: int) -> list[str]:
    """``chrt -f N`` (SCHED_FIFO priority ``priority``), or [] for 0 (normal scheduling).

    Raises
    ------
    SpecError
        If a priority is asked for and the chrt command is missing.
    """
    if priority <= 0:
        return []
    chrt = shutil.which("chrt")
    if chrt is None:
        raise SpecError("realtime_priority needs the chrt command (util-linux)")
    return [chrt, "-f", str(priority)]


CPU_AFFINITY_PRESETS = ("spread",)
"""Named CPU placements of a wall run's nodes (see :meth:`LoopSpec.cpu_affinity_map`)."""

# The processes of a motor loop run, as LoopSpec.nodes() names them ("*" in a mapping: the rest).
LOOP_NODE_NAMES = ("recorder", "dc_motor_sim", "pi_controller", "feedback", "feedforward")
_CPU_RANGE = re.compile(r"(\d+)(?:-(\d+))?")


def cpu_list(value: str | Sequence[int]) -> tuple[int, ...]:
    """CPU numbers, sorted and distinct, from ``taskset -c`` syntax ("0", "0-2,5") or integers.

    Raises
    ------
    SpecError
        If the list is empty, or an entry is not a CPU number >= 0 or an increasing range.
    """
    if isinstance(value, str):
        cpus: list[int] = []
        for item in value.split(","):
            match = _CPU_RANGE.fullmatch(item.strip())
            if match is None:
                raise SpecError(
                    f"CPU list {value!r}: {item.strip()!r} is not a CPU number or range "
                    "(taskset -c syntax, e.g. 0 or 0-1,3)"
                )
            low = int(match.group(1))
            high = low if match.group(2) is None else int(match.group(2))
            if high < low:
                raise SpecError(f"CPU list {value!r}: range {item.strip()} is decreasing")
            cpus += range(low, high + 1)
    elif isinstance(value, Sequence) and not isinstance(value, (bytes, bytearray)):
        cpus = list(value)
        for cpu in cpus:
            if not (isinstance(cpu, int) and not isinstance(cpu, bool) and cpu >= 0):
                raise SpecError(f"CPU list {value!r}: {cpu!r} is not a CPU number >= 0")
    else:
        raise SpecError(f"a CPU list must be a string or a sequence of integers, got {value!r}")
    if not cpus:
        raise SpecError(f"CPU list {value!r} is empty")
    return tuple(sorted(set(cpus)))


def usable_cpus() -> tuple[int, ...]:
    """The CPUs this process may run on (its affinity mask; all online CPUs elsewhere)."""
    if hasattr(os, "sched_getaffinity"):
        return tuple(sorted(os.sched_getaffinity(0)))
    return tuple(range(os.cpu_count() or 1))


def _format_cpus(cpus: Sequence[int]) -> str:
    """``taskset -c`` text of sorted CPU numbers: ranges of consecutive ones ("0-2,5")."""
    parts: list[str] = []
    start = prev = cpus[0]
    for cpu in [*cpus[1:], None]:
        if cpu is not None and cpu == prev + 1:
            prev = cpu
            continue
        parts.append(str(start) if start == prev else f"{start}-{prev}")
        if cpu is not None:
            start = prev = cpu
    return ",".join(parts)


def affinity_prefix(cpus: Sequence[int]) -> list[str]:
    """``taskset -c LIST``, so that the node and every thread it starts run on ``cpus`` only.

    Raises
    ------
    SpecError
        If the taskset command is missing.
    """
    taskset = shutil.which("taskset")
    if taskset is None:
        raise SpecError("cpu_affinity needs the taskset command (util-linux)")
    return [taskset, "-c", _format_cpus(sorted(cpus))]


def _parse_affinity_text(text: str) -> dict[str, tuple[int, ...]]:
    """``NODE=LIST[;NODE=LIST...]`` → node name → CPUs (LIST in taskset -c syntax)."""
    out: dict[str, tuple[int, ...]] = {}
    for item in filter(None, (part.strip() for part in text.split(";"))):
        name, eq, cpus = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise SpecError(
                f"cpu_affinity {text!r}: {item!r} is not NODE=CPUS; give a preset "
                f"({', '.join(CPU_AFFINITY_PRESETS)}) or e.g. 'dc_motor_sim=1;*=0'"
            )
        if name in out:
            raise SpecError(f"cpu_affinity {text!r}: {name} is given twice")
        out[name] = cpu_list(cpus)
    return out


def resolve_cpu_affinity(
    affinity: str | Mapping[str, str | Sequence[int]] | None,
    names: Sequence[str],
    usable: Sequence[int] | None = None,
) -> dict[str, tuple[int, ...]]:
    """Node name → the CPUs it is pinned to, for the nodes ``names`` of a run (absent: unpinned).

    Parameters
    ----------
    affinity : str or mapping or None
        None: no pinning. A preset: ``"spread"`` puts the motor alone on the highest usable CPU
        and every other node on the remaining ones (on 2 CPUs: the motor on CPU 1, the rest on
        CPU 0), so that the 1 kHz plant timer never waits for the controller, the relays or
        the recorder. Otherwise node name → CPU list (``taskset -c`` text or integers), or the
        same as text ``"NODE=LIST;NODE=LIST"``; the name ``*`` stands for every node not named.
        On the 2-core host ``spread`` made the wall loop's latency worse, with or without
        SCHED_FIFO (four nodes then share one CPU), and no pinning tried beat the scheduler's
        own placement (``docs/results/wall_noise.md``), so None is the default.
    names : sequence of str
        The run's node names.
    usable : sequence of int, optional
        The CPUs that may be used (default: this process's affinity mask).

    Raises
    ------
    SpecError
        On an unknown preset or node name, a malformed CPU list, a CPU that is not usable, or
        ``spread`` with fewer than 2 usable CPUs.
    """
    if affinity is None:
        return {}
    usable = tuple(sorted(usable_cpus() if usable is None else usable))
    if isinstance(affinity, str):
        if affinity == "spread":
            if len(usable) < 2:
                raise SpecError(
                    f"cpu_affinity spread needs at least 2 usable CPUs, this process has "
                    f"{_format_cpus(usable)}"
                )
            affinity = {"dc_motor_sim": usable[-1:], "*": usable[:-1]}
        elif "=" in affinity:
            affinity = _parse_affinity_text(affinity)
        else:
            raise SpecError(
                f"cpu_affinity {affinity!r}: not a preset ({', '.join(CPU_AFFINITY_PRESETS)}) "
                "nor NODE=CPUS[;NODE=CPUS...]"
            )
    if not isinstance(affinity, Mapping):
        raise SpecError(
            f"cpu_affinity must be None, a preset name or a mapping node → CPUs, got {affinity!r}"
        )
    given: dict[str, tuple[int, ...]] = {}
    for name, cpus in affinity.items():
        if name != "*" and name not in names:
            raise SpecError(
                f"cpu_affinity: {name!r} is not a node of this run (nodes: {', '.join(names)}; "
                "'*' for the rest)"
            )
        given[name] = cpu_list(cpus)
        if missing := sorted(set(given[name]) - set(usable)):
            raise SpecError(
                f"cpu_affinity: CPU {_format_cpus(missing)} of {name} is not usable here (this "
                f"process may use CPUs {_format_cpus(usable)}, of {os.cpu_count()} online)"
            )
    rest = given.pop("*", None)
    return {n: given.get(n, rest) for n in names if n in given or rest is not None}


@dataclass
class RelaySpec:
    """One relay: its delay and loss models (parameters as the delay_relay node names them)."""

    delay_model: str = "constant"
    delay: float = 0.0
    delay_low: float = 0.0
    delay_high: float = 0.0
    delay_mean: float = 0.0
    delay_std: float = 0.0
    delay_min: float = 0.0
    trace_file: str = ""
    loss_model: str = "none"
    loss_p: float = 0.0
    ge_p_good_to_bad: float = 0.0
    ge_p_bad_to_good: float = 1.0
    ge_loss_good: float = 0.0
    ge_loss_bad: float = 1.0
    order: str = "fifo"
    seed: int = 0

    def validate(self, name: str) -> None:
        """Build the models as the node will; raise SpecError with the relay's name."""
        try:
            self.delay_model_object()
            self.loss_model_object()
        except (ChannelConfigError, TypeError) as exc:
            raise SpecError(f"{name} relay: {exc}") from None
        if self.order not in ("fifo", "reorder", "drop_stale"):
            raise SpecError(f"{name} relay: order must be fifo, reorder or drop_stale")

    def delay_model_object(self) -> DelayModel:
        """The delay model, built exactly as the relay node builds it."""
        return delay_model_from_parameters(self.__dict__)

    def loss_model_object(self) -> LossModel:
        """The loss model, built exactly as the relay node builds it."""
        return loss_model_from_parameters(self.__dict__)

    def ros_args(self) -> list[str]:
        """``-p name:=value`` for every field."""
        out = []
        for key, value in self.__dict__.items():
            out += ["-p", f"{key}:={_param(value)}"]
        return out


@dataclass
class LoopSpec:
    """Everything that defines one run of the loop."""

    kp: float = 0.3
    ki: float = 1.0
    integrator: str = "backward"
    setpoint: float = 10.0  # the step applied at the start of the run (from 0), rad/s
    initial_setpoint: float = 0.0
    motor: str = "ayasun"
    rate_hz: float = 1000.0
    command_timeout: float = 0.5
    omega_trip: float = 1000.0
    # Voltage limit, V; None: the motor preset's rated voltage (the node's own default).
    v_max: float | None = None
    noise_std: float = 0.0
    seed: int = 0
    feedback: RelaySpec = field(default_factory=RelaySpec)
    feedforward: RelaySpec = field(default_factory=RelaySpec)
    params_file: str | None = None
    diagnostics_period: float = 0.5
    # SCHED_FIFO priority of every node process (0: normal scheduling), see realtime_prefix().
    realtime_priority: int = 0
    # Wall runs: the CPUs each node process may run on (taskset -c), see cpu_affinity_map().
    # None: the scheduler's choice; a preset ("spread"); or node name → CPU list.
    cpu_affinity: str | Mapping[str, str | Sequence[int]] | None = None
    # MCAP file to record the run to (a fifth process, the recorder), or None.
    record: str | None = None
    # "wall" or "lockstep" (sim time: a sixth process, the time owner lockstep_clock).
    time_mode: str = "wall"
    # Lockstep only: simulated length of the run, s; the grant window, s; the abort timeout
    # (wall s without progress).
    duration: float = 5.0
    lockstep_window: float = 1.0
    lockstep_timeout: float = 10.0
    # ROS namespace of every node of the run ("" = the root); topics and node names resolve in it.
    namespace: str = ""
    # Lockstep only: node names (relative to the namespace) of tools outside the loop that join
    # the protocol as readers (ncs_lockstep.participant), so that the time owner waits for
    # them at the start and counts their progress (a plotter, a test's observer).
    lockstep_observers: tuple[str, ...] = ()
    # Document 003's load scenario (§3.6 item 2), times from the set-point step; None: none, or
    # the params file's ``load_scenario`` section. In lockstep the motor gets the schedule as its
    # ``load_torque`` parameter (sim time 0 is the step); in wall mode the step comes after
    # discovery, so ``ncs-testbed run`` switches the load through the motor's parameter service
    # at the schedule's instants after the step (:meth:`load_schedule`).
    load: LoadScenario | None = None

    def validate(self) -> None:
        """Refuse anything the nodes would refuse, with a reason (raises SpecError)."""
        numbers = {
            "kp": self.kp,
            "ki": self.ki,
            "setpoint": self.setpoint,
            "initial_setpoint": self.initial_setpoint,
            "rate_hz": self.rate_hz,
            "command_timeout": self.command_timeout,
            "omega_trip": self.omega_trip,
            "noise_std": self.noise_std,
        }
        if self.v_max is not None:
            numbers["v_max"] = self.v_max
        for name, value in numbers.items():
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise SpecError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise SpecError(f"{name} must be finite, got {value}")
        # The nodes' parameter ranges (their ParameterDescriptors), checked here first.
        ranges = {
            "kp": 1000.0, "ki": 1000.0, "command_timeout": 3600.0, "omega_trip": 1e9,
            "noise_std": 1e6,
        }  # fmt: skip
        for name, high in ranges.items():
            if not 0.0 <= numbers[name] <= high:
                raise SpecError(f"{name} must be in [0, {high:g}], got {numbers[name]}")
        if not (isinstance(self.realtime_priority, int) and 0 <= self.realtime_priority <= 99):
            raise SpecError(
                f"realtime_priority must be an integer in [0, 99], got {self.realtime_priority!r}"
            )
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**30):
            raise SpecError(f"seed must be an integer in [0, 2^30), got {self.seed!r}")
        if self.cpu_affinity is not None and self.time_mode == "lockstep":
            # The lockstep launcher starts its own processes and pins none of them; refused
            # rather than ignored. Sim-time results do not depend on scheduling anyway.
            raise SpecError("cpu_affinity applies to wall-clock runs only, not to lockstep")
        self.cpu_affinity_map()
        if not 1.0 <= self.rate_hz <= 20000.0:
            raise SpecError(f"rate_hz must be in [1, 20000] Hz, got {self.rate_hz}")
        if self.integrator not in INTEGRATORS:
            raise SpecError(f"integrator must be one of {', '.join(INTEGRATORS)}")
        # The motor preset's physical ranges (dc_motor_sim.limits), as the nodes apply them.
        try:
            limits = self.limits()
            limits.check_setpoint(self.setpoint)
            limits.check_setpoint(self.initial_setpoint, "initial_setpoint")
            if self.v_max is not None:
                limits.check_v_max(self.v_max)
        except MotorParameterError as exc:
            raise SpecError(str(exc)) from None
        self.feedback.validate("feedback")
        self.feedforward.validate("feedforward")
        if self.time_mode not in ("wall", "lockstep"):
            raise SpecError(f"time_mode must be wall or lockstep, got {self.time_mode!r}")
        for name in ("duration", "lockstep_window", "lockstep_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise SpecError(f"{name} must be a positive number of s, got {value!r}")
        validate_namespace(self.namespace)
        for name in self.lockstep_observers:
            if not (isinstance(name, str) and re.fullmatch(r"/?[A-Za-z][A-Za-z0-9_]*", name)):
                raise SpecError(f"lockstep observer must be a plain node name, got {name!r}")
        if self.params_file is not None:
            try:
                named = file_motor(check_params_file(self.params_file, self.motor))
            except ParamsFileError as exc:
                raise SpecError(str(exc)) from None
            if named is not None and named != self.motor:
                # The controller's ranges come from the run's preset: they must be the motor's.
                raise SpecError(
                    f"params file {self.params_file} sets motor {named!r}, the run's is "
                    f"{self.motor!r}: give --motor {named}"
                )
        self.load_schedule()

    def load_scenario(self) -> LoadScenario | None:
        """The run's load scenario: ``load``, or the params file's ``load_scenario`` section.

        Raises
        ------
        SpecError
            If both give one, if the file also sets the motor's ``load_torque`` (the file comes
            last on the motor's command line, so it would replace the scenario's schedule), or
            if the file cannot be used.
        """
        if self.params_file is None:
            return self.load
        try:
            data = check_params_file(self.params_file, self.motor)
            fields = file_load_scenario(data)
        except ParamsFileError as exc:
            raise SpecError(str(exc)) from None
        if fields is not None and self.load is not None:
            raise SpecError(
                f"params file {self.params_file} has a load_scenario section and the run gives "
                "--load-scenario: give the load scenario once"
            )
        chosen = self.load if fields is None else LoadScenario(**fields)
        if chosen is not None and file_sets_load_torque(data):
            raise SpecError(
                f"params file {self.params_file} sets the motor's load_torque and the run has the "
                f"load scenario {chosen.name!r}: give one of the two"
            )
        return chosen

    def load_schedule(self) -> LoadSchedule:
        """The scenario's load-torque steps, s from the set-point step, N·m (empty: no load).

        Raises
        ------
        SpecError
            As :meth:`load_scenario` and :meth:`LoadScenario.schedule`.
        """
        chosen = self.load_scenario()
        if chosen is None:
            return LoadSchedule(())
        return chosen.schedule(self.motor, self.duration)

    def _common(self) -> list[str]:
        # Last on the command line, so that the file's values win over the launcher's options.
        return ["--params-file", self.params_file] if self.params_file else []

    def limits(self) -> MotorLimits:
        """The physical ranges of the run's motor preset (raises MotorParameterError)."""
        return preset_limits(self.motor)

    def v_max_applied(self) -> float:
        """The voltage limit the motor runs with, V: ``v_max``, or the preset's rated voltage."""
        return self.limits().rated_voltage if self.v_max is None else float(self.v_max)

    @property
    def ns(self) -> str:
        """The absolute namespace of the run's nodes ("" for the root): prefix of its names."""
        return validate_namespace(self.namespace)

    @property
    def lockstep(self) -> bool:
        """Whether the loop runs in lockstep (sim time)."""
        return self.time_mode == "lockstep"

    @property
    def monitor_topics(self) -> tuple[str, str]:
        """The plant's state and command topics, as a live monitor watches them."""
        return ("motor/state", "motor/command")

    @property
    def statuses(self) -> tuple[str, ...]:
        """The diagnostic statuses the loop's nodes publish (the recorder's when recording)."""
        return (*LOOP_STATUSES.values(), *((RECORDER,) if self.record else ()))

    def nodes(
        self, metadata_file: Path | None = None, report_file: Path | None = None
    ) -> list[tuple[str, str, list[str]]]:
        """(name, executable, ros_args) of the processes: recorder (if any), then motor first.

        ``metadata_file`` is the JSON the recorder writes as its ``ncs_testbed.run`` record;
        ``report_file`` the JSON the lockstep time owner writes at the end (lockstep only).
        Under a ``namespace`` every node gets ``-r __ns:=/NS``, so its topics resolve there.
        In lockstep every node runs with ``use_sim_time``, the relays are told their message
        type (nothing is discovered once sim time stands still), and the set-point step is at
        t = 0 (a step at a wall-clock moment would not be reproducible).
        """
        p = _param
        lockstep = ["-p", "use_sim_time:=true", "-p", "time_mode:=lockstep"]
        common = [*(lockstep if self.lockstep else []), *self._common()]
        relay_common = common
        if self.lockstep:
            relay_common = ["-p", "message_type:=sensor_msgs/msg/JointState", *common]
        setpoint = self.setpoint if self.lockstep else self.initial_setpoint
        limits = self.limits()
        motor = [
            "-p", f"motor:={self.motor}",
            "-p", f"rate_hz:={p(float(self.rate_hz))}",
            "-p", f"command_timeout:={p(float(self.command_timeout))}",
            "-p", f"omega_trip:={p(float(self.omega_trip))}",
            "-p", f"v_max:={p(self.v_max_applied())}",
            "-p", f"noise_std:={p(float(self.noise_std))}",
            "-p", f"seed:={self.seed}",
            "-p", f"diagnostics_period:={p(float(self.diagnostics_period))}",
            *self._load_args(),
            *common,
        ]  # fmt: skip
        controller = [
            "-p", f"kp:={p(float(self.kp))}",
            "-p", f"ki:={p(float(self.ki))}",
            "-p", f"integrator:={self.integrator}",
            "-p", f"setpoint:={p(float(setpoint))}",
            "-p", f"setpoint_limit:={p(limits.setpoint)}",
            "-p", f"speed_limit:={p(limits.speed)}",
            "-p", f"diagnostics_period:={p(float(self.diagnostics_period))}",
            *common,
        ]  # fmt: skip
        feedback = [
            "-r", "__node:=feedback", *self.feedback.ros_args(),
            "-p", "input_topic:=motor/state", "-p", "output_topic:=controller/measurement",
            "-p", f"statistics_period:={p(float(self.diagnostics_period))}", *relay_common,
        ]  # fmt: skip
        feedforward = [
            "-r", "__node:=feedforward", *self.feedforward.ros_args(),
            "-p", "input_topic:=controller/command", "-p", "output_topic:=motor/command",
            "-p", f"statistics_period:={p(float(self.diagnostics_period))}", *relay_common,
        ]  # fmt: skip
        recorder = []
        if self.record:
            args = [
                "-p", f"output:={self.record}",
                "-p", f"statistics_period:={p(float(self.diagnostics_period))}",
            ]  # fmt: skip
            if metadata_file is not None:
                args += ["-p", f"metadata_file:={metadata_file}"]
            if self.lockstep:
                args += lockstep
            # First, so that it is subscribing by the time the loop's topics appear.
            recorder = [("recorder", "recorder", args)]
        loop = [
            *recorder,
            ("dc_motor_sim", "dc_motor_sim", motor),
            ("pi_controller", "pi_controller", controller),
            ("feedback", "delay_relay", feedback),
            ("feedforward", "delay_relay", feedforward),
        ]
        return in_namespace_with_owner(self, loop, report_file)

    def _load_args(self) -> list[str]:
        """``-p load_torque:=[...]`` in lockstep, where the motor's t = 0 is the step."""
        steps = self.load_schedule().to_flat() if self.lockstep else []
        if not steps:
            return []
        return ["-p", f"load_torque:=[{', '.join(_param(float(v)) for v in steps)}]"]

    def realtime_prefix(self) -> list[str]:
        """``chrt -f N``, so that each node and all its threads run under SCHED_FIFO.

        Measured on a 2-core host, that takes the median command age at τ_F = 20 ms from about
        21.6 ms to about 21.0 ms and its p99 from about 25 ms to about 22 ms, and halves the
        relays' p99 release error, because the kernel wakes the nodes' threads (executor and
        DDS receive threads) ahead of everything else. It needs root (or CAP_SYS_NICE).
        """
        return realtime_prefix(self.realtime_priority)

    def cpu_affinity_map(self) -> dict[str, tuple[int, ...]]:
        """Node name → the CPUs it is pinned to (nodes not in it are not pinned).

        See :func:`resolve_cpu_affinity` for the forms of ``cpu_affinity`` and the presets.

        Raises
        ------
        SpecError
            If ``cpu_affinity`` names an unknown node or preset, or a CPU this process cannot use.
        """
        names = LOOP_NODE_NAMES if self.record else LOOP_NODE_NAMES[1:]
        return resolve_cpu_affinity(self.cpu_affinity, names)

    def affinity_prefix(self, name: str) -> list[str]:
        """``taskset -c LIST`` for node ``name`` when ``cpu_affinity`` pins it, else []."""
        cpus = self.cpu_affinity_map().get(name)
        return affinity_prefix(cpus) if cpus else []

    def mean_delay(self) -> float:
        """τ_B + τ_F as configured (mean of the delay models), s."""
        return (
            self.feedback.delay_model_object().mean_delay()
            + self.feedforward.delay_model_object().mean_delay()
        )
