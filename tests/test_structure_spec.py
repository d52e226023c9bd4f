"""The structure loop's description: refusals before anything starts, and the processes it names."""

from __future__ import annotations

import json

import pytest

from ncs_testbed.margins.structure.layout import Sensor
from ncs_testbed.recording.metadata_file import write_metadata
from ncs_testbed.spec import RelaySpec, SpecError
from ncs_testbed.structure_spec import StructureSpec


def _args(spec: StructureSpec) -> dict[str, list[str]]:
    return {name: args for name, _, args in spec.nodes()}


def _params(args: list[str]) -> dict[str, str]:
    return dict(a.split(":=", 1) for a in args[1::2] if ":=" in a)


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({"sensors": ()}, "at least one --sensor"),
        ({"sensors": (Sensor(6, 1.0, 0.0),)}, "sensor 1 storey"),
        ({"actuator": 0}, "actuator storey"),
        ({"preset": "nope"}, "preset must be one of"),
        ({"mu": -1.0}, "mu must be in"),
        ({"mu": float("nan")}, "mu must be in"),
        ({"k0": 0.0, "k1": 0.0, "k2": 0.0}, "at least one of K0, K1, K2"),
        ({"integrator": "euler"}, "integrator must be one of"),
        ({"initial_velocity": (1.0, 2.0)}, "initial_velocity must be 5 finite numbers"),
        ({"ground": "/no/such/file.AT2"}, "does not exist"),
        ({"time_mode": "fast"}, "time_mode must be wall or lockstep"),
        ({"channel": RelaySpec(delay_model="trace", trace_file="x.csv")}, "trace cannot be"),
        ({"feedforward": RelaySpec(delay=-0.1)}, "feedforward relay"),
    ],
)
def test_a_bad_layout_or_option_is_refused_with_its_reason(changes, reason):
    spec = StructureSpec(**changes)
    with pytest.raises(SpecError, match=reason):
        spec.validate()


def test_a_negative_delay_is_refused_when_the_sensor_is_made():
    with pytest.raises(ValueError, match="delay must be a finite number >= 0"):
        Sensor(4, 1.0, -0.01)


def test_one_relay_per_channel_reads_the_state_and_feeds_its_own_topic():
    spec = StructureSpec(sensors=(Sensor(2, 1.0, 0.025), Sensor(4, -1.0, 0.0835)))
    args = _args(spec)
    assert list(args) == [
        "shear_frame_sim", "structure_controller", "channel_1", "channel_2", "feedforward",
    ]  # fmt: skip
    for k, delay in ((1, "0.025"), (2, "0.0835")):
        p = _params(args[f"channel_{k}"])
        assert p["input_topic"] == "structure/state"
        assert p["output_topic"] == f"controller/channel_{k}"
        assert p["delay"] == delay
    assert _params(args["channel_1"])["seed"] != _params(args["channel_2"])["seed"]
    ff = _params(args["feedforward"])
    assert (ff["input_topic"], ff["output_topic"]) == ("controller/command", "structure/command")
    c = _params(args["structure_controller"])
    assert (c["sensor_storeys"], c["sensor_weights"]) == ("[2,4]", "[1.0,-1.0]")


def test_a_random_channel_model_is_shifted_by_each_channels_delay():
    template = RelaySpec(delay_model="uniform", delay_low=0.0, delay_high=0.002)
    spec = StructureSpec(sensors=(Sensor(4, 1.0, 0.018), Sensor(2, 0.5, 0.0)), channel=template)
    one, two = spec.channel_relay(1), spec.channel_relay(2)
    assert (one.delay_low, one.delay_high) == pytest.approx((0.018, 0.020))
    assert (two.delay_low, two.delay_high) == pytest.approx((0.0, 0.002))


def test_lockstep_names_every_node_as_a_participant_and_records_every_channel(tmp_path):
    spec = StructureSpec(
        time_mode="lockstep",
        record=str(tmp_path / "run.mcap"),
        sensors=(Sensor(4, 1.0, 0.018), Sensor(2, 0.5, 0.0)),
    )
    spec.validate()
    args = _args(spec)
    owner = _params(args["lockstep_clock"])["participants"]
    for name in ("recorder", "shear_frame_sim", "structure_controller", "channel_1",
                 "channel_2", "feedforward"):  # fmt: skip
        assert f"'/{name}'" in owner
    rec = _params(args["recorder"])
    assert "'controller/channel_2'" in rec["topics"]
    assert "'structure/ground'" in rec["lockstep_topics"]
    assert _params(args["channel_1"])["message_type"] == "sensor_msgs/msg/JointState"
    assert spec.statuses[-1] == "recorder: recording"
    assert "channel_2: relay" in spec.statuses


def test_the_metadata_holds_the_layout_and_the_exact_gain_margin(tmp_path):
    spec = StructureSpec(time_mode="lockstep", record=str(tmp_path / "run.mcap"))
    data = json.loads(write_metadata(spec, tmp_path).read_text())
    assert data["system"] == "structure"
    assert data["layout"] == {"actuator": 4, "sensors": [{"storey": 4, "weight": 1.0,
                                                           "delay": 0.018}]}  # fmt: skip
    # Document 001 Ex. 6.1 (T4 = 0.018 s) on the damped frame: the exact μ* of the layout,
    # which tests/test_structure_theory.py checks against the paper's 37.9 (undamped).
    assert data["prediction"]["mu_star"] == pytest.approx(42.950, abs=1e-3)
