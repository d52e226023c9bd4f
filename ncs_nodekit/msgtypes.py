"""The Python class of a ROS message type from its name ``pkg/msg/Type``.

rosidl_runtime_py (which has this lookup) is not installable here, so it is done by importing
``pkg.msg``. Importing a message package does not import rclpy.
"""

from __future__ import annotations

import importlib

__all__ = ["MessageTypeError", "message_class"]


class MessageTypeError(ValueError):
    """A message type name that is malformed or not installed."""


def message_class(type_name: str) -> type:
    """The class of ``pkg/msg/Type``.

    Raises
    ------
    MessageTypeError
        The name does not look like ``pkg/msg/Type``, or the type is not installed.
    """
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg" or not all(parts):
        raise MessageTypeError(f"message_type must look like pkg/msg/Type, got {type_name!r}")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise MessageTypeError(f"message type {type_name!r} is not installed") from None
