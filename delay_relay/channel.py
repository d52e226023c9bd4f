"""The relay channel: hold each message for a sampled delay, lose some, release the rest.

Times in this API are integer nanoseconds (in whatever clock the caller uses: wall time, or
simulated time in lockstep); model parameters are seconds. For each offered message the channel

1. draws a delay d (s) from the delay model, for *every* message, lost or not, so the delay
   sequence does not depend on the loss model;
2. asks the loss model whether the message is lost (from an independent random stream);
3. if it is not lost, queues it with ``due_ns = origin_ns + round(d·1e9)``, exactly, in integer
   nanoseconds (never rounded to a period); if the queue already holds ``max_in_flight``
   messages the *oldest* queued one is dropped first (``dropped_overflow``).

Every message gets a sequence number ``seq`` (0, 1, 2, ... in order of offer, lost messages
included, so gaps in the delivered seqs show where messages went missing).

Order policies (:data:`ORDER_POLICIES`):

``"fifo"``
    Never reorder. A late message holds back the ones behind it: the scheduled release time of
    a message is max(its due time, the scheduled release time of the message released before
    it). A message dropped by overflow holds nothing back any more.
``"reorder"``
    Release by due time; equal due times in order of arrival (seq).
``"drop_stale"``
    Release by due time, but discard (``dropped_stale``) every message older (lower seq) than
    one already released, as a receiver that keeps only the newest sample would. The discard
    happens as soon as the newer message is released, so queue depth and :meth:`next_due_ns`
    never count a message that can no longer be delivered.

Runtime changes (``set_delay_model``, ``set_loss_model``, ``set_order``,
``set_max_in_flight``) apply to messages offered afterwards; queued messages keep their due
times. Changing the order policy re-orders the messages already queued under the new policy:
to ``"fifo"``, they leave in arrival order, none scheduled before the last release; to
``"reorder"``, each leaves at its due time (at once, if that is already past); to
``"drop_stale"``, the queued messages older than the newest message released so far are
discarded at once and counted, exactly as they would be on arrival at such a receiver.

The channel is **not thread-safe**: the node that calls :meth:`Channel.offer` from a
subscription callback and :meth:`Channel.release` from a release thread must hold a lock
around every call.
"""

from __future__ import annotations

import heapq
import math
import operator
from collections import OrderedDict, deque
from dataclasses import asdict, dataclass
from typing import Any, Literal, NamedTuple

import numpy as np

from .loss import LossModel, NoLoss
from .models import ChannelConfigError, DelayModel

__all__ = [
    "DEFAULT_STATS_WINDOW",
    "ORDER_POLICIES",
    "Channel",
    "ChannelStats",
    "Offer",
    "Release",
]

ORDER_POLICIES = ("fifo", "reorder", "drop_stale")
"""Order policies accepted by :class:`Channel`."""

DEFAULT_STATS_WINDOW = 4096
"""Number of most recent releases (and release errors) the percentiles are computed over."""

# A queued message: (due_ns, seq, origin_ns, delay_ns, payload). (due_ns, seq) is unique, so
# heap comparisons never reach the payload.
_Record = tuple[int, int, int, int, object]


class Offer(NamedTuple):
    """What became of one offered message.

    Attributes
    ----------
    status : {"queued", "lost"}
        ``"lost"`` if the loss model dropped it. A queued message may still be dropped later
        by overflow or as stale; :class:`ChannelStats` counts those.
    delay_ns : int
        Sampled delay (ns), drawn for lost messages too.
    due_ns : int
        ``origin_ns + delay_ns`` (ns): when the message is due (also for lost messages).
    seq : int
        Sequence number of the message.
    """

    status: Literal["queued", "lost"]
    delay_ns: int
    due_ns: int
    seq: int


class Release(NamedTuple):
    """One released message.

    Attributes
    ----------
    payload : object
        The payload given to :meth:`Channel.offer`, untouched.
    seq : int
        Its sequence number.
    origin_ns : int
        Its origin time (ns).
    due_ns : int
        ``origin_ns + delay_ns`` (ns).
    release_ns : int
        Scheduled release time (ns): ``due_ns``, or later under ``"fifo"`` when an earlier
        message held it back. Publishing happens after this; the difference is the release
        error the node measures.
    delay_ns : int
        Sampled delay (ns). The applied delay is ``release_ns − origin_ns``.
    """

    payload: object
    seq: int
    origin_ns: int
    due_ns: int
    release_ns: int
    delay_ns: int


@dataclass(frozen=True)
class ChannelStats:
    """Counters and delay statistics of a :class:`Channel`.

    Counts satisfy ``received = lost + queued + released + dropped_overflow + dropped_stale``.
    The *applied* delay of a released message is ``release_ns − origin_ns``: the sampled delay
    plus any fifo hold-back. A statistic with no data is None.

    Attributes
    ----------
    received : int
        Messages offered.
    lost : int
        Messages dropped by the loss model.
    queued : int
        Messages queued now.
    max_depth : int
        Largest number of messages ever queued at once.
    released : int
        Messages released.
    dropped_overflow : int
        Queued messages dropped because the queue was full (the oldest goes).
    dropped_stale : int
        Queued messages discarded by ``"drop_stale"``.
    loss_fraction : float or None
        ``lost / received``: the measured loss of the loss model (overflow and stale drops
        not included).
    delay_mean_s, delay_min_s, delay_max_s, delay_last_s : float or None
        Applied delay (s) over all releases: mean, minimum, maximum and that of the last one.
    delay_p50_s, delay_p99_s : float or None
        Median and 99th percentile of the applied delay (s) over the last ``window`` releases.
    release_error_count : int
        Release errors recorded with :meth:`Channel.record_release_error`.
    release_error_median_s, release_error_p99_s, release_error_max_s : float or None
        Median, 99th percentile and maximum of the release error (s, actual publish time
        minus scheduled release; positive is late) over the last ``window`` records.
    window : int
        Size of the window of the percentiles.
    """

    received: int
    lost: int
    queued: int
    max_depth: int
    released: int
    dropped_overflow: int
    dropped_stale: int
    loss_fraction: float | None
    delay_mean_s: float | None
    delay_min_s: float | None
    delay_max_s: float | None
    delay_last_s: float | None
    delay_p50_s: float | None
    delay_p99_s: float | None
    release_error_count: int
    release_error_median_s: float | None
    release_error_p99_s: float | None
    release_error_max_s: float | None
    window: int

    def to_dict(self) -> dict[str, Any]:
        """The statistics as a plain dict of ints, floats and None (JSON/YAML-ready)."""
        return asdict(self)


def _check_count(name: str, value: object, minimum: int) -> int:
    """Return ``value`` as an int >= ``minimum``, refusing bools and non-integers."""
    if isinstance(value, bool | np.bool_):
        raise ChannelConfigError(f"Channel: {name}={value!r} must be an integer >= {minimum}")
    try:
        result = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise ChannelConfigError(
            f"Channel: {name}={value!r} must be an integer >= {minimum}"
        ) from None
    if result < minimum:
        raise ChannelConfigError(f"Channel: {name}={result!r} must be an integer >= {minimum}")
    return result


def _quantiles_s(window: deque[int], qs: tuple[float, ...]) -> list[float | None]:
    """Quantiles (s) of a window of ns values, numpy's default linear interpolation."""
    if not window:
        return [None] * len(qs)
    values = np.quantile(np.fromiter(window, dtype=np.int64, count=len(window)), qs)
    return [float(v) * 1e-9 for v in values]


class Channel:
    """A network channel with delay, loss and an ordering policy (pure, no ROS).

    Parameters
    ----------
    delay_model : DelayModel
        Delay of each message, see :mod:`delay_relay.models`.
    loss_model : LossModel, optional
        Which messages are lost, see :mod:`delay_relay.loss`. Default :class:`NoLoss`.
    order : {"fifo", "reorder", "drop_stale"}, optional
        Order policy, see the module docstring. Default ``"fifo"``.
    max_in_flight : int, optional
        Most messages queued at once, >= 1; when full, the oldest is dropped. Default 1000.
    seed : int, optional
        Seed (>= 0) of the random streams. Default 0.
    stats_window : int, optional
        Number of most recent releases the percentiles are taken over, >= 1. Default
        :data:`DEFAULT_STATS_WINDOW`.

    Notes
    -----
    Random streams: ``numpy.random.SeedSequence(seed).spawn(2)`` gives one generator for delays
    and an independent one for losses, so the same seed gives the same delays and losses,
    message for message, and changing the loss model does not change the delays.

    The channel owns the state of the models it is given: it resets them (a trace back to its
    first value, a Gilbert–Elliott chain back to the good state) at construction, when they
    are set, and on :meth:`reseed`, so its output depends only on the models' parameters, the
    seed and the sequence of calls. Do not share one stateful model between channels.

    Cost: :meth:`offer` and each released message are O(log n) (a heap under ``"reorder"`` and
    ``"drop_stale"``, O(1) under ``"fifo"``), with one or two scalar draws per message and no
    other numpy call. Not thread-safe (see the module docstring).
    """

    def __init__(
        self,
        delay_model: DelayModel,
        loss_model: LossModel | None = None,
        *,
        order: str = "fifo",
        max_in_flight: int = 1000,
        seed: int = 0,
        stats_window: int = DEFAULT_STATS_WINDOW,
    ) -> None:
        self._order = self._check_order(order)
        self._max_in_flight = _check_count("max_in_flight", max_in_flight, 1)
        window = _check_count("stats_window", stats_window, 1)
        self._delay = self._check_delay_model(delay_model)
        self._loss = self._check_loss_model(NoLoss() if loss_model is None else loss_model)
        self._seed = 0
        self._delay_rng = self._loss_rng = np.random.default_rng(0)
        self.reseed(seed)

        # Queued messages by seq, in arrival (= seq) order: the fifo queue, the "oldest" of
        # overflow and the staleness check all read its front.
        self._live: OrderedDict[int, _Record] = OrderedDict()
        # Release order under "reorder"/"drop_stale" (None under "fifo"). Entries of messages
        # dropped by overflow or as stale stay until they surface (lazy deletion), and the
        # heap is rebuilt when they outnumber the live ones, so its size stays O(max_in_flight).
        self._heap: list[_Record] | None = None if self._order == "fifo" else []
        self._next_seq = 0
        self._last_release_ns: int | None = None  # latest scheduled release so far
        self._newest_released_seq = -1

        self._received = self._lost = self._released = 0
        self._dropped_overflow = self._dropped_stale = 0
        self._max_depth = 0
        self._delay_sum_ns = 0
        self._delay_min_ns: int | None = None
        self._delay_max_ns: int | None = None
        self._delay_last_ns: int | None = None
        self._delay_window: deque[int] = deque(maxlen=window)
        self._error_count = 0
        self._error_window: deque[int] = deque(maxlen=window)

    # ------------------------------------------------------------------ configuration

    @staticmethod
    def _check_order(order: object) -> str:
        if not isinstance(order, str) or order not in ORDER_POLICIES:
            raise ChannelConfigError(
                f"Channel: order={order!r} is unknown; valid policies: {', '.join(ORDER_POLICIES)}"
            )
        return order

    @staticmethod
    def _check_delay_model(model: object) -> DelayModel:
        if not isinstance(model, DelayModel):
            raise ChannelConfigError(
                f"Channel: delay_model={model!r} must be a delay model (sample, mean_delay, "
                "min_delay, describe, reset), e.g. from delay_relay.make_delay_model"
            )
        return model

    @staticmethod
    def _check_loss_model(model: object) -> LossModel:
        if not isinstance(model, LossModel):
            raise ChannelConfigError(
                f"Channel: loss_model={model!r} must be a loss model (drop, reset, describe, "
                "stationary_loss_rate, mean_burst_length), e.g. from delay_relay.make_loss_model"
            )
        return model

    @property
    def delay_model(self) -> DelayModel:
        """The delay model applied to newly offered messages."""
        return self._delay

    @property
    def loss_model(self) -> LossModel:
        """The loss model applied to newly offered messages."""
        return self._loss

    @property
    def order(self) -> str:
        """The order policy, one of :data:`ORDER_POLICIES`."""
        return self._order

    @property
    def max_in_flight(self) -> int:
        """Most messages queued at once."""
        return self._max_in_flight

    @property
    def seed(self) -> int:
        """Seed of the random streams (set at construction or by :meth:`reseed`)."""
        return self._seed

    def __len__(self) -> int:
        """Number of messages queued now."""
        return len(self._live)

    def describe(self) -> dict[str, Any]:
        """Configuration for run metadata: models, order, max_in_flight and seed."""
        return {
            "delay": self._delay.describe(),
            "loss": self._loss.describe(),
            "order": self._order,
            "max_in_flight": self._max_in_flight,
            "seed": self._seed,
        }

    def reseed(self, seed: int) -> None:
        """Restart both random streams from ``seed`` (>= 0) and reset the models' state.

        The queue, the sequence numbers and the statistics are kept.
        """
        seed = _check_count("seed", seed, 0)
        delay_seq, loss_seq = np.random.SeedSequence(seed).spawn(2)
        self._delay_rng = np.random.default_rng(delay_seq)
        self._loss_rng = np.random.default_rng(loss_seq)
        self._seed = seed
        self._delay.reset()
        self._loss.reset()

    def set_delay_model(self, model: DelayModel) -> None:
        """Use ``model`` (after resetting it) for messages offered from now on.

        Queued messages keep their due times. The delay stream is not restarted.
        """
        self._delay = self._check_delay_model(model)
        model.reset()

    def set_loss_model(self, model: LossModel) -> None:
        """Use ``model`` (after resetting it) for messages offered from now on.

        The loss stream is not restarted.
        """
        self._loss = self._check_loss_model(model)
        model.reset()

    def set_order(self, order: str) -> None:
        """Switch the order policy; the queued messages follow the new one at once.

        See the module docstring for what happens to the messages already queued.
        """
        order = self._check_order(order)
        if order == "fifo":
            self._heap = None
        elif self._heap is None:
            self._heap = list(self._live.values())
            heapq.heapify(self._heap)
        self._order = order
        if order == "drop_stale":
            self._discard_older_than(self._newest_released_seq)

    def set_max_in_flight(self, max_in_flight: int) -> None:
        """Change the queue limit (>= 1); shrinking drops the oldest queued messages, counted."""
        limit = _check_count("max_in_flight", max_in_flight, 1)
        live = self._live
        while len(live) > limit:
            live.popitem(last=False)
            self._dropped_overflow += 1
        self._max_in_flight = limit
        self._compact()

    # ------------------------------------------------------------------ data path

    def offer(self, now_ns: int, payload: object, origin_ns: int | None = None) -> Offer:
        """Offer one message to the channel.

        Parameters
        ----------
        now_ns : int
            Current time (ns).
        payload : object
            Anything (the node passes the serialized bytes); returned untouched on release.
        origin_ns : int, optional
            Time the delay counts from (ns), e.g. the message's own stamp. Default ``now_ns``.

        Returns
        -------
        Offer
            Status, sampled delay, due time and sequence number.

        Raises
        ------
        TraceExhaustedError
            From a non-looping trace that has run out; the channel is left unchanged.
        ChannelConfigError
            If a (user-supplied) delay model returns a negative, NaN or infinite delay.
        """
        origin = operator.index(now_ns if origin_ns is None else origin_ns)
        delay_s = self._delay.sample(self._delay_rng)
        if not 0.0 <= delay_s < math.inf:
            raise ChannelConfigError(
                f"Channel: delay model {self._delay!r} returned delay={delay_s!r}; "
                "a delay must be finite and >= 0 (s)"
            )
        delay_ns = round(delay_s * 1e9)
        lost = self._loss.drop(self._loss_rng)
        seq = self._next_seq
        self._next_seq = seq + 1
        self._received += 1
        due = origin + delay_ns
        if lost:
            self._lost += 1
            return Offer("lost", delay_ns, due, seq)
        live = self._live
        if len(live) >= self._max_in_flight:
            live.popitem(last=False)
            self._dropped_overflow += 1
            self._compact()
        record = (due, seq, origin, delay_ns, payload)
        live[seq] = record
        if self._heap is not None:
            heapq.heappush(self._heap, record)
        if len(live) > self._max_depth:
            self._max_depth = len(live)
        return Offer("queued", delay_ns, due, seq)

    def next_due_ns(self) -> int | None:
        """Earliest scheduled release among the queued messages (ns), None if empty.

        This is exact under every policy for the messages queued now: :meth:`release` at this
        time releases at least one message, unless a message offered in between changes the
        picture (under ``"drop_stale"`` a newer message due earlier makes the older stale). It
        may be in the past (a message offered with an old origin); release it at once.
        """
        live = self._live
        if not live:
            return None
        heap = self._heap
        if heap is None:
            due = live[next(iter(live))][0]
            last = self._last_release_ns
            return due if last is None or due > last else last
        while heap[0][1] not in live:
            heapq.heappop(heap)
        return heap[0][0]

    def release(self, now_ns: int) -> list[Release]:
        """Take out every message whose scheduled release time is <= ``now_ns``.

        Parameters
        ----------
        now_ns : int
            Current time (ns).

        Returns
        -------
        list of Release
            In release order (by scheduled release time, ties by seq; arrival order under
            ``"fifo"``). Empty if nothing is due.
        """
        now = operator.index(now_ns)
        out: list[Release] = []
        live = self._live
        heap = self._heap
        last = self._last_release_ns
        if heap is None:
            while live:
                due, seq, origin, delay_ns, payload = live[next(iter(live))]
                rel = due if last is None or due > last else last
                if rel > now:
                    break
                live.popitem(last=False)
                out.append(Release(payload, seq, origin, due, rel, delay_ns))
                last = rel
        else:
            stale = self._order == "drop_stale"
            while heap and heap[0][0] <= now:
                due, seq, origin, delay_ns, payload = heapq.heappop(heap)
                if seq not in live:
                    continue  # dropped earlier by overflow or as stale
                del live[seq]
                out.append(Release(payload, seq, origin, due, due, delay_ns))
                if last is None or due > last:
                    last = due
                if stale:
                    # The queue front is the oldest: pop it while it is older than `seq`.
                    while live and next(iter(live)) < seq:
                        live.popitem(last=False)
                        self._dropped_stale += 1
            if stale and out:
                self._compact()
        if out:
            self._last_release_ns = last
            self._record_releases(out)
        return out

    def _record_releases(self, released: list[Release]) -> None:
        """Update the counters and the applied-delay statistics."""
        window = self._delay_window
        lo, hi = self._delay_min_ns, self._delay_max_ns
        total = 0
        newest = self._newest_released_seq
        applied = 0
        for r in released:
            applied = r.release_ns - r.origin_ns
            total += applied
            window.append(applied)
            if lo is None or applied < lo:
                lo = applied
            if hi is None or applied > hi:
                hi = applied
            if r.seq > newest:
                newest = r.seq
        self._delay_min_ns, self._delay_max_ns = lo, hi
        self._delay_last_ns = applied
        self._delay_sum_ns += total
        self._released += len(released)
        self._newest_released_seq = newest

    def _discard_older_than(self, seq: int) -> None:
        """Drop, as stale, every queued message with a seq lower than ``seq``."""
        live = self._live
        while live and next(iter(live)) < seq:
            live.popitem(last=False)
            self._dropped_stale += 1
        self._compact()

    def _compact(self) -> None:
        """Rebuild the heap when dead entries outnumber the live ones (amortised O(1))."""
        heap = self._heap
        if heap is not None and len(heap) > 2 * len(self._live) + 32:
            heap[:] = self._live.values()
            heapq.heapify(heap)

    # ------------------------------------------------------------------ statistics

    def record_release_error(self, error_ns: int) -> None:
        """Record one release error (ns): actual publish time minus the scheduled release.

        Parameters
        ----------
        error_ns : int
            Positive when the message was published late (the usual case).
        """
        self._error_window.append(operator.index(error_ns))
        self._error_count += 1

    def stats(self) -> ChannelStats:
        """Snapshot of the counters and delay statistics (O(window) for the percentiles)."""
        n = self._released

        def seconds(ns: int | None) -> float | None:
            return None if ns is None else ns * 1e-9

        p50, p99 = _quantiles_s(self._delay_window, (0.5, 0.99))
        e50, e99, emax = _quantiles_s(self._error_window, (0.5, 0.99, 1.0))
        return ChannelStats(
            received=self._received,
            lost=self._lost,
            queued=len(self._live),
            max_depth=self._max_depth,
            released=n,
            dropped_overflow=self._dropped_overflow,
            dropped_stale=self._dropped_stale,
            loss_fraction=self._lost / self._received if self._received else None,
            delay_mean_s=self._delay_sum_ns / n * 1e-9 if n else None,
            delay_min_s=seconds(self._delay_min_ns),
            delay_max_s=seconds(self._delay_max_ns),
            delay_last_s=seconds(self._delay_last_ns),
            delay_p50_s=p50,
            delay_p99_s=p99,
            release_error_count=self._error_count,
            release_error_median_s=e50,
            release_error_p99_s=e99,
            release_error_max_s=emax,
            window=self._delay_window.maxlen or 0,
        )
