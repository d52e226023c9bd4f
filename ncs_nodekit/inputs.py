"""A subscription that counts what it cannot use: malformed bytes, and samples DDS reports lost.

A typed rclpy subscription hands a message to its callback only if the middleware could
deserialize it; one that could not is skipped without a trace in the node (rclpy 7.1.6 with
``rmw_fastrtps_cpp``, measured with both the EventsExecutor and the SingleThreadedExecutor),
and for some malformed bytes the typesupport writes "sequence size exceeds remaining buffer"
to stderr on every one. :class:`CheckedInput` subscribes raw instead: it checks the bytes'
structure first (:mod:`ncs_nodekit.cdr`, which never prints), then deserializes them, and counts
and drops what fails either step, logging only the first (one line, with the reason).

Lost samples. Fast DDS reports the samples it knows a reader missed (a gap in a best-effort
stream, or samples a reliable writer overwrote before this reader had them) as the
``message_lost`` event. rclpy's ``SubscriptionEventCallbacks(message_lost=...)`` cannot be used
with the EventsExecutor that every node spins: the first lost-sample event blocks the executor
for good inside ``EventHandler.take_data`` (measured with rclpy 7.1.6; the SingleThreadedExecutor
delivers the same events). So the event is read here by polling: :meth:`CheckedInput.lost`
takes the event's running total, and nodes call it from their diagnostics report. A sample that
the reader's own history (``KEEP_LAST`` depth) overwrote before the node took it is not
reported by DDS and is not in that count.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

from rclpy.event_handler import QoSSubscriptionEventType, UnsupportedEventTypeError

# The event handle itself, without the waitable (rclpy.event_handler.EventHandler) that an
# executor would wait on: the one object rclpy offers for reading an event by polling.
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from ncs_nodekit.cdr import layout
from ncs_nodekit.fast_joint_state import decode_joint_state

__all__ = ["CheckedInput", "destroy_inputs"]

# Every node's inputs, so that the node shell can destroy their event handles with the node:
# an event handle keeps its subscription, and with it the node, alive in rcl.
_INPUTS: weakref.WeakKeyDictionary[Node, list[CheckedInput]] = weakref.WeakKeyDictionary()

# rclpy's RMWError (a RuntimeError): what deserialize_message raises on bytes it cannot read.
_DESERIALIZE_ERRORS = (RuntimeError,)


class CheckedInput:
    """A raw subscription that passes on only messages that decode, and counts the others.

    Parameters
    ----------
    node : rclpy.node.Node
        The subscribing node.
    msg_class : type
        The message class of the topic.
    topic : str
        Topic name (relative names resolve in the node's namespace).
    callback : callable
        Called with each message that passed: the decoded message, or with ``decode=False`` the
        serialized bytes themselves.
    qos : QoSProfile or int
        The subscription's QoS (an int is a KEEP_LAST depth).
    decode : bool
        Deserialize and pass on the message (True), or pass on the bytes (False: a relay).
    check : bool
        Check the bytes before they are passed on. With ``decode=False`` and ``check=False``
        nothing is checked (a relay with validation off); with ``decode=True`` the check always
        runs.

    Attributes
    ----------
    malformed : int
        Messages dropped as undecodable so far.
    """

    def __init__(
        self,
        node: Node,
        msg_class: type,
        topic: str,
        callback: Callable[[object], None],
        qos: QoSProfile | int,
        *,
        decode: bool = True,
        check: bool = True,
    ) -> None:
        self._node = node
        self._class = msg_class
        self._callback = callback
        self._decode = decode
        self.check = check
        self._layout = layout(msg_class)
        # The loop's own type has a one-pass decoder; the exact path handles what it does not.
        self._fast = decode_joint_state if msg_class is JointState else None
        self.malformed = 0
        self.subscription = node.create_subscription(msg_class, topic, self.receive, qos, raw=True)
        self.topic = self.subscription.topic_name
        self._lost_event = None
        try:
            with self.subscription.handle:
                self._lost_event = _rclpy.EventHandle(
                    self.subscription.handle,
                    QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST,
                )
        except UnsupportedEventTypeError:
            pass  # lost() is then None: not known
        self._lost_total = 0
        _INPUTS.setdefault(node, []).append(self)

    def problem(self, data: bytes) -> str | None:
        """Why ``data`` cannot be decoded as this input's type; None if it can.

        The structural check where the type has a layout, else a trial deserialization.
        """
        if self._layout is not None:
            return self._layout.problem(data)
        try:
            deserialize_message(data, self._class)
        except _DESERIALIZE_ERRORS as exc:
            return f"cannot be deserialized ({exc})"
        return None

    def receive(self, data: bytes) -> None:
        """Handle one serialized message as it arrived (the subscription's callback)."""
        if not self._decode:
            if self.check:
                reason = self.problem(data)
                if reason is not None:
                    self._drop(reason)
                    return
            self._callback(data)
            return
        if self._fast is not None and (msg := self._fast(data)) is not None:
            self._callback(msg)
            return
        if self._layout is not None:
            reason = self._layout.problem(data)
            if reason is not None:
                self._drop(reason)
                return
        try:
            msg = deserialize_message(data, self._class)
        except _DESERIALIZE_ERRORS as exc:
            self._drop(f"cannot be deserialized ({exc})")
            return
        self._callback(msg)

    def _drop(self, reason: str) -> None:
        self.malformed += 1
        if self.malformed == 1:
            self._node.get_logger().warning(
                f"{self.topic}: dropped a malformed {self._class.__name__} ({reason}); "
                "later ones are only counted, in /diagnostics"
            )

    def lost(self) -> int | None:
        """Samples DDS reports lost on this input so far; None where it cannot tell."""
        event = self._lost_event
        if event is None:
            return None
        with event:
            info = event.take_event()
        if info is not None:
            self._lost_total = int(info.total_count)
        return self._lost_total

    def destroy(self) -> None:
        """Destroy the subscription (and its lost-sample event)."""
        if self._lost_event is not None:
            self._lost_event.destroy_when_not_in_use()
            self._lost_event = None
        self._node.destroy_subscription(self.subscription)


def destroy_inputs(node: Node) -> None:
    """Destroy what every CheckedInput of ``node`` holds outside the node's own entities.

    Without it, a destroyed node stays alive in rcl (its event handles hold its subscriptions),
    and a process that constructs the node again gets a second one beside it.
    """
    for checked in _INPUTS.pop(node, []):
        if checked.subscription in node.subscriptions:
            checked.destroy()
