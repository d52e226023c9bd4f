"""What a recording holds: topics, rates, run metadata, per-hop delays and relay counters.

The delays come from the stamps alone. Every message of the loop carries the header stamp of
the motor sample it derives from, and the recorder logs each message when it receives it, so

* motor → controller: ``/controller/measurement`` log_time − header stamp is the age of a
  measurement when it reaches the controller side (feedback relay delay plus transport);
* controller → motor: ``/motor/command`` log_time − header stamp is the total age of a command
  when it reaches the motor side (both hops plus the controller's computation).

The relays' own counters (``lost``, ``dropped_overflow``, ``dropped_stale``, ``received``,
``released``) are taken from the last ``/diagnostics`` status of the relays ``feedback: relay``
and ``feedforward: relay`` (:mod:`ncs_nodekit.status_names`).
"""

from __future__ import annotations

import json
import os
import re
from typing import Any

import numpy as np

from ncs_nodekit.status_names import TASKS, field_name, status_name
from ncs_testbed.recording.arrays import Recording, TopicData, load

__all__ = [
    "HOPS",
    "RELAYS",
    "RELAY_KEYS",
    "delay_statistics",
    "inspect_recording",
    "summarize",
]

HOPS = {
    "motor_to_controller": "/controller/measurement",
    "controller_to_motor": "/motor/command",
}
"""Hop name → the topic whose log_time − header stamp measures it."""
STRUCTURE_HOPS = {"controller_to_plant": "/structure/command"}
"""The structure loop's command hop; each sensor channel adds ``plant_to_controller_channel_k``
(``/controller/channel_k``) when the recording has it."""
RELAYS = ("feedback", "feedforward")
_CHANNEL = re.compile(r"^/controller/(channel_[1-9][0-9]*)$")
RELAY_KEYS = ("received", "lost", "dropped_overflow", "dropped_stale", "released")
_DIAGNOSTICS = "/diagnostics"


def _decode_value(text: str) -> Any:
    """A metadata value: its JSON meaning if it is JSON, else the string."""
    try:
        return json.loads(text)
    except (TypeError, ValueError):
        return text


def delay_statistics(delays_ns: np.ndarray) -> dict[str, float | int] | None:
    """Median, p99, mean, min and max of delays given in ns; None for no delay.

    Each statistic comes in ms (``median_ms`` …) and in s (``median_s`` …). Percentiles use
    numpy's default (linear) interpolation, on the integer ns values.
    """
    if delays_ns.size == 0:
        return None
    d = delays_ns.astype(np.float64)
    values = {
        "median": float(np.median(d)),
        "p99": float(np.quantile(d, 0.99)),
        "mean": float(np.mean(d)),
        "min": float(np.min(d)),
        "max": float(np.max(d)),
    }
    out: dict[str, float | int] = {"count": int(d.size)}
    out.update({f"{k}_ms": v * 1e-6 for k, v in values.items()})
    out.update({f"{k}_s": v * 1e-9 for k, v in values.items()})
    return out


def _topic_summary(data: TopicData, skipped: int) -> dict[str, Any]:
    n = len(data)
    first = int(data.log_time_ns[0]) if n else None
    last = int(data.log_time_ns[-1]) if n else None
    span = (last - first) if n else 0
    return {
        "type": data.type_name,
        "count": n,
        "skipped": skipped,
        "rate_hz": (n - 1) / (span * 1e-9) if n >= 2 and span > 0 else None,
        "first_log_time_ns": first,
        "last_log_time_ns": last,
    }


def _hop(recording: Recording, topic: str) -> dict[str, Any] | None:
    data = recording.topics.get(topic)
    if data is None or data.stamp_ns is None or len(data) == 0:
        return None
    stats = delay_statistics(data.log_time_ns - data.stamp_ns)
    return None if stats is None else {"topic": topic, **stats}


def _last_value(column: np.ndarray) -> float | None:
    finite = column[~np.isnan(column)] if column.dtype.kind == "f" else column
    return float(finite[-1]) if finite.size else None


def _relay(recording: Recording, name: str) -> dict[str, int | float | None] | None:
    diag = recording.topics.get(_DIAGNOSTICS)
    if diag is None:
        return None
    # The status name is ``<node name>: relay``, the same in any namespace.
    status = status_name(name, TASKS["delay_relay"])
    if not any(k.startswith(f"{status}/") for k in diag.fields):
        return None
    out: dict[str, int | float | None] = {"status": status}
    for key in RELAY_KEYS:
        column = diag.fields.get(field_name(status, key))
        value = None if column is None else _last_value(column)
        out[key] = int(value) if value is not None and value.is_integer() else value
    return out


def _channels(recording: Recording) -> list[str]:
    """The structure loop's sensor channels in the recording (``channel_1``, …), in order."""
    found = [m.group(1) for t in recording.topics if (m := _CHANNEL.match(t))]
    return sorted(found, key=lambda c: int(c.split("_")[1]))


def _hops(recording: Recording) -> dict[str, str]:
    """The structure loop's hops for a recording of it, else the motor loop's."""
    channels = _channels(recording)
    if not (channels or "/structure/state" in recording.topics):
        return dict(HOPS)
    return {**{f"plant_to_controller_{c}": f"/controller/{c}" for c in channels}, **STRUCTURE_HOPS}


def _relays(recording: Recording) -> tuple[str, ...]:
    """The motor loop's relays, or the structure's (its channels and the command relay)."""
    channels = _channels(recording)
    return (*channels, "feedforward") if channels else RELAYS


def summarize(recording: Recording) -> dict[str, Any]:
    """The inspection of a loaded recording as a JSON-ready dict (see :func:`inspect_recording`)."""
    skipped = recording.skipped
    topics = {t: _topic_summary(d, skipped.get(t, 0)) for t, d in sorted(recording.topics.items())}
    firsts = [v["first_log_time_ns"] for v in topics.values() if v["count"]]
    lasts = [v["last_log_time_ns"] for v in topics.values() if v["count"]]
    start = min(firsts) if firsts else None
    end = max(lasts) if lasts else None
    return {
        "file": str(recording.path),
        "report": recording.report.to_dict(),
        "message_count": sum(v["count"] for v in topics.values()),
        "start_ns": start,
        "end_ns": end,
        "duration_s": (end - start) * 1e-9 if start is not None else None,
        "topics": topics,
        "metadata": {
            name: {k: _decode_value(v) for k, v in values.items()}
            for name, values in recording.metadata.items()
        },
        "hops": {hop: _hop(recording, topic) for hop, topic in _hops(recording).items()},
        "relays": {name: _relay(recording, name) for name in _relays(recording)},
    }


def inspect_recording(path: str | os.PathLike) -> dict[str, Any]:
    """Inspect a recording (complete or cut short).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mcap`` file.

    Returns
    -------
    dict
        ``file``; ``report`` (:class:`~ncs_testbed.recording.reader.ReadReport` as a dict:
        also ``damaged_chunks`` and ``skipped``, the undecodable messages per topic);
        ``message_count`` (the readable messages); ``start_ns``, ``end_ns`` (log time) and
        ``duration_s``; ``topics``: per topic ``type``, ``count``, ``skipped`` (messages that
        did not decode, not in ``count``), ``rate_hz`` ((count − 1) / span),
        ``first_log_time_ns``, ``last_log_time_ns``; ``metadata``: every record by name,
        values that are JSON decoded; ``hops``: ``motor_to_controller`` and
        ``controller_to_motor`` delay statistics (``count``, ``median_ms``, ``p99_ms``,
        ``mean_ms``, ``min_ms``, ``max_ms`` and the same in s, ``median_s`` …) and their
        ``topic``, or None where the topic is missing; ``relays``:
        ``feedback`` and ``feedforward`` counters from their last diagnostics, or None.

    Raises
    ------
    RecordingError
        Not an MCAP file, or a topic whose schema or encoding is not ROS 2's.
    """
    return summarize(load(path))
