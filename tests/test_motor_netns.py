"""The two-host wall layout's options: the motor's network namespace, checked before any run."""

from __future__ import annotations

import argparse

import pytest

from ncs_testbed.cli import onset_cmd
from ncs_testbed.ros import netns
from ncs_testbed.ros.netns import netns_prefix


@pytest.fixture
def named(tmp_path, monkeypatch):
    """A directory standing in for /run/netns, holding one namespace, ``hostA``."""
    (tmp_path / "hostA").touch()
    monkeypatch.setattr(netns, "_NETNS_DIR", str(tmp_path))
    return "hostA"


def test_an_existing_namespace_gives_the_ip_netns_exec_prefix(named):
    assert netns_prefix(named) == ["ip", "netns", "exec", "hostA"]


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("", "plain name"),
        ("../etc", "plain name"),
        ("a/b", "plain name"),
        ("..", "plain name"),
        ("hostB", "no network namespace 'hostB'"),
    ],
)
def test_other_names_are_refused_with_a_reason(named, name, match):
    with pytest.raises(ValueError, match=match):
        netns_prefix(name)


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    onset_cmd.register(parser.add_subparsers())
    return parser.parse_args(["onset", *argv])


def test_onset_runs_the_motor_in_the_named_namespace(named):
    settings = onset_cmd.settings_from_args(_args("--time-mode", "wall", "--motor-netns", named))
    assert settings.motor_netns == "hostA"
    assert onset_cmd.settings_from_args(_args("--time-mode", "wall")).motor_netns is None


def test_onset_refuses_a_namespace_in_lockstep_or_one_that_does_not_exist(named):
    with pytest.raises(ValueError, match="needs --time-mode wall"):
        onset_cmd.settings_from_args(_args("--motor-netns", named))
    with pytest.raises(ValueError, match="no network namespace 'hostB'"):
        onset_cmd.settings_from_args(_args("--time-mode", "wall", "--motor-netns", "hostB"))
