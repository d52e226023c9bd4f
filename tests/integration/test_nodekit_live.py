"""The node shell on real processes: /diagnostics as ROS names it, and the latched set-point."""

from __future__ import annotations

import math
import time

import pytest

from ncs_nodekit.diagnostics import OK, WARN
from ncs_nodekit.status_names import CONTROLLER, LOOP_STATUSES
from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.monitor import LoopMonitor
from ncs_testbed.ros.processes import ProcessGroup
from ncs_testbed.ros.session import dds_environ
from ncs_testbed.spec import LoopSpec

from .helpers import STARTUP_TIMEOUT_S, set_parameters, wait_for_loop

pytestmark = pytest.mark.integration

# Role → (status name as diagnostic_updater forms it, hardware_id = fully qualified node name).
EXPECTED = {
    "motor": ("dc_motor_sim: motor", "/dc_motor_sim"),
    "controller": ("pi_controller: controller", "/pi_controller"),
    "feedback": ("feedback: relay", "/feedback"),
    "feedforward": ("feedforward: relay", "/feedforward"),
}


def _level(status: dict) -> bytes:
    return bytes([status["level"]])


def test_live_diagnostics_names_values_and_saturation(loop_factory):
    loop = loop_factory(LoopSpec(setpoint=10.0, diagnostics_period=0.2))
    mon = loop.monitor
    wait_for_loop(mon, loop.group)
    mon.step_setpoint(10.0)
    after = time.time_ns()
    assert {role: name for role, (name, _) in EXPECTED.items()} == LOOP_STATUSES
    for name, hardware_id in EXPECTED.values():
        status = mon.fresh_diagnostics(name, after, 5.0)
        assert status["hardware_id"] == hardware_id, (name, status)
        # The monitor parses "nan" to a float NaN and "" to None, and keeps "None" as text.
        for key, value in status.items():
            assert value not in (None, "None"), (name, key)
            assert not (isinstance(value, float) and math.isnan(value)), (name, key)
        assert _level(status) == OK, (name, status)
    # A tiny output limit: the controller saturates at once and says so.
    assert set_parameters(mon, "/pi_controller", {"u_max": 0.01})[0].successful
    # The first report after the change may come before the next law step (at most one sample
    # later): wait up to 5 s for the report that follows a step at the new limit.
    changed = time.time_ns()
    assert mon.spin_until(
        lambda: (
            mon.diagnostics_received_ns.get(CONTROLLER, 0) > changed
            and _level(mon.diagnostics[CONTROLLER]) == WARN
        ),
        5.0,
    ), mon.diagnostics.get(CONTROLLER)
    status = mon.diagnostics[CONTROLLER]
    assert status["message"] == "saturated", status
    assert status["saturated"] is True


def test_controller_started_after_the_setpoint_still_gets_it(tmp_path):
    value = 7.25  # rad/s, unlike any default
    with claim_domain() as domain:
        env = ros_environment(domain, tmp_path / "ros_log")
        with dds_environ(env):
            mon = LoopMonitor(record=False)
        try:
            mon.publish_setpoint(value)  # no controller exists yet
            with ProcessGroup(tmp_path / "logs") as group:
                group.start(
                    "pi_controller", "pi_controller", ["-p", "diagnostics_period:=0.2"], env
                )
                got = mon.spin_until(
                    lambda: (
                        mon.diagnostics.get(CONTROLLER, {}).get("setpoint") == value
                        or group.failed() is not None
                    ),
                    STARTUP_TIMEOUT_S,
                )
                assert group.failed() is None, group.children[0].log_tail()
                assert got, mon.diagnostics.get(CONTROLLER)
        finally:
            mon.close()
