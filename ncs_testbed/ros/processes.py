"""Child processes of a run, started as ``ros2 run`` would, and always torn down.

Each node is an OS process started from the executable that ``ros2 run ncs_testbed <exe>``
would find (``<prefix>/lib/ncs_testbed/<exe>`` on ``AMENT_PREFIX_PATH``), with standard
``--ros-args``. Children die with the launcher even if it is killed with SIGKILL, and teardown
escalates SIGINT → SIGTERM → SIGKILL with deadlines.

How a child learns that the launcher is gone depends on how long it lives. A child of one run
gets ``PR_SET_PDEATHSIG`` (SIGTERM). That signal is sent when the *thread* that started the
child ends, not the process, which is right for a run supervised by the thread that started
it, but wrong for a serving node (``commands=True``) that outlives the thread: a loop started
by one onset's worker thread would be stopped when that search ended, in the middle of a
sweep. A serving node reads its commands from a pipe instead, and the end of that pipe, which
the kernel closes when the launcher process exits in any way, ends the node
(:mod:`ncs_nodekit.serve`).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["ChildProcess", "ProcessGroup", "find_executable"]

_PR_SET_PDEATHSIG = 1
_PACKAGE = "ncs_testbed"


def find_executable(name: str) -> Path:
    """The path ``ros2 run ncs_testbed <name>`` would run: ``<prefix>/lib/ncs_testbed/<name>``.

    The prefixes are those of ``AMENT_PREFIX_PATH`` (this environment's ``sys.prefix`` when it
    is unset). The nodes are installed there and nowhere else.

    Raises
    ------
    FileNotFoundError
        If no prefix has it (the package is not installed: run scripts/bootstrap.sh).
    """
    prefixes = os.environ.get("AMENT_PREFIX_PATH", sys.prefix).split(os.pathsep)
    for prefix in prefixes:
        candidate = Path(prefix) / "lib" / _PACKAGE / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise FileNotFoundError(
        f"executable {name!r} of package {_PACKAGE} not found under lib/{_PACKAGE} of "
        f"{prefixes}: install the package (scripts/bootstrap.sh)"
    )


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the parent dies (Linux prctl)."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:  # not Linux: teardown still covers every normal exit
        pass


@dataclass
class ChildProcess:
    """One started node process."""

    name: str
    argv: list[str]
    log_path: Path
    popen: subprocess.Popen = field(repr=False)

    def returncode(self) -> int | None:
        """Exit code, or None while running."""
        return self.popen.poll()

    def send(self, command: dict) -> bool:
        """Write one JSON line to its standard input (started with ``commands=True``).

        Returns False if it can no longer be written to (the process has gone).
        """
        if self.popen.stdin is None:
            raise ValueError(f"{self.name} was not started to take commands")
        try:
            self.popen.stdin.write((json.dumps(command) + "\n").encode())
            self.popen.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            return False
        return True

    def close_commands(self) -> None:
        """Close its standard input: a serving node ends when it reads the end of input."""
        if self.popen.stdin is not None:
            with contextlib.suppress(OSError):
                self.popen.stdin.close()

    def dump_stacks(self) -> None:
        """Ask a serving node to write its threads' stacks to its log (SIGUSR1)."""
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.popen.pid, signal.SIGUSR1)

    def log_tail(self, lines: int = 20) -> str:
        """The last lines of its combined stdout/stderr log."""
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])


class ProcessGroup:
    """Start node processes and guarantee they are all gone afterwards (a context manager)."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.children: list[ChildProcess] = []

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

    def start(
        self,
        name: str,
        executable: str,
        ros_args: list[str],
        env: dict[str, str],
        *,
        prefix: list[str] | None = None,
        commands: bool = False,
    ) -> ChildProcess:
        """Start ``executable --ros-args <ros_args>``; output goes to ``<log_dir>/<name>.log``.

        ``prefix`` is prepended to the command line (for example ``ip netns exec NS``). With
        ``commands``, its standard input is a pipe for :meth:`ChildProcess.send` (a serving
        node, :mod:`ncs_nodekit.serve`); otherwise it reads nothing.
        """
        path = find_executable(executable)
        argv = [*(prefix or []), str(path), "--ros-args", *ros_args]
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{name}.log"
        env = dict(env)
        env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
        with open(log_path, "wb") as log:
            popen = subprocess.Popen(
                argv,
                stdin=subprocess.PIPE if commands else subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                # Safe: runs before rclpy starts threads. None for a serving node (see above).
                preexec_fn=None if commands else _die_with_parent,
                start_new_session=True,
            )
        child = ChildProcess(name, argv, log_path, popen)
        self.children.append(child)
        return child

    def failed(self) -> ChildProcess | None:
        """The first child that has exited, if any (a node should run until told to stop)."""
        return next((c for c in self.children if c.returncode() is not None), None)

    def kill(self, name: str) -> None:
        """SIGKILL one child (fault injection in tests)."""
        for c in self.children:
            if c.name == name and c.returncode() is None:
                c.popen.kill()
                c.popen.wait(timeout=10)

    def shutdown(self, grace_s: float = 5.0) -> dict[str, int]:
        """Stop every child: SIGINT, then SIGTERM, then SIGKILL; returns the exit codes."""
        for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 5.0)):
            alive = [c for c in self.children if c.returncode() is None]
            if not alive:
                break
            for c in alive:
                # The whole session: a node may have started helpers of its own.
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(c.popen.pid, sig)
                    # A stopped (frozen) node handles its signal only once it runs again.
                    os.killpg(c.popen.pid, signal.SIGCONT)
            deadline = time.monotonic() + wait_s
            for c in alive:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    c.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
        for c in self.children:
            c.close_commands()
        return {c.name: c.popen.returncode for c in self.children}
