"""QoS profiles that both ends of a topic must agree on."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["LATCHED_QOS"]

LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""The current value of a state topic (the set-point): reliable, transient-local, depth 1.

A subscriber that joins late still receives the last value published; both the publisher and
the subscriber must use it (a volatile end gets nothing from the past).
"""
