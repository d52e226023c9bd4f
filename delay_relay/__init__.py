"""delay_relay: the delay and loss channel (a pure core, and its rclpy node in ``node.py``).

The pure core re-exported here has no ROS import: delay models (:mod:`delay_relay.models`),
loss models (:mod:`delay_relay.loss`) and the channel that queues, loses and releases messages
(:mod:`delay_relay.channel`). Times in the channel API are integer nanoseconds; model
parameters are seconds.
"""

from .channel import DEFAULT_STATS_WINDOW, ORDER_POLICIES, Channel, ChannelStats, Offer, Release
from .loss import (
    LOSS_KINDS,
    BernoulliLoss,
    GilbertElliottLoss,
    LossModel,
    NoLoss,
    make_loss_model,
)
from .models import (
    DELAY_KINDS,
    ChannelConfigError,
    ConstantDelay,
    DelayModel,
    NormalDelay,
    ShiftedExponentialDelay,
    TraceDelay,
    TraceExhaustedError,
    UniformDelay,
    make_delay_model,
)

__all__ = [
    "DEFAULT_STATS_WINDOW",
    "DELAY_KINDS",
    "LOSS_KINDS",
    "ORDER_POLICIES",
    "BernoulliLoss",
    "Channel",
    "ChannelConfigError",
    "ChannelStats",
    "ConstantDelay",
    "DelayModel",
    "GilbertElliottLoss",
    "LossModel",
    "NoLoss",
    "NormalDelay",
    "Offer",
    "Release",
    "ShiftedExponentialDelay",
    "TraceDelay",
    "TraceExhaustedError",
    "UniformDelay",
    "make_delay_model",
    "make_loss_model",
]
