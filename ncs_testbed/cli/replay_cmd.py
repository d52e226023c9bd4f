"""``ncs-testbed replay``: republish a recording with its timing, or check a controller with it.

A damaged or cut-off recording plays what is readable (as ``inspect`` and ``load`` read it) and
the result line says what was skipped; a file with nothing readable is bad input (exit 2).
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

import rclpy

from ncs_nodekit.main import run_node
from ncs_testbed.cli._common import add_deprecated_alias, emit_json
from ncs_testbed.cli.values import count, nonnegative, positive
from ncs_testbed.recording.playback import plan_playback
from ncs_testbed.recording.schema import RecordingError
from ncs_testbed.ros.controller_check import check_controller
from ncs_testbed.ros.replay import Replayer

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``replay`` subparser."""
    p = sub.add_parser(
        "replay",
        help="republish an MCAP recording paced by its log_time (like ros2 bag play)",
        description="Replay a recording into the current ROS domain, or check a controller.",
    )
    p.add_argument("file", type=Path, help="MCAP file")
    p.add_argument("--rate", type=positive, default=1.0, help="speed factor (1.0)")
    p.add_argument("--topics", nargs="+", default=None, help="topics to replay (default: all)")
    p.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    p.add_argument("--clock", action="store_true", help="publish /clock from the log times")
    p.add_argument(
        "--start-delay",
        type=nonnegative,
        default=1.0,
        metavar="S",
        help="s to wait before playing, so that subscribers can match (1.0; ros2 bag play's "
        "--delay)",
    )
    # Its old name read like the loop delays of `run --feedback-delay`; it never delays messages.
    add_deprecated_alias(
        p, "--delay", "--start-delay S", dest="start_delay", value_type=nonnegative
    )
    p.add_argument(
        "--wait-for-subscribers",
        type=count,
        default=0,
        metavar="N",
        help="before playing, also wait (up to 30 s) until every replayed topic has at least N "
        "matched subscribers (default 0: only --start-delay)",
    )
    p.add_argument(
        "--check-controller",
        action="store_true",
        help="feed the recorded measurements to a live pi_controller (isolated domain) and "
        "report the largest difference between its commands and the recorded ones",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Replay or check; returns the exit code."""
    if not args.file.is_file():
        raise RecordingError(f"no such file: {args.file}")
    if args.check_controller:
        with tempfile.TemporaryDirectory() as tmp:
            result = check_controller(args.file, Path(tmp), rate=args.rate).to_dict()
        if args.json:
            emit_json(result)
        else:
            print(
                f"controller check: {result['matched']} of {result['recorded']} recorded commands "
                f"matched; largest difference {result['max_abs_difference']:.3g} V "
                f"({result['max_rel_difference']:.3g} of the largest command); away from "
                f"setpoint steps {result['max_abs_difference_outside_steps']:.3g} V"
                + _note(result["recording_note"])
            )
        return 0 if result["matched"] > 0 else 1
    # The file is read before any node starts: bad input is reported without touching DDS.
    plan = plan_playback(args.file, args.topics or None)
    plan.check(require_topics=True)
    stats: dict = {}

    def play(node, executor, stop: threading.Event) -> int:
        replayer = Replayer(
            node, args.file, rate=args.rate, topics=args.topics, clock=args.clock,
            require_topics=True, plan=plan,
        )  # fmt: skip
        end = time.monotonic() + max(0.0, args.start_delay)
        while time.monotonic() < end and not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
        wanted, end = max(0, args.wait_for_subscribers), time.monotonic() + 30.0
        while (
            wanted
            and any(p.get_subscription_count() < wanted for p in replayer.publishers.values())
            and time.monotonic() < end
            and not stop.is_set()
        ):
            executor.spin_once(timeout_sec=0.05)
        stats.update(replayer.play(executor, stop, loop=args.loop).summary())
        return 130 if stop.is_set() else 0

    # Errors propagate: the CLI reports bad input (ValueError) in one line.
    code = run_node(
        "replay", lambda **kw: rclpy.create_node("replay", **kw), spin=play, restore_signals=True
    )
    if args.json:
        emit_json(stats)
    else:
        med = stats.get("schedule_error_median_s")
        print(
            f"replayed {stats['published']} messages ({stats['loops']} pass(es))"
            + (f"; schedule error median {med * 1e6:.0f} µs" if med is not None else "")
            + _note(stats.get("recording", {}).get("note", ""))
        )
    return code


def _note(note: str) -> str:
    """The reading's note as the tail of a result line (nothing for an intact recording)."""
    return f"; {note}" if note else ""
