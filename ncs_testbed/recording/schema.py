r"""ROS 2 message definitions as rosbag2 writes them into MCAP schemas, and header stamps.

The schema of a ``ros2msg`` channel is the concatenated message definition that rosbag2 builds
in ``LocalMessageDefinitionSource::get_full_text`` (ros2/rosbag2,
``rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp``):

* the top-level ``.msg`` file, verbatim;
* then, for each dependency not yet written, depth first, ``"\n"``, a line of 80 ``=``, a line
  ``MSG: pkg/Type`` and that dependency's text (followed by its own dependencies).

The dependencies of one file are the field types found by the regular expression
``(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+`` that are not primitive, a bare ``Type``
meaning ``<same package>/Type``, visited in sorted order (they are kept in a ``std::set``).
This module reproduces those rules from the ``.msg`` files installed under ``share/`` (found
through ``AMENT_PREFIX_PATH``, like ``ament_index``), without rclpy.
"""

from __future__ import annotations

import functools
import json
import os
import re
import struct
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = [
    "SEPARATOR",
    "RecordingError",
    "first_field_is_header",
    "header_stamp_ns",
    "message_definition",
    "normalize_type_name",
    "share_dirs",
    "type_hash",
]

SEPARATOR = "=" * 80
"""The delimiter line between the definitions of one schema (without its newline)."""

# The regular expression of rosbag2's parse_msg_dependencies. Like std::regex (ECMAScript,
# without the multiline flag), Python's ``^`` only matches at the start of the text, so every
# later field type has to follow a newline.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    (
        "bool", "byte", "char", "float32", "float64", "int8", "uint8",
        "int16", "uint16", "int32", "uint32", "int64", "uint64", "string",
    )
)  # fmt: skip
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")
# rosbag2's ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH.
_MAX_DEPTH = 50
_HEADER_TYPES = frozenset(("std_msgs/Header", "std_msgs/msg/Header", "Header"))
_CDR_LE = b"\x00\x01"
_CDR_BE = b"\x00\x00"


class RecordingError(ValueError):
    """A recording cannot be written or read: bad input, unknown type, corrupt or foreign file.

    Every error of :mod:`ncs_testbed.recording` is one; the message names the topic, type or
    byte offset concerned, so that the command line can print it on one line.
    """


def normalize_type_name(type_name: str) -> tuple[str, str, str]:
    """Split ``pkg/msg/Type`` or ``pkg/Type`` into ``(pkg, namespace, Type)``.

    Raises
    ------
    RecordingError
        If ``type_name`` is not of either form.
    """
    match = _TYPE_NAME.match(type_name) if isinstance(type_name, str) else None
    if match is None:
        raise RecordingError(
            f"bad ROS message type name {type_name!r}: expected 'pkg/msg/Type' or 'pkg/Type'"
        )
    pkg, namespace, name = match.groups()
    return pkg, namespace or "msg", name


def share_dirs() -> tuple[Path, ...]:
    """The ``share`` folders searched for ``.msg`` files, in ``AMENT_PREFIX_PATH`` order.

    ``sys.prefix/share`` (the venv that carries the ROS wheels) comes last, so that the
    search works without a sourced ROS environment.
    """
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    seen: dict[Path, None] = {}
    for prefix in prefixes:
        seen.setdefault(Path(prefix) / "share", None)
    return tuple(seen)


def _resolve_dirs(dirs: Sequence[str | os.PathLike] | None) -> tuple[Path, ...]:
    return share_dirs() if dirs is None else tuple(Path(d) for d in dirs)


def _interface_file(pkg: str, namespace: str, name: str, suffix: str, dirs: tuple[Path, ...]):
    for share in dirs:
        candidate = share / pkg / namespace / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    return None


@functools.lru_cache(maxsize=512)
def _msg_text(pkg: str, namespace: str, name: str, dirs: tuple[Path, ...]) -> str:
    path = _interface_file(pkg, namespace, name, ".msg", dirs)
    if path is None:
        raise RecordingError(
            f"unknown message type {pkg}/{namespace}/{name}: no {pkg}/{namespace}/{name}.msg "
            f"under {', '.join(str(d) for d in dirs) or '(no share folders)'}"
        )
    # Bytes decoded as they are: rosbag2 copies the file unchanged (no newline translation).
    return path.read_bytes().decode("utf-8")


def _dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text as ``pkg/Type``, sorted like a std::set."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        if field_type == "Header":
            # ROS 1 shorthand; ROS 2 files spell it std_msgs/Header.
            deps.add("std_msgs/Header")
        elif "/" in field_type:
            deps.add(field_type)
        else:
            deps.add(f"{package}/{field_type}")
    return sorted(deps)


@functools.lru_cache(maxsize=256)
def _full_text(pkg: str, namespace: str, name: str, dirs: tuple[Path, ...]) -> str:
    root = f"{pkg}/{namespace}/{name}"
    seen: set[str] = set()

    def append(p: str, ns: str, n: str, depth: int) -> str:
        if depth <= 0:
            raise RecordingError(f"definition of {root} nests deeper than {_MAX_DEPTH} levels")
        text = _msg_text(p, ns, n, dirs)
        out = [text]
        for dep in _dependencies(text, p):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, dep_ns, dep_name = normalize_type_name(dep)
            try:
                body = append(dep_pkg, dep_ns, dep_name, depth - 1)
            except RecordingError as exc:
                raise RecordingError(f"{root}: dependency {dep} of {p}/{n}: {exc}") from None
            out.append(f"\n{SEPARATOR}\nMSG: {dep}\n{body}")
        return "".join(out)

    return append(pkg, namespace, name, _MAX_DEPTH)


def message_definition(
    type_name: str, share_dirs: Sequence[str | os.PathLike] | None = None
) -> str:
    r"""The full message definition of a type, in rosbag2's layout (the ``ros2msg`` schema).

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (or ``pkg/Type``).
    share_dirs : sequence of path-like, optional
        ``share`` folders to search; default :func:`share_dirs`.

    Returns
    -------
    str
        The top-level ``.msg`` text, then per dependency ``"\n" + "=" * 80 + "\n"``,
        ``"MSG: pkg/Type\n"`` and its text. Results are cached.

    Raises
    ------
    RecordingError
        Bad type name, or the type or one of its dependencies is not installed.

    Examples
    --------
    >>> text = message_definition("sensor_msgs/msg/JointState")
    >>> text.count("MSG: ")  # std_msgs/Header, builtin_interfaces/Time
    2
    """
    pkg, namespace, name = normalize_type_name(type_name)
    return _full_text(pkg, namespace, name, _resolve_dirs(share_dirs))


def type_hash(type_name: str, share_dirs: Sequence[str | os.PathLike] | None = None) -> str | None:
    """The ``RIHS01_…`` type hash of a type, from the ``.json`` next to its ``.msg``.

    Returns None where the file or the entry is missing (an older or a hand-built package).
    """
    pkg, namespace, name = normalize_type_name(type_name)
    path = _interface_file(pkg, namespace, name, ".json", _resolve_dirs(share_dirs))
    if path is None:
        return None
    try:
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError, AttributeError):
        return None
    wanted = f"{pkg}/{namespace}/{name}"
    for entry in hashes:
        if isinstance(entry, dict) and entry.get("type_name") == wanted:
            value = entry.get("hash_string")
            return value if isinstance(value, str) else None
    return None


def first_field_is_header(
    type_name: str, share_dirs: Sequence[str | os.PathLike] | None = None
) -> bool:
    """Whether the first serialized field of a type is a ``std_msgs/Header``.

    Constants (``TYPE NAME=value``) are not serialized, so they are skipped.

    Raises
    ------
    RecordingError
        Bad or unknown type name.
    """
    pkg, namespace, name = normalize_type_name(type_name)
    text = _msg_text(pkg, namespace, name, _resolve_dirs(share_dirs))
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) == 2 and "=" in parts[1]:
            continue  # a constant (NAME=value; a field's default value has no '=')
        return parts[0] in _HEADER_TYPES
    return False


_STAMP_LE = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")


def header_stamp_ns(cdr: bytes | bytearray | memoryview) -> int | None:
    """``header.stamp`` of a CDR message whose first field is a ``std_msgs/Header``, ns.

    The stamp (``int32 sec``, ``uint32 nanosec``) is the first thing after the 4-byte
    encapsulation header, whose first two bytes give the byte order: ``00 01`` little-endian
    CDR, ``00 00`` big-endian CDR.

    Returns
    -------
    int or None
        ``sec * 10**9 + nanosec``; None if the data is shorter than 12 bytes or its
        encapsulation is not plain CDR.
    """
    if len(cdr) < 12:
        return None
    kind = bytes(cdr[:2])
    if kind == _CDR_LE:
        sec, nanosec = _STAMP_LE.unpack_from(cdr, 4)
    elif kind == _CDR_BE:
        sec, nanosec = _STAMP_BE.unpack_from(cdr, 4)
    else:
        return None
    return sec * 1_000_000_000 + nanosec
