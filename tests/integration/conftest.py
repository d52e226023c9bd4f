"""Fixtures for integration tests: real node processes over real DDS on loopback.

Every test gets its own ROS_DOMAIN_ID (claimed with a lock, so parallel runs never share one),
its own ROS_LOG_DIR under tmp_path, and its own rclpy Context in the monitor. Nothing is mocked.
"""

from __future__ import annotations

import contextlib

import pytest

from ncs_testbed.ros.launcher import running_loop
from ncs_testbed.spec import LoopSpec


@pytest.fixture
def loop_factory(tmp_path):
    """Start a loop from a LoopSpec; everything is torn down at the end of the test."""
    with contextlib.ExitStack() as stack:
        count = iter(range(1000))

        def start(spec: LoopSpec, **kwargs):
            return stack.enter_context(running_loop(spec, tmp_path / f"run{next(count)}", **kwargs))

        yield start
