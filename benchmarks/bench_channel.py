"""Benchmark of the relay channel: cost of one offer plus its release, per message.

The loop is that of a relay on a 1 kHz sensor stream: every simulated millisecond one message is
offered and everything due is released, so the queue holds about delay/h messages (47 at
τ = 47 ms, h = 1 ms). Each figure is the median over repeats of the mean time per message.
Target: well under 20 µs per message. Run: ``.venv/bin/python benchmarks/bench_channel.py``.
"""

from __future__ import annotations

import platform
import statistics
import sys
import time
from pathlib import Path

# Measure the working tree, not a possibly stale installed copy of the package.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from delay_relay import (
    BernoulliLoss,
    Channel,
    ConstantDelay,
    GilbertElliottLoss,
    NormalDelay,
    ShiftedExponentialDelay,
    TraceDelay,
    UniformDelay,
)

PERIOD_NS = 1_000_000  # 1 kHz
MESSAGES = 20_000
REPEATS = 7
TARGET_S = 20e-6


def per_message_seconds(channel: Channel, messages: int = MESSAGES) -> float:
    """Mean wall time (s) of one ``offer`` plus one ``release`` call, over ``messages``."""
    payload = b"\x00" * 64
    offer, release = channel.offer, channel.release
    start = time.perf_counter()
    for k in range(messages):
        now = k * PERIOD_NS
        offer(now, payload)
        release(now)
    return (time.perf_counter() - start) / messages


def median_seconds(make: type[Channel] | object, repeats: int = REPEATS) -> float:
    """Median over ``repeats`` fresh channels of :func:`per_message_seconds`."""
    per_message_seconds(make(), 2_000)  # warm-up
    return statistics.median(per_message_seconds(make()) for _ in range(repeats))


def main() -> None:
    """Time each configuration and print one line per figure."""
    trace = TraceDelay(tuple(0.040 + 0.001 * (k % 15) for k in range(1000)))
    cases = [
        ("constant 47 ms, fifo", lambda: Channel(ConstantDelay(0.047))),
        ("uniform 40-55 ms, fifo", lambda: Channel(UniformDelay(0.040, 0.055))),
        ("uniform 40-55 ms, reorder", lambda: Channel(UniformDelay(0.040, 0.055), order="reorder")),
        (
            "uniform 40-55 ms, drop_stale",
            lambda: Channel(UniformDelay(0.040, 0.055), order="drop_stale"),
        ),
        (
            "normal 47±5 ms (min 40), reorder",
            lambda: Channel(NormalDelay(0.047, 0.005, 0.040), order="reorder"),
        ),
        (
            "normal 47±1 ms (min 50), reorder",
            lambda: Channel(NormalDelay(0.047, 0.001, 0.050), order="reorder"),
        ),
        (
            "shifted exp 40+7 ms, reorder",
            lambda: Channel(ShiftedExponentialDelay(0.040, 0.007), order="reorder"),
        ),
        ("trace, fifo", lambda: Channel(trace)),
        (
            "uniform, Bernoulli 0.1, reorder",
            lambda: Channel(UniformDelay(0.040, 0.055), BernoulliLoss(0.1), order="reorder"),
        ),
        (
            "uniform, Gilbert-Elliott, reorder",
            lambda: Channel(
                UniformDelay(0.040, 0.055), GilbertElliottLoss(0.01, 0.2), order="reorder"
            ),
        ),
    ]
    print(
        f"# {platform.python_implementation()} {platform.python_version()}, "
        f"{platform.machine()}, {MESSAGES} messages at 1 kHz, median of {REPEATS} runs"
    )
    for name, make in cases:
        seconds = median_seconds(make)
        verdict = "met" if seconds < TARGET_S else "MISSED"
        print(
            f"{name:<36} {seconds * 1e6:7.2f} µs/message  target < {TARGET_S * 1e6:g} µs: {verdict}"
        )
    # The deep-queue case: 100 ms of delay at 10 kHz keeps about 1000 messages in flight.
    deep = Channel(UniformDelay(0.090, 0.110), order="reorder", max_in_flight=5000)
    payload = b"\x00" * 64
    start = time.perf_counter()
    for k in range(MESSAGES):
        now = k * 100_000
        deep.offer(now, payload)
        deep.release(now)
    seconds = (time.perf_counter() - start) / MESSAGES
    print(
        f"{'uniform 90-110 ms at 10 kHz, reorder':<36} {seconds * 1e6:7.2f} µs/message  "
        f"(queue depth {deep.stats().max_depth})"
    )
    stats = Channel(UniformDelay(0.040, 0.055))
    per_message_seconds(stats, 5_000)
    start = time.perf_counter()
    for _ in range(100):
        stats.stats()
    print(f"{'stats() with a full 4096 window':<36} {(time.perf_counter() - start) * 10:7.3f} ms")


if __name__ == "__main__":
    main()
