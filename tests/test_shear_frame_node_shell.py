"""The shear_frame_sim node in-process: diagnostics, start-up errors and the lockstep callbacks.

Each test gets its own rclpy Context; no executor spins and nothing leaves the process (the node
is built and its callbacks are called directly, as the lockstep participant would call them).
The real process over DDS is tested in tests/integration/test_shear_frame_node.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from ncs_lockstep.protocol import FOREVER_NS
from ncs_nodekit.diagnostics import ERROR, OK
from ncs_nodekit.status_names import STRUCTURE, TASKS
from shear_frame_sim.ground import GroundMotionError, synthetic_record
from shear_frame_sim.model import ShearFrameError, get_frame
from shear_frame_sim.node import ShearFrameNode
from shear_frame_sim.simulator import ShearFrameSimulator

MS = 1_000_000


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _overrides(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _command(stamp_ns: int, force: float, name: str = "storey_4") -> JointState:
    msg = JointState(name=[name], effort=[force])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def test_status_name_and_trip_level(context):
    assert TASKS["shear_frame_sim"] == "structure"
    assert STRUCTURE == "shear_frame_sim: structure"
    node = ShearFrameNode(context=context, parameter_overrides=_overrides(force_limit=80.0))
    try:
        status = node._diagnostics.status()
        assert status.name == STRUCTURE
        assert status.hardware_id == "/shear_frame_sim"
        assert status.level == OK
        values = _values(status)
        assert "command_age_median_s" not in values  # nothing measured yet: left out
        assert values["force_limit"] == "80.0"
        assert values["ground"] == ""
        # 80 N on storey 4 for 10 ms moves it past a 1 µm guard: the frame trips.
        node._sim.set_x_trip(1e-6)
        t0 = node._now_ns()
        node._apply_command(_command(t0, 500.0), t0)
        assert node._sim.force == 80.0
        node._take_sample(t0 + 10 * MS)
        status = node._diagnostics.status()
        assert status.level == ERROR
        assert _values(status)["tripped"] == "True"
        assert _values(status)["commands"] == "1"
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    ("overrides", "error", "match"),
    [
        ({"time_mode": "x"}, ShearFrameError, "time_mode"),
        ({"preset": "nope"}, ShearFrameError, "unknown frame preset"),
        ({"initial_velocity": [0.1, 0.2]}, ShearFrameError, "initial_velocity"),
        ({"force_limit": 0.0}, ShearFrameError, "force_limit"),
        ({"ground": "quake.txt"}, GroundMotionError, "ground must be"),
    ],
)
def test_bad_start_up_parameters_are_errors(context, overrides, error, match):
    with pytest.raises(error, match=match):
        ShearFrameNode(context=context, parameter_overrides=_overrides(**overrides))


def test_lockstep_samples_on_the_grid_and_applies_commands_at_their_time(context):
    overrides = _overrides(
        use_sim_time=True,
        time_mode="lockstep",
        ground="synthetic",
        ground_seed=4,
        ground_start=0.002,
        initial_displacement=[0.0, 0.0, 0.001, 0.0, 0.0],
    )
    node = ShearFrameNode(context=context, parameter_overrides=overrides)
    try:
        party = node._lockstep_party
        assert party is not None
        assert node._timer is None
        # Every sample at s <= safe (5 ms) is taken; the promise is the next sample, 6 ms.
        assert node._lockstep_advance(5 * MS, FOREVER_NS) == 6 * MS
        # A command arriving at 7.5 ms: the samples at 6 and 7 ms first, then the force.
        node._lockstep_command(party.input_topics[0], _command(2 * MS, 12.0), 7 * MS + 500_000)
        assert node._sim.time_ns == 7 * MS + 500_000
        assert node._sim.force == 12.0
        # The grant bounds the samples: none at or after it.
        assert node._lockstep_advance(20 * MS, 10 * MS) == 10 * MS
        sends = party._sends
        expected = [i * MS for i in range(10)]
        assert sends[node._state_topic] == expected
        assert sends[node._ground_topic] == expected
        # The same events offline give the very same state (the node adds nothing).
        offline = ShearFrameSimulator(
            get_frame("udwadia5"),
            4,
            force_limit=1000.0,
            ground=synthetic_record(seed=4),
            ground_start_ns=2 * MS,
            x0=[0.0, 0.0, 0.001, 0.0, 0.0],
        )
        for t in range(8):
            offline.sample(t * MS)
        offline.set_force(7 * MS + 500_000, 12.0)
        offline.sample(8 * MS)
        offline.sample(9 * MS)
        np.testing.assert_array_equal(node._sim.state, offline.state)
        assert _values(node._diagnostics.status())["ground"] == "synthetic(seed=4)"
    finally:
        node.destroy_node()
