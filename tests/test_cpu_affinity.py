"""CPU affinity of a wall run's nodes: the spec's forms, their validation, the taskset prefix."""

from __future__ import annotations

import argparse
import os
import shutil

import pytest

from ncs_testbed.cli import run as run_cli
from ncs_testbed.spec import (
    LOOP_NODE_NAMES,
    LoopSpec,
    SpecError,
    affinity_prefix,
    cpu_list,
    resolve_cpu_affinity,
    usable_cpus,
)

LOOP = ("dc_motor_sim", "pi_controller", "feedback", "feedforward")
TWO = (0, 1)


def test_cpu_list_taskset_syntax():
    assert cpu_list("0") == (0,)
    assert cpu_list("3,0-2") == (0, 1, 2, 3)
    assert cpu_list(" 1 , 1 ") == (1,)
    assert cpu_list([2, 0, 2]) == (0, 2)


@pytest.mark.parametrize(
    ("value", "reason"),
    [
        ("", "not a CPU number"),
        ("a", "not a CPU number"),
        ("2-1", "decreasing"),
        ("-1", "not a CPU number"),
        ([], "empty"),
        ([-1], "not a CPU number"),
        ([True], "not a CPU number"),
        ([0.5], "not a CPU number"),
        (3, "string or a sequence"),
    ],
)
def test_cpu_list_refuses(value, reason):
    with pytest.raises(SpecError, match=reason):
        cpu_list(value)


def test_spread_on_two_cpus():
    # The motor alone on CPU 1; controller, relays and recorder share CPU 0.
    got = resolve_cpu_affinity("spread", LOOP_NODE_NAMES, TWO)
    assert got == {
        "recorder": (0,),
        "dc_motor_sim": (1,),
        "pi_controller": (0,),
        "feedback": (0,),
        "feedforward": (0,),
    }


def test_spread_on_four_cpus_keeps_the_motor_alone():
    got = resolve_cpu_affinity("spread", LOOP, (0, 1, 2, 3))
    assert got["dc_motor_sim"] == (3,)
    assert {got[n] for n in LOOP if n != "dc_motor_sim"} == {(0, 1, 2)}


def test_spread_needs_two_cpus():
    with pytest.raises(SpecError, match="at least 2 usable CPUs"):
        resolve_cpu_affinity("spread", LOOP, (0,))


def test_mapping_and_text_forms_agree():
    text = resolve_cpu_affinity("dc_motor_sim=1; *=0", LOOP, TWO)
    mapping = resolve_cpu_affinity({"dc_motor_sim": [1], "*": "0"}, LOOP, TWO)
    assert text == mapping == resolve_cpu_affinity("spread", LOOP, TWO)


def test_unnamed_nodes_stay_unpinned_without_a_star():
    assert resolve_cpu_affinity({"feedback": "0-1"}, LOOP, TWO) == {"feedback": (0, 1)}


def test_none_pins_nothing():
    assert resolve_cpu_affinity(None, LOOP, TWO) == {}


@pytest.mark.parametrize(
    ("affinity", "reason"),
    [
        ("packed", "not a preset"),
        ({"motor": "0"}, "not a node of this run"),
        ({"recorder": "0"}, "not a node of this run"),  # LOOP has no recorder
        ({"dc_motor_sim": "2"}, "CPU 2 of dc_motor_sim is not usable"),
        ("dc_motor_sim=1;dc_motor_sim=0", "given twice"),
        ("dc_motor_sim", "not a preset"),
        ("dc_motor_sim=1;pi_controller", "not NODE=CPUS"),
        (";", "not a preset"),
        ("=0", "not NODE=CPUS"),
        (["dc_motor_sim"], "must be None, a preset name or a mapping"),
    ],
)
def test_resolve_refuses(affinity, reason):
    with pytest.raises(SpecError, match=reason):
        resolve_cpu_affinity(affinity, LOOP, TWO)


def test_node_names_are_those_of_the_launch():
    spec = LoopSpec(record="/tmp/x.mcap")
    assert tuple(name for name, _, _ in spec.nodes()) == LOOP_NODE_NAMES


def test_spec_validates_against_this_host():
    usable = usable_cpus()
    beyond = max(usable) + 1
    with pytest.raises(SpecError, match=f"CPU {beyond} of dc_motor_sim is not usable"):
        LoopSpec(cpu_affinity={"dc_motor_sim": [beyond]}).validate()
    LoopSpec(cpu_affinity={"*": [usable[0]]}).validate()


def test_spec_refuses_affinity_in_lockstep():
    with pytest.raises(SpecError, match="wall-clock runs only"):
        LoopSpec(time_mode="lockstep", cpu_affinity={"*": [usable_cpus()[0]]}).validate()


def test_recorder_is_pinned_only_when_recording():
    cpu = usable_cpus()[0]
    assert "recorder" not in LoopSpec(cpu_affinity={"*": [cpu]}).cpu_affinity_map()
    recorded = LoopSpec(cpu_affinity={"*": [cpu]}, record="/tmp/x.mcap")
    assert recorded.cpu_affinity_map()["recorder"] == (cpu,)
    with pytest.raises(SpecError, match="not a node of this run"):
        LoopSpec(cpu_affinity={"recorder": [cpu]}).validate()


@pytest.mark.skipif(shutil.which("taskset") is None, reason="needs taskset (util-linux)")
def test_prefix_is_taskset_with_ranges():
    assert affinity_prefix((0, 1, 2, 5))[1:] == ["-c", "0-2,5"]
    assert affinity_prefix([3])[1:] == ["-c", "3"]
    assert os.path.basename(affinity_prefix([0])[0]) == "taskset"


@pytest.mark.skipif(shutil.which("taskset") is None, reason="needs taskset (util-linux)")
def test_spec_prefix_per_node():
    cpu = usable_cpus()[0]
    spec = LoopSpec(cpu_affinity={"feedback": [cpu]})
    assert spec.affinity_prefix("feedback")[1:] == ["-c", str(cpu)]
    assert spec.affinity_prefix("dc_motor_sim") == []
    assert LoopSpec().affinity_prefix("feedback") == []


def test_prefix_without_taskset(monkeypatch):
    monkeypatch.setattr("ncs_testbed.spec.shutil.which", lambda name: None)
    with pytest.raises(SpecError, match="needs the taskset command"):
        affinity_prefix([0])


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    run_cli.register(parser.add_subparsers())
    return parser.parse_args(["run", *argv])


def test_cli_passes_the_option_through():
    cpu = usable_cpus()[0]
    spec = run_cli.spec_from_args(_parse(["--cpu-affinity", f"dc_motor_sim={cpu}"]))
    assert spec.cpu_affinity_map() == {"dc_motor_sim": (cpu,)}
    assert run_cli.spec_from_args(_parse([])).cpu_affinity is None


def test_cli_refuses_a_bad_value_before_starting():
    with pytest.raises(SpecError, match="not a preset"):
        run_cli.spec_from_args(_parse(["--cpu-affinity", "packed"]))
