"""Release precision of the delay_relay node in wall mode, at 1 kHz.

Target: release error (actual publish time − scheduled time) median ≤ 50 µs, p99 ≤ 0.5 ms.
A real relay process is started in an isolated domain; this process publishes JointState at
``--rate`` Hz into it for ``--seconds`` and reads the relay's own measurement from its
diagnostics. Run: ``.venv/bin/python benchmarks/bench_relay_release.py``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from ncs_nodekit.status_names import TASKS, status_name
from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.monitor import parse_value
from ncs_testbed.ros.processes import ProcessGroup
from ncs_testbed.ros.session import ros_session


def measure(
    relay_args: list[str], rate: float, seconds: float, workdir: Path, prefix: list[str]
) -> dict:
    """Start one relay, feed it at ``rate`` Hz, return its last diagnostics."""
    with claim_domain() as domain:
        env = ros_environment(domain, workdir / "ros_log")
        with ProcessGroup(workdir / "logs") as group:
            group.start("relay", "delay_relay", [
                "-r", "__node:=relay", "-p", "input_topic:=bench_in",
                "-p", "output_topic:=bench_out", "-p", "statistics_period:=0.5",
                "-p", "message_type:=sensor_msgs/msg/JointState", *relay_args,
            ], env, prefix=prefix)  # fmt: skip
            with ros_session(env, "bench_feeder") as session:
                node = session.node
                pub = node.create_publisher(JointState, "bench_in", 100)
                last: dict = {}

                def on_diag(msg: DiagnosticArray) -> None:
                    for s in msg.status:
                        if s.name == status_name("relay", TASKS["delay_relay"]):
                            last.clear()
                            last.update({kv.key: parse_value(kv.value) for kv in s.values})

                node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
                node.create_subscription(JointState, "bench_out", lambda m: None, 100)
                msg = JointState(name=["motor"], velocity=[0.0], effort=[0.0])
                node.create_timer(1.0 / rate, lambda: pub.publish(msg))
                session.spin_for(seconds)
    return last


def main() -> None:
    """Print the release-error figures for a few delay models."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=8.0)
    args = ap.parse_args()
    cases = {
        "constant 20 ms": ["-p", "delay:=0.02"],
        "constant 0 ms": ["-p", "delay:=0.0"],
        "uniform 10-30 ms, reorder": [
            "-p",
            "delay_model:=uniform",
            "-p",
            "delay_low:=0.01",
            "-p",
            "delay_high:=0.03",
            "-p",
            "order:=reorder",
        ],
    }
    print(
        f"# delay_relay release error at {args.rate:g} Hz, {args.seconds:g} s per case "
        "(window: last 4096 releases); target median <= 50 us, p99 <= 500 us"
    )
    with tempfile.TemporaryDirectory() as tmp:
        runs = [(name, a, []) for name, a in cases.items()]
        if os.geteuid() == 0 and shutil.which("chrt"):
            runs += [
                (f"{name}, SCHED_FIFO 10", a, ["chrt", "-f", "10"]) for name, a in cases.items()
            ]
        for name, relay_args, prefix in runs:
            d = measure(
                relay_args, args.rate, args.seconds, Path(tmp) / name.replace(" ", "_"), prefix
            )
            med, p99, mx = (
                d.get(k)
                for k in ("release_error_median_s", "release_error_p99_s", "release_error_max_s")
            )
            if not isinstance(med, float):
                print(f"{name:<40} no data (relay diagnostics: {d})")
                continue
            verdict = "met" if med <= 50e-6 and p99 <= 500e-6 else "MISSED"
            print(
                f"{name:<28} median {med * 1e6:7.1f} us  p99 {p99 * 1e6:8.1f} us  "
                f"max {mx * 1e6:9.1f} us  released {d.get('released')}  {verdict}"
            )


if __name__ == "__main__":
    main()
