"""Sweeps on a real Dask cluster: a worker killed mid-point, and workers on two other "hosts".

Real processes throughout: ``dask scheduler`` and ``dask worker`` (no nanny, one thread each) and
``ncs-testbed sweep --scheduler``, whose points start the real node processes in lockstep. The
grid is two points of the reference motor with short onset modes (ω ≈ 42 and 61 rad/s, so every
run is the 3 s minimum), and the local sweep of the same grid is the reference: lockstep runs
are deterministic, so every column of the cluster's table but the wall time must be identical
to it, to the last digit.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from ncs_testbed.ros.netns import namespace_star, netns_unavailable_reason

pytestmark = pytest.mark.integration

BIN = Path(sys.executable).parent
EXE = str(BIN / "ncs-testbed")
DASK = str(BIN / "dask")
GRID = (
    "axes:\n"
    "  gains: [{kp: 1.0, ki: 5.0}, {kp: 2.0, ki: 10.0}]\n"
    "fixed: {motor: ayasun, sample_period: 0.001}\n"
)
RTOL = "1e-3"  # coarser than the default: fewer runs per point, and the same for both sweeps
TIMEOUT_S = 900.0
PORT = 8786  # the scheduler's in its own namespace: nothing else listens there
VARIES = "wall_time_s"  # the one column that is not a function of the point


def _sweep_args(grid: Path, out: Path) -> list[str]:
    return [EXE, "sweep", "--grid", str(grid), "--no-pair", "--rtol", RTOL, "--out", str(out)]


def _table(out: Path) -> list[dict[str, str]]:
    with (out / "sweep.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop(VARIES)
    return rows


def _point_files(out: Path) -> list[dict]:
    return [json.loads(f.read_text()) for f in sorted(out.glob("points/*/onset.json"))]


@pytest.fixture(scope="module")
def grid(tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("grid") / "grid.yaml"
    f.write_text(GRID)
    return f


@pytest.fixture(scope="module")
def reference(grid, tmp_path_factory) -> list[dict[str, str]]:
    """The local sweep of the grid (the thread pool, two points side by side)."""
    out = tmp_path_factory.mktemp("local") / "sweep"
    done = subprocess.run(
        [*_sweep_args(grid, out), "--workers", "2"],
        capture_output=True, text=True, timeout=TIMEOUT_S, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = _table(out)
    assert len(rows) == 2
    for r in rows:
        assert r["error"] == ""
        assert r["converged"] == "True"
        # The observed onset is the sampled-data margin to the search's tolerance (lockstep).
        tau, tau_h = float(r["tau_observed"]), float(r["tau_star_sampled"])
        assert abs(tau - tau_h) <= 1e-3 * tau_h
    return rows


def _start(log: Path, argv: list[str], prefix: list[str] = ()) -> subprocess.Popen:
    # A worker takes a task only when it has a free thread (saturation 1.0, not Dask's 1.1):
    # two points on two single-threaded workers then go one to each.
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0"}
    with log.open("wb") as f:
        return subprocess.Popen(
            [*prefix, *argv],
            stdout=f,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
        )


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


def _wait_for_workers(log: Path, count: int, procs: list[subprocess.Popen]) -> None:
    """Until the scheduler's log has registered ``count`` workers (or a process died)."""
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        if log.read_text(errors="replace").count("Register worker") >= count:
            return
        dead = [p.args for p in procs if p.poll() is not None]
        assert not dead, f"exited before the sweep: {dead}"
        time.sleep(0.2)
    raise AssertionError(f"{count} workers did not register within 60 s:\n{log.read_text()}")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (from /proc; the node processes of a worker's point)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                stat = (entry / "stat").read_text()
                parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {c for c, p in parents.items() if p in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@contextlib.contextmanager
def _cluster(
    tmp: Path,
    listen: str,
    port: int,
    workers_at: list[tuple[str, str]],
    prefixes: list[list[str]] | None = None,
) -> Iterator[list[subprocess.Popen]]:
    """A scheduler on ``listen:port`` and a single-threaded worker per entry of ``workers_at``.

    An entry is (the scheduler's address as the worker reaches it, the worker's own host); the
    scheduler runs with ``prefixes[0]``, worker i with ``prefixes[i + 1]``.
    """
    prefixes = prefixes or [[] for _ in range(len(workers_at) + 1)]
    sched_log = tmp / "scheduler.log"
    argv = [DASK, "scheduler", "--host", listen, "--port", str(port), "--no-dashboard"]
    procs = [_start(sched_log, argv, prefixes[0])]
    workers = []
    try:
        for i, ((scheduler_at, host), prefix) in enumerate(
            zip(workers_at, prefixes[1:], strict=True)
        ):
            argv = [
                DASK, "worker", f"tcp://{scheduler_at}:{port}", "--host", host, "--nthreads", "1",
                "--no-nanny", "--no-dashboard", "--name", f"w{i}", "--death-timeout", "60",
                "--local-directory", str(tmp / f"w{i}"),
            ]  # fmt: skip
            workers.append(_start(tmp / f"worker{i}.log", argv, prefix))
        procs += workers
        _wait_for_workers(sched_log, len(workers), procs)
        yield workers
    finally:
        _stop(procs[1:])
        _stop(procs[:1])


def test_a_worker_killed_mid_point_is_replaced_and_nothing_is_lost(grid, reference, tmp_path):
    out = tmp_path / "sweep"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    local = ("127.0.0.1", "127.0.0.1")
    with _cluster(tmp_path, "127.0.0.1", port, [local, local]) as workers:
        sweep = _start(tmp_path / "sweep.log", [*_sweep_args(grid, out), "--scheduler", address])
        try:
            # Each worker gets one point; kill the first one seen running the nodes of a run.
            victim, nodes = None, set()
            deadline = time.monotonic() + 120.0
            while victim is None and time.monotonic() < deadline:
                for w in workers:
                    nodes = _children(w.pid)
                    if len(nodes) >= 5:  # recorder, motor, controller, two relays (and owner)
                        victim = w
                        break
                time.sleep(0.2)
            assert victim is not None, "no worker started a run within 120 s"
            assert not list(out.glob("points/*/onset.json")), "a point finished before the kill"
            os.kill(victim.pid, signal.SIGKILL)
            victim.wait(timeout=10)
            code = sweep.wait(timeout=TIMEOUT_S)
        finally:
            if sweep.poll() is None:
                sweep.kill()
    log = (tmp_path / "sweep.log").read_text(errors="replace")
    assert code == 0, log
    # The point is retried on the surviving worker: both points are done, each once, there.
    survivor = next(w for w in workers if w is not victim)
    files = _point_files(out)
    assert len(files) == 2
    assert {f["worker"].rsplit(":", 1)[1] for f in files} == {str(survivor.pid)}
    assert _table(out) == reference
    # Its one thread kept one loop of node processes for both points: started once.
    assert sorted(f["process_starts"] for f in files) == [0, 1]
    # The killed worker's node processes ended with it (their command pipe closed).
    deadline = time.monotonic() + 30.0
    while any(_alive(p) for p in nodes) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [p for p in nodes if _alive(p)]


@pytest.fixture
def netns_available() -> None:
    """Skip, naming the reason, when network namespaces cannot be made here."""
    reason = netns_unavailable_reason()
    if reason is not None:
        pytest.skip(f"the cross-host sweep needs network namespaces: {reason}")


def test_workers_on_two_hosts_give_the_local_table(grid, reference, tmp_path, netns_available):
    """Scheduler and sweep in a hub namespace, a worker in each of two others, over veths."""
    out = tmp_path / "sweep"
    with namespace_star(2, tag="ncs-dask") as star:
        prefixes = [star.exec_prefix(n) for n in star.names]
        # Each worker reaches the scheduler at the hub's end of its own link; the scheduler
        # listens on every address of the hub (0.0.0.0 there is the hub's links and lo only).
        workers_at = list(zip(star.hub_addresses, star.leaf_addresses, strict=True))
        address = f"tcp://{star.hub_addresses[0]}:{PORT}"
        with _cluster(tmp_path, "0.0.0.0", PORT, workers_at, prefixes) as workers:
            done = subprocess.run(
                [*prefixes[0], *_sweep_args(grid, out), "--scheduler", address],
                capture_output=True, text=True, timeout=TIMEOUT_S, check=False,
            )  # fmt: skip
            assert done.returncode == 0, done.stderr
            # Every worker's traffic went over its own veth to the hub.
            for leaf in star.leaves:
                assert star.link_statistics(leaf)["tx_packets"] > 0
    files = _point_files(out)
    assert len(files) == 2
    # Each point ran in a worker of another namespace, and both workers took one.
    assert {f["worker"].rsplit(":", 1)[1] for f in files} == {str(w.pid) for w in workers}
    assert _table(out) == reference
