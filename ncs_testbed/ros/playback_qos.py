"""The QoS a replay offers on a topic: the one its recording's publishers offered.

``ros2 bag play`` offers, per topic, the QoS that the recorded publishers offered (the channel
metadata ``offered_qos_profiles``, see :mod:`ncs_testbed.recording.qos`), so that every
subscriber that matched the original publishers matches the replay too: a transient-local
subscriber needs a transient-local offer, and a best-effort offer never matches a reliable
subscriber. This module applies rosbag2's rule (``Rosbag2QoS::adapt_offer_to_recorded_offers``
in ``rosbag2_transport/src/rosbag2_transport/qos.cpp``):

- no recorded offer: the fallback profile;
- all offers effectively the same (reliability, durability, deadline, lifespan, liveliness and
  its lease duration): that profile;
- offers that differ: the fallback profile, since no single offer matches what each
  original publisher matched.

The fallback, :func:`fallback_qos`, is reliable, volatile, keep-last :data:`FALLBACK_DEPTH`,
what the replay offered before it read the metadata. History and depth are not visible in
the ROS graph (a recorder sees ``unknown`` and depth 0), so an offer without a usable
keep-last depth also gets :data:`FALLBACK_DEPTH`; a deep queue lets a reliable subscriber that
lags behind a fast replay (``rate`` > 1) catch up instead of losing samples.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from rclpy.duration import Duration, Infinite
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from ncs_testbed.recording.qos import (
    DURABILITY,
    HISTORY,
    LIVELINESS,
    RELIABILITY,
    normalize_profile,
)

__all__ = ["FALLBACK_DEPTH", "fallback_qos", "offer_for", "playback_qos", "qos_from_profile"]

FALLBACK_DEPTH = 1000
_NS = 1_000_000_000
_MAX_NS = 2**63 - 1  # RMW_DURATION_INFINITE in ns
# The policies that decide matching (rosbag2's all_profiles_effectively_same).
_MATCHING = (
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
)


def fallback_qos() -> QoSProfile:
    """Reliable, volatile, keep-last :data:`FALLBACK_DEPTH` (a new object each call)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=FALLBACK_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def _number(table: dict[int, str], name: str) -> int:
    return {v: k for k, v in table.items()}[name]


def _duration(split: Mapping[str, int]) -> Duration:
    """``{sec, nsec}`` → Duration; anything at or past RMW_DURATION_INFINITE is infinite."""
    ns = split["sec"] * _NS + split["nsec"]
    return Infinite if ns >= _MAX_NS else Duration(nanoseconds=ns)


def qos_from_profile(profile: Mapping[str, Any]) -> QoSProfile:
    """One recorded profile (rosbag2's form, names or rmw integers) as an rclpy QoSProfile.

    ``unknown`` policies (what the graph reports where a middleware does not tell) become
    ``system_default``; the same holds for the liveliness ``manual_by_node``, which rclpy
    no longer offers. Durations of 0 keep rmw's default (unspecified).

    Raises
    ------
    ncs_testbed.recording.schema.RecordingError
        An unknown key or policy, or a number out of range.
    """
    p = normalize_profile(profile)
    history = HistoryPolicy(_number(HISTORY, p["history"]))
    if history == HistoryPolicy.KEEP_ALL:
        depth = p["depth"] or FALLBACK_DEPTH
    else:
        history, depth = HistoryPolicy.KEEP_LAST, p["depth"] or FALLBACK_DEPTH
    policies = {}
    for key, table, enum in (
        ("reliability", RELIABILITY, ReliabilityPolicy),
        ("durability", DURABILITY, DurabilityPolicy),
        ("liveliness", LIVELINESS, LivelinessPolicy),
    ):
        name = p[key]
        known = name not in ("unknown", "manual_by_node")
        policies[key] = enum(_number(table, name)) if known else enum.SYSTEM_DEFAULT
    return QoSProfile(
        history=history,
        depth=depth,
        **policies,
        deadline=_duration(p["deadline"]),
        lifespan=_duration(p["lifespan"]),
        liveliness_lease_duration=_duration(p["liveliness_lease_duration"]),
        avoid_ros_namespace_conventions=p["avoid_ros_namespace_conventions"],
    )


def offer_for(profiles: Sequence[Mapping[str, Any]]) -> tuple[QoSProfile, str]:
    """The QoS to offer for these recorded offers, and why (``recorded``, ``none``, ``mixed``).

    Parameters
    ----------
    profiles : sequence of mapping
        The parsed ``offered_qos_profiles`` of one channel.

    Returns
    -------
    (rclpy.qos.QoSProfile, str)
        The profile, and ``recorded`` when it is the recorded offer, ``none`` when there was
        no offer, ``mixed`` when the offers differ (both give :func:`fallback_qos`).
    """
    if not profiles:
        return fallback_qos(), "none"
    normalized = [normalize_profile(p) for p in profiles]
    first = normalized[0]
    if any(any(p[k] != first[k] for k in _MATCHING) for p in normalized[1:]):
        return fallback_qos(), "mixed"
    return qos_from_profile(first), "recorded"


def playback_qos(profiles: Sequence[Mapping[str, Any]]) -> QoSProfile:
    """The QoS to offer for these recorded offers (see :func:`offer_for`)."""
    return offer_for(profiles)[0]
