"""Recorder benchmarks: sustained throughput without loss, and memory over time.

1. Throughput: a real ``recorder`` process records one topic while this process publishes
   JointState at a fixed rate for a few seconds; every message carries its number, and the
   file is read back to count what arrived. Target: ≥ 20k msg/s without loss.
2. Memory: the recorder's resident set size, sampled every few seconds while it records 1 kHz
   for ``--memory-minutes`` (10 for the issue's figure). Target: bounded (no growth with time).

Run: ``.venv/bin/python benchmarks/bench_recorder.py [--rates 5000 20000 30000]
[--memory-minutes 10]``.
"""

from __future__ import annotations

import argparse
import signal
import tempfile
import time
from pathlib import Path

from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ncs_testbed.recording.arrays import load
from ncs_testbed.ros.environment import claim_domain, ros_environment
from ncs_testbed.ros.processes import ProcessGroup
from ncs_testbed.ros.session import ros_session

TOPIC = "/bench/state"


def _rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def record(rate: float, seconds: float, workdir: Path, sample_rss_every: float = 0.0) -> dict:
    """Publish ``rate`` msg/s for ``seconds`` into a recorder; count what the file holds."""
    out = workdir / f"bench_{int(rate)}.mcap"
    with claim_domain() as domain:
        env = ros_environment(domain, workdir / "ros_log")
        with ProcessGroup(workdir / "logs") as group:
            rec = group.start("recorder", "recorder", [
                "-p", f"output:={out}", "-p", f"topics:=['{TOPIC}']",
            ], env)  # fmt: skip
            with ros_session(env, "bench_publisher") as session:
                ex = session.executor
                pub = session.node.create_publisher(JointState, TOPIC, QoSProfile(depth=10000))
                deadline = time.monotonic() + 30
                while pub.get_subscription_count() == 0:
                    if time.monotonic() > deadline:
                        raise RuntimeError("the recorder did not subscribe:\n" + rec.log_tail())
                    ex.spin_once(timeout_sec=0.05)
                msg = JointState(name=["motor"], position=[0.0], velocity=[1.0], effort=[2.0])
                n = int(rate * seconds)
                rss = []
                start = time.monotonic()
                next_rss = start
                for i in range(n):
                    msg.position[0] = float(i)
                    pub.publish(msg)
                    now = time.monotonic()
                    if sample_rss_every and now >= next_rss:
                        rss.append((now - start, _rss_kib(rec.popen.pid)))
                        next_rss += sample_rss_every
                    if (wait := start + (i + 1) / rate - now) > 0:
                        ex.spin_once(timeout_sec=wait)
                elapsed = time.monotonic() - start
                session.spin_for(2.0)
            rec.popen.send_signal(signal.SIGINT)
            rec.popen.wait(timeout=30)
    got = load(out).topics.get(TOPIC)
    count = 0 if got is None else len(got.log_time_ns)
    return {"sent": n, "recorded": count, "rate_achieved": n / elapsed, "rss": rss,
            "bytes": out.stat().st_size}  # fmt: skip


def main() -> None:
    """Print throughput per rate and the memory trace."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rates", type=float, nargs="+", default=[5000, 20000, 30000])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--memory-minutes", type=float, default=1.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print("# recorder throughput (target >= 20000 msg/s without loss)")
        for rate in args.rates:
            r = record(rate, args.seconds, Path(tmp) / f"t{int(rate)}")
            lost = r["sent"] - r["recorded"]
            print(f"offered {rate:8.0f} msg/s (achieved {r['rate_achieved']:8.0f}): "
                  f"recorded {r['recorded']}/{r['sent']}, lost {lost}  "
                  f"{'no loss' if lost == 0 else 'LOSS'}")  # fmt: skip
        minutes = args.memory_minutes
        r = record(1000.0, 60.0 * minutes, Path(tmp) / "mem", sample_rss_every=10.0)
        rss = r["rss"]
        print(
            f"# recorder memory at 1 kHz for {minutes:g} min (RSS, MiB), "
            f"recorded {r['recorded']}/{r['sent']}, file {r['bytes'] / 2**20:.1f} MiB"
        )
        for t, kib in rss[:: max(1, len(rss) // 12)]:
            print(f"  t = {t:6.0f} s  RSS {kib / 1024:7.1f}")
        if len(rss) >= 4:
            first, last = rss[len(rss) // 4][1], rss[-1][1]
            print(f"growth from 25 % of the run to the end: {(last - first) / 1024:+.1f} MiB")


if __name__ == "__main__":
    main()
