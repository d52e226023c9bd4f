"""A wall run's timing replayed through the loop's model (ncs_testbed.experiments.timing_replay).

Tolerances. The replays are noise-free records of the exact model, which the pencil fits to
about 1e-6 1/s (test_modefit); a delay rounded to the ns moves σ by β·0.5 ns ≈ 2e-7 1/s.
"""

from __future__ import annotations

import numpy as np
import pytest

from dc_motor_sim.presets import get_motor
from ncs_testbed.experiments.modefit import fit_dominant_mode
from ncs_testbed.experiments.timing_replay import replay_timing, simulate_loop
from ncs_testbed.margins.sampled import sampled_delay_margin

KP, KI = 0.6, 0.8  # the second gain pair of the wall-mode benchmarks
MOTOR = get_motor("ayasun")
MARGIN = sampled_delay_margin(MOTOR, KP, KI, h=1e-3, integrator="backward")
BAND = (0.6 * MARGIN.omega, 1.5 * MARGIN.omega)
H_NS = 1_000_000
T0_NS = 1_700_000_000_000_000_000  # a wall clock's epoch ns, as recorded
N = 3500  # 3.5 s of samples


def _sigma(sample_ns: np.ndarray, apply_ns: np.ndarray) -> float:
    y = simulate_loop(MOTOR, KP, KI, "backward", 10.0, sample_ns, apply_ns)
    t = (sample_ns - sample_ns[0]) * 1e-9
    grid = np.arange(0.0, t[-1] + 0.5e-3, 1e-3)
    fit = fit_dominant_mode(grid, np.interp(grid, t, y), t_start=1.0, omega_band=BAND)
    assert fit.accepted, fit.reason
    return fit.sigma


def test_ideal_timing_at_the_sampled_margin_is_on_the_margin():
    # The model on ideal timing is the loop τ*_h describes: σ = 0 at τ*_h, and the sign of
    # the distance from it on either side (0.2 ms is about 0.07 1/s here).
    samples = np.arange(N, dtype=np.int64) * H_NS
    tau_ns = round(MARGIN.tau_star_sampled * 1e9)
    assert abs(_sigma(samples, samples + tau_ns)) <= 2e-6
    assert _sigma(samples, samples + tau_ns - 200_000) < -0.03
    assert _sigma(samples, samples + tau_ns + 200_000) > 0.03


def test_a_law_that_ran_before_the_step_integrates_the_interval_since():
    # A node's law has run at rest (zero error) before the step. Its first update of the step
    # then integrates the interval since the sample before: backward adds Ki·h·e_0 to the first
    # command (0.008 V here, which raises the second sample's speed), forward integrates
    # e_{-1} = 0 and is unchanged.
    samples = np.arange(50, dtype=np.int64) * H_NS + H_NS
    apply = samples + 500_000
    for integrator, moved in (("backward", True), ("forward", False)):
        fresh = simulate_loop(MOTOR, KP, KI, integrator, 10.0, samples, apply)
        warm = simulate_loop(MOTOR, KP, KI, integrator, 10.0, samples, apply, previous_ns=0)
        assert warm[0] == fresh[0] == 0.0
        if moved:
            assert warm[1] > fresh[1]
        else:
            np.testing.assert_array_equal(warm, fresh)


def _recording(path, sample_ns, arrival_ns):
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from ncs_testbed.recording.writer import BagWriter

    def message(stamp_ns: int) -> bytes:
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        m.velocity = [0.0]
        m.effort = [0.0]
        return serialize_message(m)

    rows = [(int(s) + 40_000, "/motor/state", message(s)) for s in sample_ns]
    pairs = zip(sample_ns, arrival_ns, strict=True)
    rows += [(int(a), "/motor/command", message(s)) for s, a in pairs if a >= 0]
    rows.sort(key=lambda r: r[0])
    with BagWriter(path) as bag:
        channels = {
            topic: bag.add_channel(topic, "sensor_msgs/msg/JointState")
            for topic in ("/motor/state", "/motor/command")
        }
        for log_ns, topic, data in rows:
            bag.write(channels[topic], data, log_ns)
    return path


def _replay(path, start_ns, loop_delay_s):
    return replay_timing(
        path, start_ns, loop_delay_s, motor=MOTOR, kp=KP, ki=KI, integrator="backward",
        setpoint=10.0, rate_hz=1000.0, fit_start=1.0, omega_band=BAND,
    )  # fmt: skip


def test_constant_timing_has_no_effect(tmp_path):
    # Samples every h and every command a constant delay later: the recorded timing is the
    # ideal one, so both replays are the same loop. Samples before the step are not replayed,
    # and the last commands, never recorded, are counted as missing (the last 25: in the
    # ideal replay they would arrive at or after the last sample, so act on none).
    samples = T0_NS + np.arange(N + 50, dtype=np.int64) * H_NS
    delay_ns = 24_000_000
    arrivals = samples + delay_ns
    arrivals[-25:] = -1
    path = _recording(tmp_path / "run.mcap", samples, arrivals)
    rep = _replay(path, int(samples[50]), delay_ns * 1e-9)
    assert rep is not None
    assert rep.commands_missing == 25
    assert rep.h_mean_s == pytest.approx(1e-3, rel=1e-12)
    assert rep.sigma_recorded == pytest.approx(rep.sigma_ideal, abs=1e-9)
    assert abs(rep.effect) <= 1e-9
    assert rep.sigma_ideal == pytest.approx(_sigma(samples[50:], arrivals[50:]), abs=1e-12)


def test_recorded_timing_is_replayed_as_recorded(tmp_path):
    # Jittered samples and command ages, with tails: the recorded replay is the model on
    # exactly those instants (the first arrival of a command counts), the ideal one is the
    # model at their mean interval and the given loop delay.
    rng = np.random.default_rng(3)
    k = np.arange(N, dtype=np.int64)
    samples = T0_NS + k * H_NS + rng.integers(0, 60_000, N)
    ages = 24_000_000 + rng.exponential(600_000, N).astype(np.int64)
    arrivals = samples + ages
    path = _recording(tmp_path / "run.mcap", samples, arrivals)
    loop_delay = float(ages.mean()) * 1e-9
    rep = _replay(path, int(samples[0]), loop_delay)
    assert rep.commands_missing == 0
    assert rep.sigma_recorded == pytest.approx(_sigma(samples, arrivals), abs=1e-12)
    n = samples.size
    h_mean = (int(samples[-1]) - int(samples[0])) / (n - 1)
    ideal = samples[0] + np.round(k * h_mean).astype(np.int64)
    assert rep.sigma_ideal == pytest.approx(
        _sigma(ideal, ideal + round(loop_delay * 1e9)), abs=1e-12
    )
    # The timing moves σ far beyond the fits' 1e-6: its effect is what the replay is for.
    assert abs(rep.effect) > 1e-3


def test_a_recording_without_commands_has_no_replay(tmp_path):
    samples = T0_NS + np.arange(100, dtype=np.int64) * H_NS
    path = _recording(tmp_path / "run.mcap", samples, np.full(100, -1))
    assert _replay(path, int(samples[0]), 0.024) is None
