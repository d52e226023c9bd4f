"""The loop as it ran: statistics from stamps, and the margin recomputed for them."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from dc_motor_sim.presets import get_motor
from ncs_testbed.experiments.as_run import (
    LoopArrays,
    as_run_from_arrays,
    configured_delays_from_metadata,
    hold_jitter_shift,
    latency_jitter_shift,
    loop_as_run,
    predict_as_run,
)
from ncs_testbed.margins.characteristic import loop_equation
from ncs_testbed.margins.direct_method import delay_margin
from ncs_testbed.margins.quasipoly import QuasiPolynomial
from ncs_testbed.margins.sampled import sampled_delay_margin
from ncs_testbed.recording.arrays import load

H_NS = 1_000_000  # 1 kHz, the testbed's default rate
T0_NS = 7_000_000_000
MOTOR = get_motor("ayasun")
# The ns → s conversion of a value and the subtraction of a configured delay each round once
# (relative 1.1e-16); statistics over a few thousand such values stay far inside 1e-12.
REL = 1e-12


def arrays(stamps, tau_b_ns=0, tau_f_ns=0, extra_b=0, extra_f=0, **overrides):
    """Columns of a loop whose measurement and command carry the given extra delays (ns)."""
    stamps = np.asarray(stamps, dtype=np.int64)
    meas_log = stamps + tau_b_ns + np.asarray(extra_b, dtype=np.int64)
    cmd_log = meas_log + tau_f_ns + np.asarray(extra_f, dtype=np.int64)
    columns = {
        "state_stamp_ns": stamps,
        "command_stamp_ns": stamps,
        "command_log_ns": cmd_log,
        "measurement_stamp_ns": stamps,
        "measurement_log_ns": meas_log,
    }
    columns.update(overrides)
    return LoopArrays(**columns)


def periodic(n):
    return T0_NS + H_NS * np.arange(n, dtype=np.int64)


# -- sampling ---------------------------------------------------------------------------------


def test_alternating_jitter_statistics_are_exact():
    # t_k = k·h + a·(k mod 2): intervals alternate h + a, h − a; 2000 of them, so mean h.
    a = 50_000
    k = np.arange(2001)
    stamps = T0_NS + H_NS * k + a * (k % 2)
    s = as_run_from_arrays(
        arrays(stamps), nominal_rate_hz=1000.0, configured_delays=(0.0, 0.0)
    ).sampling
    assert s.mean_s == 0.001
    assert s.std_s == pytest.approx(a / 1e9, rel=REL)
    assert s.p99_s == pytest.approx((H_NS + a) / 1e9, rel=REL)
    assert s.max_s == pytest.approx((H_NS + a) / 1e9, rel=REL)
    assert (s.missed_gaps, s.missed_ticks, s.n_intervals) == (0, 0, 2000)
    assert s.variance_on_time_s2 == pytest.approx((a / 1e9) ** 2, rel=REL)
    assert s.variance_missed_s2 == 0.0


def test_missed_ticks_are_counted_with_the_ticks_missed():
    stamps = periodic(100)
    # One tick missed at 10, two at 20–21, three at 30–32: 3 gaps, 6 ticks.
    drop = [10, 20, 21, 30, 31, 32]
    kept = np.delete(stamps, drop)
    # 1.5·h exactly is not a miss; 1 ns more is one missed tick (round(1.5) − 1).
    kept[60:] += H_NS // 2
    kept[80:] += H_NS // 2 + 1
    s = as_run_from_arrays(
        arrays(kept), nominal_rate_hz=1000.0, configured_delays=(0.0, 0.0)
    ).sampling
    assert (s.missed_gaps, s.missed_ticks) == (4, 7)
    n = kept.size - 1
    mean = (kept[-1] - kept[0]) / n / 1e9
    assert s.mean_s == mean
    gaps = np.array([2, 3, 4]) * 1e-3
    gaps = np.append(gaps, (1.5e-3 + 1e-9))
    assert s.variance_missed_s2 == pytest.approx(np.sum((gaps - mean) ** 2) / n, rel=1e-9)
    assert s.variance_on_time_s2 + s.variance_missed_s2 == pytest.approx(s.std_s**2, rel=1e-12)
    assert s.max_s == pytest.approx(4e-3, rel=REL)


def test_a_sample_the_recorder_missed_is_still_a_sample():
    stamps = periodic(50)
    cols = arrays(stamps, state_stamp_ns=np.delete(stamps, 7))
    s = as_run_from_arrays(cols, nominal_rate_hz=1000.0, configured_delays=(0.0, 0.0)).sampling
    assert (s.n_samples, s.missing_from_state, s.missed_gaps) == (50, 1, 0)
    assert s.std_s == 0.0


# -- delays -----------------------------------------------------------------------------------


def test_path_delays_are_relative_to_their_configured_delay_and_add_up():
    n = 1000
    stamps = periodic(n)
    k = np.arange(n)
    extra_b = 300_000 + 100_000 * (k % 2)  # 0.3 / 0.4 ms: mean 0.35, std 0.05, median 0.35
    extra_f = 200_000 + 400_000 * (k % 4 == 0)  # 0.2 ms, 0.6 ms every 4th: mean 0.3, std √0.03
    cols = arrays(stamps, 5_000_000, 15_000_000, extra_b, extra_f)
    # Commands in a shuffled file order: matched by stamp, not by position.
    order = np.random.default_rng(1).permutation(n)
    cols = LoopArrays(
        state_stamp_ns=cols.state_stamp_ns,
        command_stamp_ns=cols.command_stamp_ns[order],
        command_log_ns=cols.command_log_ns[order],
        measurement_stamp_ns=cols.measurement_stamp_ns,
        measurement_log_ns=cols.measurement_log_ns,
        controller_stamp_ns=stamps,
        controller_log_ns=cols.measurement_log_ns + 120_000,
    )
    run = as_run_from_arrays(cols, nominal_rate_hz=1000.0, configured_delays=(0.005, 0.015))
    b, f, total = run.sensor_to_controller, run.controller_to_actuator, run.total
    assert (b.configured_s, f.configured_s, total.configured_s) == (0.005, 0.015, 0.02)
    assert b.n == f.n == total.n == n
    assert b.mean_s == pytest.approx(0.35e-3, rel=1e-9)
    assert b.std_s == pytest.approx(0.05e-3, rel=1e-9)
    assert b.median_s == pytest.approx(0.35e-3, rel=1e-9)
    assert b.p99_s == pytest.approx(0.4e-3, rel=1e-9)
    assert f.mean_s == pytest.approx(0.3e-3, rel=1e-9)
    assert f.std_s == pytest.approx(math.sqrt(0.03) * 1e-3, rel=1e-9)
    assert f.max_s == pytest.approx(0.6e-3, rel=1e-9)
    # The paths are taken over the same samples, so their means add up to the total's.
    assert run.latency_extra_mean_s == pytest.approx(total.mean_s, rel=1e-9)
    assert total.mean_s == pytest.approx(0.65e-3, rel=1e-9)
    assert run.controller_segment.mean_s == pytest.approx(0.12e-3, rel=1e-9)
    assert run.controller_segment.std_s == pytest.approx(0.0, abs=1e-15)


def test_controller_and_actuation_periods_and_unmatched_commands():
    n = 400
    stamps = periodic(n)
    jitter = 100_000 * (np.arange(n) % 2)  # arrival alternately on time and 0.1 ms late
    cols = arrays(stamps, 0, 0, 0, jitter)
    every_other = slice(0, n, 2)
    cols = LoopArrays(
        state_stamp_ns=stamps,
        command_stamp_ns=cols.command_stamp_ns[every_other],
        command_log_ns=cols.command_log_ns[every_other],
        measurement_stamp_ns=stamps,
        measurement_log_ns=cols.measurement_log_ns,
    )
    run = as_run_from_arrays(cols, nominal_rate_hz=1000.0, configured_delays=(0.0, 0.0))
    # Every other sample gave a command: the law's h is 2 ms, and the holds are 2 ms too
    # (the commands kept are the on-time ones).
    assert run.controller_period.mean_s == pytest.approx(2e-3, rel=REL)
    assert run.controller_period.std_s == 0.0
    assert run.actuation_period.mean_s == pytest.approx(2e-3, rel=REL)
    assert run.total.n == run.sensor_to_controller.n == n // 2
    assert run.sampling.n_samples == n


def test_the_window_keeps_only_its_stamps():
    stamps = periodic(1000)
    extra = np.where(np.arange(1000) < 500, 5_000_000, 100_000)  # a slow start, then 0.1 ms
    cols = arrays(stamps, 0, 0, extra, 0)
    run = as_run_from_arrays(
        cols,
        nominal_rate_hz=1000.0,
        configured_delays=(0.0, 0.0),
        start_ns=int(stamps[500]),
        end_ns=int(stamps[899]),
    )
    assert run.sampling.n_samples == run.total.n == 400
    assert run.sensor_to_controller.max_s == pytest.approx(1e-4, rel=REL)


# -- prediction -------------------------------------------------------------------------------


def test_prediction_at_nominal_period_and_zero_latency_is_the_sampled_margin():
    run = as_run_from_arrays(
        arrays(periodic(500)), nominal_rate_hz=1000.0, configured_delays=(0.0, 0.0)
    )
    p = predict_as_run(MOTOR, 0.3, 1.0, "backward", run)
    exact = sampled_delay_margin(MOTOR, 0.3, 1.0, h=0.001, integrator="backward")
    assert p.tau_star_h_effective_s == exact.tau_star_sampled
    assert p.tau_star_h_nominal_s == exact.tau_star_sampled
    assert p.predicted_onset_s == exact.tau_star_sampled
    assert p.tau_star_s == delay_margin(loop_equation(MOTOR, 0.3, 1.0)).tau_star
    assert [e.shift_s for e in p.left_out] == [0.0, 0.0, 0.0]


def test_constant_latency_is_subtracted_from_the_margin():
    stamps = periodic(500)
    run = as_run_from_arrays(
        arrays(stamps, 2_000_000, 3_000_000, 300_000, 500_000),
        nominal_rate_hz=1000.0,
        configured_delays=(0.002, 0.003),
    )
    p = predict_as_run(MOTOR, 0.3, 1.0, "tustin", run)
    exact = sampled_delay_margin(MOTOR, 0.3, 1.0, h=0.001, integrator="tustin").tau_star_sampled
    assert p.latency_extra_mean_s == pytest.approx(0.8e-3, rel=1e-9)
    assert p.predicted_onset_s == pytest.approx(exact - 0.8e-3, rel=REL)
    shifts = {e.name: e.shift_s for e in p.included}
    assert shifts["sensor → controller mean extra latency"] == pytest.approx(-0.3e-3, rel=1e-9)
    assert shifts["controller → actuator mean extra latency"] == pytest.approx(-0.5e-3, rel=1e-9)
    assert p.left_out[0].shift_s == 0.0  # no spread in the latency: no jitter effect


def test_a_longer_mean_period_is_recomputed():
    # Every 500th tick missed: the mean interval is 1.002 ms.
    stamps = np.delete(periodic(5001), np.arange(250, 5001, 500))
    run = as_run_from_arrays(arrays(stamps), nominal_rate_hz=1000.0, configured_delays=(0, 0))
    p = predict_as_run(MOTOR, 0.3, 1.0, "backward", run)
    h = run.sampling.mean_s
    assert h == pytest.approx(5000 / 4990 * 1e-3, rel=REL)
    assert p.tau_star_h_effective_s == sampled_delay_margin(MOTOR, 0.3, 1.0, h=h).tau_star_sampled
    assert p.included[0].shift_s == p.tau_star_h_effective_s - p.tau_star_h_nominal_s
    assert p.included[0].shift_s < 0.0  # a longer hold: less margin
    # Missed ticks: −(gaps/N)·mean (g − h̄)²/(2h̄), with 10 gaps of 2 ms in 4990 intervals.
    missed = p.left_out[2].shift_s
    n = stamps.size - 1
    on_time = (n - 10) * (1e-3 - h) ** 2
    assert missed == pytest.approx(-10 * (2e-3 - h) ** 2 / n / (2 * h), rel=1e-9)
    assert p.left_out[1].shift_s == pytest.approx(-on_time / n / (2 * h), rel=1e-9)


def test_sampling_jitter_estimate_scales_as_its_variance():
    def shift(a):
        k = np.arange(2001)
        run = as_run_from_arrays(
            arrays(T0_NS + H_NS * k + a * (k % 2)), nominal_rate_hz=1000.0, configured_delays=(0, 0)
        )
        return predict_as_run(MOTOR, 0.3, 1.0, "backward", run).left_out[1].shift_s

    assert shift(0) == 0.0
    # Intervals h ± a: v = a², so −a²/(2h).
    assert shift(40_000) == pytest.approx(-((40e-6) ** 2) / 2e-3, rel=1e-9)
    assert shift(80_000) == pytest.approx(4 * shift(40_000), rel=1e-9)
    assert hold_jitter_shift(0.0, 1e-3) == 0.0


def test_latency_jitter_estimate_of_an_integrator_loop_is_analytic():
    # L = K/s: ω_c = K, τ* = π/(2K), n = 1, φ' = 0, so Δτ = τ*·K²·s²/2.
    k = 20.0
    equation = QuasiPolynomial.from_ascending([0.0, 1.0], [k])
    s = 1e-3
    shift, _ = latency_jitter_shift(equation, s)
    assert shift == pytest.approx(math.pi / (2 * k) * k**2 * s**2 / 2, rel=1e-9)


def test_latency_jitter_estimate_agrees_with_the_averaged_loop_and_scales_as_s2():
    equation = loop_equation(MOTOR, 0.3, 1.0)
    margin = delay_margin(equation)
    w0, t0 = margin.omega_c, margin.tau_star

    def loop(w):
        return equation.q_at(1j * w) / equation.p_at(1j * w)

    s = 1e-3
    # The averaged loop's margin solved directly: |L(jω)|·e^{−ω²s²/2} = 1, then the phase.
    w1 = brentq(lambda w: math.log(abs(loop(w))) - w * w * s * s / 2, 0.5 * w0, w0)
    exact = (w0 * t0 + np.angle(loop(w1) / loop(w0))) / w1 - t0
    shift, _ = latency_jitter_shift(equation, s)
    # First order in x = ω_c²s²/(2n) ≈ 1.3e-4: the remainder is relative O(x).
    assert shift == pytest.approx(exact, rel=1e-3)
    assert latency_jitter_shift(equation, 2 * s)[0] == pytest.approx(4 * shift, rel=1e-12)
    assert latency_jitter_shift(equation, 0.0)[0] == 0.0


def test_to_dict_is_json_ready():
    run = as_run_from_arrays(
        arrays(periodic(20), 0, 0, 100_000, 100_000),
        nominal_rate_hz=1000.0,
        configured_delays={"feedback": 0.0, "feedforward": 0.0},
    )
    p = predict_as_run(MOTOR, 0.3, 1.0, "backward", run)
    d = json.loads(json.dumps({"run": run.to_dict(), "prediction": p.to_dict()}))
    assert d["run"]["latency_extra_mean_s"] == pytest.approx(2e-4, rel=1e-9)
    assert d["run"]["sampling"]["n_intervals"] == 19
    assert d["prediction"]["left_out"][1]["name"] == "sampling jitter"


# -- from an MCAP file ------------------------------------------------------------------------


def test_loop_as_run_reads_a_recording(tmp_path):
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from ncs_testbed.recording.writer import BagWriter

    def joint_state(stamp_ns):
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        m.velocity = [1.0]
        m.effort = [0.5]
        return m

    n = 200
    k = np.arange(n)
    stamps = np.delete(T0_NS + H_NS * k + 30_000 * (k % 3), [10, 120, 121])
    cols = arrays(stamps, 1_000_000, 2_000_000, 200_000 + 50_000 * (stamps % 7 == 0), 250_000)
    step_ns = int(stamps[20]) - 10
    path = tmp_path / "run.mcap"
    meta = {
        "sampling": json.dumps({"rate_hz": 1000.0}),
        "relays": json.dumps(
            {
                "feedback": {"delay": {"kind": "constant", "delay": 0.001}},
                "feedforward": {"delay": {"kind": "uniform", "low": 0.0015, "high": 0.0025}},
            }
        ),
    }
    rows = []
    for stamp, m_log, c_log in zip(
        cols.state_stamp_ns, cols.measurement_log_ns, cols.command_log_ns, strict=True
    ):
        data = serialize_message(joint_state(stamp))
        rows += [(stamp + 40_000, "/motor/state", data), (m_log, "/controller/measurement", data)]
        rows.append((c_log, "/motor/command", data))
    rows.append((step_ns, "/controller/setpoint", serialize_message(Float64(data=10.0))))
    rows.sort(key=lambda r: r[0])
    with BagWriter(path) as bag:
        bag.add_metadata("ncs_testbed.run", meta)
        channels = {
            topic: bag.add_channel(topic, "sensor_msgs/msg/JointState")
            for topic in ("/motor/state", "/controller/measurement", "/motor/command")
        }
        channels["/controller/setpoint"] = bag.add_channel(
            "/controller/setpoint", "std_msgs/msg/Float64"
        )
        for log_ns, topic, data in rows:
            bag.write(channels[topic], data, int(log_ns))

    from_file = loop_as_run(path)
    rec = load(path)
    delays = configured_delays_from_metadata(rec)
    assert delays == pytest.approx((0.001, 0.002), rel=1e-15)  # the uniform model's mean
    from_arrays = as_run_from_arrays(
        cols, nominal_rate_hz=1000.0, configured_delays=delays, start_ns=step_ns
    )
    assert from_file.window_start_ns == step_ns
    assert from_file.to_dict() == from_arrays.to_dict()
    assert loop_as_run(rec).to_dict() == from_arrays.to_dict()
    assert from_file.sampling.missed_gaps == 1  # 10 is before the step; 120–121 after it
    assert from_file.sampling.missed_ticks == 2
    assert from_file.controller_to_actuator.mean_s == pytest.approx(0.25e-3, rel=1e-9)
