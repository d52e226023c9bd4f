"""Watch the loop from inside a network namespace and print what arrived as one JSON object.

The test process sits in the root namespace and cannot see DDS traffic inside the namespaces,
so ``test_two_hosts`` runs this script with ``ip netns exec <controller's namespace>``. It
waits until the motor reports received commands (the loop is closed across the veth), records
speed (``/motor/state``, velocity) and controller commands (``/controller/command``, effort)
until a speed sample stamped ``--window`` seconds after that arrives, then waits for one more
diagnostics message from every node so that the counters cover the whole window. Exit code 0
when all of that happened in time, 1 otherwise (the JSON then says what was missing).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from ncs_nodekit.status_names import LOOP_STATUSES, MOTOR
from ncs_testbed.ros.monitor import LoopMonitor

NODES = tuple(LOOP_STATUSES.values())


def main(argv: list[str] | None = None) -> int:
    """Observe, print JSON on stdout, return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--window", type=float, required=True, help="recording time, s")
    parser.add_argument("--timeout", type=float, required=True, help="deadline per wait, s")
    args = parser.parse_args(argv)

    monitor = LoopMonitor(state_topic="/motor/state", command_topic="/controller/command")
    result: dict[str, object] = {"error": None}
    try:

        def motor_commands() -> int:
            value = monitor.diagnostics.get(MOTOR, {}).get("commands", 0)
            return value if isinstance(value, int) else 0

        if not monitor.spin_until(lambda: motor_commands() > 0, args.timeout):
            result["error"] = (
                f"the motor reported no received command within {args.timeout} s "
                f"(diagnostics seen from: {sorted(monitor.diagnostics)})"
            )
        else:
            closed_ns = time.time_ns()
            result["closed_ns"] = closed_ns
            # The window is counted in the motor's stamps, not in arrival time: under load
            # the observer's subscription may lag the motor by a good part of a second.
            stamps = monitor.traces["speed"].stamps_ns
            window_ns = int(args.window * 1e9)
            if not monitor.spin_until(
                lambda: bool(stamps) and stamps[-1] >= closed_ns + window_ns,
                args.window + args.timeout,
            ):
                result["error"] = f"no speed sample stamped {args.window} s after closure"
            end_ns = time.time_ns()
            result["window_end_ns"] = end_ns
            try:
                for name in NODES:
                    monitor.fresh_diagnostics(name, after_ns=end_ns, timeout_s=args.timeout)
            except TimeoutError as exc:
                result["error"] = result["error"] or str(exc)
        speed, command = monitor.traces["speed"], monitor.traces["command"]
        result["speed"] = {"stamps_ns": speed.stamps_ns, "values": speed.values}
        result["command"] = {"stamps_ns": command.stamps_ns, "values": command.values}
        result["diagnostics"] = monitor.diagnostics
    finally:
        monitor.close()
    json.dump(result, sys.stdout)  # NaN stays NaN: json.loads reads it back
    return 0 if result["error"] is None else 1


if __name__ == "__main__":
    sys.exit(main())
