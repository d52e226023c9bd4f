"""Helpers shared by the integration tests (waits with deadlines, parameter service calls)."""

from __future__ import annotations

import os
import shutil

import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from ncs_testbed.ros.monitor import LoopMonitor

# The launcher's default: every node under SCHED_FIFO 10 where that is permitted (root, chrt),
# which is what CI here has. Timing tests use it so that they measure the loop, not the
# scheduler's treatment of the other processes on the machine.
REALTIME = 10 if os.geteuid() == 0 and shutil.which("chrt") else 0

# Discovery and process start-up on a 2-core machine take 1–3 s; 30 s is a generous bound
# that still turns a hang into a failure.
STARTUP_TIMEOUT_S = 30.0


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


def set_parameters(monitor: LoopMonitor, node: str, values: dict, timeout_s: float = 10.0):
    """Call ``<node>/set_parameters`` (the standard service) and return its results."""
    client = monitor.node.create_client(SetParameters, f"{node}/set_parameters")
    try:
        if not monitor.spin_until(client.service_is_ready, timeout_s):
            pytest.fail(f"{node}/set_parameters is not available")
        request = SetParameters.Request()
        request.parameters = [
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()
        ]
        future = client.call_async(request)
        if not monitor.spin_until(future.done, timeout_s):
            pytest.fail(f"{node}/set_parameters did not answer within {timeout_s} s")
        return future.result().results
    finally:
        monitor.node.destroy_client(client)
