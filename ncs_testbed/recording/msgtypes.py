"""The Python class of a ROS message type from its name (rosidl_runtime_py is not available)."""

from __future__ import annotations

import importlib

from ncs_testbed.recording.schema import RecordingError

__all__ = ["message_class"]


def message_class(type_name: str) -> type:
    """The class of ``pkg/msg/Type``; RecordingError if it is not installed."""
    try:
        pkg, kind, name = type_name.split("/")
        if kind != "msg":
            raise ValueError(type_name)
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ValueError, ImportError, AttributeError):
        raise RecordingError(f"message type {type_name!r} is not installed") from None
