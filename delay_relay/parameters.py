"""The relay's parameters (as the delay_relay node names them) → delay and loss models.

One mapping for the node and for the launcher's validation, so that the two cannot drift:
``delay_model`` with ``delay``, ``delay_low``/``delay_high``, ``delay_mean``/``delay_std``/
``delay_min`` and ``trace_file``; ``loss_model`` with ``loss_p`` and the ``ge_*`` parameters.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from delay_relay.loss import LOSS_KINDS, LossModel, make_loss_model
from delay_relay.models import DELAY_KINDS, ChannelConfigError, DelayModel, make_delay_model

__all__ = ["delay_model_from_parameters", "loss_model_from_parameters"]


def delay_model_from_parameters(p: Mapping[str, Any]) -> DelayModel:
    """The delay model that the relay parameters describe (raises ChannelConfigError)."""
    kind = p["delay_model"]
    args = {
        "constant": {"delay": p["delay"]},
        "uniform": {"low": p["delay_low"], "high": p["delay_high"]},
        "normal": {"mean": p["delay_mean"], "std": p["delay_std"], "minimum": p["delay_min"]},
        "shifted_exponential": {"minimum": p["delay_min"], "mean": p["delay_mean"]},
        "trace": {"path": p["trace_file"]},
    }
    if kind not in args:
        raise ChannelConfigError(
            f"delay_model must be one of {', '.join(DELAY_KINDS)}, got {kind!r}"
        )
    return make_delay_model(kind, **args[kind])


def loss_model_from_parameters(p: Mapping[str, Any]) -> LossModel:
    """The loss model that the relay parameters describe (raises ChannelConfigError)."""
    kind = p["loss_model"]
    args = {
        "none": {},
        "bernoulli": {"p": p["loss_p"]},
        "gilbert_elliott": {
            "p_good_to_bad": p["ge_p_good_to_bad"],
            "p_bad_to_good": p["ge_p_bad_to_good"],
            "loss_in_good": p["ge_loss_good"],
            "loss_in_bad": p["ge_loss_bad"],
        },
    }
    if kind not in args:
        raise ChannelConfigError(f"loss_model must be one of {', '.join(LOSS_KINDS)}, got {kind!r}")
    return make_loss_model(kind, **args[kind])
