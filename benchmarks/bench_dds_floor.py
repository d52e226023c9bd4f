"""The middleware's floor: a lockstep loop's message pattern with no node logic at all.

The loop's processes, topics and messages, with nothing but the forwarding. Each process
takes its inputs as raw bytes in its subscription callbacks and, once it has a whole burst
of ``--burst`` messages on every input, publishes a burst on each of its outputs (the bytes of
a real sample of that topic). A sink process stands for the recorder: it subscribes to every
topic and only counts. Every endpoint has the loop's QoS (reliable, keep all), every process
the loop's environment (the Fast DDS profile of ``ncs_testbed.ros.environment``,
asynchronous publication) and rclpy's EventsExecutor.

Layouts:

- ``motor``: motor → relay → controller → relay → motor, one-joint JointState samples
  (84 bytes); a burst of ``burst`` stands for ``burst`` samples at 1 kHz with τ = ``burst`` ms
  (47 by default, τ*_h of the default loop).
- ``structure``: the three-channel structure of ``benchmarks/bench_structure.py``: the frame
  publishes its state (5 storeys) and ground motion, three channel relays read the state, the
  controller reads the three channels, and the command relay closes the loop (7 topics, 8
  processes with the sink). A burst stands for ``burst`` samples at 1 kHz: 25 by default, the
  shortest channel delay (25 ms), which bounds the loop's lap.

What is left is rclpy's and Fast DDS's own cost of sending, receiving and waking up, so
``burst`` ms × laps per wall second is the real-time factor the lockstep loop would reach if
its nodes cost nothing: no simulation, no law, no protocol messages, no decoding, no
recording. Printed: laps and messages per wall second and that real-time factor (median over
``--repeats`` runs of ``--laps`` laps).

Run: ``.venv/bin/python benchmarks/bench_dds_floor.py [--layout motor|structure] [--burst N]
[--laps 200] [--repeats 3] [--no-sink]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ncs_nodekit.encoders import AccelStampedEncoder, JointStateEncoder

_MOTOR = JointStateEncoder("", ["motor"]).encode(0, 0, (0.0,), (0.0,), (0.0,))
_COMMAND = JointStateEncoder("", ["motor"]).encode(0, 0, (), (), (0.0,))
_STOREYS = [f"storey_{i}" for i in range(1, 6)]
_STATE = JointStateEncoder("", _STOREYS).encode(0, 0, [0.0] * 5, [0.0] * 5, [0.0] * 5)
_GROUND = AccelStampedEncoder("").encode(0, 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
_FORCE = JointStateEncoder("", ["storey_3"]).encode(0, 0, (), (), (0.0,))

# name → [(inputs, outputs as (topic, type, payload))]; the first process starts each lap.
LAYOUTS = {
    "motor": [
        ("motor", ["motor/command"], [("motor/state", "JointState", _MOTOR)]),
        ("feedback", ["motor/state"], [("controller/measurement", "JointState", _MOTOR)]),
        ("controller", ["controller/measurement"], [
            ("controller/command", "JointState", _COMMAND),
        ]),
        ("feedforward", ["controller/command"], [("motor/command", "JointState", _COMMAND)]),
    ],
    "structure": [
        ("frame", ["structure/command"], [
            ("structure/state", "JointState", _STATE),
            ("structure/ground", "AccelStamped", _GROUND),
        ]),
        *[
            (f"channel_{k}", ["structure/state"], [(f"channel_{k}", "JointState", _STATE)])
            for k in (1, 2, 3)
        ],
        ("controller", ["channel_1", "channel_2", "channel_3"], [
            ("controller/command", "JointState", _FORCE),
        ]),
        ("command", ["controller/command"], [("structure/command", "JointState", _FORCE)]),
    ],
}  # fmt: skip
BURSTS = {"motor": 47, "structure": 25}

_NODE = r"""
import json, sys, time
import rclpy
from rclpy.experimental import EventsExecutor
from geometry_msgs.msg import AccelStamped
from sensor_msgs.msg import JointState
from ncs_lockstep.participant import LOCKSTEP_QOS
spec = json.loads(sys.argv[1])
types = {"JointState": JointState, "AccelStamped": AccelStamped}
rclpy.init()
node = rclpy.create_node("floor_" + spec["name"])
ex = EventsExecutor()
ex.add_node(node)
burst, laps = spec["burst"], spec["laps"]
if spec["name"] == "sink":
    got = [0]
    def count(_data):
        got[0] += 1
    for topic, kind in spec["topics"]:
        node.create_subscription(types[kind], topic, count, LOCKSTEP_QOS, raw=True)
    print("ready", flush=True)
    while True:
        ex.spin_once(timeout_sec=1.0)
outputs = [
    (node.create_publisher(types[kind], topic, LOCKSTEP_QOS), bytes.fromhex(payload))
    for topic, kind, payload in spec["outputs"]
]
got = {topic: 0 for topic in spec["inputs"]}
lap = [0]
done = [False]
def send():
    for pub, payload in outputs:
        for _ in range(burst):
            pub.publish(payload)
def receive(topic):
    def on_message(_data):
        got[topic] += 1
        if all(n >= burst for n in got.values()):
            for t in got:
                got[t] -= burst
            lap[0] += 1
            if spec["first"] and lap[0] >= laps:
                done[0] = True
            else:
                send()
    return on_message
for topic in spec["inputs"]:
    node.create_subscription(JointState, topic, receive(topic), LOCKSTEP_QOS, raw=True)
while any(pub.get_subscription_count() < n for (pub, _), n in zip(outputs, spec["readers"])):
    ex.spin_once(timeout_sec=0.05)
print("ready", flush=True)
if spec["first"]:
    sys.stdin.readline()  # the launcher's go, once every process is matched
    t0 = time.monotonic()
    send()
    while not done[0]:
        ex.spin_once(timeout_sec=1.0)
    print(f"wall {time.monotonic() - t0:.6f}", flush=True)
while True:
    ex.spin_once(timeout_sec=1.0)
"""


def one_run(layout: str, burst: int, laps: int, sink: bool, domain: int) -> tuple[float, int]:
    """Wall seconds for ``laps`` laps of ``layout``, and the messages sent per lap."""
    from ncs_testbed.ros.environment import lockstep_environment, ros_environment

    nodes = LAYOUTS[layout]
    readers: dict[str, int] = {}
    for _, inputs, _ in nodes:
        for topic in inputs:
            readers[topic] = readers.get(topic, 0) + 1
    topics = [(t, kind) for _, _, outs in nodes for t, kind, _ in outs]
    specs = [
        {
            "name": name, "inputs": inputs, "burst": burst, "laps": laps, "first": i == 0,
            "outputs": [(t, kind, payload.hex()) for t, kind, payload in outputs],
            "readers": [readers.get(t, 0) + (1 if sink else 0) for t, _, _ in outputs],
        }
        for i, (name, inputs, outputs) in enumerate(nodes)
    ]  # fmt: skip
    if sink:
        specs.append({"name": "sink", "topics": topics, "burst": burst, "laps": laps})
    with tempfile.TemporaryDirectory() as tmp:
        env = lockstep_environment(ros_environment(domain, Path(tmp)))
        procs = []
        try:
            for spec in specs:
                procs.append(
                    subprocess.Popen(
                        [sys.executable, "-c", _NODE, json.dumps(spec)], env=env,
                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                    )
                )  # fmt: skip
            for p in procs:
                if p.stdout.readline().strip() != "ready":
                    raise SystemExit("a process of the ring failed to start")
            time.sleep(0.5)  # the last matches settle on every side
            procs[0].stdin.write("go\n")
            procs[0].stdin.flush()
            line = procs[0].stdout.readline().split()
            return float(line[1]), burst * len(topics)
        finally:
            for p in procs:
                p.kill()
                p.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--layout", choices=sorted(LAYOUTS), default="motor")
    ap.add_argument("--burst", type=int, help="messages per lap (motor 47, structure 25)")
    ap.add_argument("--laps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-sink", action="store_true", help="leave out the recorder's stand-in")
    ap.add_argument("--domain", type=int, default=61)
    a = ap.parse_args()
    burst = a.burst or BURSTS[a.layout]
    runs = [one_run(a.layout, burst, a.laps, not a.no_sink, a.domain) for _ in range(a.repeats)]
    walls = [w for w, _ in runs]
    per_lap = runs[0][1]
    wall = statistics.median(walls)
    laps_s = a.laps / wall
    rtfs = ", ".join(f"{a.laps / w * burst * 1e-3:.2f}" for w in walls)
    print(
        f"{a.layout}, burst {burst}, {a.laps} laps, sink {'off' if a.no_sink else 'on'}: "
        f"{laps_s:.1f} laps/s, {per_lap * laps_s:.0f} messages sent/s; the loop's floor at "
        f"1 kHz: {burst * 1e-3 * laps_s:.2f}× real time (median of {a.repeats}: {rtfs})"
    )


if __name__ == "__main__":
    main()
