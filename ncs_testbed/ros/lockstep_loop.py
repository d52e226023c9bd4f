"""A lockstep loop whose node processes are started once and run many times.

An onset search or a sweep runs the same loop again and again with other parameters. Here the
node processes are started once, in serve mode (:mod:`ncs_nodekit.serve`), and each run hands
every process its next run's command line: every node is constructed afresh from exactly the
arguments a fresh process would get, the time owner starts at t = 0, and the run has its own
MCAP file, metadata and owner report, as with :func:`ncs_testbed.ros.lockstep_run.run_lockstep`.
Only the processes, their imports and their DDS participants are kept, which is where a run's
start-up time went.

Between runs, a run is over only when every process has destroyed its node and said so: no
endpoint of run k exists when the first of run k + 1 is created, so no message of one run can
reach another.

A process that dies during a run (or between runs) is detected by its exit; the loop's
processes are then started again and the run is repeated once, and the event is kept in
:attr:`LockstepLoop.events` (an onset puts it in its report). Any other failure ends the
loop's processes too (their state is unknown), and raises as a fresh run would.

:func:`reusing_loops` makes every :func:`~ncs_testbed.ros.lockstep_run.run_lockstep` in the
process, from any thread, take an idle loop of the same shape (the same processes) from a pool,
or start one.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ncs_nodekit.serve import SERVE_ENV
from ncs_testbed.ros.environment import (
    DomainError,
    claim_domain,
    lockstep_environment,
    ros_environment,
)
from ncs_testbed.ros.lockstep_result import OWNER, LockstepRun, LockstepRunError, describe_exit
from ncs_testbed.ros.processes import ChildProcess, ProcessGroup
from ncs_testbed.spec import LoopSpec, SpecError
from ncs_testbed.structure_spec import StructureSpec

__all__ = ["LockstepLoop", "LoopPool", "active_pool", "keep_loops", "reusing_loops"]

_POLL_S = 0.02
RECORDER = "recorder"
# Wall s for every node to end its run once told (the recorder closes its file): 0.1 s is
# usual. A node past it is stuck and is replaced (after the run, or with the run repeated).
_END_GRACE_S = 8.0


class _NodeDiedError(RuntimeError):
    """A process of the loop has exited (killed, crashed), or is stuck in a run that ended."""


@dataclass
class _Run:
    """One run being supervised."""

    number: int
    done: dict[str, Path]
    codes: dict[str, int | None] = field(default_factory=dict)

    def poll(self) -> None:
        for name, path in self.done.items():
            if self.codes.get(name) is None and path.is_file():
                self.codes[name] = int(json.loads(path.read_text())["code"])


def _shape(spec: LoopSpec | StructureSpec, nodes: list[tuple[str, str, list[str]]]) -> tuple:
    return (tuple((name, exe) for name, exe, _ in nodes), tuple(spec.realtime_prefix()))


class LockstepLoop:
    """The node processes of one loop, kept up between lockstep runs.

    Parameters
    ----------
    log_dir : pathlib.Path
        Where each start of the processes keeps its node logs and ROS logs
        (``start<N>/logs``, ``start<N>/ros_log``): a process outlives the runs it serves.
    preferred_domain : int, optional
        The ROS_DOMAIN_ID to claim for the processes (a sweep worker's own); when another run
        holds it, or by default, any free one.
    """

    def __init__(self, log_dir: Path, preferred_domain: int | None = None) -> None:
        self.log_dir = log_dir
        self.preferred_domain = preferred_domain
        self.events: list[str] = []
        self.starts = 0
        self.runs = 0
        self._shape: tuple | None = None
        self._group: ProcessGroup | None = None
        self._domain: contextlib.ExitStack | None = None
        self.domain: int | None = None
        self._stuck: str | None = None

    @property
    def shape(self) -> tuple | None:
        """What the running processes are ((name, executable) pairs, prefix); None if none."""
        return self._shape if self._group is not None else None

    def close(self) -> None:
        """End the processes (end of input, then signals) and free the domain."""
        if self._group is not None:
            for c in self._group.children:
                c.close_commands()
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline and any(
                c.returncode() is None for c in self._group.children
            ):
                time.sleep(_POLL_S)
            self._group.shutdown()
            self._group = None
        if self._domain is not None:
            self._domain.close()
            self._domain = None
            self.domain = None

    def _start(self, spec: LoopSpec | StructureSpec, nodes: list) -> ProcessGroup:
        self.close()
        self.starts += 1
        base = self.log_dir / f"start{self.starts}"
        self._domain = contextlib.ExitStack()
        try:
            self.domain = self._domain.enter_context(claim_domain(self.preferred_domain))
        except DomainError:
            if self.preferred_domain is None:
                raise
            self.domain = self._domain.enter_context(claim_domain(None))
        env = lockstep_environment(ros_environment(self.domain, base / "ros_log"))
        env[SERVE_ENV] = "1"
        group = ProcessGroup(base / "logs")
        rt = spec.realtime_prefix()
        try:
            for name, exe, _ in nodes:
                group.start(name, exe, ["-r", f"__node:={name}"], env, prefix=rt, commands=True)
        except BaseException:
            group.shutdown()
            raise
        self._group = group
        self._shape = _shape(spec, nodes)
        return group

    def run(
        self,
        spec: LoopSpec | StructureSpec,
        out_dir: Path,
        *,
        stop: threading.Event | None = None,
        wall_limit_s: float | None = None,
    ) -> LockstepRun:
        """Run ``spec`` once (as :func:`~ncs_testbed.ros.lockstep_run.run_lockstep` does).

        Raises
        ------
        SpecError
            For an invalid spec (before anything starts).
        LockstepRunError
            If the run fails, or a process dies again in the repeated run.
        """
        spec.validate()
        if not spec.lockstep:
            raise SpecError("a lockstep loop runs only time_mode = 'lockstep'")
        out_dir.mkdir(parents=True, exist_ok=True)
        metadata_file = None
        if spec.record:
            from ncs_testbed.recording.metadata_file import write_metadata

            metadata_file = write_metadata(spec, out_dir)
        report_file = out_dir / "lockstep_report.json"
        nodes = spec.nodes(metadata_file, report_file)
        limit = wall_limit_s if wall_limit_s is not None else 120.0 + 30.0 * spec.duration
        t0 = time.monotonic()
        for attempt in (1, 2):
            report_file.unlink(missing_ok=True)
            if spec.record:
                Path(spec.record).unlink(missing_ok=True)
            group = self._group
            if group is None or self._shape != _shape(spec, nodes) or group.failed():
                if group is not None and (dead := group.failed()) is not None:
                    self.events.append(
                        f"node {dead.name} had exited (code {dead.returncode()}) before the run "
                        f"in {out_dir}: the loop was started again"
                    )
                group = self._start(spec, nodes)
            try:
                codes = self._supervise(group, nodes, out_dir, stop, t0 + limit)
                domain = self.domain
                if self._stuck is not None:
                    # The run is complete; its stuck process is replaced before the next one.
                    self.events.append(self._stuck)
                    self._stuck = None
                    self.close()
                break
            except _NodeDiedError as exc:
                self.close()
                if attempt == 2:
                    raise LockstepRunError(f"{exc} (in the repeated run too)") from None
                self.events.append(f"{exc}: the loop was started again and the run repeated")
            except BaseException:
                self.close()
                raise
        self.runs += 1
        report = json.loads(report_file.read_text()) if report_file.is_file() else {}
        mcap = Path(spec.record) if spec.record else None
        assert domain is not None
        return LockstepRun(spec, out_dir, domain, mcap, report, codes, time.monotonic() - t0)

    def _supervise(
        self,
        group: ProcessGroup,
        nodes: list[tuple[str, str, list[str]]],
        out_dir: Path,
        stop: threading.Event | None,
        deadline: float,
    ) -> dict[str, int | None]:
        number = self.runs + 1
        serve_dir = out_dir / "serve"
        serve_dir.mkdir(parents=True, exist_ok=True)
        run = _Run(number, {name: serve_dir / f"{name}.json" for name, _, _ in nodes})
        for path in run.done.values():
            path.unlink(missing_ok=True)
        children = {c.name: c for c in group.children}
        for name, _, args in nodes:
            command = {"run": number, "args": ["--ros-args", *args], "done": str(run.done[name])}
            if not children[name].send(command):
                raise _NodeDiedError(self._died(children[name], number))
        error = None
        while error is None:
            run.poll()
            if (dead := group.failed()) is not None:
                raise _NodeDiedError(self._died(dead, number))
            failed = [n for n, c in run.codes.items() if c not in (None, 0)]
            if failed:
                error = describe_exit(children[failed[0]], run.codes[failed[0]])
            elif run.codes.get(OWNER) == 0:
                break
            elif stop is not None and stop.is_set():
                error = "interrupted"
            elif time.monotonic() > deadline:
                error = f"the run took longer than its wall limit; logs in {self.log_dir}"
            else:
                time.sleep(_POLL_S)
        for name in run.done:
            children[name].send({"end": number})
        end_by = time.monotonic() + _END_GRACE_S
        while any(run.codes.get(n) is None for n in run.done) and time.monotonic() < end_by:
            if (dead := group.failed()) is not None:
                raise _NodeDiedError(self._died(dead, number))
            time.sleep(_POLL_S)
            run.poll()
        late = [n for n in run.done if run.codes.get(n) is None]
        for name in late:
            children[name].dump_stacks()
        if late and error is None and not {OWNER, RECORDER} & set(late):
            # The time owner ended the run and the recorder closed its file: the run is whole,
            # and only the stuck process has to go (in LockstepLoop.run, after this returns).
            time.sleep(0.5)
            self._stuck = (
                f"node {', '.join(late)} did not end run {number} within {_END_GRACE_S:g} s "
                f"(its threads' stacks are in its log under {self.log_dir}): the run was "
                "complete, and the loop was started again after it"
            )
            return dict(run.codes)
        if late and error is None:
            # A node stuck in a run that otherwise ended is replaced as a dead one is.
            time.sleep(0.5)
            raise _NodeDiedError(
                f"node {', '.join(late)} did not end run {number} within {_END_GRACE_S:g} s "
                f"(its threads' stacks are in its log under {self.log_dir})"
            )
        if error is None and (failed := [n for n, c in run.codes.items() if c != 0]):
            error = describe_exit(children[failed[0]], run.codes[failed[0]])
        if error is not None:
            # A node that died meanwhile explains the failure better than its consequences.
            time.sleep(0.2)
            if (dead := group.failed()) is not None:
                raise _NodeDiedError(self._died(dead, number))
            raise LockstepRunError(error)
        return dict(run.codes)

    @staticmethod
    def _died(child: ChildProcess, number: int) -> str:
        return f"node {child.name} died during run {number} (exit code {child.returncode()})"


class LoopPool:
    """Idle :class:`LockstepLoop` s, handed out by shape to the runs of any thread.

    Parameters
    ----------
    log_dir : pathlib.Path
        The loops' logs (``loop<N>/...``).
    """

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self._lock = threading.Lock()
        self._idle: list[LockstepLoop] = []
        self._all: list[LockstepLoop] = []

    @property
    def events(self) -> list[str]:
        """What happened to the loops' processes (a node that died and the repeated run)."""
        return [e for loop in self._all for e in loop.events]

    @property
    def starts(self) -> int:
        """How many times processes were started, over all loops."""
        return sum(loop.starts for loop in self._all)

    def run(
        self,
        spec: LoopSpec | StructureSpec,
        out_dir: Path,
        *,
        domain: int | None = None,
        **kwargs: Any,
    ) -> LockstepRun:
        """Run ``spec`` on an idle loop of its shape (or a new one); see LockstepLoop.run.

        With ``domain``, only a loop that prefers that domain is taken (or made).
        """
        nodes = spec.nodes(None, None)
        shape = _shape(spec, nodes)
        with self._lock:
            idle = [lp for lp in self._idle if domain is None or lp.preferred_domain == domain]
            loop = next((lp for lp in idle if lp.shape == shape), None)
            if loop is None and idle:
                loop = next((lp for lp in idle if lp.shape is None), idle[0])
            if loop is not None:
                self._idle.remove(loop)
            else:
                loop = LockstepLoop(self.log_dir / f"loop{len(self._all) + 1}", domain)
                self._all.append(loop)
        try:
            return loop.run(spec, out_dir, **kwargs)
        finally:
            with self._lock:
                self._idle.append(loop)

    def close(self) -> None:
        """End every loop's processes."""
        with self._lock:
            for loop in self._all:
                loop.close()
            self._idle = list(self._all)


_ACTIVE: LoopPool | None = None
_ACTIVE_LOCK = threading.Lock()


def active_pool() -> LoopPool | None:
    """The pool that :func:`reusing_loops` has made active in this process, if any."""
    return _ACTIVE


@contextlib.contextmanager
def reusing_loops(log_dir: Path) -> Iterator[LoopPool]:
    """Within the block, every lockstep run of this process reuses its loop's processes.

    Nested blocks share the outermost pool; its loops end when the outermost block ends.
    """
    global _ACTIVE
    with _ACTIVE_LOCK:
        outer = _ACTIVE is None
        if outer:
            _ACTIVE = LoopPool(log_dir)
        pool = _ACTIVE
    assert pool is not None
    try:
        yield pool
    finally:
        if outer:
            with _ACTIVE_LOCK:
                _ACTIVE = None
            pool.close()


def keep_loops(log_dir: Path) -> LoopPool:
    """Make a pool active for the rest of this process (a sweep worker); returns it.

    Its loops end when the process exits (or when :meth:`LoopPool.close` is called); a pool
    already active is returned as it is.
    """
    global _ACTIVE
    with _ACTIVE_LOCK:
        if _ACTIVE is None:
            _ACTIVE = LoopPool(log_dir)
            atexit.register(_ACTIVE.close)
        return _ACTIVE
