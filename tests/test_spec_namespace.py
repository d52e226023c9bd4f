"""LoopSpec.namespace: validated as a ROS namespace, and applied to every node and the owner."""

from __future__ import annotations

import pytest

from ncs_testbed.spec import LoopSpec, SpecError, validate_namespace


@pytest.mark.parametrize(
    ("given", "absolute"),
    [("", ""), ("/", ""), ("testns", "/testns"), ("/testns", "/testns"), ("a/b_2", "/a/b_2"),
     ("_hidden", "/_hidden")],
)  # fmt: skip
def test_legal_namespaces(given, absolute):
    assert validate_namespace(given) == absolute
    LoopSpec(namespace=given).validate()


@pytest.mark.parametrize("bad", ["1a", "a//b", "a/", "~a", "a b", "a-b", "{ns}", "a/2b", 7])
def test_illegal_namespaces_are_refused(bad):
    with pytest.raises(SpecError, match="namespace"):
        LoopSpec(namespace=bad).validate()


def test_root_namespace_adds_no_remapping():
    for _, _, args in LoopSpec(time_mode="lockstep", record="/tmp/x.mcap").nodes():
        assert not any(a.startswith("__ns:=") for a in args)


@pytest.mark.parametrize("mode", ["wall", "lockstep"])
def test_every_node_runs_in_the_namespace(mode):
    nodes = LoopSpec(time_mode=mode, namespace="testns", record="/tmp/x.mcap").nodes()
    assert len(nodes) == (6 if mode == "lockstep" else 5)
    for name, _, args in nodes:
        assert args[-2:] == ["-r", "__ns:=/testns"], name


def test_the_owner_expects_the_namespaced_participants():
    nodes = LoopSpec(time_mode="lockstep", namespace="/a/b", record="/tmp/x.mcap").nodes()
    owner = nodes[0][2]
    assert nodes[0][0] == "lockstep_clock"
    wanted = "participants:=['/a/b/recorder','/a/b/dc_motor_sim','/a/b/pi_controller'," \
        "'/a/b/feedback','/a/b/feedforward']"  # fmt: skip
    assert wanted in owner
