"""A recording as numpy arrays: one :class:`TopicData` per topic, one array per numeric field.

:func:`load` reads the file with :mod:`ncs_testbed.recording.reader` (so a file cut short by a
crash loads up to its last complete chunk, a damaged chunk or an undecodable message is skipped,
and ``.report``, ``.skipped`` and ``.damaged_chunks`` say what was missing) and turns each topic's
decoded messages into columns with :func:`flatten`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ncs_testbed.recording.joint_columns import JOINT_STATE_TYPES, joint_state_columns
from ncs_testbed.recording.reader import DecodedMessage, Entry, MessageScan, ReadReport
from ncs_testbed.recording.schema import RecordingError

__all__ = [
    "Recording",
    "TopicData",
    "flatten",
    "load",
]


_TIME_TYPES = frozenset(
    (
        "builtin_interfaces/Time", "builtin_interfaces/msg/Time",
        "builtin_interfaces/Duration", "builtin_interfaces/msg/Duration",
    )
)  # fmt: skip
_HEADER_TYPES = frozenset(("std_msgs/Header", "std_msgs/msg/Header"))
_DIAGNOSTIC_ARRAY = frozenset(
    ("diagnostic_msgs/msg/DiagnosticArray", "diagnostic_msgs/DiagnosticArray")
)


def _time_ns(value: Any) -> int:
    return int(value.sec) * 1_000_000_000 + int(value.nanosec)


def _is_message(value: Any) -> bool:
    return hasattr(value, "__slots__") and hasattr(value, "_type")


_NUMERIC = frozenset(
    (
        "bool", "byte", "char", "float32", "float64", "int8", "uint8",
        "int16", "uint16", "int32", "uint32", "int64", "uint64",
    )
)  # fmt: skip
_ARRAY_KINDS: dict[type, dict[str, bool]] = {}


def _numeric_arrays(cls: type) -> dict[str, bool]:
    """Field name -> whether it is an array of numbers, from the class's definition text.

    mcap_ros2 gives each decoded class its normalized definition (``type name`` lines), which
    tells an empty ``float64[]`` (NaN) from an empty ``string[]`` (left out).
    """
    kinds = _ARRAY_KINDS.get(cls)
    if kinds is None:
        kinds = {}
        for line in getattr(cls, "_full_text", "").splitlines():
            parts = line.split()
            if len(parts) >= 2 and not line.startswith("#") and "[" in parts[0]:
                kinds[parts[1]] = parts[0].split("[", 1)[0] in _NUMERIC
        _ARRAY_KINDS[cls] = kinds
    return kinds


def _diagnostics(msg: Any) -> dict[str, float | int]:
    out: dict[str, float | int] = {}
    for status in getattr(msg, "status", []):
        for kv in getattr(status, "values", []):
            try:
                out[f"{status.name}/{kv.key}"] = float(kv.value)
            except (TypeError, ValueError):
                continue  # text values (model descriptions, topic lists)
    return out


def flatten(msg: Any, prefix: str = "") -> dict[str, float | int]:
    """The numeric fields of a decoded message by dotted name.

    Numbers are kept (ints and bools as int); ``builtin_interfaces`` Time and Duration become
    ns (int); nested messages are flattened (``twist.linear.x``); a numeric array gives its
    first element (NaN if empty) and, when it has more than one, every element as
    ``name[i]`` (``position[4]``, 0-based); a ``std_msgs/Header``, strings and arrays of strings or
    messages are left out (:func:`load` keeps the header stamp as ``stamp_ns``). A
    ``DiagnosticArray`` gives one value per status key whose value parses as a number, named
    ``<status name>/<key>``.
    """
    if not prefix and getattr(msg, "_type", "") in _DIAGNOSTIC_ARRAY:
        return _diagnostics(msg)
    out: dict[str, float | int] = {}
    arrays = _numeric_arrays(type(msg))
    for name in msg.__slots__:
        value = getattr(msg, name)
        key = f"{prefix}{name}"
        if _is_message(value):
            if value._type in _HEADER_TYPES:
                continue
            if value._type in _TIME_TYPES:
                out[key] = _time_ns(value)
            else:
                out.update(flatten(value, f"{key}."))
        elif name in arrays:
            if arrays[name]:
                out[key] = float(value[0]) if len(value) else math.nan
                if len(value) > 1:
                    # Every element too, for multi-joint states (a shear frame's storeys).
                    out.update({f"{key}[{i}]": float(v) for i, v in enumerate(value)})
        elif isinstance(value, (bool, int, float)):
            out[key] = int(value) if isinstance(value, bool) else value
    return out


@dataclass
class TopicData:
    """One topic of a recording as arrays, one element per message, in file order.

    Attributes
    ----------
    topic, type_name : str
        Topic and ``pkg/msg/Type``.
    log_time_ns, publish_time_ns : numpy.ndarray of int64
        Receive and publish times, ns.
    stamp_ns : numpy.ndarray of int64 or None
        ``header.stamp``, ns, for types that start with a ``std_msgs/Header``.
    fields : dict of str to numpy.ndarray
        :func:`flatten`'s values: int64 where every value is an int, else float64 with NaN
        where a message lacks the field.
    """

    topic: str
    type_name: str
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    stamp_ns: np.ndarray | None
    fields: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.log_time_ns.shape[0])


class _Columns:
    """Accumulates one topic's rows; fields may appear late (diagnostics), NaN-filled."""

    def __init__(self, topic: str, type_name: str) -> None:
        self.topic = topic
        self.type_name = type_name
        self.log: list[int] = []
        self.pub: list[int] = []
        self.stamp: list[int] | None = None
        self.values: dict[str, list[Any]] = {}

    def add(self, m: DecodedMessage) -> None:
        row = len(self.log)
        self.log.append(m.log_time_ns)
        self.pub.append(m.publish_time_ns)
        header = getattr(m.message, "header", None)
        if row == 0 and _is_message(header) and header._type in _HEADER_TYPES:
            self.stamp = []
        if self.stamp is not None:
            self.stamp.append(_time_ns(m.message.header.stamp))
        for key, value in flatten(m.message).items():
            column = self.values.get(key)
            if column is None:
                column = self.values[key] = [math.nan] * row
            column.append(value)
        for column in self.values.values():
            if len(column) <= row:
                column.append(math.nan)

    def build(self) -> TopicData:
        fields = {}
        for key, column in self.values.items():
            if all(isinstance(v, int) for v in column):
                # uint64 values past 2**63 do not fit int64.
                wide = column and (max(column) >= 2**63 or min(column) < -(2**63))
                fields[key] = np.array(column, dtype=np.float64 if wide else np.int64)
            else:
                fields[key] = np.array(column, dtype=np.float64)
        return TopicData(
            topic=self.topic,
            type_name=self.type_name,
            log_time_ns=np.array(self.log, dtype=np.int64),
            publish_time_ns=np.array(self.pub, dtype=np.int64),
            stamp_ns=None if self.stamp is None else np.array(self.stamp, dtype=np.int64),
            fields=fields,
        )


class Recording(Mapping):
    """A loaded recording: a mapping of topic name to :class:`TopicData`.

    Attributes
    ----------
    path : pathlib.Path
        The file.
    topics : dict of str to TopicData
        The topics (also reachable as ``recording[topic]``); topics without messages too.
    metadata : dict of str to dict
        Metadata records by name (values are the stored strings).
    report : ReadReport
        How much of the file was read, and what was skipped.
    channels : dict of str to dict
        Per topic: ``type``, ``message_encoding`` and the channel ``metadata``.
    """

    def __init__(
        self,
        path: Path,
        topics: dict[str, TopicData],
        metadata: dict[str, dict[str, str]],
        report: ReadReport,
        channels: dict[str, dict[str, Any]],
    ) -> None:
        self.path = path
        self.topics = topics
        self.metadata = metadata
        self.report = report
        self.channels = channels

    @property
    def skipped(self) -> dict[str, int]:
        """Messages that did not decode, per topic (left out of the arrays)."""
        return dict(self.report.skipped)

    @property
    def damaged_chunks(self) -> int:
        """Chunks skipped as damaged (their messages are missing)."""
        return self.report.damaged_chunks

    def __getitem__(self, topic: str) -> TopicData:
        return self.topics[topic]

    def __iter__(self) -> Iterator[str]:
        return iter(self.topics)

    def __len__(self) -> int:
        return len(self.topics)

    def __repr__(self) -> str:
        counts = ", ".join(f"{t}: {len(d)}" for t, d in self.topics.items())
        return f"Recording({self.path.name}, {counts}, complete={self.report.complete})"


def load(
    path: str | os.PathLike, topics: Iterable[str] | None = None, *, strict: bool = False
) -> Recording:
    """Load a recording as numpy arrays per topic.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mcap`` file, complete or cut short (a crash, a full disk).
    topics : iterable of str, optional
        Only these topics.
    strict : bool
        Raise :class:`RecordingError` if the file is incomplete or damaged; by default the
        messages of every intact chunk that decode are returned, and ``.report`` tells what
        was missing.

    Returns
    -------
    Recording
        ``recording[topic]`` is a :class:`TopicData`; ``.metadata``, ``.report``, and
        ``.skipped`` (undecodable messages per topic) and ``.damaged_chunks``.

    Raises
    ------
    RecordingError
        Not an MCAP file, unsupported encoding or schema (with the topic).
    """
    scan = MessageScan(path, topics, decode=False)
    raw: dict[str, list[Entry]] = {}
    for e in scan.entries():
        raw.setdefault(e.topic, []).append(e)
    built = {topic: _build(scan, entries) for topic, entries in raw.items()}
    if strict and not scan.report.complete:
        raise RecordingError(f"{path}: incomplete recording: {scan.report.reason}")
    data: dict[str, TopicData] = {}
    channels: dict[str, dict[str, Any]] = {}
    for channel in scan.channels.values():
        schema = scan.schemas.get(channel.schema_id)
        type_name = schema.name if schema is not None else ""
        channels[channel.topic] = {
            "type": type_name,
            "message_encoding": channel.message_encoding,
            "metadata": dict(channel.metadata),
        }
        if scan.topics is not None and channel.topic not in scan.topics:
            continue
        data[channel.topic] = built.get(channel.topic) or _Columns(channel.topic, type_name).build()
    return Recording(Path(path), data, scan.metadata, scan.report, channels)


def _build(scan: MessageScan, entries: list[Entry]) -> TopicData:
    """One topic's arrays: JointStates of one layout at once, anything else message by message."""
    first = entries[0]
    if first.type_name in JOINT_STATE_TYPES:
        bulk = joint_state_columns([e.data for e in entries])
        # The generic decoder has the last word on the first message: the same layout then
        # decodes the same way in every message.
        msg = scan.decode_entry(first) if bulk is not None else None
        if bulk is not None and msg is not None:
            stamps, fields = bulk
            reference = flatten(msg)
            row0 = {k: v[0] for k, v in fields.items()}
            if (
                list(reference) == list(fields)
                and all(
                    np.float64(reference[k]).tobytes() == np.float64(row0[k]).tobytes()
                    for k in reference
                )
                and _time_ns(msg.header.stamp) == stamps[0]
            ):
                return TopicData(
                    topic=first.topic,
                    type_name=first.type_name,
                    log_time_ns=np.array([e.log_time_ns for e in entries], dtype=np.int64),
                    publish_time_ns=np.array([e.publish_time_ns for e in entries], np.int64),
                    stamp_ns=stamps,
                    fields=fields,
                )
        elif bulk is not None:
            # The first message did not decode (counted): the rest go the generic way.
            entries = entries[1:]
    col = _Columns(first.topic, first.type_name)
    for e in entries:
        msg = scan.decode_entry(e)
        if msg is not None:
            col.add(DecodedMessage(e.topic, e.type_name, e.log_time_ns, e.publish_time_ns, msg))
    return col.build()
