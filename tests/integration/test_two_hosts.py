"""Two hosts: the motor in one network namespace, controller and relays in another.

The namespaces are joined by a veth pair (:mod:`ncs_testbed.ros.netns`), so every state message
crosses the veth from the motor's namespace to the controller's, and every command crosses it
back. The observer (``loop_observer.py``) runs in the controller's namespace: the test process
stays in the root namespace, where it cannot see the loop's DDS traffic.

Skips, naming the reason, unless run as root on Linux with a working ``ip netns``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ncs_nodekit.status_names import MOTOR
from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.netns import namespace_pair, netns_unavailable_reason
from ncs_testbed.ros.processes import ProcessGroup
from ncs_testbed.spec import LoopSpec

pytestmark = pytest.mark.integration

OBSERVER = Path(__file__).with_name("loop_observer.py")
SETPOINT = 10.0  # rad/s, applied as the controller's initial setpoint: a step at loop closure
# Recording time after the loop closes, in the motor's stamps. The loop (Kp = 0.3, Ki = 1.0, no
# delay) has poles -12.5 ± 20.6j and -3.49 (source document 000, §4.1); the slow pole nearly
# cancels against the PI zero at -Ki/Kp = -3.33, so the step response enters the 1 % band after
# 0.52 s (computed from the motor's transfer function). Measured here across the veth, with
# middleware jitter on a loaded 2-core machine (command age p99 up to 0.19 s), it took
# 0.5–2.0 s. The closure is seen up to one diagnostics period (0.5 s) late, so 4 s leaves at
# least 2.5 s of settling before the last second, over which the speed is judged.
WINDOW_S = 4.0
WAIT_S = 20.0  # deadline for each wait in the observer: node start-up plus discovery
# Mean speed over the last second within 1 % of the setpoint: the PI integrator removes the
# steady-state error, so what remains is ripple from timing jitter (measured: at most 0.07 %);
# 1 % still fails a loop that has not settled or does not regulate.
MEAN_TOLERANCE = 0.01 * SETPOINT
# Every sample of the last second within 5 %: the settled loop does not oscillate (the step
# overshoots by 19 %, so a loop caught before settling fails this).
PEAK_TOLERANCE = 0.05 * SETPOINT


@pytest.fixture
def netns_available() -> None:
    """Skip, naming the reason, when two network namespaces cannot be made here."""
    reason = netns_unavailable_reason()
    if reason is not None:
        pytest.skip(f"two-host test needs network namespaces: {reason}")


def _netns_names() -> set[str]:
    done = subprocess.run(
        ["ip", "netns", "list"], capture_output=True, text=True, timeout=10, check=True
    )
    return {line.split()[0] for line in done.stdout.splitlines() if line.strip()}


def _net_inode(pid: int) -> int:
    return os.stat(f"/proc/{pid}/ns/net").st_ino


def test_loop_regulates_across_two_namespaces(tmp_path: Path, netns_available: None) -> None:
    spec = LoopSpec(initial_setpoint=SETPOINT)
    spec.validate()
    with namespace_pair() as pair:
        host_of = {name: pair.b for name, _, _ in spec.nodes()}
        host_of["dc_motor_sim"] = pair.a
        with claim_domain() as domain:
            # SUBNET: discovery must leave the namespace's loopback and go over the veth.
            env = ros_environment(domain, tmp_path / "ros_log", localhost_only=False)
            with ProcessGroup(tmp_path / "logs") as group:
                for name, exe, args in spec.nodes():
                    group.start(name, exe, args, env, prefix=pair.exec_prefix(host_of[name]))
                observed = subprocess.run(
                    [*pair.exec_prefix(pair.b), sys.executable, str(OBSERVER),
                     "--window", str(WINDOW_S), "--timeout", str(WAIT_S)],
                    env=env, capture_output=True, text=True, timeout=3 * WAIT_S + WINDOW_S,
                    check=False,
                )  # fmt: skip
                # Where each node actually ran, read while they are all still alive.
                inode_of = {c.name: _net_inode(c.popen.pid) for c in group.children}
                ns_inode = {ns: pair.inode(ns) for ns in pair.names}
                veth_a = pair.link_statistics(pair.a)
                died_early = group.failed()
                exit_codes = group.shutdown()
                logs = {c.name: c.log_tail() for c in group.children}
        created = set(pair.names)
    # After the with: the namespaces are deleted (and with them the veth).
    assert not created & _netns_names(), f"namespaces left behind: {created & _netns_names()}"

    context = f"observer stderr:\n{observed.stderr[-3000:]}\nnode logs:\n" + "\n".join(
        f"--- {name}\n{tail}" for name, tail in logs.items()
    )
    assert died_early is None, f"{died_early.name} exited during the run\n{context}"
    # The two hosts are distinct namespaces, neither of them the test's own.
    assert len({*ns_inode.values(), _net_inode(os.getpid())}) == 3
    assert inode_of == {name: ns_inode[ns] for name, ns in host_of.items()}, context

    try:
        result = json.loads(observed.stdout)
    except json.JSONDecodeError:
        result = {"error": f"no JSON on stdout: {observed.stdout[-500:]!r}"}
    assert observed.returncode == 0, f"observer: {result.get('error')}\n{context}"

    # Speed published in the motor's namespace, received in the controller's: it crossed.
    stamps = np.array(result["speed"]["stamps_ns"], dtype=np.int64)
    speed = np.array(result["speed"]["values"])
    last_second = speed[stamps >= stamps[-1] - 1_000_000_000]
    # The motor publishes at 1 kHz: a second with fewer than half of its samples is a broken link.
    assert last_second.size > 500, f"only {last_second.size} speed samples in the last second"
    mean = float(np.mean(last_second))
    assert abs(mean - SETPOINT) <= MEAN_TOLERANCE, f"mean speed {mean} rad/s"
    peak = float(np.max(np.abs(last_second - SETPOINT)))
    assert peak <= PEAK_TOLERANCE, f"speed deviates by {peak} rad/s in the last second"
    assert len(result["command"]["values"]) > 0, "no /controller/command seen"

    # Commands computed in the controller's namespace reached the motor: they crossed back.
    motor = result["diagnostics"][MOTOR]
    assert motor["commands"] > 0
    age = motor["command_age_median_s"]
    assert isinstance(age, float), age
    assert math.isfinite(age), age
    # Positive, and below the 0.5 s command timeout (else the watchdog would cut the voltage).
    assert 0.0 < age < spec.command_timeout, age
    assert motor["watchdog_expired"] is False
    assert motor["tripped"] is False
    # Only the motor lives in its namespace, so its veth end carried the loop both ways. Fast DDS
    # publishes synchronously, one datagram per sample and reader at least, and the counters were
    # read after the observer finished: so they bound the samples seen from below.
    assert veth_a["tx_packets"] >= len(speed), veth_a
    assert veth_a["rx_packets"] >= motor["commands"], veth_a

    assert exit_codes == dict.fromkeys(host_of, 0), f"exit codes {exit_codes}\n{context}"
