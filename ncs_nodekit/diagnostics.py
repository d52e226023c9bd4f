"""One diagnostic status per node on the absolute topic ``/diagnostics``, as ROS names it.

Each node reports on one task, in one :class:`diagnostic_msgs.msg.DiagnosticStatus` per period:

- ``name`` is ``<node name>: <task>`` (the form of ``diagnostic_updater``, see
  :mod:`ncs_nodekit.status_names`), for example ``dc_motor_sim: motor``;
- ``hardware_id`` is the node's fully qualified name (``/dc_motor_sim``, or ``/ns/dc_motor_sim``
  in a namespace), never empty, so that statuses of the same name from two loops are told apart;
- the topic is absolute (``/diagnostics``), where ``diagnostic_aggregator`` and the tools look,
  whatever the node's namespace.

Values. A value that is absent (None: nothing measured yet) or not a number (NaN) is left out of
the status, never written as ``"None"`` or ``"nan"``; a reader takes a missing key as "not
known yet". Booleans are ``True``/``False``, numbers Python's ``str`` (``inf`` stays ``inf``).

Levels (each node states its own reasons in its report):

- OK: the node does its job;
- WARN: it does it, but degraded: the motor's command watchdog has tripped (voltage 0 for lack
  of commands); the controller's output is saturated; a relay dropped messages on queue
  overflow since its last report;
- ERROR: it cannot do its job: the motor is tripped by ``omega_trip`` (voltage held at 0 until
  reset); a relay's input has a publisher but the relay has no message type or publisher for it;
  the recorder cannot write its file.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import NamedTuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from ncs_nodekit.status_names import status_name
from ncs_nodekit.timers import replace_timer

__all__ = ["DIAGNOSTICS_TOPIC", "ERROR", "OK", "WARN", "Diagnostics", "Report", "key_values"]

DIAGNOSTICS_TOPIC = "/diagnostics"
OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


class Report(NamedTuple):
    """What a node reports: level (OK, WARN, ERROR), a one-line message and its values."""

    level: bytes
    message: str
    values: Mapping[str, object]


def key_values(values: Mapping[str, object]) -> list[KeyValue]:
    """The values as KeyValues, leaving out None and NaN (see the module docstring)."""
    out = []
    for key, value in values.items():
        if value is None or (isinstance(value, float) and math.isnan(value)):
            continue
        out.append(KeyValue(key=key, value=str(value)))
    return out


class Diagnostics:
    """Publish a node's status on ``/diagnostics`` every period.

    Parameters
    ----------
    node : rclpy.node.Node
        The reporting node.
    task : str
        What the status is about (``motor``, ``controller``, ``relay``, ``recording``).
    report : callable
        Called once per period; returns the :class:`Report`.
    period_s : float
        Publication period, s (node clock: sim time under ``use_sim_time``).
    hardware_id : str, optional
        Default: the node's fully qualified name.
    """

    def __init__(
        self,
        node: Node,
        task: str,
        report: Callable[[], Report],
        period_s: float,
        *,
        hardware_id: str | None = None,
    ) -> None:
        self._node = node
        self._report = report
        self.name = status_name(node.get_name(), task)
        self.hardware_id = hardware_id or node.get_fully_qualified_name()
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._timer = replace_timer(node, None, period_s, self.publish)

    def set_period(self, period_s: float) -> None:
        """Publish every ``period_s`` s from now on."""
        self._timer = replace_timer(self._node, self._timer, period_s, self.publish)

    def status(self) -> DiagnosticStatus:
        """The current status (calls the node's report)."""
        level, message, values = self._report()
        return DiagnosticStatus(
            level=level,
            name=self.name,
            message=message,
            hardware_id=self.hardware_id,
            values=key_values(values),
        )

    def publish(self) -> None:
        """Publish the current status now."""
        arr = DiagnosticArray()
        arr.header.stamp = self._node.get_clock().now().to_msg()
        arr.status = [self.status()]
        self._pub.publish(arr)
