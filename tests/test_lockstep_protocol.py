"""Unit tests of the lockstep wire format and input pairing (pure Python, no DDS).

:mod:`ncs_lockstep.protocol` is checked by encode → decode round trips, both on the message
object and through its CDR serialization (what a subscriber actually gets back), with exact
equality of the decoded dataclasses. :mod:`ncs_lockstep.streams` is checked on hand-built
arrival orders with exact times, and by one property (hypothesis): for any interleaving of data
arrivals and announcements, what is delivered is exactly the announced sequence, in order, and
never a message at or after the safe time of the moment.
"""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Int64MultiArray, MultiArrayDimension

from ncs_lockstep.protocol import (
    CLOCK_TOPIC,
    FOREVER_NS,
    GRANT_TOPIC,
    PROGRESS_TOPIC,
    Hello,
    Progress,
    announce_topic,
    decode,
    encode_hello,
    encode_progress,
)
from ncs_lockstep.streams import InputStream, LockstepError, merge_ready

MS = 1_000_000
BIG = 2**62


def wire(msg: Int64MultiArray) -> Int64MultiArray:
    """The message as a subscriber receives it (CDR serialization and back)."""
    return deserialize_message(serialize_message(msg), Int64MultiArray)


def round_trips(value: Hello | Progress) -> list[Hello | Progress | None]:
    """``value`` decoded from its encoded message, directly and through serialization."""
    msg = encode_hello(value) if isinstance(value, Hello) else encode_progress(value)
    return [decode(msg), decode(wire(msg))]


# -- protocol: constants and topic names -------------------------------------------------------


def test_constants():
    assert FOREVER_NS == 9_223_372_036_854_775_807
    # The protocol's topics are relative (they follow the node namespace) and hidden; /clock is
    # the one absolute name, because rclpy's time source reads exactly that.
    assert PROGRESS_TOPIC == "_lockstep/progress"
    assert GRANT_TOPIC == "_lockstep/grant"
    assert CLOCK_TOPIC == "/clock"


@pytest.mark.parametrize(
    ("topic", "expected"),
    [
        ("/motor/state", "/motor/state/_lockstep"),
        ("/motor/state/", "/motor/state/_lockstep"),
        ("/ns/controller/command", "/ns/controller/command/_lockstep"),
        ("motor/command", "motor/command/_lockstep"),
        ("/a//", "/a/_lockstep"),
    ],
)
def test_announce_topic(topic, expected):
    assert announce_topic(topic) == expected


# -- protocol: Hello ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "hello",
    [
        Hello("/dc_motor_sim", True, {"/motor/state": (2, 3)}, ("/motor/command",)),
        Hello("/lockstep_recorder", False, {}, ()),
        Hello("/recorder", True, {}, ("/motor/state", "/controller/command", "/motor/command")),
        Hello("/multi", True, {"/a": (0, 0), "/b": (1, 2), "/c": (7, 8)}, ("/x", "/y")),
    ],
    ids=["motor", "not-ready-empty", "inputs-only", "several-topics"],
)
def test_hello_round_trip(hello):
    assert round_trips(hello) == [hello, hello]


def test_hello_layout():
    msg = encode_hello(Hello("/feedback", True, {"/controller/measurement": (2, 3)}, ("/in",)))
    dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    assert dims == [
        ("/feedback", 1, 1),
        ("out:/controller/measurement", 2, 3),
        ("in:/in", 0, 0),
    ]
    assert list(msg.data) == []


def test_hello_keeps_output_and_input_order():
    outputs = {"/z": (1, 1), "/a": (2, 2), "/m": (3, 3)}
    decoded = decode(wire(encode_hello(Hello("/n", True, outputs, ("/q", "/b")))))
    assert isinstance(decoded, Hello)
    assert list(decoded.outputs) == ["/z", "/a", "/m"]
    assert decoded.inputs == ("/q", "/b")


def test_hello_refuses_a_negative_matched_count():
    # MultiArrayDimension.size is uint32: a negative count could not be serialized, so it is
    # refused when the message is built (a participant reports 0 and "not ready" instead).
    hello = Hello("/feedback", False, {"/controller/measurement": (-1, 0)}, ())
    with pytest.raises(ValueError, match="matched"):
        encode_hello(hello)


# -- protocol: Progress ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "progress",
    [
        # A node without lockstep outputs (the recorder): no topics at all.
        Progress("/recorder", 0, 20 * MS, 1000 * MS, 1),
        # A promise-only progress: the topic is listed, with no new sends.
        Progress("/pi_controller", 5, 3 * MS, 1000 * MS, 2, {"/controller/command": []},
                 {"/controller/command": 17}),
        Progress("/dc_motor_sim", 12, 48 * MS, 1000 * MS, 3,
                 {"/motor/state": [45 * MS, 46 * MS, 47 * MS]}, {"/motor/state": 48}),
        # Several topics, one of them without new sends, in a fixed order.
        Progress("/multi", 7, 10, 20, 30, {"/a": [1, 2], "/b": [], "/c": [3, 3, 9]},
                 {"/a": 2, "/b": 4, "/c": 3}),
        # The unbounded promise and times near 2**62.
        Progress("/feedforward", 2**31, FOREVER_NS, BIG + 1, 2**40,
                 {"/motor/command": [BIG - 3, BIG - 2, BIG, BIG + 7]}, {"/motor/command": 4}),
        # Negative times are int64 too.
        Progress("/n", 1, -5, -6, 0, {"/t": [-(2**62), -1, 0]}, {"/t": 3}),
    ],
    ids=["no-topics", "empty-sends", "motor", "several-topics", "forever-big", "negative"],
)  # fmt: skip
def test_progress_round_trip(progress):
    assert round_trips(progress) == [progress, progress]


def test_progress_layout():
    p = Progress("/m", 9, 100, 200, 3, {"/a": [10, 11], "/b": [12]}, {"/a": 5, "/b": 1})
    msg = encode_progress(p)
    dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    assert dims == [("/m", 2, 9), ("/a", 2, 5), ("/b", 1, 1)]
    assert list(msg.data) == [100, 200, 3, 10, 11, 12]


def test_progress_topic_only_in_totals_decodes_with_no_sends():
    # encode_progress lists every topic of `totals`; a topic without new sends comes back with
    # an empty list (so Progress(sends={}) and Progress(sends={"/a": []}) are the same message).
    p = Progress("/m", 1, 5, 6, 7, {}, {"/a": 3})
    assert decode(wire(encode_progress(p))) == Progress("/m", 1, 5, 6, 7, {"/a": []}, {"/a": 3})


def test_forever_promise_is_exact_int64_max():
    p = Progress("/m", 0, FOREVER_NS, 0, 0)
    decoded = decode(wire(encode_progress(p)))
    assert isinstance(decoded, Progress)
    assert decoded.promise_ns == 2**63 - 1
    assert type(decoded.promise_ns) is int


# -- protocol: what is neither -----------------------------------------------------------------


def test_decode_empty_message_is_none():
    assert decode(Int64MultiArray()) is None
    assert decode(wire(Int64MultiArray())) is None


def test_decode_data_without_layout_is_none():
    assert decode(Int64MultiArray(data=[1, 2, 3, 4])) is None


@pytest.mark.parametrize("kind", [0, 3, 4, 1000])
def test_decode_unknown_kind_is_none(kind):
    msg = Int64MultiArray(data=[1, 2, 3])
    msg.layout.dim = [MultiArrayDimension(label="/n", size=kind, stride=1)]
    assert decode(msg) is None


@pytest.mark.parametrize("n", [0, 1, 2])
def test_decode_progress_without_its_three_numbers_is_none(n):
    msg = Int64MultiArray(data=list(range(n)))
    msg.layout.dim = [MultiArrayDimension(label="/n", size=2, stride=0)]
    assert decode(msg) is None


# -- streams: pairing --------------------------------------------------------------------------


def test_fresh_stream():
    s = InputStream("/t")
    assert s.topic == "/t"
    assert s.writer is None
    assert s.promise_ns == 0
    assert s.delivered == 0
    assert s.complete is True
    assert s.safe_ns() == 0
    assert s.pop_before(FOREVER_NS) == []


def test_messages_before_their_announcement():
    s = InputStream("/t")
    assert s.add_message("a") is False
    assert s.add_message("b") is False
    assert s.complete is True  # more arrived than announced: nothing is missing
    assert s.pop_before(FOREVER_NS) == []  # not paired yet
    s.add_progress("/w", [10, 20], 2, 25)
    assert s.writer == "/w"
    assert s.safe_ns() == 25
    assert s.pop_before(FOREVER_NS) == [(10, "a"), (20, "b")]
    assert s.delivered == 2


def test_messages_after_their_announcement():
    s = InputStream("/t")
    s.add_progress("/w", [10, 20, 30], 3, 35)
    assert s.complete is False
    assert s.safe_ns() == 10  # the first one is still in transit
    assert s.add_message("a") is True
    assert s.safe_ns() == 20
    assert s.pop_before(s.safe_ns()) == [(10, "a")]
    assert s.add_message("b") is True
    assert s.add_message("c") is True
    assert s.complete is True
    assert s.safe_ns() == 35
    assert s.pop_before(s.safe_ns()) == [(20, "b"), (30, "c")]
    assert s.delivered == 3


def test_mixed_arrival_order_pairs_in_order():
    s = InputStream("/t")
    assert s.add_message("m0") is False
    s.add_progress("/w", [1, 2], 2, 2)
    assert s.add_message("m1") is True
    assert s.add_message("m2") is False
    assert s.add_message("m3") is False
    s.add_progress("/w", [3, 4], 4, 5)
    assert s.add_message("m4") is False
    s.add_progress("/w", [6], 5, 9)
    s.add_progress("/w", [7], 6, 9)
    assert s.safe_ns() == 7  # m5 (time 7) is still in transit
    assert s.pop_before(s.safe_ns()) == [(1, "m0"), (2, "m1"), (3, "m2"), (4, "m3"), (6, "m4")]
    assert s.add_message("m5") is True
    assert s.safe_ns() == 9
    assert s.pop_before(s.safe_ns()) == [(7, "m5")]
    assert s.delivered == 6


def test_safe_ns_is_promise_when_nothing_is_in_transit():
    s = InputStream("/t")
    s.add_progress("/w", [], 0, 40 * MS)
    assert s.safe_ns() == 40 * MS
    s.add_progress("/w", [41 * MS], 1, 47 * MS)
    assert s.safe_ns() == 41 * MS
    s.add_message("x")
    assert s.safe_ns() == 47 * MS
    # Delivering does not change the safe time.
    assert s.pop_before(s.safe_ns()) == [(41 * MS, "x")]
    assert s.safe_ns() == 47 * MS


def test_safe_ns_with_forever_promise():
    s = InputStream("/t")
    s.add_progress("/w", [5], 1, FOREVER_NS)
    assert s.safe_ns() == 5
    s.add_message("x")
    assert s.safe_ns() == FOREVER_NS
    assert s.pop_before(s.safe_ns()) == [(5, "x")]


def test_pop_before_is_strict():
    s = InputStream("/t")
    s.add_progress("/w", [10, 20, 20, 30], 4, 31)
    for m in "abcd":
        s.add_message(m)
    assert s.pop_before(10) == []
    assert s.pop_before(11) == [(10, "a")]
    assert s.pop_before(20) == []
    assert s.pop_before(21) == [(20, "b"), (20, "c")]
    assert s.pop_before(30) == []
    assert s.delivered == 3
    assert s.pop_before(31) == [(30, "d")]
    assert s.delivered == 4


def test_pop_before_stops_at_an_unpaired_time():
    s = InputStream("/t")
    s.add_progress("/w", [1, 2, 3], 3, 4)
    s.add_message("a")
    assert s.pop_before(FOREVER_NS) == [(1, "a")]  # 2 and 3 have no message yet
    assert s.delivered == 1


def test_add_message_return_after_partial_delivery():
    # The return value compares what is left in the queues, so it stays right after pops.
    s = InputStream("/t")
    s.add_progress("/w", [1, 2], 2, 3)
    assert s.add_message("a") is True
    assert s.pop_before(2) == [(1, "a")]
    assert s.add_message("b") is True
    assert s.add_message("c") is False
    assert s.pop_before(FOREVER_NS) == [(2, "b")]
    s.add_progress("/w", [4], 3, 5)
    assert s.pop_before(FOREVER_NS) == [(4, "c")]


# -- streams: errors and the promise -----------------------------------------------------------


def test_second_writer_raises_naming_both():
    s = InputStream("/motor/command")
    s.add_progress("/feedforward", [1], 1, 2)
    with pytest.raises(LockstepError) as info:
        s.add_progress("/impostor", [], 1, 3)
    text = str(info.value)
    assert "/motor/command" in text
    assert "/feedforward" in text
    assert "/impostor" in text
    assert text == (
        "/motor/command has two lockstep writers (/feedforward and /impostor); "
        "lockstep needs exactly one per topic"
    )
    assert s.writer == "/feedforward"


def test_second_writer_raises_even_with_its_first_progress_empty():
    s = InputStream("/t")
    s.add_progress("/a", [], 0, 0)
    with pytest.raises(LockstepError, match=r"\(/a and /b\)"):
        s.add_progress("/b", [], 0, 0)


def test_same_writer_again_is_fine():
    s = InputStream("/t")
    s.add_progress("/w", [1], 1, 1)
    s.add_progress("/w", [2], 2, 3)
    assert s.writer == "/w"


def test_total_that_disagrees_raises():
    s = InputStream("/motor/state")
    s.add_progress("/dc_motor_sim", [1, 2], 2, 3)
    with pytest.raises(LockstepError) as info:
        s.add_progress("/dc_motor_sim", [3], 4, 4)  # one progress message (one send) was lost
    assert str(info.value) == (
        "/motor/state: /dc_motor_sim announced 4 messages in total, but 3 send times arrived"
    )


def test_total_disagrees_on_the_first_progress():
    s = InputStream("/t")
    with pytest.raises(LockstepError, match="announced 0 messages in total, but 1 send times"):
        s.add_progress("/w", [5], 0, 6)


def test_promise_never_decreases():
    s = InputStream("/t")
    s.add_progress("/w", [], 0, 50)
    assert s.promise_ns == 50
    s.add_progress("/w", [], 0, 30)
    assert s.promise_ns == 50
    assert s.safe_ns() == 50
    s.add_progress("/w", [], 0, 50)
    assert s.promise_ns == 50
    s.add_progress("/w", [], 0, 51)
    assert s.promise_ns == 51
    s.add_progress("/w", [], 0, -(2**62))
    assert s.promise_ns == 51


# -- merge_ready -------------------------------------------------------------------------------


def stream(topic: str, times: list[int], promise: int, messages: list[str] | None = None):
    s = InputStream(topic)
    s.add_progress(f"{topic}/writer", times, len(times), promise)
    for m in messages if messages is not None else [f"{topic}@{t}" for t in times]:
        s.add_message(m)
    return s


def test_merge_ready_orders_by_time_then_stream_index():
    a = stream("/a", [1, 3, 5, 5], 100)
    b = stream("/b", [0, 3, 5, 6], 100)
    c = stream("/c", [3, 4, 5], 100)
    assert merge_ready([c, a, b], 6) == [
        (0, 2, "/b", "/b@0"),
        (1, 1, "/a", "/a@1"),
        (3, 0, "/c", "/c@3"),
        (3, 1, "/a", "/a@3"),
        (3, 2, "/b", "/b@3"),
        (4, 0, "/c", "/c@4"),
        (5, 0, "/c", "/c@5"),
        (5, 1, "/a", "/a@5"),
        (5, 1, "/a", "/a@5"),
        (5, 2, "/b", "/b@5"),
    ]
    # Only the strict bound is taken; what is left comes next time.
    assert merge_ready([c, a, b], FOREVER_NS) == [(6, 2, "/b", "/b@6")]
    assert (a.delivered, b.delivered, c.delivered) == (4, 4, 3)


def test_merge_ready_tie_order_follows_the_list_not_the_topic():
    def make():
        return stream("/z", [7], 8), stream("/a", [7], 8)

    z, a = make()
    assert merge_ready([z, a], 8) == [(7, 0, "/z", "/z@7"), (7, 1, "/a", "/a@7")]
    z, a = make()
    assert merge_ready([a, z], 8) == [(7, 0, "/a", "/a@7"), (7, 1, "/z", "/z@7")]


def test_merge_ready_keeps_one_streams_equal_times_in_arrival_order():
    s = stream("/s", [2, 2, 2], 3, ["first", "second", "third"])
    other = stream("/o", [2], 3, ["other"])
    assert merge_ready([other, s], 3) == [
        (2, 0, "/o", "other"),
        (2, 1, "/s", "first"),
        (2, 1, "/s", "second"),
        (2, 1, "/s", "third"),
    ]


def test_merge_ready_single_and_empty():
    assert merge_ready([], FOREVER_NS) == []
    idle = InputStream("/idle")
    s = stream("/s", [1, 2], 3)
    assert merge_ready([idle, s], 2) == [(1, 1, "/s", "/s@1")]
    assert merge_ready([idle, s], 2) == []
    assert merge_ready([idle, s], 3) == [(2, 1, "/s", "/s@2")]


def test_merge_ready_is_deterministic_over_arrival_orders():
    # The same data, with each stream's messages and announcements arriving in another order,
    # is delivered the same way.
    times = {"/a": [1, 2, 4, 4], "/b": [2, 3, 4], "/c": [0, 4, 9]}

    def run(announce_first: bool) -> list[tuple[int, int, str, object]]:
        streams = [InputStream(t) for t in times]
        for s in streams if announce_first else reversed(streams):
            msgs = [f"{s.topic}#{i}" for i in range(len(times[s.topic]))]
            if announce_first:
                s.add_progress("w" + s.topic, times[s.topic], len(msgs), 10)
                for m in msgs:
                    s.add_message(m)
            else:
                for m in msgs:
                    s.add_message(m)
                s.add_progress("w" + s.topic, times[s.topic], len(msgs), 10)
        return merge_ready(streams, 10)

    first = run(True)
    assert first == run(False)
    assert [(t, i) for t, i, _, _ in first] == [
        (0, 2), (1, 0), (2, 0), (2, 1), (3, 1), (4, 0), (4, 0), (4, 1), (4, 2), (9, 2),
    ]  # fmt: skip


# -- property: any interleaving delivers the announced sequence --------------------------------


@st.composite
def announced_run(draw):
    """A writer's send times, its progress batches with promises, and an arrival interleaving.

    Send times are non-decreasing (the writer publishes in time order); every promise lies
    between the last time of its batch and the first time of the next one (the writer keeps
    it), never decreases, and the last one is beyond the last send, so at the end everything is
    deliverable.
    """
    times = sorted(draw(st.lists(st.integers(0, 10**6), max_size=30)))
    n = len(times)
    cuts = sorted(draw(st.lists(st.integers(0, n), max_size=8)))
    bounds = [0, *cuts, n]
    batches = [times[a:b] for a, b in itertools.pairwise(bounds)]
    progress = []  # (times, total, promise)
    total, promise = 0, 0
    for i, batch in enumerate(batches):
        total += len(batch)
        low = max(promise, batch[-1] if batch else promise)
        later = [t for b in batches[i + 1 :] for t in b]
        if later:
            high = later[0]
            promise = draw(st.integers(min(low, high), high))
        else:
            last = times[-1] if times else 0
            promise = draw(st.integers(max(low, last + 1), FOREVER_NS))
        progress.append((batch, total, promise))
    order = draw(st.permutations(["data"] * n + ["announce"] * len(progress)))
    return times, progress, order


@settings(max_examples=300, deadline=None)
@given(announced_run())
def test_any_interleaving_delivers_the_announced_order(run):
    times, progress, order = run
    s = InputStream("/t")
    delivered: list[tuple[int, object]] = []
    received = announced = 0
    announcements = iter(progress)
    for event in order:
        if event == "data":
            paired = s.add_message(received)  # message i carries its own index
            received += 1
            assert paired is (received <= announced)
        else:
            batch, total, promise = next(announcements)
            s.add_progress("/w", batch, total, promise)
            announced = total
        safe = s.safe_ns()
        # Every message earlier than the safe time has been announced and has arrived.
        assert sum(t < safe for t in times) <= min(received, announced)
        out = s.pop_before(safe)
        assert all(t < safe for t, _ in out)
        delivered += out
        # Always a prefix of the announced sequence.
        assert delivered == list(zip(times, range(len(times)), strict=True))[: len(delivered)]
    assert delivered == list(zip(times, range(len(times)), strict=True))
    assert s.delivered == len(times)
    assert s.complete is True
    assert s.safe_ns() == progress[-1][2]


# -- owner: participant names under a namespace --------------------------------------------------


@pytest.mark.parametrize(
    ("name", "namespace", "expected"),
    [
        ("dc_motor_sim", "/", "/dc_motor_sim"),
        ("dc_motor_sim", "/testns", "/testns/dc_motor_sim"),
        ("feedback", "/a/b", "/a/b/feedback"),
        ("/elsewhere/feedback", "/testns", "/elsewhere/feedback"),
    ],
)
def test_owner_resolves_participant_names_in_its_namespace(name, namespace, expected):
    from ncs_lockstep.owner import resolve_node_name

    assert resolve_node_name(name, namespace) == expected
