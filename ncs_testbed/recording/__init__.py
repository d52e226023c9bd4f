"""Recording the loop to MCAP files that ``ros2 bag`` (Jazzy) and Foxglove open, and reading them.

:mod:`~ncs_testbed.recording.schema` (message definitions, header stamps),
:mod:`~ncs_testbed.recording.qos` (rosbag2's ``offered_qos_profiles`` YAML),
:mod:`~ncs_testbed.recording.writer` (:class:`BagWriter`),
:mod:`~ncs_testbed.recording.scan` (the one tolerant pass over a file's records that every reader
shares: damaged chunks skipped and counted, a file cut by a crash read up to the cut),
:mod:`~ncs_testbed.recording.reader` (:func:`messages`, :func:`read_report`; undecodable
messages skipped and counted per topic), :mod:`~ncs_testbed.recording.arrays` (:func:`load`:
numpy arrays per topic), :mod:`~ncs_testbed.recording.inspect` and
:mod:`~ncs_testbed.recording.playback` (what a replay publishes, in log-time order). None of
them imports rclpy; the recorder and replay nodes live in :mod:`ncs_testbed.ros`.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ncs_testbed.recording.arrays import Recording, TopicData, load
    from ncs_testbed.recording.inspect import inspect_recording
    from ncs_testbed.recording.qos import offered_qos_profiles_yaml, parse_offered_qos_profiles
    from ncs_testbed.recording.reader import ReadReport, messages, read_report
    from ncs_testbed.recording.schema import (
        RecordingError,
        first_field_is_header,
        header_stamp_ns,
        message_definition,
        type_hash,
    )
    from ncs_testbed.recording.writer import BagWriter

# Where each public name lives. A submodule is imported on the first use of one of its
# names, so that importing one submodule (which runs this file) does not import them all.
_WHERE = {
    "BagWriter": "writer",
    "ReadReport": "reader",
    "Recording": "arrays",
    "RecordingError": "schema",
    "TopicData": "arrays",
    "first_field_is_header": "schema",
    "header_stamp_ns": "schema",
    "inspect_recording": "inspect",
    "load": "arrays",
    "message_definition": "schema",
    "messages": "reader",
    "offered_qos_profiles_yaml": "qos",
    "parse_offered_qos_profiles": "qos",
    "read_report": "reader",
    "type_hash": "schema",
}

__all__ = [
    "BagWriter",
    "ReadReport",
    "Recording",
    "RecordingError",
    "TopicData",
    "first_field_is_header",
    "header_stamp_ns",
    "inspect_recording",
    "load",
    "message_definition",
    "messages",
    "offered_qos_profiles_yaml",
    "parse_offered_qos_profiles",
    "read_report",
    "type_hash",
]


def __getattr__(name: str) -> Any:
    """Import a public name's submodule on first use (PEP 562)."""
    try:
        submodule = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(import_module(f"{__name__}.{submodule}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})
