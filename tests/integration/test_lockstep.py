"""Lockstep mode, end to end: the real node processes over real DDS, in simulated time.

What is checked, each against something computed independently of the nodes:

- determinism: two runs with jitter, loss, reordering and noise give identical decoded recordings;
- exact delays: every message reaches its receiver at exactly origin + sampled delay, in integer
  ns, as the relay's own channel core replays it offline with the same seeds;
- exact integration: the recorded speed equals an offline replay of the motor core driven by the
  recorded commands at their arrival times;
- the timing contract of :mod:`ncs_testbed.margins.sampled`: at τ 1 % below τ*_h the loop
  decays, 1 % above it grows, and the lockstep speed equals the contract's own event simulation;
- robustness: a node that stops answering (SIGSTOP) makes the time owner abort, naming it; a
  killed node ends the run with an error naming it. Neither hangs.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from dc_motor_sim.presets import get_motor
from dc_motor_sim.simulator import MotorSimulator
from delay_relay.channel import Channel
from ncs_testbed.experiments.modefit import fit_dominant_mode
from ncs_testbed.margins.sampled import sampled_delay_margin
from ncs_testbed.recording.arrays import load
from ncs_testbed.ros.lockstep_run import LockstepRunError, run_lockstep
from ncs_testbed.spec import LoopSpec, RelaySpec
from pi_controller.law import PILaw

from .helpers import fast_dds_shm_mapped

pytestmark = pytest.mark.integration

LOOP = ("/motor/state", "/controller/measurement", "/controller/command", "/motor/command")
H_NS = 1_000_000  # 1 kHz


def jittery_spec(record: str) -> LoopSpec:
    """Jitter, reordering, loss on both paths and measurement noise: every random stream on."""
    return LoopSpec(
        time_mode="lockstep",
        duration=2.0,
        noise_std=0.01,
        seed=7,
        feedback=RelaySpec(
            delay_model="uniform",
            delay_low=0.0051,
            delay_high=0.0149,
            order="reorder",
            loss_model="bernoulli",
            loss_p=0.1,
            seed=3,
        ),
        feedforward=RelaySpec(
            delay=0.0305, loss_model="gilbert_elliott", ge_p_good_to_bad=0.05, seed=4
        ),
        record=record,
    )


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The same jittery run twice, side by side in two domains."""
    base = tmp_path_factory.mktemp("lockstep")
    specs = [jittery_spec(str(base / f"run{i}" / "run.mcap")) for i in range(2)]
    with ThreadPoolExecutor(2) as pool:
        runs = list(pool.map(lambda i: run_lockstep(specs[i], base / f"run{i}"), range(2)))
    return runs, [load(r.mcap, LOOP) for r in runs]


def test_two_runs_with_the_same_seeds_give_identical_recordings(two_runs):
    runs, (a, b) = two_runs
    for topic in LOOP:
        x, y = a.topics[topic], b.topics[topic]
        # The loop ran: of 2001 samples, 10 % are lost on the feedback path and reordering makes
        # the controller drop about half of the rest as stale; more than 500 get through.
        assert len(x) > 500, topic
        assert len(x) == len(y), topic
        np.testing.assert_array_equal(x.log_time_ns, y.log_time_ns, err_msg=topic)
        np.testing.assert_array_equal(x.stamp_ns, y.stamp_ns, err_msg=topic)
        assert set(x.fields) == set(y.fields)
        for name in x.fields:
            np.testing.assert_array_equal(x.fields[name], y.fields[name], err_msg=topic)
    for r in runs:
        assert r.report["sim_time_s"] == pytest.approx(2.0)
        assert set(r.exit_codes.values()) == {0}


def replay_channel(relay: RelaySpec, times_ns: np.ndarray) -> list[tuple[int, int]]:
    """(release time, index of the input) of an offline channel with the relay's models and seed."""
    channel = Channel(
        relay.delay_model_object(),
        relay.loss_model_object(),
        order=relay.order,
        max_in_flight=1000,  # the node's default
        seed=relay.seed,
    )
    out = []
    for i, t in enumerate(times_ns.tolist()):
        out += channel.release(t - 1)  # what left before this input arrived
        channel.offer(t, i)
    out += channel.release(2**62)
    return [(r.release_ns, r.payload) for r in out]


def test_every_message_arrives_at_exactly_origin_plus_sampled_delay(two_runs):
    runs, (rec, _) = two_runs
    spec = runs[0].spec
    state = rec.topics["/motor/state"]
    meas = rec.topics["/controller/measurement"]
    cmd = rec.topics["/controller/command"]
    applied = rec.topics["/motor/command"]
    # The motor samples on the exact grid t_k = k·h.
    np.testing.assert_array_equal(state.log_time_ns, np.arange(len(state)) * H_NS)
    np.testing.assert_array_equal(state.stamp_ns, state.log_time_ns)
    # Feedback relay: the recorded arrivals are the offline channel's releases, to the ns
    # (releases after the end of the run are not recorded).
    end = round(spec.duration * 1e9)
    expected = [(t, i) for t, i in replay_channel(spec.feedback, state.log_time_ns) if t <= end]
    assert len(expected) == len(meas)
    np.testing.assert_array_equal(meas.log_time_ns, [t for t, _ in expected])
    np.testing.assert_array_equal(meas.stamp_ns, state.stamp_ns[[i for _, i in expected]])
    np.testing.assert_array_equal(
        meas.fields["velocity"], state.fields["velocity"][[i for _, i in expected]]
    )
    # The controller answers at the arrival instant (stale measurements are dropped).
    at = {int(t): int(s) for t, s in zip(meas.log_time_ns, meas.stamp_ns, strict=True)}
    for t, s in zip(cmd.log_time_ns, cmd.stamp_ns, strict=True):
        assert at[int(t)] == s
    # Feedforward relay: 30.5 ms, not a multiple of h, kept exactly.
    expected = [(t, i) for t, i in replay_channel(spec.feedforward, cmd.log_time_ns) if t <= end]
    assert len(expected) == len(applied)
    np.testing.assert_array_equal(applied.log_time_ns, [t for t, _ in expected])
    np.testing.assert_array_equal(
        applied.fields["effort"], cmd.fields["effort"][[i for _, i in expected]]
    )


def test_motor_integrates_exactly_between_command_arrivals(two_runs):
    runs, (rec, _) = two_runs
    spec = runs[0].spec
    state, applied = rec.topics["/motor/state"], rec.topics["/motor/command"]
    sim = MotorSimulator(
        get_motor(spec.motor), noise_std=spec.noise_std, seed=spec.seed, omega_trip=spec.omega_trip
    )
    commands = list(
        zip(applied.log_time_ns.tolist(), applied.fields["effort"].tolist(), strict=True)
    )
    out = []
    for t in state.log_time_ns.tolist():
        while commands and commands[0][0] < t:  # a command at the sample instant comes after it
            sim.set_voltage(*commands.pop(0))
        out.append(sim.sample(t).velocity)
        while commands and commands[0][0] == t:
            sim.set_voltage(*commands.pop(0))
    # Same core, same arithmetic, same order of events: identical to the last bit.
    np.testing.assert_array_equal(state.fields["velocity"], out)


def contract_simulation(tau_ns: int, n: int, integrator: str = "backward") -> np.ndarray:
    """The loop of the ncs_testbed.margins.sampled timing contract, simulated with the cores."""
    sim = MotorSimulator(get_motor("ayasun"), omega_trip=1000.0)
    law = PILaw(0.3, 1.0, integrator=integrator)
    pending: list[tuple[int, float]] = []
    out = []
    for k in range(n):
        t = k * H_NS
        while pending and pending[0][0] <= t:
            sim.set_voltage(*pending.pop(0))
        y = sim.sample(t).velocity
        out.append(y)
        pending.append((t + tau_ns, law.update(10.0 - y, 0.0 if k == 0 else 1e-3)))
    return np.asarray(out)


def test_the_recorder_waits_for_metadata_written_after_the_nodes_started(tmp_path):
    """A lockstep run's metadata is written while its nodes start; the record is still in.

    Here it comes two seconds after the nodes were started, and the folder holds a stale file
    of an earlier run, which must not be embedded instead: the recorder is not ready (so the run
    does not start) until this run's file is there.
    """
    (tmp_path / "run_metadata.json").write_text(json.dumps({"stale": "an earlier run"}))
    spec = LoopSpec(
        time_mode="lockstep",
        duration=0.5,
        feedforward=RelaySpec(delay=0.01),
        record=str(tmp_path / "run.mcap"),
    )
    run_lockstep(spec, tmp_path, on_started=lambda group: time.sleep(2.0))
    meta = load(tmp_path / "run.mcap").metadata["ncs_testbed.run"]
    assert "stale" not in meta
    assert meta["time_mode"] == "lockstep"
    assert json.loads(meta["relays"])["feedforward"]["delay"]["delay"] == 0.01


def test_lockstep_decays_below_and_grows_above_tau_star_h(tmp_path):
    """The nodes follow the contract that τ*_h is computed for: ±1 % of τ*_h flips σ's sign."""
    margin = sampled_delay_margin(get_motor("ayasun"), 0.3, 1.0, h=1e-3, integrator="backward")
    tau = margin.tau_star_sampled
    seconds = 6.0

    def run(factor: float):
        # The delay split over both relays, as the onset experiments do.
        d = factor * tau / 2
        spec = LoopSpec(
            time_mode="lockstep",
            duration=seconds,
            feedback=RelaySpec(delay=d),
            feedforward=RelaySpec(delay=d),
            record=str(tmp_path / f"x{factor}" / "run.mcap"),
        )
        result = run_lockstep(spec, tmp_path / f"x{factor}")
        state = load(result.mcap, ["/motor/state"]).topics["/motor/state"]
        # Both relays round their delay to the ns on their own.
        return state, 2 * round(d * 1e9)

    with ThreadPoolExecutor(2) as pool:
        (below, tau_lo), (above, tau_hi) = pool.map(run, (0.99, 1.01))
    for state, tau_ns in ((below, tau_lo), (above, tau_hi)):
        np.testing.assert_array_equal(
            state.fields["velocity"], contract_simulation(tau_ns, len(state))
        )
    fits = []
    for state in (below, above):
        t = state.log_time_ns * 1e-9
        fits.append(fit_dominant_mode(t, state.fields["velocity"], t_start=1.0))
    lo, hi = fits
    assert lo.accepted, lo.reason
    assert hi.accepted, hi.reason
    # ±1 % of τ*_h moves the crossing pair by about ∓0.06 1/s (tests/test_sampled_margin.py);
    # a noise-free 5 s window resolves σ to far better than 0.01 1/s.
    assert lo.sigma < -0.02
    assert hi.sigma > 0.02
    # ω moves by about 0.3 % over ±1 % of τ (19.03 to 18.91 rad/s): 2 % leaves room, while a fit
    # to another mode (the next one is far from ω_h) would fail it.
    assert lo.omega == pytest.approx(margin.omega, rel=0.02)


def _run_with_fault(tmp_path, fault) -> str:
    spec = LoopSpec(
        time_mode="lockstep",
        duration=600.0,  # far longer than the test: only the fault can end it
        lockstep_timeout=2.0,
        feedforward=RelaySpec(delay=0.047),
    )
    started = threading.Event()

    def inject(group):
        def later():
            # Wait until the loop is really running (the recorder-less run has no file to
            # watch: the owner's log says when it starts).
            log = next(c for c in group.children if c.name == "lockstep_clock").log_path
            deadline = time.monotonic() + 60
            while "lockstep started" not in log.read_text() and time.monotonic() < deadline:
                time.sleep(0.1)
            time.sleep(0.5)
            fault(group)
            started.set()

        threading.Thread(target=later, daemon=True).start()

    t0 = time.monotonic()
    with pytest.raises(LockstepRunError) as info:
        run_lockstep(spec, tmp_path, on_started=inject)
    assert started.is_set()
    # Never a hang: the owner's timeout (2 s) plus teardown, well inside a minute.
    assert time.monotonic() - t0 < 90
    return str(info.value)


def test_a_node_that_stops_answering_aborts_the_run_naming_it(tmp_path):
    def stop_controller(group):
        child = next(c for c in group.children if c.name == "pi_controller")
        os.kill(child.popen.pid, signal.SIGSTOP)

    message = _run_with_fault(tmp_path, stop_controller)
    assert "lockstep_clock" in message
    assert "silent node(s): /pi_controller" in message


def test_a_killed_node_ends_the_run_naming_it(tmp_path):
    mapped: set[str] = set()

    def kill_feedback(group):
        # What a SIGKILL could leave in /dev/shm: the shared memory the run's nodes map.
        mapped.update(fast_dds_shm_mapped(c.popen.pid for c in group.children))
        group.kill("feedback")

    message = _run_with_fault(tmp_path, kill_feedback)
    assert "node feedback exited with code -9" in message
    assert not mapped, f"the run's nodes map Fast DDS shared memory: {sorted(mapped)}"
