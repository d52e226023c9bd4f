"""The ``offered_qos_profiles`` YAML of rosbag2 Jazzy (metadata version 9).

rosbag2 stores, per topic, the QoS profiles that the recorded publishers offered, so that
``ros2 bag play`` can offer the same. In Jazzy the MCAP storage plugin writes them in the
channel metadata as ``serialize_rclcpp_qos_vector(profiles)``, i.e. ``YAML::Dump`` of a
sequence of profiles encoded by ``YAML::convert<rclcpp::QoS>::encode(qos, version=9)``
(ros2/rosbag2: ``rosbag2_storage/src/rosbag2_storage/qos.cpp``,
``rosbag2_storage/include/rosbag2_storage/qos.hpp`` — default version 9 —, and
``rosbag2_storage_mcap/src/mcap_storage.cpp``, ``MCAPStorage::create_topic``).

From metadata version 9 on (PR ros2/rosbag2#1476) the policies are written as the names of
rmw's ``rmw_qos_*_policy_to_str`` (``keep_last``, ``reliable``, ``volatile``, ``automatic``, …,
``unknown``), no longer as integers; the durations are ``{sec, nsec}`` maps of ``rmw_time_t``.
Jazzy's reader tries an integer history first and falls back to the names, so both forms are
read back; this module writes the names, as rosbag2 Jazzy itself does.

Profile mappings
----------------
:func:`offered_qos_profiles_yaml` takes one plain mapping per offering publisher, with

==================================== ==========================================================
key                                  value
==================================== ==========================================================
``history``                          rclpy ``HistoryPolicy`` value — 0 system_default,
                                     1 keep_last, 2 keep_all, 3 unknown — or the name
``depth``                            int >= 0
``reliability``                      0 system_default, 1 reliable, 2 best_effort, 3 unknown,
                                     4 best_available — or the name
``durability``                       0 system_default, 1 transient_local, 2 volatile,
                                     3 unknown, 4 best_available — or the name
``deadline_ns``                      int ns (0 = unspecified, 2**63 - 1 = infinite)
``lifespan_ns``                      int ns
``liveliness``                       0 system_default, 1 automatic, 3 manual_by_topic,
                                     4 unknown, 5 best_available — or the name
``liveliness_lease_duration_ns``     int ns
``avoid_ros_namespace_conventions``  bool (default False)
==================================== ==========================================================

The integers are those of rmw's enums (``rmw/types.h``), which rclpy's ``QoSProfile``
policies carry: ``int(qos.reliability)`` etc. The durations may instead be given as rosbag2
does, ``deadline: {sec, nsec}`` (so a parsed profile can be written back). An rclpy
``QoSProfile`` converts with::

    {"history": int(q.history), "depth": q.depth, "reliability": int(q.reliability),
     "durability": int(q.durability), "deadline_ns": q.deadline.nanoseconds,
     "lifespan_ns": q.lifespan.nanoseconds, "liveliness": int(q.liveliness),
     "liveliness_lease_duration_ns": q.liveliness_lease_duration.nanoseconds,
     "avoid_ros_namespace_conventions": q.avoid_ros_namespace_conventions}
"""

from __future__ import annotations

import copy
import functools
import json
import operator
from collections.abc import Mapping, Sequence
from typing import Any

import yaml

from ncs_testbed.recording.schema import RecordingError

__all__ = [
    "DURABILITY",
    "HISTORY",
    "LIVELINESS",
    "RELIABILITY",
    "normalize_profile",
    "offered_qos_profiles_yaml",
    "parse_offered_qos_profiles",
    "profile_from_fields",
]

# rmw enum value -> the name rmw_qos_*_policy_to_str gives (UNKNOWN: rosbag2 writes "unknown").
HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY = {
    0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available",
}  # fmt: skip
DURABILITY = {
    0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available",
}  # fmt: skip
# 2 was RMW_QOS_POLICY_LIVELINESS_MANUAL_BY_NODE, deprecated and gone from rclpy's enum.
LIVELINESS = {
    0: "system_default", 1: "automatic", 2: "manual_by_node", 3: "manual_by_topic",
    4: "unknown", 5: "best_available",
}  # fmt: skip
_POLICIES = (
    ("history", HISTORY),
    ("reliability", RELIABILITY),
    ("durability", DURABILITY),
    ("liveliness", LIVELINESS),
)
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
# Key order of YAML::convert<rclcpp::QoS>::encode.
_ORDER = (
    "history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
    "liveliness_lease_duration", "avoid_ros_namespace_conventions",
)  # fmt: skip
_NS = 1_000_000_000
_MAX_NS = 2**63 - 1


def _policy(key: str, table: dict[int, str], value: Any) -> str:
    if isinstance(value, str):
        name = value.strip().lower()
        if name in table.values():
            return name
        raise RecordingError(
            f"QoS {key}: unknown policy {value!r} (one of {sorted(table.values())})"
        )
    try:
        number = operator.index(value)
    except TypeError:
        raise RecordingError(f"QoS {key}: {value!r} is neither a policy name nor an int") from None
    if isinstance(value, bool) or number not in table:
        raise RecordingError(f"QoS {key}: unknown policy value {value!r} (rmw: {table})")
    return table[number]


def _int(key: str, value: Any, maximum: int) -> int:
    if isinstance(value, bool):
        raise RecordingError(f"QoS {key}: {value!r} is not an integer")
    try:
        number = operator.index(value)
    except TypeError:
        raise RecordingError(f"QoS {key}: {value!r} is not an integer") from None
    if not 0 <= number <= maximum:
        raise RecordingError(f"QoS {key}: {number} is outside [0, {maximum}]")
    return number


def _duration(key: str, profile: Mapping[str, Any]) -> dict[str, int]:
    """``{sec, nsec}`` (rmw_time_t) from ``<key>_ns`` or an already split ``<key>`` map."""
    if f"{key}_ns" in profile:
        ns = _int(f"{key}_ns", profile[f"{key}_ns"], _MAX_NS)
        return {"sec": ns // _NS, "nsec": ns % _NS}
    split = profile.get(key, {"sec": 0, "nsec": 0})
    if not isinstance(split, Mapping) or set(split) != {"sec", "nsec"}:
        raise RecordingError(f"QoS {key}: expected {key}_ns or {{sec, nsec}}, got {split!r}")
    # rmw_time_t holds two uint64.
    return {
        "sec": _int(f"{key}.sec", split["sec"], 2**64 - 1),
        "nsec": _int(f"{key}.nsec", split["nsec"], 2**64 - 1),
    }


def normalize_profile(profile: Mapping[str, Any]) -> dict[str, Any]:
    """One profile in rosbag2's form: policy names, ``{sec, nsec}`` durations, rosbag2's order.

    Missing keys take rmw's system-default values (policy ``system_default``, depth 0,
    durations 0).

    Raises
    ------
    RecordingError
        Unknown key, unknown policy value, negative or non-integer number.
    """
    if not isinstance(profile, Mapping):
        raise RecordingError(f"QoS profile must be a mapping, got {type(profile).__name__}")
    known = set(_ORDER) | {f"{d}_ns" for d in _DURATIONS}
    unknown = sorted(set(profile) - known)
    if unknown:
        raise RecordingError(f"QoS profile: unknown keys {unknown} (known: {sorted(known)})")
    out: dict[str, Any] = {}
    for key in _ORDER:
        if key == "depth":
            out[key] = _int("depth", profile.get("depth", 0), 2**64 - 1)
        elif key == "avoid_ros_namespace_conventions":
            value = profile.get(key, False)
            if not isinstance(value, bool):
                raise RecordingError(f"QoS {key}: {value!r} is not a bool")
            out[key] = value
        elif key in _DURATIONS:
            out[key] = _duration(key, profile)
        else:
            table = dict(_POLICIES)[key]
            out[key] = _policy(key, table, profile.get(key, 0))
    return out


def profile_from_fields(
    history: int | str,
    depth: int,
    reliability: int | str,
    durability: int | str,
    deadline_ns: int,
    lifespan_ns: int,
    liveliness: int | str,
    liveliness_lease_ns: int,
    avoid_ros_namespace_conventions: bool = False,
) -> dict[str, Any]:
    """A profile in rosbag2's form from its fields (rmw integers or names; durations in ns).

    Examples
    --------
    >>> p = profile_from_fields(1, 10, 1, 2, 0, 0, 1, 0)
    >>> p["history"], p["reliability"], p["durability"], p["deadline"]
    ('keep_last', 'reliable', 'volatile', {'sec': 0, 'nsec': 0})
    """
    return normalize_profile(
        {
            "history": history,
            "depth": depth,
            "reliability": reliability,
            "durability": durability,
            "deadline_ns": deadline_ns,
            "lifespan_ns": lifespan_ns,
            "liveliness": liveliness,
            "liveliness_lease_duration_ns": liveliness_lease_ns,
            "avoid_ros_namespace_conventions": avoid_ros_namespace_conventions,
        }
    )


def offered_qos_profiles_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` text rosbag2 Jazzy writes for these profiles.

    Emitted by PyYAML in the layout of yaml-cpp's block emitter for ``YAML::Dump`` of the
    sequence: two spaces of indentation, no trailing newline, ``[]`` for no profile.

    Parameters
    ----------
    profiles : sequence of mapping
        One mapping per offering publisher; keys and values in the module docstring.

    Returns
    -------
    str
        YAML text for the channel metadata key ``offered_qos_profiles``.

    Examples
    --------
    >>> print(offered_qos_profiles_yaml([{
    ...     "history": 1, "depth": 10, "reliability": 1, "durability": 2,
    ...     "deadline_ns": 2**63 - 1, "lifespan_ns": 2**63 - 1, "liveliness": 1,
    ...     "liveliness_lease_duration_ns": 2**63 - 1}]))
    - history: keep_last
      depth: 10
      reliability: reliable
      durability: volatile
      deadline:
        sec: 9223372036
        nsec: 854775807
      lifespan:
        sec: 9223372036
        nsec: 854775807
      liveliness: automatic
      liveliness_lease_duration:
        sec: 9223372036
        nsec: 854775807
      avoid_ros_namespace_conventions: false
    """
    if isinstance(profiles, (str, bytes, Mapping)):
        raise RecordingError("offered QoS profiles must be a sequence of mappings")
    data = [normalize_profile(profile) for profile in profiles]
    if not data:
        return "[]"
    return _dump(json.dumps(data))


# A recorder registers the same few topics with the same profiles run after run (and PyYAML
# costs milliseconds a text): the texts are kept, keyed by the normalized profiles' JSON (which
# keeps their key order, names and integers).
@functools.lru_cache(maxsize=256)
def _dump(key: str) -> str:
    data = json.loads(key)
    # Block style, keys in rosbag2's order, two-space indentation: what yaml-cpp's emitter
    # writes for YAML::Dump, so the text also reads the same to a person comparing bags.
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=False, indent=2, width=1 << 16)
    return text.rstrip("\n")


def parse_offered_qos_profiles(text: str) -> list[dict[str, Any]]:
    """Parse an ``offered_qos_profiles`` text (names or, pre-Jazzy, integers) as plain data.

    Returns
    -------
    list of dict
        The profiles as ``yaml.safe_load`` gives them; ``[]`` for an empty text.

    Raises
    ------
    RecordingError
        Not YAML, or not a sequence of mappings.
    """
    if not text or not text.strip():
        return []
    return copy.deepcopy(_parse(text))  # a copy: the caller may change what it gets


@functools.lru_cache(maxsize=256)
def _parse(text: str) -> list[dict[str, Any]]:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise RecordingError(f"offered_qos_profiles is not YAML: {exc}") from None
    if data is None:
        return []
    if not isinstance(data, list) or not all(isinstance(p, dict) for p in data):
        raise RecordingError("offered_qos_profiles is not a sequence of mappings")
    return data
