"""The isolated environment of a run.

Domain claims: only 1..101, one lock file per domain, released even by SIGKILL. The DDS
configuration: no shared memory, traffic on loopback for a local run.
"""

import contextlib
import os
import subprocess
import sys
from xml.etree import ElementTree

import pytest

from ncs_testbed.ros import environment
from ncs_testbed.ros.environment import (
    DOMAIN_RANGE,
    FASTDDS_PROFILE,
    DomainError,
    claim_domain,
    ros_environment,
)


@pytest.fixture
def lock_dir(tmp_path, monkeypatch):
    # A private folder: the machine's real one is shared with every other run.
    monkeypatch.setattr(environment, "_LOCK_DIR", tmp_path / "domains")
    return tmp_path / "domains"


def test_range_is_the_linux_safe_one_without_the_default_domain():
    assert range(1, 102) == DOMAIN_RANGE


def test_every_domain_once_then_none_and_one_file_per_domain(lock_dir):
    with contextlib.ExitStack() as stack:
        held = [stack.enter_context(claim_domain()) for _ in DOMAIN_RANGE]
        assert sorted(held) == list(DOMAIN_RANGE)
        with pytest.raises(DomainError, match=r"every ROS_DOMAIN_ID in 1\.\.101"), claim_domain():
            pass
    # Claim again after release: the files are reused, none is added.
    for _ in range(3):
        with claim_domain():
            pass
    names = sorted(p.name for p in lock_dir.iterdir())
    assert names == sorted(f"{d}.lock" for d in DOMAIN_RANGE)


@pytest.mark.parametrize("bad", [0, 102, 232, -1, 5.0, True, "5"])
def test_preferred_outside_the_range_is_refused_before_any_file(lock_dir, bad):
    with pytest.raises(DomainError, match=r"must be an int in 1\.\.101"), claim_domain(bad):
        pass
    assert not lock_dir.exists() or not any(lock_dir.iterdir())


def test_preferred_domain_held_is_named(lock_dir):
    with claim_domain(7) as d, pytest.raises(DomainError, match="7 is held"), claim_domain(7):
        pass
    assert d == 7


def test_claim_of_a_sigkilled_holder_is_free_again(lock_dir):
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time\n"
         "from pathlib import Path\n"
         "from ncs_testbed.ros import environment\n"
         f"environment._LOCK_DIR = Path({str(lock_dir)!r})\n"
         "with environment.claim_domain(42):\n"
         "    print('held', flush=True)\n"
         "    time.sleep(60)\n"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(DomainError, match="42 is held"), claim_domain(42):
            pass
        holder.kill()
        holder.wait(timeout=10)
        with claim_domain(42) as d:
            assert d == 42
    finally:
        holder.kill()
        holder.wait(timeout=10)
        holder.stdout.close()


# -- the DDS configuration of a run: no shared memory ------------------------------------------

_NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_a_local_run_selects_the_shipped_profile_not_rmw_localhost(tmp_path):
    # rmw_fastrtps's LOCALHOST installs the shared-memory transport whatever else is set, and
    # ROS_LOCALHOST_ONLY=1 (deprecated) would select it; a profile of the user's is not used.
    base = {"ROS_LOCALHOST_ONLY": "1", "FASTRTPS_DEFAULT_PROFILES_FILE": "/elsewhere.xml"}
    env = ros_environment(7, tmp_path / "log", base=base)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert "ROS_LOCALHOST_ONLY" not in env
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(FASTDDS_PROFILE)
    assert FASTDDS_PROFILE.is_file()
    # Nor a DEFAULT_FASTRTPS_PROFILES.xml that happens to be in the working directory.
    assert env["SKIP_DEFAULT_XML_FILE"] == "1"
    assert env["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"


def test_a_subnet_run_has_the_builtin_udp_transport_only(tmp_path):
    base = {"FASTRTPS_DEFAULT_PROFILES_FILE": str(FASTDDS_PROFILE), "ROS_LOCALHOST_ONLY": "1"}
    env = ros_environment(7, tmp_path / "log", localhost_only=False, base=base)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in env
    assert "ROS_LOCALHOST_ONLY" not in env
    assert env["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"


def test_the_profile_is_loopback_udp_only_without_data_sharing():
    root = ElementTree.parse(FASTDDS_PROFILE).getroot()
    profiles = root.find("p:profiles", _NS)
    participant = profiles.find("p:participant[@is_default_profile='true']", _NS)
    rtps = participant.find("p:rtps", _NS)
    assert rtps.findtext("p:useBuiltinTransports", namespaces=_NS) == "false"
    used = [t.text for t in rtps.findall("p:userTransports/p:transport_id", _NS)]
    descriptors = {
        d.findtext("p:transport_id", namespaces=_NS): d
        for d in profiles.findall("p:transport_descriptors/p:transport_descriptor", _NS)
    }
    assert used
    assert set(used) <= set(descriptors)
    for name in used:
        assert descriptors[name].findtext("p:type", namespaces=_NS) == "UDPv4"
        allowed = [a.text for a in descriptors[name].findall("p:interfaceWhiteList/p:address", _NS)]
        assert allowed == ["127.0.0.1"]
    builtin = rtps.find("p:builtin", _NS)
    assert builtin.find("p:metatrafficMulticastLocatorList", _NS) is None
    for path in ("p:metatrafficUnicastLocatorList", "p:initialPeersList"):
        addresses = [a.text for a in builtin.findall(f"{path}/p:locator/p:udpv4/p:address", _NS)]
        assert addresses == ["127.0.0.1"], path
    for kind in ("data_writer", "data_reader"):
        assert profiles.find(f"p:{kind}[@is_default_profile='true']", _NS) is not None, kind
        # Every profile, the default and the ones named after a topic (which replace it for
        # that topic's endpoints), keeps data sharing off.
        for profile in profiles.findall(f"p:{kind}", _NS):
            sharing = profile.findtext("p:qos/p:data_sharing/p:kind", namespaces=_NS)
            assert sharing == "OFF", (kind, profile.get("profile_name"))


def test_dds_environ_applies_the_run_variables_and_removes_the_others(monkeypatch, tmp_path):
    from ncs_testbed.ros.session import dds_environ

    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "1")
    monkeypatch.setenv("ROS_DOMAIN_ID", "3")
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.delenv("SKIP_DEFAULT_XML_FILE", raising=False)
    env = ros_environment(9, tmp_path / "log")
    with dds_environ(env):
        assert os.environ["ROS_DOMAIN_ID"] == "9"
        assert "ROS_LOCALHOST_ONLY" not in os.environ
        assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(FASTDDS_PROFILE)
        assert os.environ["SKIP_DEFAULT_XML_FILE"] == "1"
    assert os.environ["ROS_DOMAIN_ID"] == "3"
    assert os.environ["ROS_LOCALHOST_ONLY"] == "1"
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in os.environ
    assert "SKIP_DEFAULT_XML_FILE" not in os.environ
