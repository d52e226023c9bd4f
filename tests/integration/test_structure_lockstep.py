"""The structure loop in lockstep, end to end: real node processes over real DDS, sim time.

Document 001's Fig. 13 layout (force on storey 3; sensors 2, 4 and 5 with a = 1, −1, 1 and
T = 0.025, 0.0835, 0.055 s) under the seeded synthetic ground motion, with jitter on the
sensor channels: eight processes (plant, controller, three channel relays, the command relay,
the recorder and the time owner). Checked against things computed without the nodes:

- determinism: two runs side by side give identical decoded recordings;
- exact integration: the recorded storey states equal an offline replay of the plant's core
  (:class:`shear_frame_sim.simulator.ShearFrameSimulator`) driven by the recorded commands at
  their arrival times, to the last bit;
- the law: every command equals the controller core (:class:`structure_controller.law.
  StructureLaw`) fed the recorded channel messages in their arrival order.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from ncs_testbed.margins.structure.layout import Sensor
from ncs_testbed.recording.arrays import load
from ncs_testbed.ros.lockstep_run import run_lockstep
from ncs_testbed.spec import RelaySpec
from ncs_testbed.structure_spec import StructureSpec
from shear_frame_sim.ground import load_ground
from shear_frame_sim.model import get_frame
from shear_frame_sim.simulator import ShearFrameSimulator
from structure_controller.law import Channel, StructureLaw

pytestmark = pytest.mark.integration

FIG13 = (Sensor(2, 1.0, 0.025), Sensor(4, -1.0, 0.0835), Sensor(5, 1.0, 0.055))
CHANNELS = tuple(f"/controller/channel_{k}" for k in (1, 2, 3))
LOOP = ("/structure/state", "/structure/ground", "/controller/command", "/structure/command",
        *CHANNELS)  # fmt: skip


def fig13_spec(record: str) -> StructureSpec:
    """Fig. 13's layout, μ = 10 (stable, document 001 Fig. 13), ground motion and jitter."""
    return StructureSpec(
        actuator=3,
        sensors=FIG13,
        mu=10.0,
        k1=1.0,
        ground="synthetic",
        ground_seed=5,
        channel=RelaySpec(delay_model="uniform", delay_low=0.0, delay_high=0.0015),
        seed=11,
        time_mode="lockstep",
        duration=1.5,
        record=record,
    )


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The same run twice, side by side in two domains."""
    base = tmp_path_factory.mktemp("structure")
    specs = [fig13_spec(str(base / f"run{i}" / "run.mcap")) for i in range(2)]
    with ThreadPoolExecutor(2) as pool:
        runs = list(pool.map(lambda i: run_lockstep(specs[i], base / f"run{i}"), range(2)))
    return runs, [load(r.mcap, LOOP) for r in runs]


def test_two_runs_of_the_three_channel_layout_give_identical_recordings(two_runs):
    runs, (a, b) = two_runs
    for topic in LOOP:
        x, y = a.topics[topic], b.topics[topic]
        # 1.5 s at 1 kHz: 1501 samples; every channel and command topic carries most of them.
        assert len(x) > 1400, topic
        assert len(x) == len(y), topic
        np.testing.assert_array_equal(x.log_time_ns, y.log_time_ns, err_msg=topic)
        np.testing.assert_array_equal(x.stamp_ns, y.stamp_ns, err_msg=topic)
        assert set(x.fields) == set(y.fields)
        for name in x.fields:
            np.testing.assert_array_equal(x.fields[name], y.fields[name], err_msg=topic)
    for r in runs:
        assert r.report["sim_time_s"] == pytest.approx(1.5)
        assert set(r.exit_codes.values()) == {0}


def _columns(data, name: str, n: int) -> np.ndarray:
    return np.column_stack([data.fields[f"{name}[{i}]"] for i in range(n)])


def test_the_recorded_states_are_the_plant_core_driven_by_the_recorded_commands(two_runs):
    runs, (rec, _) = two_runs
    spec = runs[0].spec
    frame = get_frame(spec.preset)
    state, command = rec.topics["/structure/state"], rec.topics["/structure/command"]
    sim = ShearFrameSimulator(
        frame, spec.actuator, force_limit=spec.force_limit,
        ground=load_ground(spec.ground, seed=spec.ground_seed), ground_start_ns=0,
    )  # fmt: skip
    commands = list(
        zip(command.log_time_ns.tolist(), command.fields["effort"].tolist(), strict=True)
    )
    x, v = [], []
    for t in state.stamp_ns.tolist():
        while commands and commands[0][0] < t:
            sim.set_force(*commands.pop(0))
        s = sim.sample(t)
        x.append(s.position)
        v.append(s.velocity)
    # The ground motion moved the frame (peak storey 5 displacement of several mm).
    assert np.max(np.abs(_columns(state, "position", 5))) > 1e-3
    # Same core, same arithmetic, same order of events: identical to the last bit.
    np.testing.assert_array_equal(_columns(state, "position", 5), np.array(x))
    np.testing.assert_array_equal(_columns(state, "velocity", 5), np.array(v))


def test_every_command_is_the_control_law_of_the_channel_messages_as_they_arrived(two_runs):
    runs, (rec, _) = two_runs
    spec = runs[0].spec
    law = StructureLaw(
        [Channel(s.storey, s.weight) for s in spec.sensors], mu=spec.mu, k0=spec.k0,
        k1=spec.k1, k2=spec.k2, integrator=spec.integrator, force_limit=spec.force_limit,
    )  # fmt: skip
    arrivals = []
    for k, topic in enumerate(CHANNELS, start=1):
        data = rec.topics[topic]
        storey = spec.sensors[k - 1].storey - 1
        for i in range(len(data)):
            arrivals.append((
                int(data.log_time_ns[i]), k, int(data.stamp_ns[i]),
                float(data.fields[f"position[{storey}]"][i]),
                float(data.fields[f"velocity[{storey}]"][i]),
            ))  # fmt: skip
    arrivals.sort(key=lambda a: (a[0], a[1]))  # at one instant, channels in order (the node's)
    expected = [law.on_sample(k, stamp, x, v) for _, k, stamp, x, v in arrivals]
    command = rec.topics["/controller/command"]
    assert len(command) == len(expected)
    np.testing.assert_array_equal(command.fields["effort"], [c.force for c in expected])
    np.testing.assert_array_equal(command.stamp_ns, [c.stamp_ns for c in expected])


def test_inspect_shows_each_channels_hop_and_relay(two_runs):
    from ncs_testbed.recording.inspect import inspect_recording

    runs, _ = two_runs
    s = inspect_recording(runs[0].mcap)
    assert list(s["relays"]) == ["channel_1", "channel_2", "channel_3", "feedforward"]
    # /diagnostics is recorded as it comes, not at exact times: a relay's last status may miss
    # the end of a short run; those that are there lost nothing.
    assert all(r["lost"] == 0 for r in s["relays"].values() if r is not None)
    for k, sensor in enumerate(FIG13, start=1):
        hop = s["hops"][f"plant_to_controller_channel_{k}"]
        # The channel's delay T_k plus the template's uniform jitter in [0, 1.5] ms.
        assert sensor.delay * 1e3 <= hop["min_ms"] <= hop["max_ms"] <= sensor.delay * 1e3 + 1.5
    # A command is stamped with the oldest sample it used: channel 2's, 83.5 ms old or more.
    assert s["hops"]["controller_to_plant"]["median_ms"] >= 83.5
