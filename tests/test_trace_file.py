"""Trace files: only regular files of bounded size are read, so a FIFO can never block a node."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from delay_relay import trace
from delay_relay.models import ChannelConfigError, TraceDelay
from delay_relay.trace import TraceFileError, read_trace_csv

EXE = str(Path(sys.executable).parent / "ncs-testbed")


def test_a_fifo_is_refused_without_opening_it(tmp_path):
    fifo = tmp_path / "trace.csv"
    os.mkfifo(fifo)
    # open() of a FIFO with no writer blocks forever: reaching the assertion proves it is not
    # opened.
    with pytest.raises(TraceFileError, match="not a regular file"):
        read_trace_csv(fifo)
    with pytest.raises(ChannelConfigError, match="not a regular file"):
        TraceDelay.from_csv(fifo)


def test_a_device_and_a_folder_are_refused(tmp_path):
    for path in ("/dev/zero", tmp_path):
        with pytest.raises(TraceFileError, match="not a regular file"):
            read_trace_csv(path)


def test_an_oversized_trace_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(trace, "MAX_TRACE_BYTES", 16)
    path = tmp_path / "big.csv"
    path.write_text("0.01\n" * 10)
    with pytest.raises(TraceFileError, match="larger than 16 bytes"):
        read_trace_csv(path)


def test_a_regular_trace_still_reads(tmp_path):
    path = tmp_path / "ok.csv"
    path.write_text("delay\n0.01\n0.02\n")
    assert read_trace_csv(path) == (0.01, 0.02)


def test_run_with_a_fifo_trace_ends_at_once_with_one_line(tmp_path):
    fifo = tmp_path / "trace.csv"
    os.mkfifo(fifo)
    done = subprocess.run(
        [EXE, "run", "--feedback-delay", f"trace:file={fifo}", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "not a regular file" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_replay_of_a_topic_the_recording_lacks_is_refused(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from ncs_testbed.recording.writer import BagWriter

    path = tmp_path / "bare.mcap"
    with BagWriter(path) as bag:
        ch = bag.add_channel("/controller/setpoint", "std_msgs/msg/Float64")
        bag.write(ch, serialize_message(Float64(data=1.0)), 10)
    done = subprocess.run(
        [EXE, "replay", str(path), "--topics", "/nonexistent", "--start-delay", "0"],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "/nonexistent" in done.stderr
    assert "/controller/setpoint" in done.stderr  # what it does have
    assert "Traceback" not in done.stderr
