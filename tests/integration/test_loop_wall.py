"""The four-node loop in wall mode: real processes, real DDS on loopback, an isolated domain."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from dc_motor_sim.model import AYASUN_2013
from ncs_nodekit.status_names import CONTROLLER, FEEDFORWARD, MOTOR
from ncs_testbed.experiments.as_run import first_by_stamp
from ncs_testbed.experiments.timing_replay import simulate_loop
from ncs_testbed.spec import LoopSpec, RelaySpec
from pi_controller.law import PILaw

from .helpers import REALTIME, set_parameters, wait_for_loop

pytestmark = pytest.mark.integration

MS = 1_000_000  # ns
# The step-response test samples at 250 Hz: six node processes at 1 kHz saturate a slow 2-core
# host (its motor timer then fires at a few hundred Hz, which is a property of the host, not of
# the loop), and the comparison with the exact model holds at any rate.
STEP_RATE_HZ = 250.0


def test_step_response_matches_model(loop_factory):
    # Zero configured delay: the loop's only delay is the middleware's. Checked in two parts
    # against the exact cores, each on the timing this run had, so that the scheduling gaps of
    # a loaded host (a command held for tens of ms, a timer skipping samples) are not mistaken
    # for an error of the nodes:
    # - the controller: every command is the PI law of the speed sample it is stamped with,
    #   stepped with the interval between stamps, exactly;
    # - the loop: the recorded speed against the motor model integrated exactly between
    #   events, under the PI law, with a sample at each recorded sample instant and each
    #   command applied when the monitor received it from the motor's command topic.
    spec = LoopSpec(setpoint=10.0, rate_hz=STEP_RATE_HZ, realtime_priority=REALTIME)
    loop = loop_factory(spec)
    mon = loop.monitor
    wait_for_loop(mon, loop.group)
    mon.step_setpoint(10.0)
    mon.spin_for(3.0)
    # The step starts at the sample from which the first non-zero command was computed; the
    # motor was at rest, under zero voltage, until that command arrived, and the controller
    # had run with zero error at the sample before.
    cmd, speed = mon.traces["command"], mon.traces["speed"]
    order = np.argsort(cmd.received_ns, kind="stable")
    stamps = np.asarray(cmd.stamps_ns)[order]
    cmd_stamps, arrivals = first_by_stamp(stamps, np.asarray(cmd.received_ns)[order])
    _, commands = first_by_stamp(stamps, np.asarray(cmd.values)[order])
    at = int(np.flatnonzero(commands != 0.0)[0])
    first, before = int(cmd_stamps[at]), int(cmd_stamps[at - 1])
    measured = dict(zip(speed.stamps_ns, speed.values, strict=True))
    step = (cmd_stamps >= first) & (cmd_stamps <= first + 2_500 * MS)
    samples = cmd_stamps[step]
    # 2.5 s at 250 Hz is 626 samples; the timer may skip a few under load.
    assert samples.size > 500, "too few samples were recorded"
    assert all(s in measured for s in samples.tolist()), "the monitor missed a speed sample"

    law = PILaw(spec.kp, spec.ki, integrator=spec.integrator)
    law.update(0.0, 0.0)
    last = before
    for s, u in zip(samples.tolist(), commands[step].tolist(), strict=True):
        assert u == law.update(10.0 - measured[s], (s - last) * 1e-9), s
        last = s

    def model(shift_ns: int) -> np.ndarray:
        apply = np.maximum(arrivals[step] + shift_ns, samples)
        return simulate_loop(
            AYASUN_2013, spec.kp, spec.ki, spec.integrator, 10.0, samples, apply,
            v_max=spec.v_max_applied(), previous_ns=before,
        )  # fmt: skip

    y = np.array([measured[s] for s in samples.tolist()])
    predicted = model(0)
    # Tolerance, per sample: the monitor receives a command a little after the motor applies
    # it (medians 0.10-0.24 ms later, measured below), and 1-2 ms late when its own callback
    # lags on a loaded host (seen on the state topic). The speed's sensitivity to that is the
    # model moved by 2 ms either way (never before the sample): up to about 0.25 rad/s in the
    # rise, where the 3 V step acts, and below 1e-3 rad/s after it. On top, 0.1 rad/s (1 % of
    # the set-point) for arrivals that lag unequally; the most measured in 30 runs, some beside
    # a CPU-bound job, was 0.071. Replayed on a recorded run, a motor with 5 % more inertia
    # exceeds the allowance by up to 0.18 rad/s, and Kp 3 % high (caught exactly above) by 0.07;
    # one that held commands to its next sample stays within it, and the age check below
    # catches that.
    spread = np.maximum(np.abs(model(2 * MS) - predicted), np.abs(model(-2 * MS) - predicted))
    excess = np.abs(y - predicted) - spread
    worst = int(np.argmax(excess))
    assert excess[worst] <= 0.1, (excess[worst], worst, spread[worst])
    assert abs(y[-50:].mean() - 10.0) < 0.05  # integral action: no steady-state error
    # The monitor's arrivals stand for the motor's: the motor's own median command age (taken
    # when it applies a command) must agree with the monitor's. A motor that held commands to
    # its next sample would be 2 ms (half a period) older; measured, the monitor's is 0.10-0.24
    # ms the later of the two.
    motor_age = mon.fresh_diagnostics(MOTOR, time.time_ns(), 5.0)["command_age_median_s"]
    monitor_age = float(np.median(arrivals[step] - samples)) * 1e-9
    assert abs(motor_age - monitor_age) < 0.0005, (motor_age, monitor_age)


def test_feedforward_delay_is_added_exactly_at_runtime(loop_factory):
    # τ_F = 0, then 20 ms set at runtime through the standard SetParameters service. The motor
    # measures the command age; the relay must add 20 ms to it, ± 0.5 ms. The
    # absolute age also carries the middleware's latency of four DDS hops, which is measured
    # here at τ_F = 0 and reported rather than hidden. The monitor records no 1 kHz topic, so
    # that it adds no load to what it measures.
    spec = LoopSpec(setpoint=10.0, initial_setpoint=10.0, realtime_priority=REALTIME)
    loop = loop_factory(spec, record=False)
    mon = loop.monitor
    assert mon.spin_until(
        lambda: (mon.diagnostics.get(MOTOR, {}).get("commands") or 0) > 0, 30.0
    ), "no command reached the motor"
    # The motor's age statistics cover the last 4096 commands (4.1 s at 1 kHz).
    mon.spin_for(4.5)
    base = mon.fresh_diagnostics(MOTOR, time.time_ns(), 5.0)["command_age_median_s"]
    result = set_parameters(mon, "/feedforward", {"delay": 0.02})
    assert result[0].successful, result[0].reason
    mon.spin_for(4.5)
    after = mon.fresh_diagnostics(MOTOR, time.time_ns(), 5.0)["command_age_median_s"]
    assert after - base == pytest.approx(0.020, abs=0.0005), (base, after)
    # Latency floor measured on a 2-core host: four hops at 0.13-0.23 ms each (docs/nodes.md,
    # "Timing in wall mode"); 3 ms bounds it with margin and fails if the relay double-counts.
    assert 0.0 < base < 0.003
    relay = mon.fresh_diagnostics(FEEDFORWARD, time.time_ns(), 5.0)
    assert relay["delay_p50_s"] == pytest.approx(0.020, abs=1e-9)  # exact in the channel


def test_runtime_gain_change_within_one_sample(loop_factory):
    # P control (Ki = 0), so every command is exactly u = Kp·(r − y) of the measurement whose
    # stamp it carries: each command says which Kp computed it.
    loop = loop_factory(LoopSpec(ki=0.0, setpoint=10.0, initial_setpoint=10.0))
    mon = loop.monitor
    wait_for_loop(mon, loop.group)
    mon.spin_for(0.5)
    requested = time.time_ns()
    result = set_parameters(mon, "/pi_controller", {"kp": 0.6})
    answered = time.time_ns()
    assert result[0].successful, result[0].reason
    mon.spin_for(0.5)
    # The controller's inputs: the feedback relay adds no delay, so the motor's samples are the
    # measurements (same stamps, same values).
    speed = dict(zip(mon.traces["speed"].stamps_ns, mon.traces["speed"].values, strict=True))
    cmd = mon.traces["command"]
    old_after = 0
    for stamp, u, received in zip(cmd.stamps_ns, cmd.values, cmd.received_ns, strict=True):
        if stamp not in speed:
            continue
        e = 10.0 - speed[stamp]
        kp = u / e
        if stamp < requested - 5 * MS:
            assert kp == pytest.approx(0.3, rel=1e-9)
        if received > answered and kp == pytest.approx(0.3, rel=1e-9):
            old_after += 1
        if stamp > answered:
            assert kp == pytest.approx(0.6, rel=1e-9)
    # "Within one sample": at most one command computed with the old gain arrives after the
    # service has answered (the one already in flight).
    assert old_after <= 1
    # An out-of-range value is refused with a reason, and the node keeps running with 0.6.
    refused = set_parameters(mon, "/pi_controller", {"kp": -1.0})
    assert not refused[0].successful
    assert "range" in refused[0].reason
    before = len(cmd)
    diag = mon.fresh_diagnostics(CONTROLLER, time.time_ns(), 5.0)
    assert diag["kp"] == 0.6
    # The status can come before the next command does: wait for one (it keeps running).
    assert mon.spin_until(lambda: len(cmd) > before, 5.0)
    assert loop.group.failed() is None


def test_watchdog_zeroes_voltage_when_controller_is_killed(loop_factory):
    loop = loop_factory(LoopSpec(setpoint=10.0, initial_setpoint=10.0, command_timeout=0.2))
    mon = loop.monitor
    wait_for_loop(mon, loop.group)
    mon.spin_for(1.0)
    # The watchdog also fired while the controller was starting up (it runs from the motor's
    # start, so a controller that never appears is caught too): count from here.
    before = mon.fresh_diagnostics(MOTOR, time.time_ns(), 5.0)["watchdog_expiries"]
    loop.group.kill("pi_controller")  # SIGKILL: no goodbye
    killed = time.time_ns()
    ok = mon.spin_until(lambda: mon.diagnostics.get(MOTOR, {}).get("watchdog_expired") is True, 5.0)
    assert ok, "the motor's watchdog did not report"
    d = mon.diagnostics[MOTOR]
    assert d["voltage"] == 0.0
    assert d["watchdog_expiries"] == before + 1
    silence = (d["watchdog_at_ns"] - d["last_command_ns"]) * 1e-9
    # Expiry is detected at the first 1 kHz sample after 0.2 s of silence; 5 ms allows for the
    # timer gaps of a loaded 2-core machine (rare gaps over 1.5 ms measured).
    assert 0.2 < silence <= 0.2 + 0.005
    assert (d["watchdog_at_ns"] - killed) * 1e-9 < 0.2 + 0.05
    # The motor itself keeps running, and the speed decays with the voltage off.
    mon.spin_for(0.5)
    assert loop.group.children[0].returncode() is None
    speed = mon.traces["speed"].values
    assert speed[-1] < 0.9 * 10.0


def test_nan_and_empty_measurements_are_dropped(loop_factory):
    # The controller fed directly: three good measurements, a NaN one and an empty one.
    from sensor_msgs.msg import JointState

    loop = loop_factory(LoopSpec(setpoint=10.0, initial_setpoint=10.0))
    mon = loop.monitor
    wait_for_loop(mon, loop.group)
    # Stop the feedback relay's traffic so that only our messages reach the controller.
    assert set_parameters(mon, "/feedback", {"input_topic": "unused"})[0].successful
    mon.spin_for(0.3)  # let measurements already in flight arrive
    base = mon.fresh_diagnostics(CONTROLLER, time.time_ns(), 5.0)
    pub = mon.node.create_publisher(JointState, "/controller/measurement", 10)
    commands: list[float] = []
    sub = mon.node.create_subscription(
        JointState,
        "/controller/command",
        lambda m: commands.append(m.effort[0] if m.effort else math.nan),
        100,
    )
    # Both ends matched, or the first command may go out before the subscription is known.
    mon.spin_until(lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0, 5.0)
    now = time.time_ns()
    for i, velocity in enumerate([[1.0], [math.nan], [], [2.0], [3.0]]):
        msg = JointState(name=["motor"], velocity=velocity)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now + (i + 1) * MS, 10**9)
        pub.publish(msg)
    mon.spin_for(1.5)
    d = mon.fresh_diagnostics(CONTROLLER, time.time_ns(), 5.0)
    assert d["invalid_measurements"] - base["invalid_measurements"] == 2
    assert d["commands"] - base["commands"] == 3
    assert len(commands) == 3
    assert all(math.isfinite(u) for u in commands)


def _deliveries(tmp_path, relay: RelaySpec, n: int) -> list[int]:
    """Send ``n`` numbered messages through a real relay process; return the numbers delivered.

    Only the relay runs (its own process, its own domain), fed and drained by a bare node on
    the EventsExecutor, so that nothing but the loss model can lose a message.
    """
    from sensor_msgs.msg import JointState

    from ncs_testbed.ros.environment import claim_domain, ros_environment
    from ncs_testbed.ros.processes import ProcessGroup
    from ncs_testbed.ros.session import ros_session

    with claim_domain() as domain:
        env = ros_environment(domain, tmp_path / "ros_log")
        with ProcessGroup(tmp_path / "logs") as group:
            group.start("relay", "delay_relay", [
                "-r", "__node:=relay", *relay.ros_args(),
                "-p", "input_topic:=numbered", "-p", "output_topic:=delivered",
                "-p", "message_type:=sensor_msgs/msg/JointState",
            ], env)  # fmt: skip
            with ros_session(env, "feeder") as session:
                node, ex = session.node, session.executor
                got: list[int] = []
                sub = node.create_subscription(
                    JointState, "delivered", lambda m: got.append(int(m.position[0])), 1000
                )
                pub = node.create_publisher(JointState, "numbered", 1000)
                deadline = time.monotonic() + 30.0
                while pub.get_subscription_count() == 0 or sub.get_publisher_count() == 0:
                    assert time.monotonic() < deadline, group.children[0].log_tail()
                    ex.spin_once(timeout_sec=0.05)
                # Paced at 1 kHz, the loop's own rate.
                start = time.monotonic()
                for i in range(n):
                    pub.publish(JointState(name=["motor"], position=[float(i)]))
                    while (wait := start + (i + 1) * 1e-3 - time.monotonic()) > 0:
                        ex.spin_once(timeout_sec=wait)
                session.spin_for(2.0)
            assert group.failed() is None
    return got


def test_bernoulli_loss_rate(tmp_path):
    p, n = 0.3, 4000
    got = _deliveries(tmp_path, RelaySpec(loss_model="bernoulli", loss_p=p, seed=7), n)
    assert len(set(got)) == len(got), "a message was delivered twice"
    assert got == sorted(got)  # fifo: never reordered
    lost = 1.0 - len(got) / n
    # Binomial 99.9 % interval: p ± 3.29·sqrt(p(1 − p)/n) = 0.3 ± 0.024.
    half = 3.29 * math.sqrt(p * (1 - p) / n)
    assert abs(lost - p) <= half, (lost, half)


def test_gilbert_elliott_loss_and_bursts(tmp_path):
    p_gb, p_bg, n = 0.05, 0.5, 6000
    got = _deliveries(
        tmp_path,
        RelaySpec(
            loss_model="gilbert_elliott",
            ge_p_good_to_bad=p_gb,
            ge_p_bad_to_good=p_bg,
            ge_loss_good=0.0,
            ge_loss_bad=1.0,
            seed=11,
        ),
        n,
    )
    delivered = np.zeros(n, dtype=bool)
    delivered[got] = True
    lost = ~delivered
    # Stationary loss = P(bad) = p_gb/(p_gb + p_bg) = 0.0909. The loss indicator is a two-state
    # Markov chain with λ = 1 − p_gb − p_bg, so the variance of its mean is
    # π(1 − π)(1 + λ)/((1 − λ)n); 99.9 % → 3.29 standard deviations.
    pi = p_gb / (p_gb + p_bg)
    lam = 1 - p_gb - p_bg
    half = 3.29 * math.sqrt(pi * (1 - pi) * (1 + lam) / ((1 - lam) * n))
    assert abs(lost.mean() - pi) <= half, (lost.mean(), pi, half)
    # Bursts: runs of consecutive losses, geometric with mean 1/p_bg = 2 and standard deviation
    # sqrt(1 − p_bg)/p_bg = 1.41; 99.9 % interval over the observed number of bursts.
    edges = np.diff(np.concatenate([[0], lost.astype(int), [0]]))
    lengths = np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]
    half_b = 3.29 * math.sqrt(1 - p_bg) / p_bg / math.sqrt(len(lengths))
    assert abs(lengths.mean() - 1 / p_bg) <= half_b, (lengths.mean(), half_b)
