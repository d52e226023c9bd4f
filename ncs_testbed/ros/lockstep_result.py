"""What a lockstep run gives back, and how a failed node is described (shared by both launchers)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ncs_testbed.ros.processes import ChildProcess
from ncs_testbed.spec import LoopSpec
from ncs_testbed.structure_spec import StructureSpec

__all__ = ["OWNER", "LockstepRun", "LockstepRunError", "describe_exit"]

OWNER = "lockstep_clock"
"""The time owner's node name."""


class LockstepRunError(RuntimeError):
    """A lockstep run failed; the message names the node and quotes its last output."""


@dataclass
class LockstepRun:
    """The outcome of one lockstep run."""

    spec: LoopSpec | StructureSpec
    out_dir: Path
    domain: int
    mcap: Path | None
    report: dict[str, Any] = field(default_factory=dict)  # the time owner's report
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    wall_time_s: float = 0.0


def describe_exit(child: ChildProcess, code: int | None) -> str:
    """Why ``child`` ended its run with ``code``, with the last lines of its log."""
    tail = child.log_tail()
    what = f"node {child.name} exited with code {code}"
    if "time owner is not responding" in tail:
        # The participants watch the owner; the one that noticed first is not the culprit.
        what = f"the time owner {OWNER} is not responding ({child.name} gave up on it)"
    return f"{what}; its last output ({child.log_path}):\n{tail}"
