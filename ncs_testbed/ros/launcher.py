"""The delayed loop as OS processes: start them in an isolated domain, and always tear down.

The loop itself is described by :class:`ncs_testbed.spec.LoopSpec` (pure); this module turns
it into child processes with their environment, and joins the same domain with a monitor.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.monitor import LoopMonitor
from ncs_testbed.ros.processes import ProcessGroup
from ncs_testbed.ros.session import dds_environ
from ncs_testbed.spec import LoopSpec

__all__ = ["RunningLoop", "running_loop"]


@dataclass
class RunningLoop:
    """Handles of a started loop."""

    spec: LoopSpec
    domain: int
    env: dict[str, str]
    group: ProcessGroup
    monitor: LoopMonitor
    out_dir: Path


@contextlib.contextmanager
def running_loop(
    spec: LoopSpec,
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
    spec : LoopSpec
        The loop (validated here first).
    out_dir : pathlib.Path
        Run folder: node logs go to ``out_dir/logs``, ROS logs to ``out_dir/ros_log``.
    domain : int, optional
        ROS_DOMAIN_ID to claim (default: any free one).
    prefixes : dict, optional
        Command prefix per node name (for example ``ip netns exec NS``).
    localhost_only : bool
        Localhost discovery (the default); False for runs across network namespaces.
    record : bool
        Whether the monitor records the state and command topics (see LoopMonitor).
    """
    spec.validate()
    out_dir.mkdir(parents=True, exist_ok=True)
    metadata_file = None
    if spec.record:
        from ncs_testbed.recording.metadata import run_metadata  # the theory, only when recording

        metadata_file = out_dir / "run_metadata.json"
        metadata_file.write_text(json.dumps(run_metadata(spec), indent=2, allow_nan=False))
    with claim_domain(domain) as dom:
        env = ros_environment(dom, out_dir / "ros_log", localhost_only=localhost_only)
        with ProcessGroup(out_dir / "logs") as group:
            rt = spec.realtime_prefix()
            for name, exe, args in spec.nodes(metadata_file):
                group.start(name, exe, args, env, prefix=[*(prefixes or {}).get(name, []), *rt])
            # The monitor joins the same domain; set the variables for this process's rclpy.
            with dds_environ(env):
                monitor = LoopMonitor(record=record, namespace=spec.ns)
            try:
                yield RunningLoop(spec, dom, env, group, monitor, out_dir)
            finally:
                monitor.close()
