"""An isolated DDS environment per run: its own domain, localhost discovery, its own log folder.

Distinct ``ROS_DOMAIN_ID`` values do not cross-talk (measured, see ``shared/DESIGN.md``), so
each run takes a domain that no other run of this package on the machine holds. The claim is
an exclusive ``flock`` on a file per domain, released automatically when the holder exits,
even by SIGKILL, so a crashed run never leaks its domain.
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

__all__ = ["DOMAIN_RANGE", "DomainError", "claim_domain", "ros_environment"]

# ROS_DOMAIN_ID 0..232 are valid with Fast DDS's default port mapping; 0 is the default domain
# that other ROS software on the machine uses, so it is never taken.
DOMAIN_RANGE = range(1, 233)
_LOCK_DIR = Path(tempfile.gettempdir()) / "ncs_testbed-domains"


class DomainError(RuntimeError):
    """No ROS domain could be claimed."""


@contextlib.contextmanager
def claim_domain(preferred: int | None = None) -> Iterator[int]:
    """Hold an unused ROS_DOMAIN_ID for the duration of the ``with`` block.

    Parameters
    ----------
    preferred : int, optional
        A specific domain to claim; by default the domains are tried in random order so that
        parallel runs rarely contend for the same lock.

    Yields
    ------
    int
        The domain id.
    """
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = [preferred] if preferred is not None else random.sample(DOMAIN_RANGE, 232)
    for domain in candidates:
        if domain not in DOMAIN_RANGE:
            raise DomainError(f"ROS_DOMAIN_ID must be in 1..232, got {domain}")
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
    raise DomainError("every ROS_DOMAIN_ID in 1..232 is held by another run")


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
        ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST when true, SUBNET otherwise.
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
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST" if localhost_only else "SUBNET"
    # UDP only: shared-memory transport segments would survive a kill -9 in /dev/shm.
    env.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env
