"""Domain claims: only 1..101, one lock file per domain, released even by SIGKILL."""

import contextlib
import subprocess
import sys

import pytest

from ncs_testbed.ros import environment
from ncs_testbed.ros.environment import DOMAIN_RANGE, DomainError, claim_domain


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
