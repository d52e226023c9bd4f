"""Read a recording back, also a damaged one or one cut short by a crash, as decoded messages.

The file is read by :class:`~ncs_testbed.recording.scan.RecordWalk`, the one tolerant pass
every reader shares: every intact chunk is read, a damaged chunk is skipped and counted, and a
file cut short is read up to the cut. :class:`MessageScan` decodes the messages of the intact
chunks; one that does not decode (bytes that are not CDR of its type) is skipped and counted
per topic, never a reason to refuse the file. The :class:`~ncs_testbed.recording.scan.ReadReport`
says how far the file went, why it stopped, and what was skipped.

Messages are decoded with ``mcap_ros2``'s CDR decoder from the schema stored in the file (no
rclpy, no installed message packages needed). The numpy view of a recording, one array per
field, is :mod:`ncs_testbed.recording.arrays`.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

from mcap.records import Channel, Message, Metadata, Schema
from mcap_ros2.decoder import DecoderFactory

from ncs_testbed.recording.scan import ReadReport, RecordWalk
from ncs_testbed.recording.schema import RecordingError

__all__ = [
    "DecodedMessage",
    "Entry",
    "MessageScan",
    "ReadReport",
    "messages",
    "read_report",
]

# What mcap_ros2's CDR decoder raises on bytes that do not fit the schema: struct.error past the
# end, ValueError (UnicodeDecodeError, a short header), RuntimeError (a seek out of range), and
# IndexError / OverflowError / MemoryError on nonsense lengths.
_DECODE_ERRORS = (struct.error, ValueError, RuntimeError, IndexError, OverflowError, MemoryError)


class DecodedMessage(NamedTuple):
    """One message as :func:`messages` yields it."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    message: Any


class Entry(NamedTuple):
    """One readable message with where it sits in the file (:meth:`MessageScan.entries`).

    ``unit`` is the file offset of its chunk and ``index`` its place among the chunk's records:
    together a stable key of the message in this file.
    """

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    message: Any
    data: bytes
    unit: int
    index: int


class MessageScan:
    """One pass over a recording: schemas, channels, metadata and the readable messages.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mcap`` file.
    topics : iterable of str, optional
        Only these topics are decoded and yielded (default: all).
    decode : bool
        Decode the messages (and skip those that do not decode); without it every message of
        an intact chunk is yielded with ``message`` None.
    exclude : iterable of str
        Topics never yielded (with ``topics`` None).

    Attributes
    ----------
    report : ReadReport
        Final once the iteration has ended; ``report.skipped`` counts the undecodable messages.
    schemas, channels : dict
        By id, as the file defines them.
    metadata : dict of str to dict
        Metadata records by name.
    skipped_at : list of (int, int)
        ``(unit, index)`` of each message that did not decode (see :class:`Entry`).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        topics: Iterable[str] | None = None,
        *,
        decode: bool = True,
        exclude: Iterable[str] = (),
    ) -> None:
        self.path = Path(path)
        self.topics = None if topics is None else set(topics)
        self.exclude = frozenset(exclude)
        self.decode = decode
        self._walk = RecordWalk(self.path)
        self.report: ReadReport = self._walk.report
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.skipped_at: list[tuple[int, int]] = []
        self._decoders: dict[int, Any] = {}
        self._topic_channel: dict[str, Channel] = {}
        self._factory = DecoderFactory()

    def wanted(self, topic: str) -> bool:
        """Whether messages of ``topic`` are yielded."""
        if self.topics is not None:
            return topic in self.topics
        return topic not in self.exclude

    def _decoder(self, channel: Channel):
        decoder = self._decoders.get(channel.id)
        if decoder is not None:
            return decoder
        schema = self.schemas.get(channel.schema_id)
        if schema is None:
            raise RecordingError(
                f"{self.path}: channel {channel.topic} refers to schema id {channel.schema_id}, "
                "which the file does not define"
            )
        if schema.encoding != "ros2msg":
            raise RecordingError(
                f"{self.path}: topic {channel.topic}: unsupported schema encoding "
                f"{schema.encoding!r} (only ros2msg)"
            )
        if channel.message_encoding != "cdr":
            raise RecordingError(
                f"{self.path}: topic {channel.topic}: unsupported message encoding "
                f"{channel.message_encoding!r} (only cdr)"
            )
        try:
            decoder = self._factory.decoder_for(channel.message_encoding, schema)
        except Exception as exc:  # mcap_ros2 raises a variety for a bad definition
            raise RecordingError(
                f"{self.path}: topic {channel.topic}: schema {schema.name} does not parse: {exc}"
            ) from None
        if decoder is None:
            raise RecordingError(
                f"{self.path}: topic {channel.topic}: no decoder for {schema.name}"
            )
        self._decoders[channel.id] = decoder
        return decoder

    def _skip(self, topic: str) -> None:
        self.report.skipped[topic] = self.report.skipped.get(topic, 0) + 1

    def _seed(self) -> None:
        """Definitions from an intact summary, for channels whose own chunk was damaged."""
        for sid, schema in self._walk.schemas.items():
            self.schemas.setdefault(sid, schema)
        for cid, channel in self._walk.channels.items():
            self.channels.setdefault(cid, channel)

    def _message(self, record: Message, unit: int, index: int) -> Entry | None:
        channel = self.channels.get(record.channel_id)
        if channel is None:
            if self.topics is None:
                self._skip(f"(channel {record.channel_id})")
            return None
        if not self.wanted(channel.topic):
            return None
        schema = self.schemas.get(channel.schema_id)
        msg = None
        self._topic_channel.setdefault(channel.topic, channel)
        if self.decode:
            decoder = self._decoder(channel)
            try:
                msg = decoder(record.data)
            except _DECODE_ERRORS:
                self._skip(channel.topic)
                self.skipped_at.append((unit, index))
                return None
        return Entry(
            channel.topic, schema.name if schema is not None else "", record.log_time,
            record.publish_time, msg, record.data, unit, index,
        )  # fmt: skip

    def decode_entry(self, entry: Entry) -> Any | None:
        """Decode an entry read with ``decode=False``; None, counted as skipped, if it fails.

        Raises
        ------
        RecordingError
            For an unsupported schema or encoding of its topic.
        """
        decoder = self._decoder(self._topic_channel[entry.topic])
        try:
            return decoder(entry.data)
        except _DECODE_ERRORS:
            self._skip(entry.topic)
            self.skipped_at.append((entry.unit, entry.index))
            return None

    def entries(self) -> Iterator[Entry]:
        """Yield every readable, wanted message in file order, with its place in the file."""
        seeded = False
        for unit in self._walk:
            if not seeded:
                self._seed()
                seeded = True
            for index, record in enumerate(unit.records):
                if isinstance(record, Message):
                    entry = self._message(record, unit.offset, index)
                    if entry is not None:
                        yield entry
                elif isinstance(record, Schema):
                    self.schemas[record.id] = record
                elif isinstance(record, Channel):
                    self.channels[record.id] = record
                elif isinstance(record, Metadata):
                    self.metadata[record.name] = dict(record.metadata)
        if not seeded:
            self._seed()

    def __iter__(self) -> Iterator[DecodedMessage]:
        for e in self.entries():
            yield DecodedMessage(e.topic, e.type_name, e.log_time_ns, e.publish_time_ns, e.message)

    def run(self) -> MessageScan:
        """Read the whole file (for its report, channels and metadata); returns self."""
        for _ in self.entries():
            pass
        return self


def read_report(path: str | os.PathLike) -> ReadReport:
    """Check a recording without decoding its messages (chunks are decompressed and CRC-checked).

    Raises
    ------
    RecordingError
        The file cannot be opened or is not an MCAP file.
    """
    return MessageScan(path, decode=False).run().report


def messages(
    path: str | os.PathLike, topics: Iterable[str] | None = None, *, strict: bool = False
) -> Iterator[DecodedMessage]:
    """Yield every readable message of a recording in file order, decoded.

    Messages of damaged chunks, and messages that do not decode, are skipped (use
    :class:`MessageScan` to see the counts).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mcap`` file.
    topics : iterable of str, optional
        Only these topics (others are not decoded).
    strict : bool
        Raise at the end if the file is incomplete or damaged (default: read what is readable).

    Yields
    ------
    DecodedMessage
        ``(topic, type_name, log_time_ns, publish_time_ns, message)``; ``message`` is the
        ``mcap_ros2`` object (attributes named as the fields).
    """
    scan = MessageScan(path, topics)
    yield from scan
    if strict and not scan.report.complete:
        raise RecordingError(f"{path}: incomplete recording: {scan.report.reason}")
