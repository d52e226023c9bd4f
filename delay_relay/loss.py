"""Loss models of the relay channel: which messages never arrive.

Every model has ``drop(rng) -> bool`` (called once per offered message with the generator the
channel dedicates to losses), ``reset()``, ``describe()`` (kind and parameters, for run
metadata), ``stationary_loss_rate()`` and ``mean_burst_length()`` (the long-run mean number of
consecutive lost messages). Probabilities are per message, finite reals in [0, 1], bool refused;
a violation raises :class:`~delay_relay.models.ChannelConfigError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .models import ChannelConfigError, _check_kind_params, _check_real

__all__ = [
    "LOSS_KINDS",
    "BernoulliLoss",
    "GilbertElliottLoss",
    "LossModel",
    "NoLoss",
    "make_loss_model",
]

LOSS_KINDS = ("none", "bernoulli", "gilbert_elliott")
"""Kinds accepted by :func:`make_loss_model`."""


@runtime_checkable
class LossModel(Protocol):
    """What :class:`~delay_relay.channel.Channel` needs from a loss model."""

    def drop(self, rng: np.random.Generator) -> bool:
        """Whether the next message is lost."""
        ...

    def reset(self) -> None:
        """Restart the model's own state, if it has any."""
        ...

    def describe(self) -> dict[str, Any]:
        """Kind and parameters, for run metadata."""
        ...

    def stationary_loss_rate(self) -> float:
        """Long-run fraction of messages lost."""
        ...

    def mean_burst_length(self) -> float:
        """Long-run mean number of consecutive lost messages (0 if none is ever lost)."""
        ...


def _check_probability(owner: str, name: str, value: object) -> float:
    """Return ``value`` as a float in [0, 1], or raise :class:`ChannelConfigError`."""
    p = _check_real(owner, name, value)
    if not 0.0 <= p <= 1.0:
        raise ChannelConfigError(f"{owner}: {name}={p!r} must be a probability in [0, 1]")
    return p


@dataclass(frozen=True)
class NoLoss:
    """Nothing is ever lost; no random number is drawn."""

    def drop(self, rng: np.random.Generator) -> bool:
        """Return False."""
        return False

    def reset(self) -> None:
        """Do nothing: the model has no state."""

    def describe(self) -> dict[str, Any]:
        """``{"kind": "none"}``."""
        return {"kind": "none"}

    def stationary_loss_rate(self) -> float:
        """0."""
        return 0.0

    def mean_burst_length(self) -> float:
        """0: there are no bursts."""
        return 0.0


@dataclass(frozen=True)
class BernoulliLoss:
    """Each message is lost independently with probability ``p``.

    Parameters
    ----------
    p : float
        Loss probability per message, in [0, 1]. One uniform draw is made per message even
        when p is 0 or 1, so the loss stream advances the same way for every p.
    """

    p: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "p", _check_probability("BernoulliLoss", "p", self.p))

    def drop(self, rng: np.random.Generator) -> bool:
        """Lose the next message with probability ``p``."""
        # random() is in [0, 1), so p = 1 always drops and p = 0 never does.
        return rng.random() < self.p

    def reset(self) -> None:
        """Do nothing: the model has no state."""

    def describe(self) -> dict[str, Any]:
        """``{"kind": "bernoulli", "p": p}``."""
        return {"kind": "bernoulli", "p": self.p}

    def stationary_loss_rate(self) -> float:
        """``p``."""
        return self.p

    def mean_burst_length(self) -> float:
        """1/(1 − p): burst lengths are geometric (0 for p = 0, ``inf`` for p = 1)."""
        if self.p == 0.0:
            return 0.0
        return math.inf if self.p == 1.0 else 1.0 / (1.0 - self.p)


class _GEState:
    """Mutable state of a :class:`GilbertElliottLoss`: whether the chain is in the bad state."""

    __slots__ = ("bad",)

    def __init__(self) -> None:
        self.bad = False


@dataclass(frozen=True)
class GilbertElliottLoss:
    """Bursty loss: a two-state (good/bad) Markov chain, evaluated once per message.

    For each message, in this order: (1) the chain makes one transition, good → bad with
    probability ``p_good_to_bad`` or bad → good with ``p_bad_to_good``; (2) the message is lost
    with the loss probability of the state it is now in. The chain starts in the good state
    (and :meth:`reset` returns it there), so the first message's state is already the result of
    one transition. Two uniform draws are made per message, whatever the parameters.

    Let a = p_good_to_bad, b = p_bad_to_good, h_G = loss_in_good, h_B = loss_in_bad. The
    stationary distribution is π_B = a/(a + b), π_G = b/(a + b), and the loss rate is
    r = π_G·h_G + π_B·h_B. With ``loss_in_good = 0`` and ``loss_in_bad = 1`` this is the
    Gilbert model: every burst is one stay in the bad state, of mean length 1/b.

    Degenerate chain: with a = b = 0 the chain never leaves the state it starts in, the good
    state, so the model is Bernoulli(h_G) and the stationary quantities are those of the good
    state (π_B = 0). This is accepted rather than refused, because it is the a → 0 limit of a
    valid chain; a configuration that really wants bursts should check
    :meth:`stationary_bad_fraction`.

    Parameters
    ----------
    p_good_to_bad : float
        Per-message transition probability good → bad, in [0, 1].
    p_bad_to_good : float
        Per-message transition probability bad → good, in [0, 1].
    loss_in_good : float, optional
        Loss probability in the good state, in [0, 1]. Default 0.
    loss_in_bad : float, optional
        Loss probability in the bad state, in [0, 1]. Default 1.
    """

    p_good_to_bad: float
    p_bad_to_good: float
    loss_in_good: float = 0.0
    loss_in_bad: float = 1.0
    _state: _GEState = field(default_factory=_GEState, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("p_good_to_bad", "p_bad_to_good", "loss_in_good", "loss_in_bad"):
            value = _check_probability("GilbertElliottLoss", name, getattr(self, name))
            object.__setattr__(self, name, value)

    @property
    def in_bad_state(self) -> bool:
        """Whether the chain is in the bad state (the state of the last message)."""
        return self._state.bad

    def drop(self, rng: np.random.Generator) -> bool:
        """Make one transition, then lose the message with the new state's probability."""
        state = self._state
        if state.bad:
            if rng.random() < self.p_bad_to_good:
                state.bad = False
        elif rng.random() < self.p_good_to_bad:
            state.bad = True
        return rng.random() < (self.loss_in_bad if state.bad else self.loss_in_good)

    def reset(self) -> None:
        """Put the chain back in the good state."""
        self._state.bad = False

    def describe(self) -> dict[str, Any]:
        """Kind and the four probabilities."""
        return {
            "kind": "gilbert_elliott",
            "p_good_to_bad": self.p_good_to_bad,
            "p_bad_to_good": self.p_bad_to_good,
            "loss_in_good": self.loss_in_good,
            "loss_in_bad": self.loss_in_bad,
        }

    def stationary_bad_fraction(self) -> float:
        """Long-run fraction of messages sent in the bad state, π_B = a/(a + b).

        0 for the degenerate a = b = 0 (the chain stays in the good state it starts in).
        """
        a, b = self.p_good_to_bad, self.p_bad_to_good
        return 0.0 if a + b == 0.0 else a / (a + b)

    def stationary_loss_rate(self) -> float:
        """Long-run fraction of messages lost, r = π_G·h_G + π_B·h_B."""
        pi_b = self.stationary_bad_fraction()
        return (1.0 - pi_b) * self.loss_in_good + pi_b * self.loss_in_bad

    def mean_burst_length(self) -> float:
        """Long-run mean number of consecutive lost messages.

        By the ergodic theorem the mean burst length is (rate of lost messages)/(rate of burst
        ends), that is r / P(a message is lost and the next one is not). In stationarity

            P(lost, next not lost) = π_G·h_G·q_G + π_B·h_B·q_B,

        where q_s = Σ_t P(s → t)·(1 − h_t) is the probability that the next message is not
        lost given the state s of this one (q_G = (1 − a)(1 − h_G) + a(1 − h_B),
        q_B = b(1 − h_G) + (1 − b)(1 − h_B)). Every term is non-negative, so the formula has
        no cancellation. For h_G = 0, h_B = 1 it reduces to 1/b.

        Returns
        -------
        float
            Mean burst length (messages); 0 when no message is ever lost, ``inf`` when a loss
            is never followed by a delivery (e.g. an absorbing bad state with h_B = 1).
        """
        a, b = self.p_good_to_bad, self.p_bad_to_good
        h_g, h_b = self.loss_in_good, self.loss_in_bad
        pi_b = self.stationary_bad_fraction()
        pi_g = 1.0 - pi_b
        rate = pi_g * h_g + pi_b * h_b
        if rate == 0.0:
            return 0.0
        q_g = (1.0 - a) * (1.0 - h_g) + a * (1.0 - h_b)
        q_b = b * (1.0 - h_g) + (1.0 - b) * (1.0 - h_b)
        ends = pi_g * h_g * q_g + pi_b * h_b * q_b
        return math.inf if ends == 0.0 else rate / ends


_LOSS_PARAMS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "none": ((), ()),
    "bernoulli": (("p",), ()),
    "gilbert_elliott": (("p_good_to_bad", "p_bad_to_good"), ("loss_in_good", "loss_in_bad")),
}


def make_loss_model(kind: str, **params: Any) -> LossModel:
    """Build a loss model from its kind and parameters, as they come from a config file.

    Parameters
    ----------
    kind : str
        One of :data:`LOSS_KINDS`.
    **params
        ``none``: no parameter; ``bernoulli``: ``p``; ``gilbert_elliott``: ``p_good_to_bad``,
        ``p_bad_to_good``, optional ``loss_in_good``, ``loss_in_bad`` (all probabilities).

    Returns
    -------
    LossModel

    Raises
    ------
    ChannelConfigError
        For an unknown kind, a missing or unexpected parameter (the message lists the valid
        ones) or an invalid value.
    """
    _check_kind_params("make_loss_model", kind, params, _LOSS_PARAMS)
    if kind == "none":
        return NoLoss()
    if kind == "bernoulli":
        return BernoulliLoss(**params)
    return GilbertElliottLoss(**params)
