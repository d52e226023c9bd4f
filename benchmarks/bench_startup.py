"""Start-up cost of one run: each executable's import time and its time from spawn to ready.

A lockstep run starts six to eight Python processes at once (time owner, recorder, plant,
controller, relays), so their start-up is paid on every run of an onset search or a sweep.
Per executable this prints, as the median of ``--repeat`` fresh processes:

- import: the time to import its entry module, measured inside the interpreter (s);
- process: the wall time of ``python -c 'import <module>'``, interpreter start included (s);
- ready: the wall time from spawning the installed executable, with the arguments a lockstep
  run gives it, until it is up on DDS: its first lockstep hello arrives (a participant), or its
  grant publisher is discovered (the time owner). Nothing else runs in that domain but this
  script's own listener, started beforehand, so the figure is one node's start-up alone. Its
  worst case (max) shows discovery: a node that misses the others' first announcements waits
  for their next periodic one (the Fast DDS profile's ``leaseAnnouncement``).

and the wall time of ``ncs-testbed --help`` and ``ncs-testbed run --help`` (the command line's
own start-up, paid again by every ``ncs-testbed`` invocation).

Run: ``.venv/bin/python benchmarks/bench_startup.py [--repeat 5] [--skip-ready]``. It uses the
INSTALLED executables (re-run the bootstrap after changing the code).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# (executable, entry module); bin/<executable> runs the module's main().
EXECUTABLES = (
    ("lockstep_clock", "ncs_lockstep.owner"),
    ("recorder", "ncs_testbed.ros.recorder"),
    ("dc_motor_sim", "dc_motor_sim.node"),
    ("pi_controller", "pi_controller.node"),
    ("delay_relay", "delay_relay.node"),
    ("shear_frame_sim", "shear_frame_sim.node"),
    ("structure_controller", "structure_controller.node"),
    ("replay", "ncs_testbed.ros.replay"),
    ("ncs-testbed", "ncs_testbed.cli"),
)
_READY_TIMEOUT_S = 30.0
_POLL_S = 0.002


def _env() -> dict[str, str]:
    return {**os.environ, "OPENBLAS_NUM_THREADS": "1"}


def import_seconds(module: str) -> tuple[float, float]:
    """(import time inside the interpreter, wall time of the whole process), s."""
    code = (
        "import time; t = time.perf_counter(); import " + module + "; "
        "print(time.perf_counter() - t)"
    )
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True, env=_env()
    )
    wall = time.perf_counter() - t0
    return float(out.stdout.strip().splitlines()[-1]), wall


def cli_seconds(*argv: str) -> float:
    """Wall time of ``ncs-testbed ARGV`` (s)."""
    exe = Path(sys.executable).parent / "ncs-testbed"
    t0 = time.perf_counter()
    subprocess.run([str(exe), *argv], check=True, capture_output=True, env=_env())
    return time.perf_counter() - t0


def _node_args(tmp: Path) -> dict[str, list[str]]:
    """The ros arguments a lockstep run gives each executable (from the run's own specs)."""
    from ncs_testbed.cli import build_parser
    from ncs_testbed.cli.run import _relay, spec_from_args
    from ncs_testbed.cli.run_structure import structure_spec_from_args

    parser = build_parser()
    base = ["run", "--time-mode", "lockstep", "--duration", "10"]
    motor = spec_from_args(parser.parse_args([*base, "--record", str(tmp / "bench.mcap")]))
    args = parser.parse_args([*base, "--system", "structure"])
    frame = structure_spec_from_args(args, _relay, args.motor_defaults)
    out = {}
    for spec in (motor, frame):
        for name, exe, ros_args in spec.nodes(None, tmp / "report.json"):
            out.setdefault(exe, ros_args)
            out.setdefault(name, ros_args)
    return out


def _renamed(ros_args: list[str], name: str) -> list[str]:
    """``ros_args`` with the node named ``name`` (its own ``__node`` remapping replaced)."""
    out: list[str] = []
    for a in ros_args:
        if a.startswith("__node:=") and out and out[-1] == "-r":
            out.pop()  # the "-r" of that rule
        else:
            out.append(a)
    return [*out, "-r", f"__node:={name}"]


class _Listener:
    """The benchmark's own DDS participant: sees hellos and the owner's grant publisher."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Int64MultiArray

        from ncs_lockstep.participant import LOCKSTEP_QOS
        from ncs_lockstep.protocol import GRANT_TOPIC, PROGRESS_TOPIC, Hello, decode

        rclpy.init()
        self._rclpy = rclpy
        self.node = rclpy.create_node("bench_startup")
        self.hellos: dict[str, float] = {}
        self._grant_topic = "/" + GRANT_TOPIC

        def on_progress(msg: Int64MultiArray) -> None:
            m = decode(msg)
            if isinstance(m, Hello):
                self.hellos.setdefault(m.node, time.perf_counter())

        self.node.create_subscription(Int64MultiArray, PROGRESS_TOPIC, on_progress, LOCKSTEP_QOS)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def wait(self, ready: object, timeout_s: float) -> float | None:
        """Spin until ``ready()`` returns a time (perf_counter s); None on timeout."""
        end = time.perf_counter() + timeout_s
        while time.perf_counter() < end:
            self.executor.spin_once(timeout_sec=_POLL_S)
            t = ready()
            if t is not None:
                return t
        return None

    def owner_up(self) -> float | None:
        if self.node.count_publishers(self._grant_topic) > 0:
            return time.perf_counter()
        return None

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown()


def ready_seconds(repeat: int) -> dict[str, list[float]]:
    """Spawn-to-ready times (s) of every node executable, ``repeat`` fresh processes each."""
    from ncs_testbed.ros.environment import claim_domain, ros_environment
    from ncs_testbed.ros.processes import ProcessGroup
    from ncs_testbed.ros.session import dds_environ

    results: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as d, claim_domain() as dom:
        tmp = Path(d)
        args = _node_args(tmp)
        env = ros_environment(dom, tmp / "ros_log")
        env["OPENBLAS_NUM_THREADS"] = "1"
        with dds_environ(env):
            listener = _Listener()
        try:
            for exe, _ in EXECUTABLES:
                if exe not in args:
                    continue  # replay and the command line are not lockstep nodes
                node = "lockstep_clock" if exe == "lockstep_clock" else None
                for i in range(repeat):
                    # A fresh node name each time: a late hello of the one before never counts.
                    name = f"bench_{exe}_{i}"
                    with ProcessGroup(tmp / "logs") as group:
                        t0 = time.perf_counter()
                        group.start(name, exe, _renamed(args[exe], name), env)
                        if node is not None:
                            t = listener.wait(listener.owner_up, _READY_TIMEOUT_S)
                        else:
                            t = listener.wait(
                                lambda n=name: listener.hellos.get(f"/{n}"), _READY_TIMEOUT_S
                            )
                        group.shutdown()
                    if t is None:
                        raise RuntimeError(f"{exe} not ready in {_READY_TIMEOUT_S:g} s")
                    results.setdefault(exe, []).append(t - t0)
                    # The owner's grant publisher must have left the graph before the next one.
                    listener.wait(lambda: None if listener.owner_up() else time.perf_counter(), 5.0)
        finally:
            listener.close()
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="fresh processes per figure")
    parser.add_argument("--skip-ready", action="store_true", help="import times only")
    a = parser.parse_args()
    med = statistics.median
    ready = {} if a.skip_ready else ready_seconds(a.repeat)
    print(f"start-up, median of {a.repeat} fresh processes (s)")
    print(f"{'executable':<22}{'import':>8}{'process':>9}{'ready':>8}{'max':>7}")
    for exe, module in EXECUTABLES:
        samples = [import_seconds(module) for _ in range(a.repeat)]
        imp = med(s[0] for s in samples)
        proc = med(s[1] for s in samples)
        r = f"{med(ready[exe]):8.3f}{max(ready[exe]):7.3f}" if exe in ready else f"{'-':>8}"
        print(f"{exe:<22}{imp:8.3f}{proc:9.3f}{r}")
    for argv in (["--help"], ["run", "--help"]):
        t = med(cli_seconds(*argv) for _ in range(a.repeat))
        print(f"ncs-testbed {' '.join(argv):<14}{'':>3}wall {t:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
