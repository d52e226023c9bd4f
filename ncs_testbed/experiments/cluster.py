"""A sweep's points on a ``dask.distributed`` cluster: one task per point, results streamed back.

:func:`dask_results` submits one task per grid point to the scheduler at an address and yields
each point's row as it finishes, to :func:`ncs_testbed.experiments.sweep.run_sweep`, which
writes the table, the point files and the progress bar exactly as for the local pool. A worker
runs a point with :func:`run_on_worker`, which calls the sweep's single per-point entry point
:func:`ncs_testbed.experiments.point.run_point`. In lockstep each worker thread keeps one loop
of node processes, in its domain, for every point it runs (:func:`~ncs_testbed.ros.
lockstep_loop.keep_loops`; their logs in ``ncs_testbed-worker-<pid>`` under the temporary
folder), ended when the worker exits.

ROS domains: each worker process reserves, on its first point, one ROS_DOMAIN_ID per thread
(:func:`worker_domains`), with a lock file per domain in a folder of its own, held for the
process's life (released by the kernel even on SIGKILL). Two workers on one host therefore
never hold the same domain, and a point's runs all run in one of its worker's domains (each run
also claims it through :func:`ncs_testbed.ros.environment.claim_domain`, which keeps out any
other run on the host; should another run hold it, the run takes any free domain). DDS stays on
each worker's host: the runs use the localhost Fast DDS profile, so a domain reused on two
hosts never meets.

A worker that dies mid-point (killed, out of memory, its host lost) is the scheduler's to
handle: the point is rescheduled on another worker (up to ``distributed.scheduler.
allowed-failures`` times, 3 by default, after which it is recorded with the error), and the
retry starts its point folder afresh. The client takes each point's result once, so a sweep
loses and duplicates nothing.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import queue
import random
import tempfile
import threading
import uuid
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from ncs_testbed.experiments.grid import GridPoint
from ncs_testbed.experiments.point import run_point
from ncs_testbed.experiments.runner import RunSettings
from ncs_testbed.ros.environment import DOMAIN_RANGE, DomainError

__all__ = ["dask_results", "run_on_worker", "worker_domains"]

# Reservations, not the runs' own locks (ncs_testbed-domains): a worker holds these for its
# life, and each of its runs still claims its domain there for the length of the run.
_RESERVATIONS = Path(tempfile.gettempdir()) / "ncs_testbed-worker-domains"
_CONNECT_TIMEOUT_S = 30.0

_lock = threading.Lock()
_free: queue.Queue[int] | None = None
_held: list[tuple[int, int]] = []  # (domain, fd): kept open for the process's life


def _reserve(count: int) -> list[int]:
    """Reserve ``count`` domains for this process (lock files held until it exits)."""
    _RESERVATIONS.mkdir(parents=True, exist_ok=True)
    got = []
    for domain in random.sample(DOMAIN_RANGE, len(DOMAIN_RANGE)):
        fd = os.open(_RESERVATIONS / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _held.append((domain, fd))
        got.append(domain)
        if len(got) == count:
            return sorted(got)
    raise DomainError(f"only {len(got)} of {count} ROS domains are free to reserve on this host")


def worker_domains() -> list[int]:
    """The ROS domains this worker process has reserved (reserving them on the first call).

    One per thread of the Dask worker (1 outside a worker).
    """
    global _free
    with _lock:
        if _free is None:
            threads = 1
            with contextlib.suppress(ValueError, ImportError):
                from distributed import get_worker

                threads = max(1, int(get_worker().state.nthreads))
            domains = _reserve(threads)
            _free = queue.Queue()
            for d in domains:
                _free.put(d)
        return sorted(d for d, _ in _held)


def run_on_worker(settings: RunSettings, out: str, rtol: float) -> dict[str, Any]:
    """A point on a Dask worker: :func:`~ncs_testbed.experiments.point.run_point` in its domain.

    The domain is one of the worker's own (:func:`worker_domains`); the row also says which
    host, process (``worker``) and ``domain`` ran it.
    """
    worker_domains()
    assert _free is not None
    if settings.time_mode == "lockstep":
        # The worker's loops (one per thread, in its domain) serve every point it runs.
        from ncs_testbed.ros.lockstep_loop import keep_loops

        keep_loops(_RESERVATIONS.parent / f"ncs_testbed-worker-{os.getpid()}")
    domain = _free.get()
    try:
        row = run_point(replace(settings, domain=domain), Path(out), rtol)
    finally:
        _free.put(domain)
    row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    row["domain"] = domain
    return row


def dask_results(
    address: str,
    jobs: list[tuple[GridPoint, RunSettings, Path]],
    rtol: float,
    stop: threading.Event | None = None,
) -> Iterator[tuple[GridPoint, dict[str, Any]]]:
    """Run the points on the cluster at ``address``; yield (point, row) as each finishes.

    A point whose task failed (its workers kept dying, or it raised) is yielded with the
    ``error``, so that the sweep records it and goes on.

    Raises
    ------
    OSError
        If the scheduler cannot be reached within 30 s.
    """
    from distributed import Client, as_completed
    from distributed.scheduler import KilledWorker

    try:
        client = Client(address, timeout=_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise OSError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    with client:
        run = uuid.uuid4().hex[:8]
        futures = {}
        for point, settings, folder in jobs:
            fut = client.submit(
                run_on_worker, settings, str(folder), rtol, key=f"ncs-point-{point.key}-{run}"
            )
            futures[fut] = (point, settings)
        for fut in as_completed(list(futures), loop=client.loop):
            point, settings = futures.pop(fut)
            try:
                row = fut.result()
            except KilledWorker as exc:
                row = {"error": f"every worker that ran the point died: {exc}"}
            except Exception as exc:  # recorded: the sweep goes on
                row = {"error": f"the point's task failed: {type(exc).__name__}: {exc}"}
            yield point, {"kp": settings.kp, "ki": settings.ki, **row}
            if stop is not None and stop.is_set():
                client.cancel(list(futures))
                return
