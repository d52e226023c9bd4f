"""An isolated DDS environment per run: its own domain, localhost discovery, its own log folder.

Distinct ``ROS_DOMAIN_ID`` values do not cross-talk (measured), so
each run takes a domain that no other run of this package on the machine holds. The claim is
an exclusive ``flock`` on a file per domain, released automatically when the holder exits,
even by SIGKILL, so a crashed run never leaks its domain.

No shared memory. A Fast DDS participant with its shared-memory transport maps segments in
``/dev/shm`` (``fastrtps_*``, ``sem.fastrtps_*``) that a SIGKILL leaves behind. Under
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, rmw_fastrtps (Jazzy) installs that transport itself,
overriding ``FASTDDS_BUILTIN_TRANSPORTS`` and any XML profile; so a local run selects the
``SYSTEM_DEFAULT`` range, which leaves discovery and transports to the Fast DDS profile shipped
here (:data:`FASTDDS_PROFILE`: UDP on 127.0.0.1 only, unicast discovery to 127.0.0.1, no data
sharing). A subnet run keeps ``SUBNET`` with the builtin UDPv4 transport only.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import sys
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

__all__ = [
    "DOMAIN_RANGE",
    "FASTDDS_PROFILE",
    "DomainError",
    "claim_domain",
    "lockstep_environment",
    "ros_environment",
]

# The ROS docs call only 0..101 safe on Linux: above 101 a participant's ports reach into the
# ephemeral range (32768..60999), where any outgoing connection can take them. 0 is the default
# domain that other ROS software on the machine uses, so it is never taken.
#
# ros-jazzy-domain-coordinator (what launch_testing uses) is not used here: it claims 1..100 by
# binding TCP port 32768 + id, which sits in that same ephemeral range (any client socket can
# hold it and make the domain look taken); a port is per network namespace, so runs started in
# different namespaces would share a domain; it tries the ids in the same order 1, 2, ... in
# every process, so parallel runs contend; and an OSError raised inside its ``with`` block is
# swallowed by its retry loop and surfaces as "generator didn't stop after throw()".
# A flock is per file, machine-wide, and also released by the kernel on SIGKILL.
DOMAIN_RANGE = range(1, 102)
# One lock file per domain in one fixed folder: at most len(DOMAIN_RANGE) files ever exist, and
# they are reused, never removed (removing one could split a lock between two holders).
_LOCK_DIR = Path(tempfile.gettempdir()) / "ncs_testbed-domains"
_RANGE_TEXT = f"{DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1}"

FASTDDS_PROFILE = Path(__file__).with_name("fastdds_localhost.xml")
"""The Fast DDS XML profile of a local run (package data, installed with this module)."""
# Profile files a run never inherits: Fast DDS 2.14 (Jazzy) reads the first, Fast DDS 3 the
# second. Fast DDS also loads DEFAULT_FASTRTPS_PROFILES.xml from the working directory unless
# SKIP_DEFAULT_XML_FILE=1, which a local run sets.
_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


class DomainError(RuntimeError):
    """No ROS domain could be claimed."""


@contextlib.contextmanager
def claim_domain(preferred: int | None = None) -> Iterator[int]:
    """Hold an unused ROS_DOMAIN_ID for the duration of the ``with`` block.

    Parameters
    ----------
    preferred : int, optional
        A specific domain to claim, in :data:`DOMAIN_RANGE`; by default the domains are tried
        in random order so that parallel runs rarely contend for the same lock.

    Yields
    ------
    int
        The domain id.

    Raises
    ------
    DomainError
        ``preferred`` is outside :data:`DOMAIN_RANGE` or held, or every domain is held.
    """
    valid = isinstance(preferred, int) and not isinstance(preferred, bool)
    if preferred is not None and not (valid and preferred in DOMAIN_RANGE):
        # Checked before any file is made: only the domains of the range ever get a lock file.
        raise DomainError(f"ROS_DOMAIN_ID must be an int in {_RANGE_TEXT}, got {preferred!r}")
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    if preferred is not None:
        candidates = [preferred]
    else:
        candidates = random.sample(DOMAIN_RANGE, len(DOMAIN_RANGE))
    for domain in candidates:
        fd = os.open(_LOCK_DIR / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        try:
            yield domain
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
        return
    if preferred is not None:
        raise DomainError(f"ROS_DOMAIN_ID {preferred} is held by another run")
    raise DomainError(f"every ROS_DOMAIN_ID in {_RANGE_TEXT} is held by another run")


def ros_environment(
    domain: int,
    log_dir: Path,
    *,
    localhost_only: bool = True,
    base: Mapping[str, str] | None = None,
) -> dict[str, str]:
    """Environment variables for a child process of an isolated run.

    Parameters
    ----------
    domain : int
        ROS_DOMAIN_ID.
    log_dir : pathlib.Path
        ROS_LOG_DIR (created).
    localhost_only : bool
        Discovery and traffic on 127.0.0.1 only, through :data:`FASTDDS_PROFILE` (true), or
        ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (false). Shared memory is off either way.
    base : mapping, optional
        Environment to start from (default: this process's).

    Returns
    -------
    dict
    """
    env = dict(os.environ if base is None else base)
    log_dir.mkdir(parents=True, exist_ok=True)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_LOG_DIR"] = str(log_dir)
    # ROS_LOCALHOST_ONLY=1 (deprecated) would force LOCALHOST, and with it shared memory.
    env.pop("ROS_LOCALHOST_ONLY", None)
    for name in _PROFILE_VARIABLES:
        env.pop(name, None)
    if localhost_only:
        # Localhost as the profile defines it (see the module docstring): not rmw's LOCALHOST.
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)
        env["SKIP_DEFAULT_XML_FILE"] = "1"
    else:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    # UDP only, also where no profile applies: shared-memory segments outlive a SIGKILL.
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


def lockstep_environment(env: dict[str, str]) -> dict[str, str]:
    """``env`` (from :func:`ros_environment`) for the nodes of a lockstep run.

    Writers publish asynchronously: ``publish`` queues the sample and Fast DDS's own thread
    sends it, so that a node's burst of a lockstep window leaves in fewer, fuller datagrams and
    the node goes on computing meanwhile. Measured with ``benchmarks/bench_lockstep.py`` and
    ``benchmarks/bench_structure.py`` on 2 cores: the motor loop at 1 kHz 1.09× → 1.42× real
    time, the three-channel structure loop 0.35× → 0.43×. The order of one writer's samples and
    their reliability are unchanged, and lockstep results do not depend on timing; a wall-clock
    run keeps synchronous publication, whose latency is lower and steadier.
    """
    out = dict(env)
    out["RMW_FASTRTPS_PUBLICATION_MODE"] = "ASYNCHRONOUS"
    return out
