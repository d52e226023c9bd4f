"""The delayed loop as OS processes: start them in an isolated domain, and always tear down.

The loop itself is described by :class:`ncs_testbed.spec.LoopSpec` (pure); this module turns
it into child processes with their environment, and joins the same domain with a monitor.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from ncs_testbed.liveness import Silence, liveness_bound, silent_nodes, watch_time
from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.monitor import LoopMonitor
from ncs_testbed.ros.processes import ProcessGroup
from ncs_testbed.ros.session import dds_environ
from ncs_testbed.spec import LoopSpec
from ncs_testbed.structure_spec import StructureSpec

__all__ = ["NotRespondingError", "RunningLoop", "running_loop"]


class NotRespondingError(RuntimeError):
    """A node of a wall-clock run has gone silent (stopped, deadlocked or starved)."""


@dataclass
class RunningLoop:
    """Handles of a started loop."""

    spec: LoopSpec | StructureSpec
    domain: int
    env: dict[str, str]
    group: ProcessGroup
    monitor: LoopMonitor
    out_dir: Path
    watch_since_s: float = field(default_factory=time.time)  # wall s, the nodes' stamp clock

    @property
    def statuses(self) -> tuple[str, ...]:
        """The diagnostic statuses the loop's nodes publish (the recorder's when recording)."""
        return self.spec.statuses

    @property
    def liveness_bound_s(self) -> float:
        """The silence after which a node counts as not responding, wall s."""
        return liveness_bound(self.spec.diagnostics_period)

    def watch_from_now(self) -> None:
        """Start the liveness watch (once the loop is up; start-up has its own timeout)."""
        self.watch_since_s = time.time()

    def not_responding(self) -> list[Silence]:
        """The loop's nodes that have sent no status for longer than the liveness bound."""
        stamps = self.monitor.diagnostics_stamp_s
        bound = self.liveness_bound_s
        idle = time.monotonic() - self.monitor.diagnostics_last_s
        now = watch_time(stamps, idle, bound, time.time())
        return silent_nodes(self.statuses, stamps, now, self.watch_since_s, bound)

    def check_alive(self) -> None:
        """Raise NotRespondingError naming every silent node (the longest silence first)."""
        if self.not_responding():
            # Nodes frozen together last spoke up to one period apart: give the others that
            # period to cross the bound too, so that the error names all of them.
            self.monitor.spin_for(self.spec.diagnostics_period + 0.1)
        if silent := self.not_responding():
            raise NotRespondingError(
                "; ".join(s.describe() for s in silent)
                + f" (no /diagnostics for longer than {self.liveness_bound_s:g} s)"
            )


@contextlib.contextmanager
def running_loop(
    spec: LoopSpec | StructureSpec,
    out_dir: Path,
    *,
    domain: int | None = None,
    prefixes: dict[str, list[str]] | None = None,
    localhost_only: bool = True,
    record: bool = True,
) -> Iterator[RunningLoop]:
    """Start the four node processes in an isolated domain; tear everything down afterwards.

    Parameters
    ----------
    spec : LoopSpec or StructureSpec
        The loop (validated here first): the motor loop or the structure loop.
    out_dir : pathlib.Path
        Run folder: node logs go to ``out_dir/logs``, ROS logs to ``out_dir/ros_log``.
    domain : int, optional
        ROS_DOMAIN_ID to claim (default: any free one).
    prefixes : dict, optional
        Command prefix per node name (for example ``ip netns exec NS``); then come the spec's
        ``taskset -c`` (its ``cpu_affinity``) and ``chrt -f`` (its ``realtime_priority``).
    localhost_only : bool
        Localhost discovery (the default); False for runs across network namespaces.
    record : bool
        Whether the monitor records the state and command topics (see LoopMonitor).
    """
    spec.validate()
    out_dir.mkdir(parents=True, exist_ok=True)
    metadata_file = None
    if spec.record:
        from ncs_testbed.recording.metadata_file import write_metadata  # theory: when recording

        metadata_file = write_metadata(spec, out_dir)
    with claim_domain(domain) as dom:
        env = ros_environment(dom, out_dir / "ros_log", localhost_only=localhost_only)
        with ProcessGroup(out_dir / "logs") as group:
            rt = spec.realtime_prefix()
            for name, exe, args in spec.nodes(metadata_file):
                # taskset first, so that chrt (and the node) start on the pinned CPUs already.
                pin = spec.affinity_prefix(name) if isinstance(spec, LoopSpec) else []
                prefix = [*(prefixes or {}).get(name, []), *pin, *rt]
                group.start(name, exe, args, env, prefix=prefix)
            # The monitor joins the same domain; set the variables for this process's rclpy.
            with dds_environ(env):
                monitor = LoopMonitor(*spec.monitor_topics, record=record, namespace=spec.ns)
            try:
                yield RunningLoop(spec, dom, env, group, monitor, out_dir)
            finally:
                monitor.close()
