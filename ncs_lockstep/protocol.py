"""Wire format of the lockstep protocol (std_msgs/Int64MultiArray).

A node announces what it sent on a lockstep topic X on ``X/_lockstep`` (:func:`announce_topic`),
which only X's readers and the time owner subscribe to; a node without lockstep outputs (the
recorder) sends its progress, and every node its hello, on ``_lockstep/progress``, which only
the time owner reads. (A single shared topic was measured first: every node then decodes every
other node's messages, and the loop ran at 2.7–3.1× real time instead of 3.6–3.8×.) The time
owner sends its grant on ``_lockstep/grant`` and the simulated time on ``/clock``.

The protocol's names are relative, so that a loop under a namespace keeps its protocol to
itself, and hidden (a token that starts with ``_``), so that ``ros2 topic list`` shows only the
loop's own topics. ``/clock`` is absolute: rclpy's time source reads exactly that name.

No custom message type can be built here (the package is pure Python, with no rosidl step), so
the protocol uses a standard one. Both kinds of message name their sender in
``layout.dim[0].label`` and their kind in ``layout.dim[0].size``:

``HELLO`` (before the start, repeated): ``dim[0].stride`` = 1 once the sender is ready (its
endpoints exist) and has received a grant message. Then one dimension per endpoint, label
``"out:<topic>"`` with ``size`` = the data publisher's matched subscriptions and ``stride`` =
its announcement publisher's, or ``"in:<topic>"`` (size 0).

``PROGRESS``: ``dim[0].stride`` = sequence number. ``data[0]`` = the promise P (ns): the
sender will never send a message with a time earlier than P. ``data[1]`` = its safe time S
(ns): every lockstep message on its inputs with a time earlier than S has arrived
(:data:`FOREVER_NS` without inputs); the owner publishes no ``/clock`` beyond any node's S.
``data[2]`` = how many grant messages it has received (the owner's liveness check). Then one
dimension per output topic: label = topic, ``size`` = how many messages the sender published
on it since its previous progress message, ``stride`` = how many in total; their send times
(ns) follow in ``data``, in publication order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from std_msgs.msg import Int64MultiArray, MultiArrayDimension

__all__ = [
    "CLOCK_TOPIC",
    "FOREVER_NS",
    "GRANT_TOPIC",
    "PROGRESS_TOPIC",
    "Hello",
    "Progress",
    "announce_topic",
    "decode",
    "encode_hello",
    "encode_progress",
]

PROGRESS_TOPIC = "_lockstep/progress"
"""Hellos, and the progress of nodes without lockstep outputs (relative to the node namespace)."""
GRANT_TOPIC = "_lockstep/grant"
"""The time owner's grant G: no node processes an event at or after G (relative)."""
CLOCK_TOPIC = "/clock"
"""The simulated time every node's ROS clock follows (absolute: rclpy's time source reads it)."""
FOREVER_NS = 2**63 - 1
"""A promise with no bound (int64 max, ns)."""


def announce_topic(topic: str) -> str:
    """Where the writer of ``topic`` announces its send times and promise."""
    return f"{topic.rstrip('/')}/_lockstep"


_HELLO = 1
_PROGRESS = 2


@dataclass(frozen=True)
class Hello:
    """A participant's announcement before the start."""

    node: str
    ready: bool
    outputs: dict[str, tuple[int, int]]  # topic → matched subscriptions (data, announcements)
    inputs: tuple[str, ...]


@dataclass(frozen=True)
class Progress:
    """A participant's promise and what it has sent since its previous progress."""

    node: str
    seq: int
    promise_ns: int
    safe_ns: int
    grant_count: int
    sends: dict[str, list[int]] = field(default_factory=dict)  # topic → new send times (ns)
    totals: dict[str, int] = field(default_factory=dict)  # topic → total sent


def _dim(label: str, size: int, stride: int = 0) -> MultiArrayDimension:
    return MultiArrayDimension(label=label, size=size, stride=stride)


def encode_hello(hello: Hello) -> Int64MultiArray:
    """The message for a :class:`Hello`."""
    if any(n < 0 or a < 0 for n, a in hello.outputs.values()):
        raise ValueError(f"matched subscription counts must be >= 0, got {hello.outputs}")
    msg = Int64MultiArray()
    dims = [_dim(hello.node, _HELLO, int(hello.ready))]
    dims += [_dim(f"out:{t}", n, a) for t, (n, a) in hello.outputs.items()]
    dims += [_dim(f"in:{t}", 0) for t in hello.inputs]
    msg.layout.dim = dims
    return msg


def encode_progress(p: Progress) -> Int64MultiArray:
    """The message for a :class:`Progress`."""
    if set(p.sends) - set(p.totals):
        raise ValueError(f"sends on topics without a total: {sorted(set(p.sends) - set(p.totals))}")
    msg = Int64MultiArray()
    dims = [_dim(p.node, _PROGRESS, p.seq % 2**32)]
    data = [p.promise_ns, p.safe_ns, p.grant_count]
    for topic, total in p.totals.items():
        times = p.sends.get(topic, [])
        dims.append(_dim(topic, len(times), total))
        data += times
    msg.layout.dim = dims
    msg.data = data
    return msg


def decode(msg: Int64MultiArray) -> Hello | Progress | None:
    """The :class:`Hello` or :class:`Progress` a message carries; None if it is neither."""
    dims = msg.layout.dim
    if not dims:
        return None
    head = dims[0]
    if head.size == _HELLO:
        outputs: dict[str, tuple[int, int]] = {}
        inputs: list[str] = []
        for d in dims[1:]:
            if d.label.startswith("out:"):
                outputs[d.label[4:]] = (int(d.size), int(d.stride))
            elif d.label.startswith("in:"):
                inputs.append(d.label[3:])
        return Hello(head.label, bool(head.stride), outputs, tuple(inputs))
    if head.size == _PROGRESS:
        data = msg.data
        if len(data) < 3:
            return None
        if len(data) != 3 + sum(int(d.size) for d in dims[1:]):
            return None  # truncated or malformed: never half-read
        sends: dict[str, list[int]] = {}
        totals: dict[str, int] = {}
        i = 3
        for d in dims[1:]:
            n = int(d.size)
            sends[d.label] = [int(x) for x in data[i : i + n]]
            totals[d.label] = int(d.stride)
            i += n
        return Progress(
            head.label, int(head.stride), int(data[0]), int(data[1]), int(data[2]), sends, totals
        )
    return None
