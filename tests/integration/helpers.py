"""Helpers shared by the integration tests.

Waits with deadlines, parameter service calls, and the Fast DDS shared-memory entries of
/dev/shm.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
from collections.abc import Iterable
from pathlib import Path

import pytest
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python

from ncs_testbed.ros.monitor import LoopMonitor

# The launcher's default: every node under SCHED_FIFO 10 where that is permitted (root, chrt),
# which is what CI here has. Timing tests use it so that they measure the loop, not the
# scheduler's treatment of the other processes on the machine.
REALTIME = 10 if os.geteuid() == 0 and shutil.which("chrt") else 0

# Discovery and process start-up on a 2-core machine take 1–3 s; 30 s is a generous bound
# that still turns a hang into a failure.
STARTUP_TIMEOUT_S = 30.0

SHM_DIR = Path("/dev/shm")
# What Fast DDS puts there: its shared-memory transport's segments (fastrtps_<random hex>) and
# ports (fastrtps_port<N>), their lock files (..._el) and mutexes (sem.fastrtps_port<N>_mutex),
# and data-sharing pools (fast_datasharing_<guid>).
_FAST_DDS_SHM = re.compile(r"^(?:sem\.)?(?:fastrtps_|fast_datasharing_)")
_PORT = re.compile(r"^(?:sem\.)?fastrtps_port(\d+)")


def fast_dds_shm_names() -> set[str]:
    """The Fast DDS entries in /dev/shm now (of every process on the machine)."""
    try:
        return {p.name for p in SHM_DIR.iterdir() if _FAST_DDS_SHM.match(p.name)}
    except FileNotFoundError:
        return set()


def fast_dds_shm_mapped(pids: Iterable[int]) -> set[str]:
    """The Fast DDS entries of /dev/shm that these processes map (from /proc/<pid>/maps)."""
    names = set()
    for pid in pids:
        with contextlib.suppress(FileNotFoundError, ProcessLookupError):
            for line in Path(f"/proc/{pid}/maps").read_text().splitlines():
                path = line.split(maxsplit=5)[5:]
                if path and path[0].startswith(f"{SHM_DIR}/"):
                    name = path[0][len(str(SHM_DIR)) + 1 :].removesuffix(" (deleted)")
                    if _FAST_DDS_SHM.match(name):
                        names.add(name)
    return names


def of_domain(names: Iterable[str], domain: int) -> set[str]:
    """The port entries among ``names`` whose port is one of ``domain``'s RTPS ports.

    The segments' names are random and carry no PID, but a port's name is its number, and the
    RTPS ports of domain d are 7400 + 250 d and the 250 above (RTPS 2.2, §9.6.1.1: PB = 7400,
    DG = 250), so an entry left by another domain's run is never counted as this one's.
    """
    base = 7400 + 250 * domain
    return {n for n in names if (m := _PORT.match(n)) and base <= int(m.group(1)) < base + 250}


def udp_addresses(pid: int) -> set[str]:
    """Local IPv4 addresses of the UDP sockets process ``pid`` holds (``/proc/<pid>/net/udp``)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        with contextlib.suppress(OSError):
            link = os.readlink(fd)
            if link.startswith("socket:["):
                inodes.add(link[len("socket:[") : -1])
    addresses = set()
    for line in Path(f"/proc/{pid}/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[9] in inodes:
            # local_address is the IPv4 address in hex, in host (little-endian) byte order.
            ip = bytes.fromhex(fields[1].split(":")[0])[::-1]
            addresses.add(".".join(str(b) for b in ip))
    return addresses


def wait_for_loop(monitor: LoopMonitor, group, timeout_s: float = STARTUP_TIMEOUT_S) -> None:
    """Block until commands reach the motor; fail with the node logs if a node died."""
    ok = monitor.spin_until(
        lambda: len(monitor.traces["command"]) > 0 or group.failed() is not None, timeout_s
    )
    failed = group.failed()
    if failed is not None:
        pytest.fail(f"{failed.name} exited with {failed.returncode()}:\n{failed.log_tail()}")
    if not ok:
        logs = "\n".join(f"--- {c.name}\n{c.log_tail()}" for c in group.children)
        pytest.fail(f"the loop did not start within {timeout_s} s\n{logs}")


def call_service(monitor: LoopMonitor, srv_type, name: str, request, timeout_s: float = 10.0):
    """Call the service ``name`` with an idempotent ``request`` from a fresh client; its response.

    A fresh client's service is "ready" once the client has matched the server's endpoints,
    but discovery is not symmetric: the server may not have matched the client's response
    reader yet, and a response it sends then never arrives (parameter calls timed out this way
    in two of six full runs on a loaded 2-core host, while the node kept regulating and
    answered the calls before). So a request not answered within half the timeout is sent once
    more; a node that does not answer at all still fails the call.
    """
    client = monitor.node.create_client(srv_type, name)
    try:
        if not monitor.spin_until(client.service_is_ready, timeout_s):
            pytest.fail(f"{name} is not available")
        for _ in range(2):
            future = client.call_async(request)
            if monitor.spin_until(future.done, timeout_s / 2):
                return future.result()
        pytest.fail(f"{name} did not answer two requests within {timeout_s} s")
    finally:
        monitor.node.destroy_client(client)


def set_parameters(monitor: LoopMonitor, node: str, values: dict, timeout_s: float = 10.0):
    """Call ``<node>/set_parameters`` (the standard service) and return its results."""
    request = SetParameters.Request()
    request.parameters = [
        Parameter(name, value=value).to_parameter_msg() for name, value in values.items()
    ]
    return call_service(
        monitor, SetParameters, f"{node}/set_parameters", request, timeout_s
    ).results


def get_parameters(monitor: LoopMonitor, node: str, names: list[str]) -> list[object]:
    """Call ``<node>/get_parameters`` (the standard service); the values, in Python types."""
    request = GetParameters.Request(names=names)
    response = call_service(monitor, GetParameters, f"{node}/get_parameters", request)
    return [parameter_value_to_python(v) for v in response.values]
