"""Read a recording back, also one cut short by a crash, as a stream of decoded messages.

The file is read front to back with mcap's non-seeking :class:`mcap.stream_reader.StreamReader`
(the summary at the end is never needed), through a file wrapper that refuses short reads: the
first record that the file ends inside stops the reading cleanly, and everything before it —
every complete chunk — is returned. :class:`ReadReport` says how far the file went and why it
stopped. A chunk that is complete but does not decompress or fails its CRC is corruption, not
truncation, and raises :class:`~ncs_testbed.recording.schema.RecordingError`.

Messages are decoded with ``mcap_ros2``'s CDR decoder from the schema stored in the file (no
rclpy, no installed message packages needed). The numpy view of a recording, one array per
field, is :mod:`ncs_testbed.recording.arrays`.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from mcap.exceptions import InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory

from ncs_testbed.recording.schema import RecordingError

__all__ = [
    "DecodedMessage",
    "ReadReport",
    "messages",
    "read_report",
]


class _TruncatedError(Exception):
    """The file ends inside what mcap's reader asked for."""


class _ExactFile:
    """A binary file that raises :class:`_TruncatedError` instead of returning a short read.

    mcap's ``ReadDataStream`` only notices an empty read; a partial one would hand a cut
    record to the parser. Refusing it here turns every cut into a clean stop.
    """

    def __init__(self, f: Any, size: int) -> None:
        self._f = f
        self.size = size
        self.pos = 0

    def read(self, n: int = -1) -> bytes:
        if n is None or n < 0:
            n = self.size - self.pos
        if n > self.size - self.pos:
            # Also guards against allocating a huge buffer for a garbage length field.
            raise _TruncatedError
        data = self._f.read(n)
        if len(data) != n:
            raise _TruncatedError
        self.pos += n
        return data


@dataclass
class ReadReport:
    """How much of a recording was read.

    Attributes
    ----------
    complete : bool
        The file ends with its footer and magic: nothing is missing.
    messages : int
        Messages recovered (all topics).
    chunks : int
        Complete chunks read.
    bytes_used : int
        Offset just after the last complete record read, bytes.
    bytes_total : int
        File size, bytes.
    reason : str
        Why the reading stopped, in words.
    data_complete : bool
        The data section ended normally (its DataEnd record was read): every message is
        there, even if the summary after it was cut.
    """

    complete: bool = False
    messages: int = 0
    chunks: int = 0
    bytes_used: int = 0
    bytes_total: int = 0
    reason: str = ""
    data_complete: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return dict(self.__dict__)


class DecodedMessage(NamedTuple):
    """One message as :func:`messages` yields it."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    message: Any


class _Scan:
    """One front-to-back pass over a file: schemas, channels, metadata and messages."""

    def __init__(self, path: str | os.PathLike, topics: Iterable[str] | None, decode: bool):
        self.path = Path(path)
        self.topics = None if topics is None else set(topics)
        self.decode = decode
        self.report = ReadReport()
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self._decoders: dict[int, Any] = {}
        self._factory = DecoderFactory()
        self._footer = False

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

    def _inner(self, record: Any, offset: int) -> Iterator[DecodedMessage]:
        """Handle a data record; yields the message if it is one that is wanted."""
        if isinstance(record, Schema):
            # Skip the summary's repeats of an already known schema.
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)
        elif isinstance(record, Message):
            channel = self.channels.get(record.channel_id)
            if channel is None:
                raise RecordingError(
                    f"{self.path}: message at log time {record.log_time} ns (record near byte "
                    f"{offset}) refers to channel id {record.channel_id}, not defined before it"
                )
            self.report.messages += 1
            if self.topics is not None and channel.topic not in self.topics:
                return
            schema = self.schemas.get(channel.schema_id)
            type_name = schema.name if schema is not None else ""
            msg = None
            if self.decode:
                decoder = self._decoder(channel)
                try:
                    msg = decoder(record.data)
                except Exception as exc:  # CDR that does not fit the schema
                    raise RecordingError(
                        f"{self.path}: topic {channel.topic}: message at log time "
                        f"{record.log_time} ns does not decode as {type_name}: {exc}"
                    ) from None
            yield DecodedMessage(
                channel.topic, type_name, record.log_time, record.publish_time, msg
            )
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)

    def __iter__(self) -> Iterator[DecodedMessage]:
        try:
            f = open(self.path, "rb")  # noqa: SIM115 - closed in the finally below
        except OSError as exc:
            raise RecordingError(f"cannot open {self.path}: {exc.strerror or exc}") from None
        try:
            size = os.fstat(f.fileno()).st_size
            self.report.bytes_total = size
            src = _ExactFile(f, size)
            reader = StreamReader(src, emit_chunks=True, record_size_limit=None)  # type: ignore[arg-type]
            start = 8
            in_summary = False
            records = reader.records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    self.report.complete = True
                    self.report.bytes_used = src.pos
                    self.report.reason = "complete: footer and closing magic read"
                    return
                except _TruncatedError:
                    self._stopped(src, f, start, in_summary)
                    return
                except InvalidMagic:
                    raise RecordingError(
                        f"{self.path}: not an MCAP file (bad magic bytes)"
                    ) from None
                except (McapError, struct.error, UnicodeDecodeError, ValueError) as exc:
                    raise RecordingError(
                        f"{self.path}: malformed record at byte {start}: {exc}"
                    ) from None
                if isinstance(record, Chunk):
                    inner = self._chunk_records(record, start)
                    self.report.chunks += 1
                    for item in inner:
                        yield from self._inner(item, start)
                elif isinstance(record, DataEnd):
                    in_summary = True
                    self.report.data_complete = True
                elif isinstance(record, Footer):
                    self._footer = True
                elif not in_summary or isinstance(record, Metadata):
                    # Data-section records outside chunks (an unchunked file); the summary
                    # only repeats what the data section held.
                    yield from self._inner(record, start)
                start = src.pos
                self.report.bytes_used = src.pos
        finally:
            f.close()

    def _chunk_records(self, chunk: Chunk, offset: int) -> list[Any]:
        try:
            return breakup_chunk(chunk, validate_crc=True)
        except Exception as exc:  # zstd/lz4 errors, CRC mismatch, cut inner records
            known = sorted({c.topic for c in self.channels.values()})
            raise RecordingError(
                f"{self.path}: corrupt chunk at byte {offset} (log time "
                f"{chunk.message_start_time}–{chunk.message_end_time} ns, "
                f"{chunk.compression or 'no'} compression; topics so far: "
                f"{', '.join(known) or 'none'}): {exc}"
            ) from None

    def _stopped(self, src: _ExactFile, f: Any, start: int, in_summary: bool) -> None:
        """Fill the report for a file that ends inside the record starting at ``start``."""
        r = self.report
        r.bytes_used = start
        if src.size < 8:
            raise RecordingError(f"{self.path}: not an MCAP file (only {src.size} bytes)")
        if self._footer:
            r.reason = (
                f"cut at byte {src.size} in the closing magic after the footer; all data read"
            )
            return
        where = "the summary" if in_summary else "the data section"
        if start >= src.size:
            r.reason = f"the file ends after {start} bytes, in {where}, without a footer"
            return
        f.seek(start)
        code = f.read(1)[0]
        try:
            kind = Opcode(code).name
        except ValueError:
            kind = f"unknown (opcode 0x{code:02x})"
        r.reason = (
            f"cut at byte {src.size} inside a {kind} record of {where} starting at byte {start} "
            f"({src.size - start} bytes of it present); "
            + ("all data was read" if in_summary else f"the {r.messages} messages before it read")
        )


def _scan_all(scan: _Scan) -> None:
    for _ in scan:
        pass


def read_report(path: str | os.PathLike) -> ReadReport:
    """Check a recording without decoding its messages (chunks are decompressed and CRC-checked).

    Raises
    ------
    RecordingError
        Not an MCAP file, or a corrupt chunk.
    """
    scan = _Scan(path, None, decode=False)
    _scan_all(scan)
    return scan.report


def messages(
    path: str | os.PathLike, topics: Iterable[str] | None = None, *, strict: bool = False
) -> Iterator[DecodedMessage]:
    """Yield every message of a recording in file order, decoded.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mcap`` file.
    topics : iterable of str, optional
        Only these topics (others are not decoded).
    strict : bool
        Raise at the end if the file is incomplete (default: stop quietly at the cut).

    Yields
    ------
    DecodedMessage
        ``(topic, type_name, log_time_ns, publish_time_ns, message)``; ``message`` is the
        ``mcap_ros2`` object (attributes named as the fields).
    """
    scan = _Scan(path, topics, decode=True)
    yield from scan
    if strict and not scan.report.complete:
        raise RecordingError(f"{path}: incomplete recording: {scan.report.reason}")
