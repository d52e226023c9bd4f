"""Tests of the relay channel (delay_relay.channel): exact timing, policies, accounting.

Almost everything here is exact (integer nanoseconds, deterministic traces), so the assertions
are equalities. The one statistical check, the Bernoulli loss fraction seen through the channel,
uses the exact binomial 99.9 % interval with a fixed seed. Property tests (hypothesis) cover
random delays, arrival times, release times, queue limits and policy switches.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from delay_relay import (
    ORDER_POLICIES,
    BernoulliLoss,
    Channel,
    ChannelConfigError,
    ConstantDelay,
    GilbertElliottLoss,
    NoLoss,
    ShiftedExponentialDelay,
    TraceDelay,
    TraceExhaustedError,
    UniformDelay,
)

MS = 1_000_000


def trace_channel(delays_ms, order="fifo", **kwargs) -> Channel:
    return Channel(TraceDelay(tuple(d * 1e-3 for d in delays_ms)), order=order, **kwargs)


def offer_each_ms(channel: Channel, n: int, start_ms: int = 0) -> None:
    for k in range(n):
        channel.offer((start_ms + k) * MS, f"m{k}")


def seqs(releases) -> list[int]:
    return [r.seq for r in releases]


def check_accounting(channel: Channel) -> None:
    s = channel.stats()
    assert s.received == s.lost + s.queued + s.released + s.dropped_overflow + s.dropped_stale
    assert s.queued == len(channel)


# ---------------------------------------------------------------- exact times


def test_due_time_is_exact_in_ns():
    ch = Channel(ConstantDelay(0.047))
    offer = ch.offer(5 * MS, b"x")
    assert offer == (
        "queued",
        47_000_000,
        5 * MS + 47_000_000,
        0,
    )
    assert ch.next_due_ns() == 52_000_000
    assert ch.release(52_000_000 - 1) == []
    (r,) = ch.release(52_000_000)
    assert (r.origin_ns, r.due_ns, r.release_ns, r.delay_ns) == (5 * MS, 52 * MS, 52 * MS, 47 * MS)


def test_due_time_counts_from_origin_and_is_not_rounded_to_a_period():
    # A wall-clock origin (ns since the epoch) and a delay that is no multiple of anything.
    origin = 1_765_432_109_876_543_210
    ch = Channel(ConstantDelay(0.0123456789))
    offer = ch.offer(origin + 3 * MS, "p", origin_ns=origin)
    assert offer.delay_ns == 12_345_679
    assert offer.due_ns == origin + 12_345_679
    (r,) = ch.release(origin + 20 * MS)
    assert r.origin_ns == origin
    assert r.due_ns == origin + 12_345_679


def test_payload_is_passed_through_untouched():
    payload = bytearray(b"\x00\x01")
    ch = Channel(ConstantDelay(0.0))
    ch.offer(0, payload)
    assert ch.release(0)[0].payload is payload


def test_zero_delay_is_released_at_once():
    ch = Channel(ConstantDelay(0.0))
    ch.offer(7, "a")
    assert ch.next_due_ns() == 7
    assert seqs(ch.release(7)) == [0]


def test_past_origin_is_due_immediately():
    ch = Channel(ConstantDelay(0.001))
    ch.offer(100 * MS, "old", origin_ns=10 * MS)
    assert ch.next_due_ns() == 11 * MS  # in the past: release at once
    assert seqs(ch.release(100 * MS)) == [0]


# ---------------------------------------------------------------- order policies

# Delays 10, 1, 5 ms for messages offered at 0, 1, 2 ms: due at 10, 2, 7 ms.
DELAYS = (10, 1, 5)


def test_fifo_late_message_holds_back_later_ones():
    ch = trace_channel(DELAYS, "fifo")
    offer_each_ms(ch, 3)
    assert ch.next_due_ns() == 10 * MS  # the head is due at 10 ms and holds the others
    assert ch.release(9 * MS) == []
    out = ch.release(10 * MS)
    assert seqs(out) == [0, 1, 2]
    assert [(r.due_ns, r.release_ns) for r in out] == [
        (10 * MS, 10 * MS),
        (2 * MS, 10 * MS),
        (7 * MS, 10 * MS),
    ]
    assert ch.stats().delay_max_s == pytest.approx(0.010)  # applied delay includes hold-back
    assert ch.stats().delay_min_s == pytest.approx(0.008)


def test_fifo_release_time_is_max_of_due_and_previous_release():
    # Dues 10, 2, 14 ms: the third is not held (14 > 10).
    ch = trace_channel((10, 1, 12), "fifo")
    offer_each_ms(ch, 3)
    assert [r.release_ns for r in ch.release(20 * MS)] == [10 * MS, 10 * MS, 14 * MS]


def test_reorder_delivers_by_due_time():
    ch = trace_channel(DELAYS, "reorder")
    offer_each_ms(ch, 3)
    assert ch.next_due_ns() == 2 * MS
    assert seqs(ch.release(2 * MS)) == [1]
    assert ch.next_due_ns() == 7 * MS
    assert seqs(ch.release(9 * MS)) == [2]
    assert ch.next_due_ns() == 10 * MS
    out = ch.release(10 * MS)
    assert seqs(out) == [0]
    assert out[0].release_ns == out[0].due_ns == 10 * MS
    assert ch.next_due_ns() is None


def test_reorder_ties_by_arrival():
    # Message 0 at 0 ms + 5 ms, message 1 at 1 ms + 4 ms: both due at 5 ms.
    ch = trace_channel((5, 4), "reorder")
    offer_each_ms(ch, 2)
    assert seqs(ch.release(5 * MS)) == [0, 1]


def test_drop_stale_discards_and_counts():
    ch = trace_channel(DELAYS, "drop_stale")
    offer_each_ms(ch, 3)
    assert seqs(ch.release(2 * MS)) == [1]
    # Message 0 (due 10 ms) is older than the released message 1: discarded at once.
    s = ch.stats()
    assert (s.dropped_stale, s.queued) == (1, 1)
    assert ch.next_due_ns() == 7 * MS
    assert seqs(ch.release(100 * MS)) == [2]
    check_accounting(ch)


def test_drop_stale_keeps_newer_messages_with_later_due():
    ch = trace_channel((1, 10, 2), "drop_stale")
    offer_each_ms(ch, 3)  # dues 1, 11, 4 ms
    assert seqs(ch.release(4 * MS)) == [0, 2]
    assert ch.stats().dropped_stale == 1  # message 1 is older than message 2
    assert ch.next_due_ns() is None


# ---------------------------------------------------------------- overflow


@pytest.mark.parametrize("order", ORDER_POLICIES)
def test_overflow_drops_oldest_and_counts(order):
    ch = Channel(ConstantDelay(0.010), order=order, max_in_flight=3)
    offer_each_ms(ch, 5)  # messages 0..4, due 10..14 ms
    s = ch.stats()
    assert (s.queued, s.dropped_overflow, s.max_depth) == (3, 2, 3)
    assert seqs(ch.release(100 * MS)) == [2, 3, 4]
    check_accounting(ch)


def test_overflow_of_a_held_back_head_releases_the_rest():
    # fifo: message 0 (due 50 ms) holds 1 and 2; when it overflows they are no longer held.
    ch = trace_channel((50, 1, 1, 1), "fifo", max_in_flight=3)
    offer_each_ms(ch, 3)
    assert ch.next_due_ns() == 50 * MS
    ch.offer(3 * MS, "m3")
    assert ch.stats().dropped_overflow == 1
    assert ch.next_due_ns() == 2 * MS
    assert seqs(ch.release(4 * MS)) == [1, 2, 3]


def test_shrinking_max_in_flight_drops_oldest():
    ch = Channel(ConstantDelay(0.010), order="reorder", max_in_flight=10)
    offer_each_ms(ch, 6)
    ch.set_max_in_flight(2)
    assert ch.max_in_flight == 2
    s = ch.stats()
    assert (s.queued, s.dropped_overflow) == (2, 4)
    assert ch.next_due_ns() == 14 * MS
    assert seqs(ch.release(100 * MS)) == [4, 5]
    ch.set_max_in_flight(5)  # growing drops nothing
    assert ch.stats().dropped_overflow == 4


# ---------------------------------------------------------------- loss


def test_lost_messages_consume_delay_draw_and_seq():
    ch = trace_channel((1, 2, 3), loss_model=GilbertElliottLoss(1.0, 1.0))  # lose every other
    offers = [ch.offer(0, k) for k in range(3)]
    assert [o.status for o in offers] == ["lost", "queued", "lost"]
    assert [o.delay_ns for o in offers] == [1 * MS, 2 * MS, 3 * MS]
    assert [o.seq for o in offers] == [0, 1, 2]
    assert offers[0].due_ns == 1 * MS
    assert seqs(ch.release(10 * MS)) == [1]
    s = ch.stats()
    assert (s.lost, s.loss_fraction) == (2, pytest.approx(2 / 3))
    check_accounting(ch)


def test_delays_do_not_depend_on_the_loss_model():
    def delays(loss):
        ch = Channel(UniformDelay(0.01, 0.05), loss, seed=42)
        return [ch.offer(k * MS, k).delay_ns for k in range(300)]

    reference = delays(NoLoss())
    assert delays(BernoulliLoss(0.5)) == reference
    assert delays(GilbertElliottLoss(0.1, 0.3, loss_in_good=0.05)) == reference


def test_measured_loss_fraction_in_binomial_interval():
    n, p = 20_000, 0.2
    ch = Channel(ConstantDelay(0.0), BernoulliLoss(p), seed=3)
    for k in range(n):
        ch.offer(k, None)
        ch.release(k)
    low, high = stats.binom.interval(0.999, n, p)
    assert low / n <= ch.stats().loss_fraction <= high / n


# ---------------------------------------------------------------- determinism, seeds


def run_offers(ch: Channel, n: int = 200) -> list[tuple[str, int]]:
    return [(o.status, o.delay_ns) for o in (ch.offer(k * MS, k) for k in range(n))]


def test_same_seed_same_delays_and_losses():
    def make(seed):
        return Channel(ShiftedExponentialDelay(0.04, 0.007), BernoulliLoss(0.3), seed=seed)

    assert run_offers(make(9)) == run_offers(make(9))
    assert run_offers(make(9)) != run_offers(make(10))


def test_reseed_restarts_streams_and_models():
    trace = TraceDelay((0.001, 0.002, 0.003))
    ch = Channel(UniformDelay(0.0, 0.01), GilbertElliottLoss(0.2, 0.3), seed=4)
    first = run_offers(ch, 50)
    ch.reseed(4)
    assert run_offers(ch, 50) == first
    assert ch.seed == 4
    ch.set_delay_model(trace)
    ch.offer(0, None)
    ch.reseed(4)  # also puts the trace back at its first value
    assert ch.offer(0, None).delay_ns == 1 * MS


def test_channel_resets_a_used_trace():
    trace = TraceDelay((0.001, 0.002))
    trace.sample(np.random.default_rng(0))
    assert Channel(trace).offer(0, None).delay_ns == 1 * MS


# ---------------------------------------------------------------- runtime changes


def test_delay_model_change_affects_only_new_messages():
    ch = Channel(ConstantDelay(0.050), order="reorder")
    ch.offer(0, "old")
    ch.set_delay_model(ConstantDelay(0.010))
    ch.offer(1 * MS, "new")
    assert ch.next_due_ns() == 11 * MS
    out = ch.release(60 * MS)
    assert [(r.payload, r.due_ns) for r in out] == [("new", 11 * MS), ("old", 50 * MS)]


def test_loss_model_change_affects_only_new_messages():
    ch = Channel(ConstantDelay(0.001))
    ch.offer(0, "kept")
    ch.set_loss_model(BernoulliLoss(1.0))
    assert ch.offer(0, "lost").status == "lost"
    assert [r.payload for r in ch.release(MS)] == ["kept"]
    assert ch.loss_model == BernoulliLoss(1.0)


def test_order_change_with_messages_queued():
    # Dues 10, 2, 7, 20 ms.
    ch = trace_channel((10, 1, 5, 17), "fifo")
    offer_each_ms(ch, 4)
    assert ch.next_due_ns() == 10 * MS
    ch.set_order("reorder")  # the queued messages now leave by due time
    assert ch.next_due_ns() == 2 * MS
    assert seqs(ch.release(2 * MS)) == [1]
    ch.set_order("drop_stale")  # message 0 is older than the released 1: discarded now
    assert ch.stats().dropped_stale == 1
    assert ch.next_due_ns() == 7 * MS
    ch.set_order("fifo")  # back to arrival order: 2 then 3, none before the last release
    assert ch.next_due_ns() == 7 * MS
    ch.offer(4 * MS, "m4")  # delay 10 ms (trace looped): due 14 ms, behind message 3 (20 ms)
    assert seqs(ch.release(15 * MS)) == [2]
    assert ch.next_due_ns() == 20 * MS
    out = ch.release(20 * MS)
    assert seqs(out) == [3, 4]
    assert [r.release_ns for r in out] == [20 * MS, 20 * MS]
    check_accounting(ch)
    assert ch.order == "fifo"


def test_fifo_after_reorder_never_schedules_before_last_release():
    ch = trace_channel((1,), "reorder")
    ch.offer(0, "a")
    assert ch.release(5 * MS)[0].release_ns == 1 * MS
    ch.set_order("fifo")
    ch.offer(5 * MS, "b", origin_ns=-10 * MS)  # due at -9 ms, before the last release (1 ms)
    assert ch.next_due_ns() == 1 * MS
    (r,) = ch.release(5 * MS)
    assert (r.due_ns, r.release_ns) == (-9 * MS, 1 * MS)


# ---------------------------------------------------------------- statistics


def test_stats_values():
    ch = trace_channel((10, 1, 5), "fifo", stats_window=2)
    offer_each_ms(ch, 3)
    ch.release(10 * MS)
    ch.record_release_error(50_000)
    ch.record_release_error(-10_000)
    ch.record_release_error(30_000)
    s = ch.stats()
    # Applied delays (release − origin): 10, 9, 8 ms.
    assert (s.received, s.released, s.queued, s.max_depth, s.lost) == (3, 3, 0, 3, 0)
    assert s.delay_mean_s == pytest.approx(0.009)
    assert (s.delay_min_s, s.delay_max_s, s.delay_last_s) == pytest.approx((0.008, 0.010, 0.008))
    # The window (2) holds the last two: 9 and 8 ms.
    assert s.delay_p50_s == pytest.approx(0.0085)
    assert s.delay_p99_s == pytest.approx(0.008 + 0.99 * 0.001)
    assert s.window == 2
    # Error window holds -10 µs and 30 µs.
    assert s.release_error_count == 3
    assert s.release_error_median_s == pytest.approx(10e-6)
    assert s.release_error_max_s == pytest.approx(30e-6)
    d = s.to_dict()
    assert d["received"] == 3
    assert set(d) >= {"dropped_overflow", "dropped_stale", "loss_fraction", "delay_p99_s"}


def test_stats_empty():
    s = Channel(ConstantDelay(0.01)).stats()
    assert s.received == 0
    assert s.loss_fraction is None
    assert s.delay_mean_s is None
    assert s.delay_p50_s is None
    assert s.release_error_median_s is None


def test_stats_percentiles_match_numpy_over_window():
    ch = Channel(UniformDelay(0.01, 0.05), order="reorder", stats_window=500, seed=1)
    applied = []
    for k in range(2000):
        ch.offer(k * MS, k)
        applied += [r.release_ns - r.origin_ns for r in ch.release(k * MS)]
    applied += [r.release_ns - r.origin_ns for r in ch.release(10**12)]
    s = ch.stats()
    last = np.array(applied[-500:]) * 1e-9
    assert s.delay_p50_s == pytest.approx(np.median(last), rel=1e-12)
    assert s.delay_p99_s == pytest.approx(np.quantile(last, 0.99), rel=1e-12)
    assert s.delay_mean_s == pytest.approx(np.mean(applied) * 1e-9, rel=1e-12)
    assert s.delay_max_s == pytest.approx(max(applied) * 1e-9)


def test_describe():
    ch = Channel(ConstantDelay(0.047), BernoulliLoss(0.1), order="reorder", seed=7)
    assert ch.describe() == {
        "delay": {"kind": "constant", "delay": 0.047},
        "loss": {"kind": "bernoulli", "p": 0.1},
        "order": "reorder",
        "max_in_flight": 1000,
        "seed": 7,
    }


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"order": "lifo"}, "order"),
        ({"order": None}, "order"),
        ({"max_in_flight": 0}, "max_in_flight"),
        ({"max_in_flight": 2.5}, "max_in_flight"),
        ({"max_in_flight": True}, "max_in_flight"),
        ({"seed": -1}, "seed"),
        ({"stats_window": 0}, "stats_window"),
    ],
)
def test_bad_channel_parameters(kwargs, name):
    with pytest.raises(ChannelConfigError, match=f"{name}="):
        Channel(ConstantDelay(0.01), **kwargs)


def test_unknown_policy_lists_valid_ones():
    with pytest.raises(ChannelConfigError) as info:
        Channel(ConstantDelay(0.01)).set_order("random")
    for policy in ORDER_POLICIES:
        assert policy in str(info.value)


def test_bad_models():
    with pytest.raises(ChannelConfigError, match="delay_model="):
        Channel(0.047)
    with pytest.raises(ChannelConfigError, match="loss_model="):
        Channel(ConstantDelay(0.01), 0.1)
    with pytest.raises(ChannelConfigError, match="max_in_flight="):
        Channel(ConstantDelay(0.01)).set_max_in_flight(0)
    with pytest.raises(ChannelConfigError, match=r"delay=-0\.001"):
        Channel(ConstantDelay(-0.001))


def test_a_custom_model_returning_a_bad_delay_is_refused():
    class Broken(ConstantDelay):
        def sample(self, rng):
            return -1e-3

    ch = Channel(Broken(0.0))
    with pytest.raises(ChannelConfigError, match=r"delay=-0\.001"):
        ch.offer(0, None)
    assert ch.stats().received == 0


def test_exhausted_trace_leaves_channel_unchanged():
    ch = Channel(TraceDelay((0.001,), loop=False))
    ch.offer(0, "a")
    with pytest.raises(TraceExhaustedError):
        ch.offer(1, "b")
    assert ch.stats().received == 1
    assert len(ch) == 1


def test_times_must_be_integers():
    ch = Channel(ConstantDelay(0.01))
    with pytest.raises(TypeError):
        ch.offer(0.5, None)
    with pytest.raises(TypeError):
        ch.release(1.0)
    ch.offer(np.int64(5), None)  # numpy integers are fine
    assert type(ch.next_due_ns()) is int


# ---------------------------------------------------------------- properties

delays_ms = st.lists(st.integers(min_value=0, max_value=30_000), min_size=1, max_size=40)
events = st.lists(
    st.tuples(st.sampled_from(["offer", "release"]), st.integers(min_value=0, max_value=5_000)),
    min_size=1,
    max_size=80,
)


def drive(ch: Channel, script):
    """Play a script of offers and releases; return offers and (release call time, Release)."""
    now = 0
    offers, released = [], []
    for action, gap_us in script:
        now += gap_us * 1000
        if action == "offer":
            offers.append(ch.offer(now, len(offers)))
        else:
            released += [(now, r) for r in ch.release(now)]
        nxt = ch.next_due_ns()
        assert nxt is None or nxt > now or action == "offer"
    final = 10**15
    released += [(final, r) for r in ch.release(final)]
    assert ch.next_due_ns() is None
    return offers, released


@settings(max_examples=60, deadline=None)
@given(trace_us=delays_ms, script=events)
def test_fifo_properties(trace_us, script):
    ch = Channel(TraceDelay(tuple(d * 1e-6 for d in trace_us)), order="fifo")
    offers, released = drive(ch, script)
    rs = [r for _, r in released]
    assert seqs(rs) == [o.seq for o in offers]  # all released, in arrival order
    previous = -math.inf
    for call_ns, r in released:
        assert r.release_ns >= r.due_ns
        assert r.release_ns == max(r.due_ns, previous)  # hold-back rule, exactly
        assert r.release_ns <= call_ns
        previous = r.release_ns


def _release_calls(script) -> list[tuple[int, int, int]]:
    """(time, index, messages offered before it) of each release call of a drive() script."""
    now, offered, out = 0, 0, []
    for i, (action, gap_us) in enumerate(script):
        now += gap_us * 1000
        if action == "offer":
            offered += 1
        else:
            out.append((now, i, offered))
    return out


@settings(max_examples=60, deadline=None)
@given(trace_us=delays_ms, script=events)
def test_reorder_releases_each_message_once_at_its_due_time(trace_us, script):
    ch = Channel(TraceDelay(tuple(d * 1e-6 for d in trace_us)), order="reorder")
    offers, released = drive(ch, script)
    rs = [r for _, r in released]
    assert sorted(seqs(rs)) == [o.seq for o in offers]
    due = {o.seq: o.due_ns for o in offers}
    for r in rs:
        assert r.release_ns == r.due_ns == due[r.seq]
    # Released by (due, seq) within each call, and never later than the first release call
    # made after the message was offered at a time at or after its due time.
    calls = sorted({c for c, _ in released})
    for c in calls:
        batch = [(r.due_ns, r.seq) for cc, r in released if cc == c]
        assert batch == sorted(batch)
    for when, _index, n_offered in _release_calls(script):
        for call_ns, r in released:
            # A call after message r was offered, at a time ≥ its due, must have released it.
            if r.seq < n_offered and when >= r.due_ns:
                assert call_ns <= when, (r, when)


@settings(max_examples=60, deadline=None)
@given(trace_us=delays_ms, script=events)
def test_drop_stale_delivers_increasing_seqs_and_drops_only_stale(trace_us, script):
    ch = Channel(TraceDelay(tuple(d * 1e-6 for d in trace_us)), order="drop_stale")
    offers, released = drive(ch, script)
    rs = [r for _, r in released]
    delivered = seqs(rs)
    assert delivered == sorted(set(delivered))
    assert all(r.release_ns == r.due_ns for r in rs)
    due = {o.seq: o.due_ns for o in offers}
    dropped = set(due) - set(delivered)
    assert ch.stats().dropped_stale == len(dropped)
    for k in dropped:  # some newer message was released, due strictly before k
        assert any(r.seq > k and r.due_ns < due[k] for r in rs)


@settings(max_examples=80, deadline=None)
@given(
    trace_us=delays_ms,
    script=st.lists(
        st.tuples(
            st.sampled_from(["offer", "offer", "release", "order", "limit"]),
            st.integers(min_value=0, max_value=5_000),
            st.sampled_from(ORDER_POLICIES),
        ),
        min_size=1,
        max_size=80,
    ),
    p_loss=st.sampled_from([0.0, 0.3]),
)
def test_accounting_with_runtime_changes(trace_us, script, p_loss):
    ch = Channel(TraceDelay(tuple(d * 1e-6 for d in trace_us)), BernoulliLoss(p_loss), seed=1)
    now = 0
    seen: set[int] = set()
    for action, gap_us, policy in script:
        now += gap_us * 1000
        if action == "offer":
            ch.offer(now, None)
        elif action == "release":
            nxt = ch.next_due_ns()
            out = ch.release(now)
            assert bool(out) == (nxt is not None and nxt <= now)
            for r in out:
                assert r.seq not in seen
                assert r.release_ns >= r.due_ns
                seen.add(r.seq)
        elif action == "order":
            ch.set_order(policy)
        else:
            ch.set_max_in_flight(1 + gap_us % 7)
        check_accounting(ch)
        assert len(ch) <= ch.max_in_flight
    ch.release(10**15)
    assert len(ch) == 0
    check_accounting(ch)
