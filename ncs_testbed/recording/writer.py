"""Write ROS 2 CDR messages to an MCAP file that ``ros2 bag`` (Jazzy) and Foxglove open.

The file follows what rosbag2's MCAP storage plugin writes (ros2/rosbag2,
``rosbag2_storage_mcap/src/mcap_storage.cpp``): profile ``ros2``; one ``ros2msg`` schema per
type, named ``pkg/msg/Type``, holding the concatenated definition of
:func:`ncs_testbed.recording.schema.message_definition`; one ``cdr`` channel per topic with the
metadata ``offered_qos_profiles`` (see :mod:`ncs_testbed.recording.qos`) and
``topic_type_hash``; and, before the summary, a Metadata record ``rosbag2`` whose
``serialized_metadata`` is the YAML of rosbag2's ``BagMetadata`` at version 9 (Jazzy), as
``MCAPStorage::update_metadata`` writes it (``YAML::convert<BagMetadata>::encode`` in
``rosbag2_storage/include/rosbag2_storage/yaml.hpp``).

Crash safety. Messages are collected in a chunk that is zstd-compressed and written when it
exceeds ``chunk_size`` bytes, or when it spans ``max_chunk_interval_ns`` of log time or
``max_chunk_age_s`` of wall time (through ``mcap.writer.Writer.flush``, which closes the chunk
in progress). The file is unbuffered, so each chunk reaches the OS as it is written, and a
process killed by SIGKILL leaves a file readable up to its last complete chunk by
:func:`ncs_testbed.recording.arrays.load`. No fsync: the data is safe from a crash of the
process, not from one of the machine. A topic that goes silent leaves its last chunk open;
call :meth:`BagWriter.flush` from a timer if that matters.

A full disk. When the file cannot be written any more (``OSError``, ENOSPC), the recording ends
there: the file is cut back to the end of its last complete chunk and closed with a DataEnd
and a Footer without summary, which every MCAP reader opens (if even those do not fit, it stays
cut at that record boundary). The call that met the error raises it; every later message is
counted in :attr:`BagWriter.dropped`, with those of the chunk that was lost.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import operator
import os
import re
import struct
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import DataEnd, Footer, MessageIndex
from mcap.writer import LIBRARY_IDENTIFIER, MCAP0_MAGIC, CompressionType
from mcap.writer import Writer as McapWriter

from ncs_testbed import __version__
from ncs_testbed.recording.qos import offered_qos_profiles_yaml, parse_offered_qos_profiles
from ncs_testbed.recording.schema import (
    RecordingError,
    message_definition,
    normalize_type_name,
)
from ncs_testbed.recording.schema import type_hash as lookup_type_hash

__all__ = ["BAG_METADATA_VERSION", "BagWriter", "bag_metadata_yaml"]

BAG_METADATA_VERSION = 9
"""rosbag2's ``BagMetadata::version`` in Jazzy."""

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
    "": CompressionType.NONE,
}


class _CountingFile:
    """The output file as mcap's Writer sees it: counts the bytes handed to the OS.

    The count doubles as ``tell()`` (the file is written from byte 0, and only cut back), and
    a change of the count after a message tells :class:`BagWriter` that a chunk was written.
    The file is unbuffered (mcap hands it whole records, a few per chunk), so the count is
    exactly what the OS has, also when a write fails half-way.
    """

    def __init__(self, path: Path) -> None:
        self._file = open(path, "wb", buffering=0)  # noqa: SIM115 - closed by BagWriter
        self.count = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = self._file.write(view)  # short when the disk fills; the next write raises
            if not n:
                raise OSError(errno.EIO, "the file takes no more bytes")
            self.count += n
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self.count

    def flush(self) -> None:
        self._file.flush()

    def cut(self, size: int) -> None:
        """Drop everything after byte ``size``; writing goes on from there."""
        self._file.seek(size)
        self._file.truncate()
        self.count = size

    def close(self) -> None:
        self._file.close()


# A Message record's head: opcode, record length, channel id, sequence, log and publish time.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIELDS = _MESSAGE_HEAD.size - 9  # the record length counts what follows opcode+length


class _MessageAppender:
    """mcap's ``Writer.add_message`` for a chunked writer, without its per-message objects.

    mcap's own call builds a ``Message`` dataclass and writes its six fields through six
    ``struct.pack`` calls and two seeks, about 40 % of the recorder's CPU per message at
    1 kHz. This appends the same bytes (one packed head, then the data) to the chunk in
    progress and keeps the same statistics and message index, so the file is byte for byte
    the one mcap writes (``tests/test_recording_writer.py`` compares them). It works on the
    writer's private state, of the mcap version pinned in requirements.txt:
    :meth:`bind` returns None when that state is not there, and the writer then uses mcap's
    public call.
    """

    def __init__(self, mcap: McapWriter, chunk_size: int) -> None:
        self._stats = mcap._Writer__statistics  # type: ignore[attr-defined]
        self._chunk = mcap._Writer__chunk_builder  # type: ignore[attr-defined]
        self._finalize = mcap._Writer__maybe_finalize_chunk  # type: ignore[attr-defined]
        self._chunk_size = chunk_size
        if self._chunk is None:
            raise AttributeError("an unchunked mcap writer")
        self._chunk.record_writer._buffer  # noqa: B018 - the chunk's buffer must be there too

    @classmethod
    def bind(cls, mcap: McapWriter, chunk_size: int) -> _MessageAppender | None:
        """The appender of ``mcap``, or None where its internals are not the expected ones."""
        try:
            return cls(mcap, chunk_size)
        except AttributeError:
            return None

    def add(self, channel_id: int, log_time: int, data: bytes, publish_time: int, seq: int) -> None:
        """What ``Writer.add_message(channel_id, log_time, data, publish_time, seq)`` does."""
        stats = self._stats
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        chunk = self._chunk
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = MessageIndex(channel_id, [])
        buffer = chunk.record_writer._buffer  # replaced by a new one whenever a chunk ends
        offset = buffer.tell()
        index.records.append((log_time, offset))
        chunk.num_messages += 1
        size = _MESSAGE_FIELDS + len(data)
        head = _MESSAGE_HEAD.pack(Opcode.MESSAGE, size, channel_id, seq, log_time, publish_time)
        buffer.write(head)
        buffer.write(data)
        if offset + 9 + size > self._chunk_size:  # 9: the opcode and the record length
            self._finalize()


class _Dumper(yaml.SafeDumper):
    """Indent sequences under their key, as yaml-cpp's block emitter does."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        return super().increase_indent(flow, False)


def bag_metadata_yaml(metadata: Mapping[str, Any]) -> str:
    """YAML text of a BagMetadata mapping, in yaml-cpp's block layout (keys in given order).

    The text is PyYAML's, made once per shape: a recorder writes the same topics with other
    counts and times run after run, and the emitter costs tens of ms for a loop's topics. The
    integers are emitted as placeholders of one width (plain scalars, so their own width
    changes nothing else in the text) and put in afterwards.
    """
    numbers: list[int] = []
    try:
        shape = _shape(dict(metadata), numbers)
    except _NoShapeError:  # a text that looks like a placeholder, or an odd integer
        return _dump_metadata(dict(metadata))
    template = _metadata_template(shape)
    return _PLACEHOLDER.sub(lambda m: str(numbers[int(m.group(1))]), template)


# 22 digits: longer than any count or time in ns a bag holds (below 2**64, 20 digits).
_PLACEHOLDER_BASE = 7 * 10**21
_PLACEHOLDER = re.compile(r"\b7000000000000000000(\d{3})\b")


class _NoShapeError(Exception):
    pass


def _shape(value: Any, numbers: list[int]) -> Any:
    """``value`` as a hashable tree with every int replaced by its placeholder (in order)."""
    if isinstance(value, str):
        if _PLACEHOLDER.search(value):
            raise _NoShapeError
        return value
    if isinstance(value, bool) or not isinstance(value, (int, Mapping, list, tuple)):
        return value
    if isinstance(value, int):
        if not 0 <= value < 2**64 or len(numbers) >= 1000:
            raise _NoShapeError
        numbers.append(value)
        return _PLACEHOLDER_BASE + len(numbers) - 1
    if isinstance(value, Mapping):
        return ("map", tuple((k, _shape(v, numbers)) for k, v in value.items()))
    return ("seq", tuple(_shape(v, numbers) for v in value))


def _unshape(value: Any) -> Any:
    if isinstance(value, tuple) and len(value) == 2 and value[0] == "map":
        return {k: _unshape(v) for k, v in value[1]}
    if isinstance(value, tuple) and len(value) == 2 and value[0] == "seq":
        return [_unshape(v) for v in value[1]]
    return value


@functools.lru_cache(maxsize=64)
def _metadata_template(shape: tuple) -> str:
    return _dump_metadata(_unshape(shape))


def _dump_metadata(metadata: dict[str, Any]) -> str:
    return yaml.dump(
        metadata, Dumper=_Dumper, sort_keys=False, default_flow_style=False, width=1 << 16
    )


_TIME_END = 2**64


def _time(name: str, value: Any) -> int:
    if isinstance(value, bool):
        raise RecordingError(f"{name} must be an integer number of ns, got {value!r}")
    try:
        ns = operator.index(value)
    except TypeError:
        raise RecordingError(
            f"{name} must be an integer number of ns, got {type(value).__name__} {value!r}"
        ) from None
    if ns < 0 or ns >= 2**64:
        raise RecordingError(f"{name} must be in [0, 2**64) ns, got {ns}")
    return ns


class BagWriter:
    """An MCAP recording of ROS 2 topics, written as messages arrive.

    The file is created and its header written on construction; :meth:`finish` (or leaving
    the ``with`` block) writes the ``rosbag2`` metadata and the summary and closes it. Not
    thread-safe: callers that write from several threads hold one lock around the calls.

    Parameters
    ----------
    path : str or os.PathLike
        Output ``.mcap`` file (overwritten).
    chunk_size : int
        Uncompressed size, bytes, above which a chunk is closed and written.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    profile : str
        MCAP profile of the header (``ros2`` for rosbag2).
    max_chunk_interval_ns : int or None
        Close a chunk once its messages span this much log time, ns (None: no bound). The
        default, 1 s, bounds what a SIGKILL loses to about 1 s of data.
    max_chunk_age_s : float or None
        Close a chunk once it has been open this long in wall (monotonic) time, s.
    ros_distro : str
        ``ros_distro`` of the rosbag2 metadata.

    Examples
    --------
    >>> with BagWriter("run.mcap") as bag:  # doctest: +SKIP
    ...     ch = bag.add_channel("/motor/state", "sensor_msgs/msg/JointState",
    ...                          offered_qos_profiles=qos_yaml)
    ...     bag.write(ch, cdr_bytes, log_time_ns=t, publish_time_ns=stamp)
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        chunk_size: int = 262144,
        compression: str = "zstd",
        profile: str = "ros2",
        max_chunk_interval_ns: int | None = 1_000_000_000,
        max_chunk_age_s: float | None = 1.0,
        ros_distro: str = "jazzy",
    ) -> None:
        if compression not in _COMPRESSION:
            choices = sorted(k for k in _COMPRESSION if k)
            raise RecordingError(f"compression {compression!r}: expected one of {choices}")
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise RecordingError(f"chunk_size must be a positive int of bytes, got {chunk_size!r}")
        if max_chunk_interval_ns is not None:
            max_chunk_interval_ns = _time("max_chunk_interval_ns", max_chunk_interval_ns)
        if max_chunk_age_s is not None and not max_chunk_age_s > 0:
            raise RecordingError(f"max_chunk_age_s must be > 0, got {max_chunk_age_s!r}")
        self.path = Path(path)
        self._max_interval = max_chunk_interval_ns
        self._max_age = max_chunk_age_s
        self._ros_distro = ros_distro
        try:
            self._file = _CountingFile(self.path)
        except OSError as exc:
            raise RecordingError(f"cannot create {self.path}: {exc.strerror or exc}") from None
        self._mcap = McapWriter(
            self._file,  # type: ignore[arg-type]  # a duck-typed binary stream
            chunk_size=chunk_size,
            compression=_COMPRESSION[compression],
            enable_crcs=True,
        )
        try:
            self._mcap.start(
                profile=profile, library=f"ncs_testbed/{__version__} {LIBRARY_IDENTIFIER}"
            )
        except OSError as exc:
            self._file.close()
            raise RecordingError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, dict[str, Any]] = {}
        self._by_topic: dict[str, int] = {}
        self._counts: dict[int, int] = {}
        self._first_ns: int | None = None
        self._last_ns: int | None = None
        self._chunk_start_ns: int | None = None
        self._chunk_opened = 0.0
        self._written = self._file.count
        self._finished = False
        # The end of the last complete record on disk, and the message counts up to there:
        # where a failed write cuts the file back to.
        self._kept_counts: dict[int, int] = {}
        self._failure: OSError | None = None
        self._dropped = 0
        self._append = _MessageAppender.bind(self._mcap, chunk_size)

    # -- properties -------------------------------------------------------------------------

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self._counts.values())

    @property
    def topic_counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return {c["topic"]: self._counts[cid] for cid, c in self._channels.items()}

    @property
    def bytes_written(self) -> int:
        """Bytes handed to the file so far (the chunk in progress not included)."""
        return self._file.count

    @property
    def finished(self) -> bool:
        """Whether :meth:`finish` has run, or a write error ended the recording."""
        return self._finished

    @property
    def failure(self) -> OSError | None:
        """The error that ended the recording early (a full disk), or None."""
        return self._failure

    @property
    def dropped(self) -> int:
        """Messages not in the file because of :attr:`failure`: the lost chunk's, and later."""
        return self._dropped

    # -- writing ----------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._failure is not None:
            raise RecordingError(f"{self.path}: the recording ended at an error: {self._failure}")
        if self._finished:
            raise RecordingError(f"{self.path}: the recording is finished; nothing more is written")

    @contextlib.contextmanager
    def _writing(self) -> Iterator[None]:
        """End the recording cleanly on an OSError of the file, then let it propagate."""
        try:
            yield
        except OSError as exc:
            self._fail(exc)
            raise

    def _fail(self, exc: OSError) -> None:
        """Cut the file back to its last complete record, close it with a footer if it fits."""
        self._failure = exc
        self._finished = True
        kept = {cid: self._kept_counts.get(cid, 0) for cid in self._counts}
        self._dropped += self.message_count - sum(kept.values())
        self._counts = kept
        end = RecordBuilder()
        # CRCs 0 mean "not computed"; no summary, so no index: readers scan the records.
        DataEnd(data_section_crc=0).write(end)
        Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(end)
        try:
            with contextlib.suppress(OSError):
                self._file.cut(self._written)
                try:
                    self._file.write(end.end() + MCAP0_MAGIC)
                except OSError:
                    self._file.cut(self._written)  # no room even for that: cut, not torn
        finally:
            self._file.close()

    def add_channel(
        self,
        topic: str,
        type_name: str,
        *,
        offered_qos_profiles: str | Sequence[Mapping[str, Any]] = "",
        type_hash: str | None = None,
    ) -> int:
        """Register a topic; returns its channel id for :meth:`write`.

        Parameters
        ----------
        topic : str
            Topic name, as recorded (fully qualified, e.g. ``/motor/state``).
        type_name : str
            ``pkg/msg/Type``; its schema is registered once, on its first channel.
        offered_qos_profiles : str or sequence of mapping
            The YAML of :func:`~ncs_testbed.recording.qos.offered_qos_profiles_yaml`, or the
            profile mappings themselves.
        type_hash : str, optional
            ``RIHS01_…``; default: the hash of the installed type, if any.

        Raises
        ------
        RecordingError
            Empty topic, bad or unknown type, topic already registered with another type.
        """
        self._check_open()
        if not isinstance(topic, str) or not topic.strip() or topic != topic.strip():
            raise RecordingError(f"bad topic name {topic!r}: must be a non-empty name")
        pkg, namespace, name = normalize_type_name(type_name)
        full_type = f"{pkg}/{namespace}/{name}"
        if topic in self._by_topic:
            cid = self._by_topic[topic]
            if self._channels[cid]["type"] != full_type:
                raise RecordingError(
                    f"topic {topic} is recorded as {self._channels[cid]['type']}, not {full_type}"
                )
            return cid
        if not isinstance(offered_qos_profiles, str):
            offered_qos_profiles = offered_qos_profiles_yaml(offered_qos_profiles)
        qos_profiles = parse_offered_qos_profiles(offered_qos_profiles)
        if type_hash is None:
            type_hash = lookup_type_hash(full_type)
        schema_id = self._schemas.get(full_type)
        if schema_id is None:
            definition = message_definition(full_type)
            with self._writing():
                schema_id = self._mcap.register_schema(full_type, "ros2msg", definition.encode())
            self._schemas[full_type] = schema_id
        metadata = {"offered_qos_profiles": offered_qos_profiles}
        if type_hash:
            metadata["topic_type_hash"] = type_hash
        with self._writing():
            cid = self._mcap.register_channel(topic, "cdr", schema_id, metadata)
        self._channels[cid] = {
            "topic": topic,
            "type": full_type,
            "qos": qos_profiles,
            "type_hash": type_hash or "",
        }
        self._by_topic[topic] = cid
        self._counts[cid] = 0
        if self._file.count != self._written:
            # Registering can close a full chunk of pending messages too.
            self._chunk_written()
        return cid

    def write(
        self,
        channel_id: int,
        data: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append one serialized (CDR) message.

        Parameters
        ----------
        channel_id : int
            From :meth:`add_channel`.
        data : bytes-like
            The serialized message, as received.
        log_time_ns : int
            Receive time, ns (rosbag2's ``recv_timestamp``; playback is paced by it).
        publish_time_ns : int, optional
            Publish time, ns; default ``log_time_ns``.

        Raises
        ------
        RecordingError
            Unknown channel, data not bytes, time not a non-negative int, writer finished.
        OSError
            The file could not be written: the recording ended (see the module docstring).
            After that, messages are counted in :attr:`dropped` and nothing is raised.
        """
        if self._failure is not None:
            self._dropped += 1
            return
        self._check_open()
        if (
            isinstance(channel_id, bool)
            or not isinstance(channel_id, int)
            or (channel_id not in self._channels)
        ):
            raise RecordingError(f"write to unknown channel id {channel_id!r}")
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise RecordingError(
                f"{self._channels[channel_id]['topic']}: message data must be bytes, "
                f"got {type(data).__name__}"
            )
        # Plain ints in range (every message of a recording) skip _time's checks.
        if type(log_time_ns) is int and 0 <= log_time_ns < _TIME_END:
            log_ns = log_time_ns
        else:
            log_ns = _time("log_time_ns", log_time_ns)
        if publish_time_ns is None:
            pub_ns = log_ns
        elif type(publish_time_ns) is int and 0 <= publish_time_ns < _TIME_END:
            pub_ns = publish_time_ns
        else:
            pub_ns = _time("publish_time_ns", publish_time_ns)
        if self._chunk_start_ns is None:
            self._chunk_start_ns = log_ns
            self._chunk_opened = time.monotonic()
        sequence = self._counts[channel_id] & 0xFFFFFFFF
        # Counted first: if writing the chunk fails, this message is among the dropped.
        self._counts[channel_id] += 1
        try:  # not self._writing(): a context manager costs a µs per message
            if self._append is not None:
                self._append.add(channel_id, log_ns, data, pub_ns, sequence)
            else:
                self._mcap.add_message(channel_id, log_ns, bytes(data), pub_ns, sequence=sequence)
        except OSError as exc:
            self._fail(exc)
            raise
        if self._first_ns is None:
            self._first_ns = self._last_ns = log_ns
        elif log_ns < self._first_ns:
            self._first_ns = log_ns
        elif log_ns > self._last_ns:
            self._last_ns = log_ns
        if self._file.count != self._written:
            # The message filled the chunk and mcap wrote it out.
            self._chunk_written()
        elif self._chunk_due(log_ns):
            self.flush()

    def _chunk_due(self, log_ns: int) -> bool:
        if (
            self._max_interval is not None
            and self._chunk_start_ns is not None
            and abs(log_ns - self._chunk_start_ns) >= self._max_interval
        ):
            return True
        return self._max_age is not None and time.monotonic() - self._chunk_opened >= self._max_age

    def _chunk_written(self) -> None:
        self._written = self._file.count
        self._kept_counts = dict(self._counts)
        self._chunk_start_ns = None

    def flush(self) -> None:
        """Close the chunk in progress and write it (no fsync); nothing after a write error."""
        if self._failure is not None:
            return
        self._check_open()
        with self._writing():
            self._mcap.flush()
        self._chunk_written()

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """Write a Metadata record (a named map of strings), e.g. ``ncs_testbed.run``.

        Raises
        ------
        RecordingError
            Empty name, or a key or value that is not a string.
        """
        self._check_open()
        if not isinstance(name, str) or not name:
            raise RecordingError(f"metadata name must be a non-empty string, got {name!r}")
        if not isinstance(values, Mapping):
            raise RecordingError(f"metadata {name}: values must be a mapping of strings")
        for key, value in values.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise RecordingError(
                    f"metadata {name}: {key!r} → {type(value).__name__}: keys and values must be "
                    "strings (JSON-encode other values)"
                )
        with self._writing():
            self._mcap.add_metadata(name, dict(values))
        self._written = self._file.count

    def bag_metadata(self) -> dict[str, Any]:
        """rosbag2's BagMetadata (version 9) of what was written so far, as plain data."""
        start = self._first_ns or 0
        duration = (self._last_ns - self._first_ns) if self._first_ns is not None else 0
        count = self.message_count
        return {
            "version": BAG_METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": c["topic"],
                        "type": c["type"],
                        "serialization_format": "cdr",
                        "offered_qos_profiles": c["qos"],
                        "type_description_hash": c["type_hash"],
                    },
                    "message_count": self._counts[cid],
                }
                for cid, c in self._channels.items()
            ],
            # rosbag2's own file/message compression, not MCAP chunk compression.
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.path.name],
            "files": [
                {
                    "path": self.path.name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": {},
            "ros_distro": self._ros_distro,
        }

    def finish(self) -> None:
        """Write the last chunk, the ``rosbag2`` metadata and the summary; close the file.

        Idempotent, and a no-op after a write error (the file is already closed). The file is
        closed even if writing the end fails; an OSError ends it as a write error does.
        """
        if self._finished:
            return
        try:
            with self._writing():
                self._mcap.flush()
                self._chunk_written()
                serialized = bag_metadata_yaml(self.bag_metadata())
                self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized})
                self._mcap.finish()
        finally:
            self._finished = True
            self._file.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.finish()
