"""delay_relay: the delay and loss channel (a pure core, and its rclpy node in ``node.py``).

The pure core re-exported here has no ROS import: delay models (:mod:`delay_relay.models`),
loss models (:mod:`delay_relay.loss`) and the channel that queues, loses and releases messages
(:mod:`delay_relay.channel`). Times in the channel API are integer nanoseconds; model
parameters are seconds.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

# Where each public name lives. A submodule is imported on the first use of one of its
# names, so that importing one submodule (which runs this file) does not import them all.
_WHERE = {
    "BernoulliLoss": "loss",
    "Channel": "channel",
    "ChannelConfigError": "models",
    "ChannelStats": "channel",
    "ConstantDelay": "models",
    "DEFAULT_STATS_WINDOW": "channel",
    "DELAY_KINDS": "models",
    "DelayModel": "models",
    "GilbertElliottLoss": "loss",
    "LOSS_KINDS": "loss",
    "LossModel": "loss",
    "NoLoss": "loss",
    "NormalDelay": "models",
    "ORDER_POLICIES": "channel",
    "Offer": "channel",
    "Release": "channel",
    "ShiftedExponentialDelay": "models",
    "TraceDelay": "models",
    "TraceExhaustedError": "models",
    "UniformDelay": "models",
    "make_delay_model": "models",
    "make_loss_model": "loss",
}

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
