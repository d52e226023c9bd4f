"""Several "hosts" on one machine: network namespaces joined by veth pairs.

:func:`namespace_pair` makes two namespaces joined by one veth pair; :func:`namespace_star`
makes a hub namespace joined to each of several leaf namespaces by a veth pair of its own (a
scheduler in the hub, a worker in each leaf: the leaves reach the hub, not each other).

Each namespace holds one end of the veth, with an address of a private /30 that exists only
inside the two namespaces, so nothing this module sets up can send traffic anywhere else. A
process joins a namespace through the command prefix ``ip netns exec NAME`` (see
:meth:`NamespacePair.exec_prefix`), which :class:`~ncs_testbed.ros.processes.ProcessGroup`
prepends to a node's command line.

DDS discovery (Fast DDS SPDP) multicasts to 239.255.0.1. Measured here: Fast DDS discovers
across the veth with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` even without a multicast route
(it picks the outgoing interface of each multicast socket itself), and never with
``LOCALHOST``. A route for 224.0.0.0/4 via the veth is still added in each namespace, so that
any socket that relies on the routing table (another DDS, a test tool) reaches the peer too.

Needs root (CAP_NET_ADMIN and CAP_SYS_ADMIN) and iproute2; :func:`netns_unavailable_reason`
says why it cannot be used, by actually trying.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass

__all__ = [
    "NamespacePair",
    "NamespaceStar",
    "NetnsError",
    "namespace_pair",
    "namespace_star",
    "netns_prefix",
    "netns_unavailable_reason",
]

# Private /30 used inside the namespaces only: .1 in the first, .2 in the second. Every pair
# lives in namespaces of its own, so pairs that exist at the same time do not conflict.
_ADDRESS_A = "10.213.0.1"
_ADDRESS_B = "10.213.0.2"
_PREFIX_LENGTH = 30
_INTERFACE = "ncs0"  # the same name in both namespaces: interface names are per namespace
_MULTICAST = "224.0.0.0/4"
_TIMEOUT_S = 10.0  # every ip call; ip itself never blocks for long, this only bounds a hang
_counter = itertools.count()


class NetnsError(RuntimeError):
    """An ``ip`` command that sets up or removes the namespaces failed."""


_NETNS_DIR = "/run/netns"  # where ``ip netns add`` puts a named namespace


def netns_prefix(name: str) -> list[str]:
    """Command prefix that runs a program in the existing named network namespace ``name``.

    Raises
    ------
    ValueError
        If ``name`` is not a plain name (no ``/``, not ``.`` or ``..``), or no such
        namespace exists (``ip netns list`` names the ones that do).
    """
    if (
        not isinstance(name, str)
        or not name
        or "/" in name
        or name in (".", "..")
        or ("\0" in name)
    ):
        raise ValueError(f"a network namespace name must be a plain name, got {name!r}")
    if not os.path.exists(os.path.join(_NETNS_DIR, name)):
        raise ValueError(f"no network namespace {name!r} (see ip netns list)")
    return ["ip", "netns", "exec", name]


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    """Run ``ip ARGS`` with a deadline; never raises for a non-zero exit."""
    return subprocess.run(
        ["ip", *args], capture_output=True, text=True, timeout=_TIMEOUT_S, check=False
    )


def _ip_checked(*args: str) -> str:
    """Run ``ip ARGS``; raise NetnsError with its stderr if it fails. Returns stdout."""
    done = _ip(*args)
    if done.returncode != 0:
        raise NetnsError(f"ip {' '.join(args)} failed: {done.stderr.strip() or done.returncode}")
    return done.stdout


def netns_unavailable_reason() -> str | None:
    """Why two network namespaces joined by a veth cannot be created here, or None if they can.

    The check is real: it creates a throw-away namespace with a veth pair inside it, runs a
    command in it with ``ip netns exec``, and deletes it again. A container without
    CAP_SYS_ADMIN, for example, passes the root check but fails here.

    Returns
    -------
    str or None
        A reason fit for ``pytest.skip``, or None.
    """
    if not sys.platform.startswith("linux"):
        return f"network namespaces need Linux, this is {sys.platform}"
    if os.geteuid() != 0:
        return f"network namespaces need root, running as uid {os.geteuid()}"
    if shutil.which("ip") is None:
        return "the ip binary (iproute2) is not on PATH"
    name = f"ncs-probe-{os.getpid()}-{next(_counter)}"
    try:
        done = _ip("netns", "add", name)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"ip netns add failed: {exc}"
    if done.returncode != 0:
        return f"ip netns add failed: {done.stderr.strip() or done.returncode}"
    steps = [
        # Both ends inside the probe namespace: nothing appears in the root namespace.
        ("-n", name, "link", "add", "p0", "type", "veth", "peer", "name", "p1"),
        # Needs a private mount namespace and a /sys remount (CAP_SYS_ADMIN).
        ("netns", "exec", name, "ip", "link", "set", "lo", "up"),
    ]
    try:
        for step in steps:
            try:
                done = _ip(*step)
            except (OSError, subprocess.TimeoutExpired) as exc:
                return f"ip {' '.join(step)} failed: {exc}"
            if done.returncode != 0:
                return f"ip {' '.join(step)} failed: {done.stderr.strip() or done.returncode}"
        return None
    finally:
        failures = _delete([name])
        if failures:  # should not happen; the probe must not leave a namespace unnoticed
            raise NetnsError("could not delete probe namespace " + "; ".join(failures))


@dataclass(frozen=True)
class NamespacePair:
    """Two network namespaces, ``a`` and ``b``, joined by a veth pair.

    Attributes
    ----------
    a, b : str
        Namespace names (as ``ip netns list`` shows them).
    address_a, address_b : str
        IPv4 address of the veth end in ``a`` and in ``b``.
    prefix_length : int
        Prefix length of the link's subnet.
    interface : str
        Name of the veth end in each namespace.
    """

    a: str
    b: str
    address_a: str
    address_b: str
    prefix_length: int
    interface: str

    @property
    def names(self) -> tuple[str, str]:
        """Both namespace names."""
        return (self.a, self.b)

    def exec_prefix(self, namespace: str) -> list[str]:
        """Command prefix that runs a program inside ``namespace``."""
        if namespace not in self.names:
            raise ValueError(f"{namespace!r} is not one of {self.names}")
        return netns_prefix(namespace)

    def inode(self, namespace: str) -> int:
        """Inode of the namespace; equals ``os.stat(f"/proc/{pid}/ns/net").st_ino`` of members."""
        if namespace not in self.names:
            raise ValueError(f"{namespace!r} is not one of {self.names}")
        return os.stat(f"/run/netns/{namespace}").st_ino

    def link_statistics(self, namespace: str) -> dict[str, int]:
        """Packet and byte counters of the veth end in ``namespace`` (``rx_packets`` etc.)."""
        out = _ip_checked("-n", namespace, "-j", "-s", "link", "show", "dev", self.interface)
        stats = json.loads(out)[0]["stats64"]
        return {
            f"{direction}_{key}": int(stats[direction][key])
            for direction in ("rx", "tx")
            for key in ("packets", "bytes")
        }


def _configure(
    name: str, address: str, interface: str = _INTERFACE, *, multicast_route: bool = True
) -> None:
    """Address, bring up and route multicast on the veth end and lo inside ``name``."""
    _ip_checked("-n", name, "addr", "add", f"{address}/{_PREFIX_LENGTH}", "dev", interface)
    # lo: DDS participants in the same namespace also talk over loopback.
    _ip_checked("-n", name, "link", "set", "dev", "lo", "up")
    _ip_checked("-n", name, "link", "set", "dev", interface, "multicast", "on", "up")
    if multicast_route:
        # SPDP discovery is multicast (239.255.0.1); without this route a socket that does not
        # choose its multicast interface itself gets ENETUNREACH (there is no default route).
        _ip_checked("-n", name, "route", "add", _MULTICAST, "dev", interface)


def _delete(names: list[str]) -> list[str]:
    """Delete the namespaces; returns a description of each deletion that failed."""
    failures = []
    for name in names:
        try:
            done = _ip("netns", "del", name)
        except (OSError, subprocess.TimeoutExpired) as exc:
            failures.append(f"{name}: {exc}")
            continue
        if done.returncode != 0:
            failures.append(f"{name}: {done.stderr.strip() or done.returncode}")
    return failures


@contextlib.contextmanager
def namespace_pair(tag: str = "ncs") -> Iterator[NamespacePair]:
    """Create two network namespaces joined by a veth pair; always delete them afterwards.

    The names are ``<tag>-<pid>-<n>-a`` and ``...-b``: the pid makes them unique on the
    machine, ``n`` within this process, and both say which process owns a leftover after a
    SIGKILL (the only exit that skips the cleanup).

    Deleting a namespace while processes still run in it only removes its name: the kernel
    frees it (and the veth) when the last of them exits. Stop the processes first.

    Parameters
    ----------
    tag : str
        Prefix of the namespace names.

    Yields
    ------
    NamespacePair

    Raises
    ------
    NetnsError
        If a namespace cannot be created or configured (after deleting what was created), or
        if a namespace cannot be deleted at the end of an otherwise successful block.
    """
    stem = f"{tag}-{os.getpid()}-{next(_counter)}"
    pair = NamespacePair(
        a=f"{stem}-a",
        b=f"{stem}-b",
        address_a=_ADDRESS_A,
        address_b=_ADDRESS_B,
        prefix_length=_PREFIX_LENGTH,
        interface=_INTERFACE,
    )
    created: list[str] = []
    try:
        for name in pair.names:
            _ip_checked("netns", "add", name)
            created.append(name)
        # Both ends are created directly inside their namespaces, so the veth never exists
        # in the root namespace (no name clash with other runs, nothing routable from it).
        _ip_checked(
            "link", "add", _INTERFACE, "netns", pair.a,
            "type", "veth", "peer", "name", _INTERFACE, "netns", pair.b,
        )  # fmt: skip
        _configure(pair.a, pair.address_a)
        _configure(pair.b, pair.address_b)
        yield pair
    except BaseException:
        # Best effort: the error that got us here matters more than a failed deletion.
        _delete(created)
        raise
    failures = _delete(created)
    if failures:
        raise NetnsError("could not delete network namespaces: " + "; ".join(failures))


@dataclass(frozen=True)
class NamespaceStar:
    """A hub namespace joined to each leaf namespace by a veth pair of its own.

    Leaf k (from 0) and the hub share the private /30 ``10.213.<k+1>.0``: the hub's end,
    ``ncs<k+1>``, is ``.1``, the leaf's end, ``ncs0``, is ``.2``. The hub does not forward, so
    the leaves reach the hub and not each other.

    Attributes
    ----------
    hub : str
        The hub's namespace name.
    leaves : tuple of str
        The leaves' namespace names.
    hub_addresses : tuple of str
        The hub's IPv4 address on the link to each leaf.
    leaf_addresses : tuple of str
        Each leaf's IPv4 address.
    """

    hub: str
    leaves: tuple[str, ...]
    hub_addresses: tuple[str, ...]
    leaf_addresses: tuple[str, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """Every namespace name, the hub first."""
        return (self.hub, *self.leaves)

    def exec_prefix(self, namespace: str) -> list[str]:
        """Command prefix that runs a program inside ``namespace``."""
        if namespace not in self.names:
            raise ValueError(f"{namespace!r} is not one of {self.names}")
        return netns_prefix(namespace)

    def inode(self, namespace: str) -> int:
        """Inode of the namespace; equals ``os.stat(f"/proc/{pid}/ns/net").st_ino`` of members."""
        if namespace not in self.names:
            raise ValueError(f"{namespace!r} is not one of {self.names}")
        return os.stat(f"/run/netns/{namespace}").st_ino

    def link_statistics(self, leaf: str) -> dict[str, int]:
        """Packet and byte counters of ``leaf``'s end of its link to the hub (``rx_packets``...)."""
        if leaf not in self.leaves:
            raise ValueError(f"{leaf!r} is not one of {self.leaves}")
        out = _ip_checked("-n", leaf, "-j", "-s", "link", "show", "dev", _INTERFACE)
        stats = json.loads(out)[0]["stats64"]
        return {
            f"{direction}_{key}": int(stats[direction][key])
            for direction in ("rx", "tx")
            for key in ("packets", "bytes")
        }


@contextlib.contextmanager
def namespace_star(count: int = 2, tag: str = "ncs") -> Iterator[NamespaceStar]:
    """Create a hub and ``count`` leaf namespaces, each leaf joined to the hub; delete them after.

    The names are ``<tag>-<pid>-<n>-hub`` and ``...-<k>`` (k = 1..count), unique on the machine
    as :func:`namespace_pair`'s are. Stop the processes in them before the block ends.

    Parameters
    ----------
    count : int
        Number of leaves, 1..250.
    tag : str
        Prefix of the namespace names.

    Yields
    ------
    NamespaceStar

    Raises
    ------
    NetnsError
        If a namespace cannot be created, configured or deleted (as :func:`namespace_pair`).
    ValueError
        For a ``count`` outside 1..250.
    """
    if not (isinstance(count, int) and 1 <= count <= 250):
        raise ValueError(f"count must be an int in 1..250, got {count!r}")
    stem = f"{tag}-{os.getpid()}-{next(_counter)}"
    star = NamespaceStar(
        hub=f"{stem}-hub",
        leaves=tuple(f"{stem}-{k}" for k in range(1, count + 1)),
        hub_addresses=tuple(f"10.213.{k}.1" for k in range(1, count + 1)),
        leaf_addresses=tuple(f"10.213.{k}.2" for k in range(1, count + 1)),
    )
    created: list[str] = []
    try:
        for name in star.names:
            _ip_checked("netns", "add", name)
            created.append(name)
        for k, leaf in enumerate(star.leaves, start=1):
            hub_end = f"ncs{k}"
            # Both ends created inside their namespaces, as for a pair.
            _ip_checked(
                "link", "add", hub_end, "netns", star.hub,
                "type", "veth", "peer", "name", _INTERFACE, "netns", leaf,
            )  # fmt: skip
            # The hub has one link per leaf: no single interface for multicast to take.
            _configure(star.hub, star.hub_addresses[k - 1], hub_end, multicast_route=False)
            _configure(leaf, star.leaf_addresses[k - 1])
        yield star
    except BaseException:
        _delete(created)
        raise
    failures = _delete(created)
    if failures:
        raise NetnsError("could not delete network namespaces: " + "; ".join(failures))
