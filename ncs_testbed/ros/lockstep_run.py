"""Run the loop once in lockstep: start every process, wait for the time owner, tear down.

Unlike a wall-clock run, the launcher joins no DDS domain itself: the time owner
(``lockstep_clock``) drives the run and ends it at the simulated ``duration``, the recorder writes
every loop message at its exact time, and this module only supervises the processes. That keeps
it cheap to run many lockstep runs side by side (each in its own ``ROS_DOMAIN_ID``), as the onset
search and the gain sweep do.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from pathlib import Path

from ncs_testbed.recording.metadata_file import metadata_path, write_metadata
from ncs_testbed.ros.environment import claim_domain, lockstep_environment, ros_environment
from ncs_testbed.ros.lockstep_loop import active_pool
from ncs_testbed.ros.lockstep_result import OWNER, LockstepRun, LockstepRunError, describe_exit
from ncs_testbed.ros.processes import ChildProcess, ProcessGroup
from ncs_testbed.spec import LoopSpec, SpecError
from ncs_testbed.structure_spec import StructureSpec

__all__ = ["LockstepRun", "LockstepRunError", "run_lockstep"]

_POLL_S = 0.05


def _describe(child: ChildProcess) -> str:
    return describe_exit(child, child.returncode())


def run_lockstep(
    spec: LoopSpec | StructureSpec,
    out_dir: Path,
    *,
    domain: int | None = None,
    stop: threading.Event | None = None,
    wall_limit_s: float | None = None,
    on_started: Callable[[ProcessGroup], None] | None = None,
) -> LockstepRun:
    """Run ``spec`` (time_mode lockstep) to its end and return where everything went.

    Parameters
    ----------
    spec : LoopSpec or StructureSpec
        The loop; ``spec.time_mode`` must be ``"lockstep"``. Recorded when ``spec.record`` is set.
    out_dir : pathlib.Path
        Run folder (logs, ROS logs, the owner's report, the run metadata).
    domain : int, optional
        ROS_DOMAIN_ID to claim (default: any free one).
    stop : threading.Event, optional
        Set it to end the run early (raises LockstepRunError, "interrupted").
    wall_limit_s : float, optional
        Last-resort bound on the wall time (default: generous, from the duration); the time
        owner's own timeouts normally end a stuck run long before.
    on_started : callable, optional
        Called with the process group once every process is started (fault injection in tests).

    Within :func:`ncs_testbed.ros.lockstep_loop.reusing_loops` or after
    :func:`~ncs_testbed.ros.lockstep_loop.keep_loops` (and without ``on_started``), the run
    reuses the processes of an idle loop of the same shape (and of ``domain``, if given).

    Raises
    ------
    SpecError
        For an invalid spec (before anything starts).
    LockstepRunError
        If a node exits, the time owner aborts (naming the silent node), or the run is stopped.
    """
    pool = active_pool()
    if pool is not None and on_started is None:
        return pool.run(spec, out_dir, domain=domain, stop=stop, wall_limit_s=wall_limit_s)
    spec.validate()
    if not spec.lockstep:
        raise SpecError("run_lockstep needs time_mode = 'lockstep'")
    out_dir.mkdir(parents=True, exist_ok=True)
    metadata_file = metadata_path(out_dir) if spec.record else None
    if metadata_file is not None:
        metadata_file.unlink(missing_ok=True)  # the recorder waits for this run's own
    report_file = out_dir / "lockstep_report.json"
    report_file.unlink(missing_ok=True)
    limit = wall_limit_s if wall_limit_s is not None else 120.0 + 30.0 * spec.duration
    t0 = time.monotonic()
    with claim_domain(domain) as dom:
        env = lockstep_environment(ros_environment(dom, out_dir / "ros_log"))
        with ProcessGroup(out_dir / "logs") as group:
            rt = spec.realtime_prefix()
            for name, exe, args in spec.nodes(metadata_file, report_file):
                group.start(name, exe, args, env, prefix=rt)
            owner = next(c for c in group.children if c.name == OWNER)
            if on_started is not None:
                on_started(group)
            if metadata_file is not None:
                # While the nodes start (the recorder waits for it): the margins' imports and
                # the nodes' start-up then share the cores instead of taking turns.
                write_metadata(spec, out_dir)
            error = None
            while error is None:
                if owner.returncode() is not None:
                    if owner.returncode() != 0:
                        error = _describe(owner)
                    break
                failed = group.failed()
                if failed is owner:
                    continue  # it ended between the two checks: the check above decides
                if failed is not None:
                    error = _describe(failed)
                elif stop is not None and stop.is_set():
                    error = "interrupted"
                elif time.monotonic() - t0 > limit:
                    error = f"the run took longer than {limit:g} s of wall time; logs in {out_dir}"
                else:
                    time.sleep(_POLL_S)
            codes = group.shutdown()
    if error is not None:
        raise LockstepRunError(error)
    report = json.loads(report_file.read_text()) if report_file.is_file() else {}
    return LockstepRun(
        spec,
        out_dir,
        dom,
        Path(spec.record) if spec.record else None,
        report,
        codes,
        time.monotonic() - t0,
    )
